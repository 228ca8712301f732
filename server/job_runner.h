#pragma once
/// The job runner: one robot runs one pick-and-drop job at a time, the others wait in FIFO order.
///
/// Threading: the runner has its own thread (not Services::robot_work), so a job that drives
/// for minutes never delays POST /api/v1/robot/stop, which runs on robot_work. Route handlers
/// call submit()/cancel() from I/O threads: both only touch the store and memory and return at once.
///
/// Per job, on the runner thread: executing (persisted with a job event) -> the gates again
/// (task::checkGates; the robot may have changed while the job waited) and the map's alignment
/// -> the map and a head-camera detector from the map's scan (JobInputsLoader) and the Stretch
/// model (loaded once) -> the run function (task::runPickDrop unless a test injects another) ->
/// the outcome as the final state (succeeded | failed with error_code = failCodeName | canceled).
/// Every state and phase change is written to the store with a job event, and published on the
/// hub topics `jobs` and `jobs/<id>`; progress ticks stay in memory (Store::setJobProgress) and
/// reach the hub at most every progress_event_interval_s. Webhooks get every state change.
///
/// Restart: start() turns jobs left executing/canceling by a process that died into `failed`
/// with error_code `interrupted` (and tells the robot to stop), then queues the queued jobs in
/// their creation order. Shutdown: the running job is stopped (it ends `failed`/`interrupted`
/// "the server shut down", or `canceled` when a cancel was asked before), the robot is told to
/// stop, the thread is joined; queued jobs stay queued for the next start.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "engine/core/config.h"
#include "engine/core/stop_token.h"
#include "engine/store/store.h"
#include "engine/task/pick_drop.h"

namespace okrobot::mapping {
struct MapResult;
}
namespace okrobot::model {
class StretchModel;
}

namespace okrobot::server {

class EventHub;
class WebhookDispatcher;

/// The signature of task::runPickDrop (injectable so the runner's tests can use a fake task).
using RunPickDropFn =
    std::function<task::TaskOutcome(const task::TaskContext&, const task::PickDropRequest&, const task::TaskOptions&,
                                    const std::function<void(const task::TaskUpdate&)>&, const StopToken&)>;

/// What a job reads from its map: the map itself and a detector for head-camera frames (null:
/// the task relies on the map alone).
struct JobInputs {
  std::shared_ptr<const mapping::MapResult> map;
  std::shared_ptr<const perception::Detector> head_detector;
};
/// Loads a map's inputs (blocking file I/O; called on the runner thread). Throws Error.
using JobInputsLoader = std::function<JobInputs(const std::string& map_id)>;

struct JobRunnerOptions {
  task::TaskOptions task;
  std::size_t queue_limit = 100;          ///< jobs waiting behind the running one
  double progress_event_interval_s = 0.25;
  /// The Stretch model; empty = model::StretchModel::defaultUrdfPath().
  std::string urdf_path;
};

/// The task's options from the config's jobs.* keys.
task::TaskOptions taskOptionsFrom(const JobsConfig& config);
/// The runner's options from the config's jobs.* keys.
/// The runner's options from the `jobs` section; the task's arm planner from `planning`.
JobRunnerOptions jobRunnerOptionsFrom(const JobsConfig& config, const PlanningConfig& planning = {});

/// A task plan as the API shows it (map frame; see api/openapi.yaml JobPlan).
nlohmann::json planJson(const task::TaskPlan& plan);
/// A job row as the API lists it (no history).
nlohmann::json jobJson(const store::JobRow& job);

class JobRunner {
 public:
  /// References must outlive the runner. `webhooks` may be null.
  JobRunner(store::Store& store, EventHub& hub, robot::RobotLink& robot, const perception::Backend& perception,
            JobInputsLoader inputs, JobRunnerOptions options, RunPickDropFn run = task::runPickDrop,
            WebhookDispatcher* webhooks = nullptr);
  /// shutdown().
  ~JobRunner();
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  /// Recover what a previous process left (see the file comment) and start the runner thread.
  void start();

  /// Persist `job` (state queued; with its first job event and, if given, the Idempotency-Key
  /// row, in one transaction) and queue it. Returns false, queuing nothing, when the key is
  /// already held (a concurrent request with the same key won). Error(overloaded) when
  /// queue_limit jobs are waiting; Error(unavailable) after shutdown.
  bool submit(const store::JobRow& job, const store::IdempotentInsert* idempotency = nullptr);

  /// Cancel: a queued job becomes canceled at once; an executing one canceling (the task is
  /// stopped; it becomes canceled when the task returns). Error(not_found) for an unknown job,
  /// Error(conflict) for one already finished or canceling. Returns the row after the change.
  store::JobRow cancel(const std::string& id);

  /// The running job's id, if any.
  std::optional<std::string> running() const;
  /// Jobs waiting.
  std::size_t queued() const;

  /// Test support (POST /api/v1/debug/jobs/hold with server.debug_routes): while held, queued
  /// jobs wait and none starts; the running job is not affected.
  void hold(bool held);

  /// Stop the running job, tell the robot to stop, join the thread. Idempotent.
  void shutdown();

 private:
  struct Running {
    std::string id;
    StopToken stop;
    bool shutdown_stop = false;  ///< stopped by shutdown(), not by a cancel
  };

  void loop();
  void runJob(const std::string& id);
  /// Apply `patch` to a job that is executing or canceling (whichever it is); returns the state
  /// it was in, or nullopt when it was in neither.
  std::optional<JobState> patchActive(const std::string& id, const store::JobPatch& patch, const nlohmann::json& event);
  /// Publish `event` on `jobs` and `jobs/<id>`.
  void publish(const std::string& id, const nlohmann::json& event);
  /// The job's terminal (or queued/executing/canceling) state change: hub event and webhooks.
  void announce(const std::string& id, const nlohmann::json& event);
  void finish(const std::string& id, JobState state, const std::string& phase, const std::string& error_code,
              const std::string& error_msg, const task::TaskOutcome* outcome);
  void stopRobot(const char* why);

  store::Store& store_;
  EventHub& hub_;
  robot::RobotLink& robot_;
  const perception::Backend& perception_;
  JobInputsLoader inputs_;
  JobRunnerOptions options_;
  RunPickDropFn run_;
  WebhookDispatcher* webhooks_;
  std::unique_ptr<model::StretchModel> model_;  // loaded on the runner thread at the first job

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::string> queue_;
  std::optional<Running> running_;
  bool stopping_ = false;
  bool held_ = false;
  bool stop_at_start_ = false;  // start() found interrupted jobs: stop the robot once it is reachable
  std::thread thread_;
};

}  // namespace okrobot::server
