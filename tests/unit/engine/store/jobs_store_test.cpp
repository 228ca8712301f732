// The store's additions for pick-and-drop jobs: job fields, insert with the first event and an
// Idempotency-Key, unfinished/last-finished queries, the map_id filter, alignments, deliveries.
#include <gtest/gtest.h>

#include <filesystem>

#include "engine/core/error.h"
#include "engine/store/store.h"

namespace okrobot::store {
namespace {

class JobsStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / newId("okrobot-jobs-store-test");
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "okrobot.db").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  static JobRow job(const std::string& id, const std::string& state = "queued", double created = 0) {
    JobRow j;
    j.id = id;
    j.map_id = "map_1";
    j.pick = "mug";
    j.place = "sink";
    j.state = state;
    j.created = j.updated = created > 0 ? created : nowSeconds();
    return j;
  }
  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(JobsStoreTest, NewJobFieldsRoundTripAndSurviveAReopen) {
  {
    Store store(path_);
    EXPECT_EQ(store.schemaVersion(), 2);
    JobRow j = job("job_1");
    j.request_json = R"({"confirm":{"center":[1,2,3],"extent":[0,0,0]}})";
    ASSERT_TRUE(store.insertJob(j, R"({"event":"state","state":"queued"})", nullptr));
    JobPatch p;
    p.state = JobState::executing;
    p.started = 100.5;
    ASSERT_TRUE(store.updateJobIf("job_1", JobState::queued, p));
    p = {};
    p.state = JobState::failed;
    p.finished = 200.25;
    p.timings_json = R"([{"phase":"localizing","seconds":3}])";
    ASSERT_TRUE(store.updateJobIf("job_1", JobState::executing, p));
  }
  Store store(path_);
  const auto row = store.job("job_1");
  ASSERT_TRUE(row);
  EXPECT_EQ(row->request_json, R"({"confirm":{"center":[1,2,3],"extent":[0,0,0]}})");
  EXPECT_EQ(row->started, 100.5);
  EXPECT_EQ(row->finished, 200.25);
  EXPECT_EQ(row->timings_json, R"([{"phase":"localizing","seconds":3}])");
  const auto events = store.jobEvents("job_1");
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].seq, 1);
  EXPECT_EQ(store.lastFinishedJob()->id, "job_1");
}

TEST_F(JobsStoreTest, IdempotencyKeyIsTakenOnceUntilItExpires) {
  Store store(path_);
  const double now = nowSeconds();
  IdempotentInsert key{.scope = "POST /api/v1/jobs", .row = {"k", "hash1", 202, "{\"id\":\"job_1\"}", now - 100},
                       .replace_before = now - 1000};
  EXPECT_TRUE(store.insertJob(job("job_1"), "", &key));
  key.row.created = now;
  EXPECT_FALSE(store.insertJob(job("job_2"), "{}", &key));
  EXPECT_FALSE(store.job("job_2"));
  EXPECT_TRUE(store.jobEvents("job_2").empty());
  // Expired (created before replace_before): the key is taken again, by the new job.
  key.replace_before = now - 10;
  key.row.body = "{\"id\":\"job_3\"}";
  EXPECT_TRUE(store.insertJob(job("job_3"), "", &key));
  EXPECT_EQ(store.idempotent("POST /api/v1/jobs", "k")->body, "{\"id\":\"job_3\"}");
  EXPECT_EQ(store.purgeIdempotent(now + 1), 1);
  EXPECT_FALSE(store.idempotent("POST /api/v1/jobs", "k"));
}

TEST_F(JobsStoreTest, UnfinishedJobsOldestFirstAndTheMapFilter) {
  Store store(path_);
  store.insertJob(job("job_c", "queued", 30));
  store.insertJob(job("job_a", "executing", 10));
  store.insertJob(job("job_b", "succeeded", 20));
  store.insertJob(job("job_d", "canceling", 40));
  JobRow other = job("job_e", "queued", 50);
  other.map_id = "map_2";
  store.insertJob(other);
  std::vector<std::string> ids;
  for (const auto& j : store.unfinishedJobs()) ids.push_back(j.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"job_a", "job_c", "job_d", "job_e"}));
  const auto [rows, next] = store.jobs("queued", "", 10, "map_2");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].id, "job_e");
  EXPECT_EQ(store.jobs("", "", 10, "map_1").first.size(), 4u);
  EXPECT_FALSE(store.lastFinishedJob());  // none has a finished time
}

TEST_F(JobsStoreTest, OneAlignmentPerMapAndDeletingTheMapRemovesIt) {
  Store store(path_);
  MapRow m;
  m.id = "map_1";
  m.scan_id = "scan_1";
  m.state = "ready";
  store.insertMap(m);
  AlignmentRow a;
  a.map_id = "map_1";
  a.robot_in_map = {1, 2, 0.5};
  a.robot_in_odom = {0.1, -0.2, 0.05};
  a.method = "two_points";
  a.input_json = "{}";
  a.created = 10;
  store.putAlignment(a);
  a.robot_in_map = {3, 4, -1};
  a.created = 20;
  store.putAlignment(a);
  AlignmentRow b = a;
  b.map_id = "map_2";
  b.created = 15;
  store.putAlignment(b);
  const auto got = store.alignment("map_1");
  ASSERT_TRUE(got);
  EXPECT_EQ(got->robot_in_map.x, 3);
  EXPECT_EQ(got->robot_in_map.yaw, -1);
  EXPECT_EQ(got->robot_in_odom.y, -0.2);
  EXPECT_EQ(got->method, "two_points");
  EXPECT_EQ(store.latestAlignment()->map_id, "map_1");
  EXPECT_TRUE(store.deleteMap("map_1"));
  EXPECT_FALSE(store.alignment("map_1"));
  EXPECT_EQ(store.latestAlignment()->map_id, "map_2");
}

TEST_F(JobsStoreTest, DeliveriesAreRecordedAndPendingOnesListedByNextTry) {
  Store store(path_);
  DeliveryRow d;
  d.id = "dlv_1";
  d.job_id = "job_1";
  d.url = "http://h/a";
  d.event_type = "job.queued";
  d.body = "{}";
  d.next_at = 5;
  d.created = d.updated = 1;
  store.insertDelivery(d);
  DeliveryRow e = d;
  e.id = "dlv_2";
  e.next_at = 3;
  e.created = 2;
  store.insertDelivery(e);
  auto pending = store.pendingDeliveries();
  ASSERT_EQ(pending.size(), 2u);
  EXPECT_EQ(pending[0].id, "dlv_2");
  d.attempts = 2;
  d.status_code = 200;
  d.delivered = d.done = true;
  d.updated = 9;
  store.updateDelivery(d);
  pending = store.pendingDeliveries();
  ASSERT_EQ(pending.size(), 1u);
  const auto rows = store.deliveries("job_1");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].id, "dlv_1");
  EXPECT_TRUE(rows[0].delivered);
  EXPECT_EQ(rows[0].attempts, 2);
  EXPECT_EQ(rows[0].status_code, 200);
}

}  // namespace
}  // namespace okrobot::store
