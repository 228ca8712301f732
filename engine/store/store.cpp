#include "engine/store/store.h"

#include <spdlog/spdlog.h>
#include <sqlite3.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "engine/core/error.h"

namespace okrobot::store {

namespace {

// Migrations are append-only: never edit one that has shipped, add the next.
const char* const kMigrations[] = {
    // 1: the initial schema.
    R"sql(
    CREATE TABLE events (
      topic TEXT NOT NULL, seq INTEGER NOT NULL, time REAL NOT NULL, data TEXT NOT NULL,
      PRIMARY KEY (topic, seq)) WITHOUT ROWID;
    CREATE TABLE uploads (
      id TEXT PRIMARY KEY, length INTEGER NOT NULL, offset INTEGER NOT NULL, metadata TEXT NOT NULL,
      filename TEXT NOT NULL, part_path TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL,
      scan_id TEXT NOT NULL DEFAULT '');
    CREATE TABLE scans (
      id TEXT PRIMARY KEY, name TEXT NOT NULL, path TEXT NOT NULL, size_bytes INTEGER NOT NULL,
      state TEXT NOT NULL, error TEXT NOT NULL, info TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
    CREATE TABLE maps (
      id TEXT PRIMARY KEY, scan_id TEXT NOT NULL, state TEXT NOT NULL, progress REAL NOT NULL,
      options TEXT NOT NULL, result TEXT NOT NULL, error TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
    CREATE TABLE jobs (
      id TEXT PRIMARY KEY, map_id TEXT NOT NULL, pick TEXT NOT NULL, place TEXT NOT NULL, state TEXT NOT NULL,
      phase TEXT NOT NULL, progress REAL NOT NULL, attempts INTEGER NOT NULL, error_code TEXT NOT NULL,
      error_msg TEXT NOT NULL, plan TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
    CREATE INDEX jobs_by_created ON jobs (created DESC, id DESC);
    CREATE TABLE job_events (
      job_id TEXT NOT NULL, seq INTEGER NOT NULL, time REAL NOT NULL, data TEXT NOT NULL,
      PRIMARY KEY (job_id, seq)) WITHOUT ROWID;
    CREATE TABLE idempotency_keys (
      scope TEXT NOT NULL, key TEXT NOT NULL, request_hash TEXT NOT NULL, status INTEGER NOT NULL,
      body TEXT NOT NULL, created REAL NOT NULL, PRIMARY KEY (scope, key)) WITHOUT ROWID;
    )sql",
    // 2: pick-and-drop jobs (request, timings, start/end times), alignments, webhook deliveries.
    R"sql(
    ALTER TABLE jobs ADD COLUMN request TEXT NOT NULL DEFAULT '{}';
    ALTER TABLE jobs ADD COLUMN timings TEXT NOT NULL DEFAULT '[]';
    ALTER TABLE jobs ADD COLUMN started REAL NOT NULL DEFAULT 0;
    ALTER TABLE jobs ADD COLUMN finished REAL NOT NULL DEFAULT 0;
    CREATE INDEX jobs_by_state ON jobs (state, created);
    CREATE TABLE alignments (
      map_id TEXT PRIMARY KEY, map_x REAL NOT NULL, map_y REAL NOT NULL, map_yaw REAL NOT NULL,
      odom_x REAL NOT NULL, odom_y REAL NOT NULL, odom_yaw REAL NOT NULL, method TEXT NOT NULL,
      input TEXT NOT NULL, created REAL NOT NULL);
    CREATE TABLE webhook_deliveries (
      id TEXT PRIMARY KEY, job_id TEXT NOT NULL, url TEXT NOT NULL, event_type TEXT NOT NULL, body TEXT NOT NULL,
      attempts INTEGER NOT NULL, status_code INTEGER NOT NULL, last_error TEXT NOT NULL, delivered INTEGER NOT NULL,
      done INTEGER NOT NULL, next_at REAL NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
    CREATE INDEX deliveries_by_job ON webhook_deliveries (job_id, created);
    )sql",
};

/// One prepared statement; binds by position (1-based), finalizes on destruction.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw Error(Code::internal, std::string("sqlite prepare: ") + sqlite3_errmsg(db));
  }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& bind(int i, const char* v) { return bind(i, std::string(v)); }
  Stmt& bind(int i, double v) {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  Stmt& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Stmt& bind(int i, std::uint64_t v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }

  /// Advance; true while a row is available.
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw Error(Code::io_error, std::string("sqlite: ") + sqlite3_errmsg(db_));
  }
  void run() {
    while (step()) {
    }
  }
  /// Ready the statement to run again with new bindings.
  void reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  std::string text(int col) const {
    const auto* p = sqlite3_column_text(stmt_, col);
    return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(stmt_, col)) : std::string();
  }
  double real(int col) const { return sqlite3_column_double(stmt_, col); }
  std::int64_t integer(int col) const { return sqlite3_column_int64(stmt_, col); }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

UploadRow readUpload(const Stmt& s) {
  UploadRow u;
  u.id = s.text(0);
  u.length = static_cast<std::uint64_t>(s.integer(1));
  u.offset = static_cast<std::uint64_t>(s.integer(2));
  u.metadata = s.text(3);
  u.filename = s.text(4);
  u.part_path = s.text(5);
  u.created = s.real(6);
  u.updated = s.real(7);
  u.scan_id = s.text(8);
  return u;
}
constexpr const char* kUploadCols = "id, length, offset, metadata, filename, part_path, created, updated, scan_id";

ScanRow readScan(const Stmt& s) {
  ScanRow r;
  r.id = s.text(0);
  r.name = s.text(1);
  r.path = s.text(2);
  r.size_bytes = static_cast<std::uint64_t>(s.integer(3));
  r.state = s.text(4);
  r.error = s.text(5);
  r.info_json = s.text(6);
  r.created = s.real(7);
  r.updated = s.real(8);
  return r;
}
constexpr const char* kScanCols = "id, name, path, size_bytes, state, error, info, created, updated";

MapRow readMap(const Stmt& s) {
  MapRow m;
  m.id = s.text(0);
  m.scan_id = s.text(1);
  m.state = s.text(2);
  m.progress = s.real(3);
  m.options_json = s.text(4);
  m.result_json = s.text(5);
  m.error = s.text(6);
  m.created = s.real(7);
  m.updated = s.real(8);
  return m;
}
constexpr const char* kMapCols = "id, scan_id, state, progress, options, result, error, created, updated";

JobRow readJob(const Stmt& s) {
  JobRow j;
  j.id = s.text(0);
  j.map_id = s.text(1);
  j.pick = s.text(2);
  j.place = s.text(3);
  j.state = s.text(4);
  j.phase = s.text(5);
  j.progress = s.real(6);
  j.attempts = static_cast<int>(s.integer(7));
  j.error_code = s.text(8);
  j.error_msg = s.text(9);
  j.plan_json = s.text(10);
  j.created = s.real(11);
  j.updated = s.real(12);
  j.request_json = s.text(13);
  j.timings_json = s.text(14);
  j.started = s.real(15);
  j.finished = s.real(16);
  return j;
}
constexpr const char* kJobCols =
    "id, map_id, pick, place, state, phase, progress, attempts, error_code, error_msg, plan, created, updated, "
    "request, timings, started, finished";

AlignmentRow readAlignment(const Stmt& s) {
  AlignmentRow a;
  a.map_id = s.text(0);
  a.robot_in_map = {s.real(1), s.real(2), s.real(3)};
  a.robot_in_odom = {s.real(4), s.real(5), s.real(6)};
  a.method = s.text(7);
  a.input_json = s.text(8);
  a.created = s.real(9);
  return a;
}
constexpr const char* kAlignmentCols =
    "map_id, map_x, map_y, map_yaw, odom_x, odom_y, odom_yaw, method, input, created";

DeliveryRow readDelivery(const Stmt& s) {
  DeliveryRow d;
  d.id = s.text(0);
  d.job_id = s.text(1);
  d.url = s.text(2);
  d.event_type = s.text(3);
  d.body = s.text(4);
  d.attempts = static_cast<int>(s.integer(5));
  d.status_code = static_cast<int>(s.integer(6));
  d.last_error = s.text(7);
  d.delivered = s.integer(8) != 0;
  d.done = s.integer(9) != 0;
  d.next_at = s.real(10);
  d.created = s.real(11);
  d.updated = s.real(12);
  return d;
}
constexpr const char* kDeliveryCols =
    "id, job_id, url, event_type, body, attempts, status_code, last_error, delivered, done, next_at, created, updated";

std::string sql(const std::string& a, const char* cols, const std::string& b) { return a + cols + b; }

// The same three statements for every entity table: one row by id, all rows newest first, delete by id.
template <class Row>
std::optional<Row> selectById(sqlite3* db, const char* table, const char* cols, Row (*read)(const Stmt&),
                              const std::string& id) {
  Stmt s(db, sql("SELECT ", cols, std::string(" FROM ") + table + " WHERE id = ?").c_str());
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read(s);
}

template <class Row>
std::vector<Row> selectNewestFirst(sqlite3* db, const char* table, const char* cols, Row (*read)(const Stmt&)) {
  Stmt s(db, sql("SELECT ", cols, std::string(" FROM ") + table + " ORDER BY created DESC, id DESC").c_str());
  std::vector<Row> rows;
  while (s.step()) rows.push_back(read(s));
  return rows;
}

bool deleteById(sqlite3* db, const char* table, const std::string& id) {
  Stmt(db, (std::string("DELETE FROM ") + table + " WHERE id = ?").c_str()).bind(1, id).run();
  return sqlite3_changes(db) > 0;
}

void execSql(sqlite3* db, const char* text) {
  char* message = nullptr;
  if (sqlite3_exec(db, text, nullptr, nullptr, &message) != SQLITE_OK) {
    std::string why = message ? message : "unknown";
    sqlite3_free(message);
    throw Error(Code::io_error, "sqlite: " + why);
  }
}

/// BEGIN IMMEDIATE .. COMMIT; rolls back when destroyed uncommitted (an exception unwound it).
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) { execSql(db_, "BEGIN IMMEDIATE"); }
  ~Transaction() {
    if (done_) return;
    try {
      execSql(db_, "ROLLBACK");
    } catch (const Error& e) {
      spdlog::error("store: rollback failed: {}", e.what());
    }
  }
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit() {
    execSql(db_, "COMMIT");
    done_ = true;
  }

 private:
  sqlite3* db_;
  bool done_ = false;
};

// Rows carry states as their stable names; refuse a name the enums do not know (a caller bug
// that would otherwise be stored and served).
void checkState(std::optional<ScanState> parsed, const std::string& name) {
  if (!parsed) throw Error(Code::internal, "unknown scan state '" + name + "'", "state");
}
void checkState(std::optional<MapState> parsed, const std::string& name) {
  if (!parsed) throw Error(Code::internal, "unknown map state '" + name + "'", "state");
}
void checkState(std::optional<JobState> parsed, const std::string& name) {
  if (!parsed) throw Error(Code::internal, "unknown job state '" + name + "'", "state");
}

void overlay(const std::map<std::string, double>& pending, auto& row) {
  if (const auto it = pending.find(row.id); it != pending.end()) row.progress = it->second;
}

}  // namespace

double nowSeconds() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count() / 1e6;
}

std::string newId(const std::string& prefix) {
  thread_local std::mt19937_64 rng{std::random_device{}() ^
                                   static_cast<std::uint64_t>(
                                       std::chrono::steady_clock::now().time_since_epoch().count())};
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(rng()));
  return prefix + "_" + hex;
}

Store::Store(const std::string& path, bool synchronous_full) {
  if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(Code::unavailable, "cannot open store '" + path + "': " + why, "store.path");
  }
  sqlite3_busy_timeout(db_, 5000);
  try {
    exec("PRAGMA journal_mode=WAL");
    exec(synchronous_full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL");
    exec("PRAGMA foreign_keys=ON");
    migrate();
  } catch (const Error& e) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(Code::unavailable, "cannot prepare store '" + path + "': " + e.what(), "store.path");
  }
}

Store::~Store() {
  if (!db_) return;
  try {
    std::lock_guard lock(mutex_);
    flushProgressLocked();
  } catch (const Error& e) {
    spdlog::error("store: progress not saved at close: {}", e.what());
  }
  sqlite3_close(db_);
}

void Store::exec(const char* text) { execSql(db_, text); }

void Store::migrate() {
  std::lock_guard lock(mutex_);
  int version = 0;
  {
    Stmt s(db_, "PRAGMA user_version");
    if (s.step()) version = static_cast<int>(s.integer(0));
  }
  const int latest = static_cast<int>(std::size(kMigrations));
  if (version > latest)
    throw Error(Code::unavailable, "store schema version " + std::to_string(version) +
                                       " is newer than this build knows (" + std::to_string(latest) + ")");
  for (int v = version; v < latest; ++v) {
    exec("BEGIN IMMEDIATE");
    try {
      exec(kMigrations[v]);
      exec(("PRAGMA user_version=" + std::to_string(v + 1)).c_str());
      exec("COMMIT");
    } catch (...) {
      exec("ROLLBACK");
      throw;
    }
  }
}

int Store::schemaVersion() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "PRAGMA user_version");
  return s.step() ? static_cast<int>(s.integer(0)) : 0;
}

bool Store::healthy() {
  std::lock_guard lock(mutex_);
  try {
    Stmt s(db_, "SELECT 1");
    return s.step();
  } catch (const Error& e) {
    spdlog::warn("store health check failed: {}", e.what());
    return false;
  }
}

void Store::appendEvent(const EventRow& e) {
  std::lock_guard lock(mutex_);
  Stmt(db_, "INSERT OR REPLACE INTO events (topic, seq, time, data) VALUES (?, ?, ?, ?)")
      .bind(1, e.topic).bind(2, e.seq).bind(3, e.time).bind(4, e.data_json).run();
}

void Store::appendEvents(const std::vector<EventRow>& events) {
  if (events.empty()) return;
  std::lock_guard lock(mutex_);
  exec("BEGIN IMMEDIATE");
  try {
    Stmt s(db_, "INSERT OR REPLACE INTO events (topic, seq, time, data) VALUES (?, ?, ?, ?)");
    for (const auto& e : events) {
      s.bind(1, e.topic).bind(2, e.seq).bind(3, e.time).bind(4, e.data_json).run();
      s.reset();
    }
    exec("COMMIT");
  } catch (...) {
    exec("ROLLBACK");
    throw;
  }
}

std::vector<EventRow> Store::eventsAfter(const std::string& topic, std::int64_t after, int limit) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "SELECT topic, seq, time, data FROM events WHERE topic = ? AND seq > ? ORDER BY seq LIMIT ?");
  s.bind(1, topic).bind(2, after).bind(3, limit);
  std::vector<EventRow> rows;
  while (s.step()) rows.push_back({s.text(0), s.integer(1), s.real(2), s.text(3)});
  return rows;
}

std::vector<std::pair<std::string, std::int64_t>> Store::lastSeqs() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "SELECT topic, MAX(seq) FROM events GROUP BY topic");
  std::vector<std::pair<std::string, std::int64_t>> rows;
  while (s.step()) rows.emplace_back(s.text(0), s.integer(1));
  return rows;
}

void Store::trimEvents(int keep) {
  std::lock_guard lock(mutex_);
  Stmt(db_,
       "DELETE FROM events WHERE EXISTS (SELECT 1 FROM (SELECT topic t, MAX(seq) m FROM events GROUP BY topic) "
       "WHERE t = events.topic AND events.seq <= m - ?)")
      .bind(1, keep).run();
}

void Store::insertUpload(const UploadRow& u) {
  std::lock_guard lock(mutex_);
  Stmt(db_, sql("INSERT INTO uploads (", kUploadCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str())
      .bind(1, u.id).bind(2, u.length).bind(3, u.offset).bind(4, u.metadata).bind(5, u.filename)
      .bind(6, u.part_path).bind(7, u.created).bind(8, u.updated).bind(9, u.scan_id).run();
}

std::optional<UploadRow> Store::upload(const std::string& id) {
  std::lock_guard lock(mutex_);
  return selectById(db_, "uploads", kUploadCols, readUpload, id);
}

void Store::setUploadOffset(const std::string& id, std::uint64_t offset, double updated) {
  std::lock_guard lock(mutex_);
  Stmt(db_, "UPDATE uploads SET offset = ?, updated = ? WHERE id = ?").bind(1, offset).bind(2, updated)
      .bind(3, id).run();
}

void Store::setUploadScan(const std::string& id, const std::string& scan_id) {
  std::lock_guard lock(mutex_);
  Stmt(db_, "UPDATE uploads SET scan_id = ? WHERE id = ?").bind(1, scan_id).bind(2, id).run();
}

void Store::deleteUpload(const std::string& id) {
  std::lock_guard lock(mutex_);
  deleteById(db_, "uploads", id);
}

std::vector<UploadRow> Store::staleUploads(double before) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kUploadCols, " FROM uploads WHERE scan_id = '' AND updated < ?").c_str());
  s.bind(1, before);
  std::vector<UploadRow> rows;
  while (s.step()) rows.push_back(readUpload(s));
  return rows;
}

void Store::insertScan(const ScanRow& r) {
  checkState(parseScanState(r.state), r.state);
  std::lock_guard lock(mutex_);
  Stmt(db_, sql("INSERT INTO scans (", kScanCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str())
      .bind(1, r.id).bind(2, r.name).bind(3, r.path).bind(4, r.size_bytes).bind(5, r.state).bind(6, r.error)
      .bind(7, r.info_json).bind(8, r.created).bind(9, r.updated).run();
}

void Store::updateScanState(const std::string& id, ScanState state, const std::string& error,
                            const std::string& info_json) {
  updateScanState(id, std::string(toString(state)), error, info_json);
}

void Store::updateScanState(const std::string& id, const std::string& state, const std::string& error,
                            const std::string& info_json) {
  checkState(parseScanState(state), state);
  std::lock_guard lock(mutex_);
  Stmt(db_, "UPDATE scans SET state = ?, error = ?, info = ?, updated = ? WHERE id = ?")
      .bind(1, state).bind(2, error).bind(3, info_json).bind(4, nowSeconds()).bind(5, id).run();
}

std::optional<ScanRow> Store::scan(const std::string& id) {
  std::lock_guard lock(mutex_);
  return selectById(db_, "scans", kScanCols, readScan, id);
}

std::vector<ScanRow> Store::scans() {
  std::lock_guard lock(mutex_);
  return selectNewestFirst(db_, "scans", kScanCols, readScan);
}

bool Store::deleteScan(const std::string& id) {
  std::lock_guard lock(mutex_);
  return deleteById(db_, "scans", id);
}

void Store::insertMap(const MapRow& m) {
  checkState(parseMapState(m.state), m.state);
  std::lock_guard lock(mutex_);
  Stmt(db_, sql("INSERT INTO maps (", kMapCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str())
      .bind(1, m.id).bind(2, m.scan_id).bind(3, m.state).bind(4, m.progress).bind(5, m.options_json)
      .bind(6, m.result_json).bind(7, m.error).bind(8, m.created).bind(9, m.updated).run();
}

void Store::updateMap(const MapRow& m) {
  checkState(parseMapState(m.state), m.state);
  std::lock_guard lock(mutex_);
  pending_map_progress_.erase(m.id);
  Stmt(db_, "UPDATE maps SET state = ?, progress = ?, result = ?, error = ?, updated = ? WHERE id = ?")
      .bind(1, m.state).bind(2, m.progress).bind(3, m.result_json).bind(4, m.error).bind(5, m.updated)
      .bind(6, m.id).run();
}

void Store::setMapProgress(const std::string& id, double progress) {
  std::lock_guard lock(mutex_);
  pending_map_progress_[id] = progress;
}

std::optional<MapRow> Store::map(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto row = selectById(db_, "maps", kMapCols, readMap, id);
  if (row) overlay(pending_map_progress_, *row);
  return row;
}

std::vector<MapRow> Store::maps() {
  std::lock_guard lock(mutex_);
  auto rows = selectNewestFirst(db_, "maps", kMapCols, readMap);
  for (auto& row : rows) overlay(pending_map_progress_, row);
  return rows;
}

bool Store::deleteMap(const std::string& id) {
  std::lock_guard lock(mutex_);
  pending_map_progress_.erase(id);
  Stmt(db_, "DELETE FROM alignments WHERE map_id = ?").bind(1, id).run();
  return deleteById(db_, "maps", id);
}

void Store::insertJob(const JobRow& j) { insertJob(j, {}, nullptr); }

namespace {
void insertJobRow(sqlite3* db, const JobRow& j) {
  Stmt(db, sql("INSERT INTO jobs (", kJobCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str())
      .bind(1, j.id).bind(2, j.map_id).bind(3, j.pick).bind(4, j.place).bind(5, j.state).bind(6, j.phase)
      .bind(7, j.progress).bind(8, j.attempts).bind(9, j.error_code).bind(10, j.error_msg).bind(11, j.plan_json)
      .bind(12, j.created).bind(13, j.updated).bind(14, j.request_json).bind(15, j.timings_json).bind(16, j.started)
      .bind(17, j.finished).run();
}
}  // namespace

bool Store::insertJob(const JobRow& j, const std::string& job_event_json, const IdempotentInsert* idempotency) {
  checkState(parseJobState(j.state), j.state);
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  if (idempotency) {
    Stmt(db_, "DELETE FROM idempotency_keys WHERE scope = ? AND key = ? AND created < ?")
        .bind(1, idempotency->scope).bind(2, idempotency->row.key).bind(3, idempotency->replace_before).run();
    Stmt(db_,
         "INSERT OR IGNORE INTO idempotency_keys (scope, key, request_hash, status, body, created) "
         "VALUES (?, ?, ?, ?, ?, ?)")
        .bind(1, idempotency->scope).bind(2, idempotency->row.key).bind(3, idempotency->row.request_hash)
        .bind(4, idempotency->row.status).bind(5, idempotency->row.body).bind(6, idempotency->row.created).run();
    if (sqlite3_changes(db_) == 0) return false;  // held by another request: roll back
  }
  insertJobRow(db_, j);
  if (!job_event_json.empty())
    Stmt(db_, "INSERT INTO job_events (job_id, seq, time, data) VALUES (?, 1, ?, ?)")
        .bind(1, j.id).bind(2, j.created).bind(3, job_event_json).run();
  tx.commit();
  return true;
}

std::vector<JobRow> Store::unfinishedJobs() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kJobCols,
                  " FROM jobs WHERE state IN ('queued', 'executing', 'canceling') ORDER BY created, id").c_str());
  std::vector<JobRow> rows;
  while (s.step()) rows.push_back(readJob(s));
  for (auto& row : rows) overlay(pending_job_progress_, row);
  return rows;
}

std::optional<JobRow> Store::lastFinishedJob() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kJobCols, " FROM jobs WHERE finished > 0 ORDER BY finished DESC LIMIT 1").c_str());
  if (!s.step()) return std::nullopt;
  return readJob(s);
}

void Store::updateJob(const JobRow& j) {
  checkState(parseJobState(j.state), j.state);
  std::lock_guard lock(mutex_);
  pending_job_progress_.erase(j.id);
  Stmt(db_,
       "UPDATE jobs SET state = ?, phase = ?, progress = ?, attempts = ?, error_code = ?, error_msg = ?, "
       "plan = ?, updated = ?, timings = ?, started = ?, finished = ? WHERE id = ?")
      .bind(1, j.state).bind(2, j.phase).bind(3, j.progress).bind(4, j.attempts).bind(5, j.error_code)
      .bind(6, j.error_msg).bind(7, j.plan_json).bind(8, j.updated).bind(9, j.timings_json).bind(10, j.started)
      .bind(11, j.finished).bind(12, j.id).run();
}

bool Store::updateJobIf(const std::string& id, JobState expected, const JobPatch& patch,
                        const std::string& job_event_json, const EventRow* hub_event) {
  std::lock_guard lock(mutex_);
  std::optional<double> progress = patch.progress;
  const auto pending = pending_job_progress_.find(id);
  if (!progress && pending != pending_job_progress_.end()) progress = pending->second;

  // Only the patched columns are set; binds follow the order the clauses are added in.
  std::string set = "updated = ?";
  if (patch.state) set += ", state = ?";
  if (patch.phase) set += ", phase = ?";
  if (progress) set += ", progress = ?";
  if (patch.attempts) set += ", attempts = ?";
  if (patch.error_code) set += ", error_code = ?";
  if (patch.error_msg) set += ", error_msg = ?";
  if (patch.plan_json) set += ", plan = ?";
  if (patch.timings_json) set += ", timings = ?";
  if (patch.started) set += ", started = ?";
  if (patch.finished) set += ", finished = ?";
  const double now = nowSeconds();

  Transaction tx(db_);
  {
    Stmt s(db_, ("UPDATE jobs SET " + set + " WHERE id = ? AND state = ?").c_str());
    int i = 1;
    s.bind(i++, now);
    if (patch.state) s.bind(i++, std::string(toString(*patch.state)));
    if (patch.phase) s.bind(i++, *patch.phase);
    if (progress) s.bind(i++, *progress);
    if (patch.attempts) s.bind(i++, *patch.attempts);
    if (patch.error_code) s.bind(i++, *patch.error_code);
    if (patch.error_msg) s.bind(i++, *patch.error_msg);
    if (patch.plan_json) s.bind(i++, *patch.plan_json);
    if (patch.timings_json) s.bind(i++, *patch.timings_json);
    if (patch.started) s.bind(i++, *patch.started);
    if (patch.finished) s.bind(i++, *patch.finished);
    s.bind(i, id);
    s.bind(i + 1, std::string(toString(expected)));
    s.run();
  }
  if (sqlite3_changes(db_) == 0) return false;  // tx rolls back (nothing was written)
  if (!job_event_json.empty()) {
    Stmt(db_,
         "INSERT INTO job_events (job_id, seq, time, data) "
         "VALUES (?1, (SELECT COALESCE(MAX(seq), 0) + 1 FROM job_events WHERE job_id = ?1), ?2, ?3)")
        .bind(1, id).bind(2, now).bind(3, job_event_json).run();
  }
  if (hub_event) {
    Stmt(db_, "INSERT OR REPLACE INTO events (topic, seq, time, data) VALUES (?, ?, ?, ?)")
        .bind(1, hub_event->topic).bind(2, hub_event->seq).bind(3, hub_event->time).bind(4, hub_event->data_json)
        .run();
  }
  tx.commit();
  if (pending != pending_job_progress_.end()) pending_job_progress_.erase(pending);
  return true;
}

void Store::setJobProgress(const std::string& id, double progress) {
  std::lock_guard lock(mutex_);
  pending_job_progress_[id] = progress;
}

std::vector<JobEventRow> Store::jobEvents(const std::string& job_id) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "SELECT job_id, seq, time, data FROM job_events WHERE job_id = ? ORDER BY seq");
  s.bind(1, job_id);
  std::vector<JobEventRow> rows;
  while (s.step()) rows.push_back({s.text(0), s.integer(1), s.real(2), s.text(3)});
  return rows;
}

void Store::flushProgress() {
  std::lock_guard lock(mutex_);
  flushProgressLocked();
}

void Store::flushProgressLocked() {
  if (pending_job_progress_.empty() && pending_map_progress_.empty()) return;
  Transaction tx(db_);
  for (const auto& [id, progress] : pending_job_progress_)
    Stmt(db_, "UPDATE jobs SET progress = ? WHERE id = ?").bind(1, progress).bind(2, id).run();
  for (const auto& [id, progress] : pending_map_progress_)
    Stmt(db_, "UPDATE maps SET progress = ? WHERE id = ?").bind(1, progress).bind(2, id).run();
  tx.commit();
  pending_job_progress_.clear();
  pending_map_progress_.clear();
}

std::optional<JobRow> Store::job(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto row = selectById(db_, "jobs", kJobCols, readJob, id);
  if (row) overlay(pending_job_progress_, *row);
  return row;
}

std::pair<std::vector<JobRow>, std::string> Store::jobs(const std::string& state, const std::string& page_token,
                                                        int page_size, const std::string& map_id) {
  // The page token is "<created>/<id>" of the last row returned: keyset pagination, stable under inserts.
  double after_created = 1e300;
  std::string after_id;
  if (!page_token.empty()) {
    const auto slash = page_token.find('/');
    // Strict: the whole number must parse and be finite ("nan/x", "1e999/x", "5abc/x" are refused).
    bool ok = slash != std::string::npos && slash > 0 && slash + 1 < page_token.size();
    if (ok) {
      const char* first = page_token.data();
      const auto [end, ec] = std::from_chars(first, first + slash, after_created);
      ok = ec == std::errc() && end == first + slash && std::isfinite(after_created);
      after_id = page_token.substr(slash + 1);
    }
    if (!ok)
      throw Error(Code::invalid_argument, "page_token is not a token this server issued", "page_token");
  } else {
    after_id = "\x7f";
  }
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kJobCols,
                  " FROM jobs WHERE (? = '' OR state = ?) AND (? = '' OR map_id = ?) AND "
                  "(created < ? OR (created = ? AND id < ?)) ORDER BY created DESC, id DESC LIMIT ?")
                  .c_str());
  s.bind(1, state).bind(2, state).bind(3, map_id).bind(4, map_id).bind(5, after_created).bind(6, after_created)
      .bind(7, after_id).bind(8, page_size + 1);
  std::vector<JobRow> rows;
  while (s.step()) rows.push_back(readJob(s));
  for (auto& row : rows) overlay(pending_job_progress_, row);
  std::string next;
  if (static_cast<int>(rows.size()) > page_size) {
    rows.pop_back();
    char created[64];
    std::snprintf(created, sizeof created, "%.17g", rows.back().created);
    next = std::string(created) + "/" + rows.back().id;
  }
  return {rows, next};
}

std::vector<std::pair<std::string, std::int64_t>> Store::jobCounts() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
  std::vector<std::pair<std::string, std::int64_t>> rows;
  while (s.step()) rows.emplace_back(s.text(0), s.integer(1));
  return rows;
}

std::optional<IdempotencyRow> Store::idempotent(const std::string& scope, const std::string& key) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, "SELECT key, request_hash, status, body, created FROM idempotency_keys WHERE scope = ? AND key = ?");
  s.bind(1, scope).bind(2, key);
  if (!s.step()) return std::nullopt;
  return IdempotencyRow{s.text(0), s.text(1), static_cast<int>(s.integer(2)), s.text(3), s.real(4)};
}

void Store::putIdempotent(const std::string& scope, const IdempotencyRow& row) {
  std::lock_guard lock(mutex_);
  Stmt(db_,
       "INSERT OR REPLACE INTO idempotency_keys (scope, key, request_hash, status, body, created) "
       "VALUES (?, ?, ?, ?, ?, ?)")
      .bind(1, scope).bind(2, row.key).bind(3, row.request_hash).bind(4, row.status).bind(5, row.body)
      .bind(6, row.created).run();
}

int Store::purgeIdempotent(double before) {
  std::lock_guard lock(mutex_);
  Stmt(db_, "DELETE FROM idempotency_keys WHERE created < ?").bind(1, before).run();
  return sqlite3_changes(db_);
}

void Store::putAlignment(const AlignmentRow& a) {
  std::lock_guard lock(mutex_);
  Stmt(db_, sql("INSERT OR REPLACE INTO alignments (", kAlignmentCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str())
      .bind(1, a.map_id).bind(2, a.robot_in_map.x).bind(3, a.robot_in_map.y).bind(4, a.robot_in_map.yaw)
      .bind(5, a.robot_in_odom.x).bind(6, a.robot_in_odom.y).bind(7, a.robot_in_odom.yaw).bind(8, a.method)
      .bind(9, a.input_json).bind(10, a.created).run();
}

std::optional<AlignmentRow> Store::alignment(const std::string& map_id) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kAlignmentCols, " FROM alignments WHERE map_id = ?").c_str());
  s.bind(1, map_id);
  if (!s.step()) return std::nullopt;
  return readAlignment(s);
}

std::optional<AlignmentRow> Store::latestAlignment() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kAlignmentCols, " FROM alignments ORDER BY created DESC LIMIT 1").c_str());
  if (!s.step()) return std::nullopt;
  return readAlignment(s);
}

void Store::insertDelivery(const DeliveryRow& d) {
  std::lock_guard lock(mutex_);
  Stmt(db_, sql("INSERT INTO webhook_deliveries (", kDeliveryCols, ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")
                .c_str())
      .bind(1, d.id).bind(2, d.job_id).bind(3, d.url).bind(4, d.event_type).bind(5, d.body).bind(6, d.attempts)
      .bind(7, d.status_code).bind(8, d.last_error).bind(9, d.delivered ? 1 : 0).bind(10, d.done ? 1 : 0)
      .bind(11, d.next_at).bind(12, d.created).bind(13, d.updated).run();
}

void Store::updateDelivery(const DeliveryRow& d) {
  std::lock_guard lock(mutex_);
  Stmt(db_,
       "UPDATE webhook_deliveries SET attempts = ?, status_code = ?, last_error = ?, delivered = ?, done = ?, "
       "next_at = ?, updated = ? WHERE id = ?")
      .bind(1, d.attempts).bind(2, d.status_code).bind(3, d.last_error).bind(4, d.delivered ? 1 : 0)
      .bind(5, d.done ? 1 : 0).bind(6, d.next_at).bind(7, d.updated).bind(8, d.id).run();
}

std::vector<DeliveryRow> Store::deliveries(const std::string& job_id) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kDeliveryCols, " FROM webhook_deliveries WHERE job_id = ? ORDER BY created, id").c_str());
  s.bind(1, job_id);
  std::vector<DeliveryRow> rows;
  while (s.step()) rows.push_back(readDelivery(s));
  return rows;
}

std::vector<DeliveryRow> Store::pendingDeliveries() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql("SELECT ", kDeliveryCols, " FROM webhook_deliveries WHERE done = 0 ORDER BY next_at, id").c_str());
  std::vector<DeliveryRow> rows;
  while (s.step()) rows.push_back(readDelivery(s));
  return rows;
}

}  // namespace okrobot::store
