#include "engine/store/store.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <set>

#include "engine/core/error.h"

namespace okrobot::store {
namespace {

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / newId("okrobot-store-test");
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "okrobot.db").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(StoreTest, MigratesToLatestOnceAndUsesWal) {
  int version = 0;
  {
    Store store(path_);
    version = store.schemaVersion();
    EXPECT_GE(version, 1);
  }
  Store again(path_);  // reopening does not re-run migrations
  EXPECT_EQ(again.schemaVersion(), version);
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path_.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &stmt, nullptr);
  ASSERT_EQ(sqlite3_step(stmt), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0)), "wal");
  sqlite3_finalize(stmt);
  for (const char* table : {"scans", "maps", "jobs", "job_events", "uploads", "idempotency_keys", "events"}) {
    sqlite3_prepare_v2(db, "SELECT count(*) FROM sqlite_master WHERE type='table' AND name=?", -1, &stmt, nullptr);
    sqlite3_bind_text(stmt, 1, table, -1, SQLITE_STATIC);
    ASSERT_EQ(sqlite3_step(stmt), SQLITE_ROW);
    EXPECT_EQ(sqlite3_column_int(stmt, 0), 1) << table;
    sqlite3_finalize(stmt);
  }
  sqlite3_close(db);
}

TEST_F(StoreTest, RefusesANewerSchema) {
  { Store store(path_); }
  sqlite3* db = nullptr;
  sqlite3_open(path_.c_str(), &db);
  sqlite3_exec(db, "PRAGMA user_version=999", nullptr, nullptr, nullptr);
  sqlite3_close(db);
  try {
    Store store(path_);
    FAIL() << "expected unavailable";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::unavailable);
    EXPECT_NE(std::string(e.what()).find("999"), std::string::npos);
  }
}

TEST_F(StoreTest, UnopenablePathIsUnavailable) {
  try {
    Store store((dir_ / "missing-dir" / "x.db").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::unavailable);
    EXPECT_EQ(e.field(), "store.path");
  }
}

TEST_F(StoreTest, EventsRoundTripAndTrim) {
  Store store(path_);
  for (int i = 1; i <= 30; ++i) store.appendEvent({"jobs", i, 1.0 * i, "{\"i\":" + std::to_string(i) + "}"});
  store.appendEvent({"maps/a", 1, 1.0, "{}"});
  auto rows = store.eventsAfter("jobs", 25, 100);
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows.front().seq, 26);
  EXPECT_EQ(rows.back().data_json, "{\"i\":30}");
  auto last = store.lastSeqs();
  EXPECT_EQ(last.size(), 2u);
  store.trimEvents(10);
  EXPECT_EQ(store.eventsAfter("jobs", 0, 100).size(), 10u);
  EXPECT_EQ(store.eventsAfter("jobs", 0, 100).front().seq, 21);
  EXPECT_EQ(store.eventsAfter("maps/a", 0, 100).size(), 1u);
}

TEST_F(StoreTest, UploadsAndScans) {
  Store store(path_);
  store.insertUpload({"upl_1", 100, 0, "filename aA==", "h", "/tmp/x.part", 1, 1, ""});
  store.setUploadOffset("upl_1", 40, 2);
  auto upload = store.upload("upl_1");
  ASSERT_TRUE(upload);
  EXPECT_EQ(upload->offset, 40u);
  EXPECT_EQ(store.staleUploads(3).size(), 1u);
  EXPECT_EQ(store.staleUploads(1.5).size(), 0u);
  store.setUploadScan("upl_1", "scan_1");
  EXPECT_EQ(store.staleUploads(3).size(), 0u) << "finished uploads never expire";
  store.insertScan({"scan_1", "home.r3d", "/d/scan_1.r3d", 100, "indexing", "", "{}", 1, 1});
  store.updateScanState("scan_1", "ready", "", "{\"frames\":3}");
  EXPECT_EQ(store.scan("scan_1")->info_json, "{\"frames\":3}");
  EXPECT_EQ(store.scans().size(), 1u);
  EXPECT_TRUE(store.deleteScan("scan_1"));
  EXPECT_FALSE(store.deleteScan("scan_1"));
  EXPECT_FALSE(store.scan("scan_1"));
}

TEST_F(StoreTest, JobsPaginateNewestFirstWithStableTokens) {
  Store store(path_);
  for (int i = 0; i < 7; ++i) {
    JobRow job;
    job.id = "job_" + std::to_string(i);
    job.state = i % 2 ? "failed" : "succeeded";
    job.created = job.updated = 100 + i;
    store.insertJob(job);
  }
  auto [page1, token1] = store.jobs("", "", 3);
  ASSERT_EQ(page1.size(), 3u);
  EXPECT_EQ(page1[0].id, "job_6");
  ASSERT_FALSE(token1.empty());
  auto [page2, token2] = store.jobs("", token1, 3);
  EXPECT_EQ(page2[0].id, "job_3");
  auto [page3, token3] = store.jobs("", token2, 3);
  EXPECT_EQ(page3.size(), 1u);
  EXPECT_TRUE(token3.empty());
  auto [failed, none] = store.jobs("failed", "", 10);
  EXPECT_EQ(failed.size(), 3u);
  EXPECT_THROW(store.jobs("", "garbage", 3), Error);
  auto counts = store.jobCounts();
  EXPECT_EQ(counts.size(), 2u);
}

TEST_F(StoreTest, IdempotencyKeysAreScoped) {
  Store store(path_);
  store.putIdempotent("POST /api/v1/jobs", {"k1", "h", 202, "{}", 1});
  EXPECT_TRUE(store.idempotent("POST /api/v1/jobs", "k1"));
  EXPECT_FALSE(store.idempotent("POST /api/v1/maps", "k1"));
}

TEST(StoreIds, AreUniqueAndPrefixed) {
  std::set<std::string> ids;
  for (int i = 0; i < 1000; ++i) ids.insert(newId("job"));
  EXPECT_EQ(ids.size(), 1000u);
  EXPECT_EQ(newId("scan").rfind("scan_", 0), 0u);
}

}  // namespace
}  // namespace okrobot::store
