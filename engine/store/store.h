#pragma once
/// Durable state: one SQLite file in WAL mode. Every write is committed before the call returns
/// (progress ticks excepted: setJobProgress/setMapProgress stay in memory until the next state
/// or phase change),
/// so a kill -9 at any moment loses nothing acknowledged (synchronous=NORMAL); with
/// `synchronous_full` each commit is also fsynced, surviving power loss at the cost of latency. Versioned
/// migrations run at open. Values cross this interface as plain structs and JSON text; no
/// SQLite types leak out. Thread-safe: one connection behind a mutex (calls are short).

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "engine/core/pose2d.h"
#include "engine/core/states.h"

struct sqlite3;

namespace okrobot::store {

/// A persisted hub event (`data_json` is the event's JSON payload as text).
struct EventRow {
  std::string topic;
  std::int64_t seq = 0;
  double time = 0;  ///< unix seconds
  std::string data_json;
};

/// A tus upload in progress (or finished: `scan_id` set).
struct UploadRow {
  std::string id;
  std::uint64_t length = 0;   ///< declared Upload-Length in bytes
  std::uint64_t offset = 0;   ///< bytes durably written to `part_path`
  std::string metadata;       ///< raw Upload-Metadata header
  std::string filename;       ///< decoded from metadata, may be empty
  std::string part_path;      ///< <data>/uploads/<id>.part
  double created = 0;         ///< unix seconds
  double updated = 0;
  std::string scan_id;        ///< set once the upload completed and registered a scan
};

/// A scan file and what indexing found.
struct ScanRow {
  std::string id;
  std::string name;           ///< user-facing name (upload filename)
  std::string path;           ///< file on disk under <data>/scans/
  std::uint64_t size_bytes = 0;
  std::string state;          ///< toString(ScanState): indexing|ready|invalid
  std::string error;          ///< reason when invalid
  std::string info_json;      ///< summary (frames, fps, sizes, ...) as JSON text
  double created = 0;
  double updated = 0;
};

/// A map build (the mapping issue fills `result_json`).
struct MapRow {
  std::string id;
  std::string scan_id;
  std::string state;          ///< toString(MapState): building|ready|failed|canceled
  double progress = 0;
  std::string options_json;
  std::string result_json;
  std::string error;
  double created = 0;
  double updated = 0;
};

/// A pick-and-drop job (the jobs issue drives its state machine).
struct JobRow {
  std::string id;
  std::string map_id;
  std::string pick;
  std::string place;
  std::string state;          ///< toString(JobState): queued|executing|canceling|succeeded|failed|canceled
  std::string phase;
  double progress = 0;
  int attempts = 0;
  std::string error_code;
  std::string error_msg;
  std::string plan_json;
  double created = 0;
  double updated = 0;
  /// What was asked, as JSON text: pick, place and the optional confirmed targets (the jobs
  /// issue's request body less map_id); "{}" for rows written before it existed.
  std::string request_json = "{}";
  /// Seconds per phase as a JSON array of {"phase", "seconds"} (filled when the job ends).
  std::string timings_json = "[]";
  double started = 0;   ///< unix seconds the job began executing; 0 = not yet
  double finished = 0;  ///< unix seconds the job reached a terminal state; 0 = not yet
};

/// The fields of a job that one updateJobIf changes; unset fields keep their stored value.
struct JobPatch {
  std::optional<JobState> state;
  std::optional<std::string> phase;
  std::optional<double> progress;  ///< 0..1; unset: the last setJobProgress value, if any
  std::optional<int> attempts;
  std::optional<std::string> error_code;
  std::optional<std::string> error_msg;
  std::optional<std::string> plan_json;
  std::optional<std::string> timings_json;
  std::optional<double> started;
  std::optional<double> finished;
};

/// One entry of a job's own history (the `job_events` table), seq 1, 2, ... per job.
struct JobEventRow {
  std::string job_id;
  std::int64_t seq = 0;
  double time = 0;  ///< unix seconds
  std::string data_json;
};

/// A stored response for an Idempotency-Key.
struct IdempotencyRow {
  std::string key;
  std::string request_hash;   ///< a retry with a different body is refused
  int status = 0;
  std::string body;
  double created = 0;
};

/// Where the robot stands in a map, as the user gave it, and the robot's odometry pose at that
/// moment (POST /api/v1/robot/alignment). One per map: a new one replaces the old.
struct AlignmentRow {
  std::string map_id;
  Pose2D robot_in_map;   ///< map frame, metres and radians
  Pose2D robot_in_odom;  ///< odom frame, metres and radians
  std::string method;    ///< two_points | pose
  std::string input_json;  ///< the request's points or pose, as JSON text
  double created = 0;      ///< unix seconds
};

/// One webhook delivery of one job event: its body and how its tries went.
struct DeliveryRow {
  std::string id;
  std::string job_id;
  std::string url;
  std::string event_type;   ///< job.<state>
  std::string body;         ///< the exact JSON text that is signed and POSTed
  int attempts = 0;         ///< tries made so far
  int status_code = 0;      ///< HTTP status of the last try; 0 = no answer
  std::string last_error;   ///< why the last try failed (empty after a 2xx)
  bool delivered = false;   ///< a try got a 2xx
  bool done = false;        ///< no more tries: delivered, or every try used
  double next_at = 0;       ///< unix seconds of the next try (when not done)
  double created = 0;
  double updated = 0;
};

/// An Idempotency-Key to record together with a new row (insertJob): the key is taken in the
/// same transaction, so two concurrent requests with one key cannot both create a job.
struct IdempotentInsert {
  std::string scope;            ///< e.g. "POST /api/v1/jobs"
  IdempotencyRow row;
  /// A stored row for the same key created before this (unix seconds) has expired and is
  /// replaced; a newer one makes the insert fail.
  double replace_before = 0;
};

/// Current time as unix seconds (double, microsecond resolution).
double nowSeconds();

/// A new random id with a readable prefix, e.g. newId("scan") -> "scan_3f9a0c1e7b2d4a58".
std::string newId(const std::string& prefix);

class Store {
 public:
  /// Open (creating if needed) the database at `path` and run pending migrations.
  /// Throws Error(Code::unavailable) if the file cannot be opened or migrated.
  explicit Store(const std::string& path, bool synchronous_full = false);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  /// The schema version after migrations (the number of migrations applied).
  int schemaVersion();
  /// Cheap liveness check for /readyz.
  bool healthy();

  // Events (the hub's ring is backed by these rows).
  void appendEvent(const EventRow& event);
  /// Append several events in one transaction (a burst costs one commit, not one per event).
  void appendEvents(const std::vector<EventRow>& events);
  /// Events of `topic` with seq > `after`, oldest first, at most `limit`.
  std::vector<EventRow> eventsAfter(const std::string& topic, std::int64_t after, int limit);
  /// Highest seq stored for each topic (so seq continues after a restart).
  std::vector<std::pair<std::string, std::int64_t>> lastSeqs();
  /// Keep at most `keep` newest events per topic.
  void trimEvents(int keep);

  // Uploads.
  void insertUpload(const UploadRow& upload);
  std::optional<UploadRow> upload(const std::string& id);
  void setUploadOffset(const std::string& id, std::uint64_t offset, double updated);
  void setUploadScan(const std::string& id, const std::string& scan_id);
  void deleteUpload(const std::string& id);
  /// Unfinished uploads last touched before `before` (unix seconds).
  std::vector<UploadRow> staleUploads(double before);

  // Scans.
  void insertScan(const ScanRow& scan);
  /// `state` must be a ScanState name (Error(Code::internal) otherwise: a bug in the caller).
  void updateScanState(const std::string& id, const std::string& state, const std::string& error,
                       const std::string& info_json);
  void updateScanState(const std::string& id, ScanState state, const std::string& error,
                       const std::string& info_json);
  std::optional<ScanRow> scan(const std::string& id);
  std::vector<ScanRow> scans();
  bool deleteScan(const std::string& id);

  // Maps. Rows' `state` must be a MapState name (Error(Code::internal) otherwise).
  void insertMap(const MapRow& map);
  /// Writes state, progress, result, error, updated (and drops any pending setMapProgress value).
  void updateMap(const MapRow& map);
  /// Record build progress (0..1) in memory only: map()/maps() report it at once; it reaches
  /// the file with the next updateMap or flushProgress (a tick per frame costs no disk write).
  void setMapProgress(const std::string& id, double progress);
  std::optional<MapRow> map(const std::string& id);
  std::vector<MapRow> maps();
  bool deleteMap(const std::string& id);

  // Jobs. Rows' `state` must be a JobState name (Error(Code::internal) otherwise).
  void insertJob(const JobRow& job);
  /// Insert `job` and, in the same transaction, its first history entry `job_event_json` (if
  /// not empty) and the Idempotency-Key row `idempotency` (if given). Returns false, writing
  /// nothing, when that key is already held by an unexpired row (a concurrent request won).
  bool insertJob(const JobRow& job, const std::string& job_event_json, const IdempotentInsert* idempotency);
  /// Jobs in queued, executing or canceling, oldest first (restart recovery, the run queue).
  std::vector<JobRow> unfinishedJobs();
  /// The most recently finished job (largest `finished`), if any: GET /api/v1/status.
  std::optional<JobRow> lastFinishedJob();
  /// Unconditional write of every mutable field (drops any pending setJobProgress value).
  void updateJob(const JobRow& job);
  /// Compare-and-set: apply `patch` only if the job's stored state is `expected` (so a cancel
  /// racing a finishing executor has exactly one winner). In the same transaction, when the
  /// patch applies: appends `job_event_json` (if not empty) to the job's history, and inserts
  /// `hub_event` (if given) into the hub's event table, so the row change and its event are
  /// durable together or not at all. A pending setJobProgress value is persisted with it.
  /// Returns whether it applied (false also when the job does not exist).
  bool updateJobIf(const std::string& id, JobState expected, const JobPatch& patch,
                   const std::string& job_event_json = {}, const EventRow* hub_event = nullptr);
  /// Record progress (0..1) of a running job in memory only (see setMapProgress).
  void setJobProgress(const std::string& id, double progress);
  /// The job's history, oldest first.
  std::vector<JobEventRow> jobEvents(const std::string& job_id);
  std::optional<JobRow> job(const std::string& id);
  /// Jobs newest first, optionally filtered by state; `page_token` is the opaque token of the
  /// previous page ("" = first). Returns the page and the next token ("" = no more).
  /// `map_id` (if not empty) keeps only that map's jobs.
  std::pair<std::vector<JobRow>, std::string> jobs(const std::string& state, const std::string& page_token,
                                                   int page_size, const std::string& map_id = {});
  /// Number of jobs per state, for /metrics.
  std::vector<std::pair<std::string, std::int64_t>> jobCounts();

  /// Write every pending progress value (maps and jobs) in one transaction. Called by the
  /// destructor; call it at phase boundaries of long work if a crash must not lose progress.
  void flushProgress();

  // Idempotency keys (scope = route, e.g. "POST /api/v1/jobs").
  std::optional<IdempotencyRow> idempotent(const std::string& scope, const std::string& key);
  void putIdempotent(const std::string& scope, const IdempotencyRow& row);
  /// Delete idempotency rows created before `before` (unix seconds); returns how many.
  int purgeIdempotent(double before);

  // Alignments (one per map; deleteMap removes the map's).
  void putAlignment(const AlignmentRow& alignment);
  std::optional<AlignmentRow> alignment(const std::string& map_id);
  /// The alignment given last, over all maps.
  std::optional<AlignmentRow> latestAlignment();

  // Webhook deliveries.
  void insertDelivery(const DeliveryRow& delivery);
  /// Writes attempts, status_code, last_error, delivered, done, next_at, updated.
  void updateDelivery(const DeliveryRow& delivery);
  /// A job's deliveries, oldest first.
  std::vector<DeliveryRow> deliveries(const std::string& job_id);
  /// Deliveries not done (to resume after a restart), by next_at.
  std::vector<DeliveryRow> pendingDeliveries();

 private:
  void migrate();
  void exec(const char* sql);

  void flushProgressLocked();

  std::mutex mutex_;
  sqlite3* db_ = nullptr;
  // Progress not yet written (id -> 0..1), guarded by mutex_; overlaid on rows read back.
  std::map<std::string, double> pending_map_progress_;
  std::map<std::string, double> pending_job_progress_;
};

}  // namespace okrobot::store
