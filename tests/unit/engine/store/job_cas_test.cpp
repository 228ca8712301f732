#include <gtest/gtest.h>
#include <sqlite3.h>

#include <atomic>
#include <filesystem>
#include <thread>
#include <vector>

#include "engine/core/error.h"
#include "engine/store/store.h"

namespace okrobot::store {
namespace {

class JobStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / newId("okrobot-job-test");
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "okrobot.db").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static JobRow queuedJob(const std::string& id) {
    JobRow job;
    job.id = id;
    job.map_id = "map_1";
    job.pick = "blue mug";
    job.place = "sink";
    job.state = std::string(toString(JobState::queued));
    job.created = job.updated = nowSeconds();
    return job;
  }

  /// Read a column straight from the file with a second connection (what a restart would see).
  double storedProgress(const std::string& table, const std::string& id) {
    sqlite3* db = nullptr;
    EXPECT_EQ(sqlite3_open(path_.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* stmt = nullptr;
    const std::string sql = "SELECT progress FROM " + table + " WHERE id = ?";
    sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr);
    sqlite3_bind_text(stmt, 1, id.c_str(), -1, SQLITE_TRANSIENT);
    double value = -1;
    if (sqlite3_step(stmt) == SQLITE_ROW) value = sqlite3_column_double(stmt, 0);
    sqlite3_finalize(stmt);
    sqlite3_close(db);
    return value;
  }

  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(JobStoreTest, CompareAndSetAppliesOnlyFromTheExpectedState) {
  Store store(path_);
  store.insertJob(queuedJob("job_1"));
  JobPatch start;
  start.state = JobState::executing;
  start.phase = "navigating_to_object";
  EXPECT_TRUE(store.updateJobIf("job_1", JobState::queued, start, R"({"state":"executing"})"));
  EXPECT_FALSE(store.updateJobIf("job_1", JobState::queued, start)) << "already executing";
  auto job = store.job("job_1");
  ASSERT_TRUE(job);
  EXPECT_EQ(job->state, "executing");
  EXPECT_EQ(job->phase, "navigating_to_object");
  EXPECT_EQ(job->pick, "blue mug") << "unpatched fields keep their value";

  JobPatch fail;
  fail.state = JobState::failed;
  fail.error_code = "robot_link_lost";
  fail.error_msg = "no joint_states for 1.2 s";
  fail.attempts = 2;
  EXPECT_FALSE(store.updateJobIf("job_1", JobState::canceling, fail));
  EXPECT_TRUE(store.updateJobIf("job_1", JobState::executing, fail, R"({"state":"failed"})"));
  job = store.job("job_1");
  EXPECT_EQ(job->state, "failed");
  EXPECT_EQ(job->error_code, "robot_link_lost");
  EXPECT_EQ(job->attempts, 2);
  EXPECT_EQ(job->phase, "navigating_to_object");
  EXPECT_FALSE(store.updateJobIf("job_missing", JobState::queued, start));

  const auto history = store.jobEvents("job_1");
  ASSERT_EQ(history.size(), 2u) << "refused patches write no event";
  EXPECT_EQ(history[0].seq, 1);
  EXPECT_EQ(history[0].data_json, R"({"state":"executing"})");
  EXPECT_EQ(history[1].seq, 2);
  EXPECT_EQ(history[1].data_json, R"({"state":"failed"})");
}

TEST_F(JobStoreTest, CancelRaceHasExactlyOneWinner) {
  Store store(path_);
  store.insertJob(queuedJob("job_1"));
  JobPatch exec;
  exec.state = JobState::executing;
  ASSERT_TRUE(store.updateJobIf("job_1", JobState::queued, exec));
  std::atomic<int> wins{0};
  std::vector<std::thread> racers;
  for (int k = 0; k < 8; ++k) {
    racers.emplace_back([&, k] {
      JobPatch p;
      p.state = k % 2 ? JobState::canceling : JobState::succeeded;
      if (store.updateJobIf("job_1", JobState::executing, p)) ++wins;
    });
  }
  for (auto& t : racers) t.join();
  EXPECT_EQ(wins.load(), 1);
}

TEST_F(JobStoreTest, HubEventIsWrittenWithTheRowOrNotAtAll) {
  Store store(path_);
  store.insertJob(queuedJob("job_1"));
  JobPatch p;
  p.state = JobState::canceled;
  const EventRow event{"jobs", 7, nowSeconds(), R"({"job_id":"job_1","state":"canceled"})"};
  EXPECT_FALSE(store.updateJobIf("job_1", JobState::executing, p, "{}", &event));
  EXPECT_TRUE(store.eventsAfter("jobs", 0, 10).empty()) << "a refused CAS must not publish";
  EXPECT_TRUE(store.updateJobIf("job_1", JobState::queued, p, "{}", &event));
  const auto events = store.eventsAfter("jobs", 0, 10);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].seq, 7);
  EXPECT_EQ(events[0].data_json, event.data_json);
}

TEST_F(JobStoreTest, FailedEventInsertRollsBackTheRowChange) {
  Store store(path_);
  store.insertJob(queuedJob("job_1"));
  {
    // Make the job_events insert fail inside the transaction.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path_.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "CREATE TRIGGER no_events BEFORE INSERT ON job_events "
                           "BEGIN SELECT RAISE(ABORT, 'disk says no'); END",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  JobPatch p;
  p.state = JobState::executing;
  EXPECT_THROW(store.updateJobIf("job_1", JobState::queued, p, R"({"x":1})"), Error);
  EXPECT_EQ(store.job("job_1")->state, "queued") << "row change must roll back with its event";
  // The store is still usable afterwards.
  EXPECT_TRUE(store.updateJobIf("job_1", JobState::queued, p));
}

TEST_F(JobStoreTest, ProgressTicksStayInMemoryUntilAPhaseChange) {
  {
    Store store(path_);
    store.insertJob(queuedJob("job_1"));
    JobPatch exec;
    exec.state = JobState::executing;
    exec.phase = "navigating_to_object";
    exec.progress = 0.0;
    ASSERT_TRUE(store.updateJobIf("job_1", JobState::queued, exec));
    for (int i = 1; i <= 50; ++i) store.setJobProgress("job_1", i / 100.0);
    EXPECT_DOUBLE_EQ(store.job("job_1")->progress, 0.5) << "readers see the live value";
    EXPECT_DOUBLE_EQ(store.jobs("", "", 10).first.at(0).progress, 0.5);
    EXPECT_DOUBLE_EQ(storedProgress("jobs", "job_1"), 0.0) << "ticks are not written";
    JobPatch phase;
    phase.phase = "grasping";
    ASSERT_TRUE(store.updateJobIf("job_1", JobState::executing, phase));
    EXPECT_DOUBLE_EQ(storedProgress("jobs", "job_1"), 0.5) << "the phase change persists the last tick";
    store.setJobProgress("job_1", 0.7);
    EXPECT_DOUBLE_EQ(storedProgress("jobs", "job_1"), 0.5);
  }  // closing the store flushes pending progress
  EXPECT_DOUBLE_EQ(storedProgress("jobs", "job_1"), 0.7);
}

TEST_F(JobStoreTest, MapProgressIsCoalescedToo) {
  Store store(path_);
  store.insertMap({"map_1", "scan_1", "building", 0, "{}", "", "", 1, 1});
  store.setMapProgress("map_1", 0.25);
  EXPECT_DOUBLE_EQ(store.map("map_1")->progress, 0.25);
  EXPECT_DOUBLE_EQ(store.maps().at(0).progress, 0.25);
  EXPECT_DOUBLE_EQ(storedProgress("maps", "map_1"), 0.0);
  store.flushProgress();
  EXPECT_DOUBLE_EQ(storedProgress("maps", "map_1"), 0.25);
  store.setMapProgress("map_1", 0.5);
  MapRow done = *store.map("map_1");
  done.state = std::string(toString(MapState::ready));
  done.progress = 1.0;
  store.updateMap(done);
  EXPECT_DOUBLE_EQ(store.map("map_1")->progress, 1.0) << "an explicit update wins over a stale tick";
  EXPECT_DOUBLE_EQ(storedProgress("maps", "map_1"), 1.0);
}

TEST_F(JobStoreTest, UnknownStateNamesAreRefused) {
  Store store(path_);
  JobRow job = queuedJob("job_1");
  job.state = "exploded";
  EXPECT_THROW(store.insertJob(job), Error);
  EXPECT_THROW(store.insertScan({"scan_1", "a", "/a", 1, "half-done", "", "{}", 1, 1}), Error);
  store.insertScan({"scan_1", "a", "/a", 1, "indexing", "", "{}", 1, 1});
  EXPECT_THROW(store.updateScanState("scan_1", "sort of ready", "", "{}"), Error);
  store.updateScanState("scan_1", ScanState::invalid, "bad zip", "{}");
  EXPECT_EQ(store.scan("scan_1")->state, "invalid");
  EXPECT_EQ(store.scan("scan_1")->error, "bad zip");
}

}  // namespace
}  // namespace okrobot::store
