// The job runner (see job_runner.h for the contract).
#include "server/job_runner.h"

#include <spdlog/spdlog.h>

#include <chrono>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/map_builder.h"
#include "engine/model/stretch_model.h"
#include "engine/robot/robot_link.h"
#include "server/event_hub.h"
#include "server/webhooks.h"

namespace okrobot::server {

namespace {

nlohmann::json vec3(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
nlohmann::json pose(const Pose2D& p) { return {{"x", p.x}, {"y", p.y}, {"yaw", p.yaw}}; }

nlohmann::json parsed(const std::string& text, nlohmann::json fallback) {
  nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
  return value.is_discarded() ? fallback : value;
}

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::optional<task::ConfirmedTarget> confirmedFrom(const nlohmann::json& request, const char* key) {
  if (!request.contains(key) || !request[key].is_object()) return std::nullopt;
  const auto& c = request[key];
  task::ConfirmedTarget target;
  const auto& center = c.at("center");
  target.center = {center.at(0).get<double>(), center.at(1).get<double>(), center.at(2).get<double>()};
  if (c.contains("extent")) {
    const auto& extent = c["extent"];
    target.extent = {extent.at(0).get<double>(), extent.at(1).get<double>(), extent.at(2).get<double>()};
  }
  return target;
}

nlohmann::json timingsJson(const std::vector<task::PhaseTiming>& timings) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& t : timings) out.push_back({{"phase", task::phaseName(t.phase)}, {"seconds", t.seconds}});
  return out;
}

}  // namespace

task::TaskOptions taskOptionsFrom(const JobsConfig& c) {
  task::TaskOptions o;
  o.min_battery_fraction = c.min_battery_fraction;
  o.max_candidates = c.max_candidates;
  o.max_grasp_attempts = c.max_grasp_attempts;
  o.max_base_poses = c.max_base_poses;
  o.max_replans = c.max_replans;
  o.navigate_timeout_s = c.navigate_timeout_s;
  o.perceive_timeout_s = c.perceive_timeout_s;
  o.grasp_timeout_s = c.grasp_timeout_s;
  o.drop_timeout_s = c.drop_timeout_s;
  o.localize_timeout_s = c.localize_timeout_s;
  o.icp_max_fitness_m = c.icp_max_fitness_m;
  o.refine_localization = c.refine_localization;
  o.update_map = c.update_map;
  return o;
}

JobRunnerOptions jobRunnerOptionsFrom(const JobsConfig& c, const PlanningConfig& planning) {
  JobRunnerOptions o;
  o.task = taskOptionsFrom(c);
  o.task.arm_planner = planning.arm;
  o.task.arm_plan_budget_s = planning.arm_time_budget_s;
  o.queue_limit = static_cast<std::size_t>(c.queue_limit);
  o.progress_event_interval_s = c.progress_event_interval_s;
  o.urdf_path = c.urdf_path;
  return o;
}

nlohmann::json planJson(const task::TaskPlan& plan) {
  nlohmann::json out = {{"frame", "map"}};
  out["pick_target"] = plan.pick_target ? vec3(*plan.pick_target) : nlohmann::json(nullptr);
  out["place_target"] = plan.place_target ? vec3(*plan.place_target) : nlohmann::json(nullptr);
  out["base_goals"] = nlohmann::json::array();
  for (const auto& g : plan.base_goals) out["base_goals"].push_back(pose(g));
  out["path"] = nlohmann::json::array();
  for (const auto& p : plan.path) out["path"].push_back(pose(p));
  if (plan.grasp)
    out["grasp"] = {{"center", vec3(plan.grasp->center)}, {"approach", vec3(plan.grasp->approach)},
                    {"width", plan.grasp->width}, {"score", plan.grasp->score}, {"source", plan.grasp->source}};
  else
    out["grasp"] = nullptr;
  out["drop_point"] = plan.drop_point ? vec3(*plan.drop_point) : nlohmann::json(nullptr);
  out["localizations"] = nlohmann::json::array();
  for (const auto& l : plan.localizations)
    out["localizations"].push_back(
        {{"dx", l.dx}, {"dy", l.dy}, {"dyaw", l.dyaw}, {"fitness_m", l.fitness_m}, {"accepted", l.accepted},
         {"pose", pose(l.map)}});
  out["candidates"] = nlohmann::json::array();
  for (const auto& c : plan.candidates) out["candidates"].push_back(vec3(c));
  return out;
}

nlohmann::json jobJson(const store::JobRow& job) {
  const auto ts = [](double t) { return t > 0 ? nlohmann::json(t) : nlohmann::json(nullptr); };
  nlohmann::json request = parsed(job.request_json, nlohmann::json::object());
  return {{"id", job.id},
          {"map_id", job.map_id},
          {"pick", job.pick},
          {"place", job.place},
          {"confirm", request.value("confirm", nlohmann::json(nullptr))},
          {"confirm_place", request.value("confirm_place", nlohmann::json(nullptr))},
          {"state", job.state},
          {"phase", job.phase},
          {"progress", job.progress},
          {"attempts", job.attempts},
          {"error_code", job.error_code},
          {"error_msg", job.error_msg},
          {"created", job.created},
          {"updated", job.updated},
          {"started", ts(job.started)},
          {"finished", ts(job.finished)},
          {"timings", parsed(job.timings_json, nlohmann::json::array())},
          {"plan", parsed(job.plan_json, nlohmann::json::object())},
          {"links", {{"self", "/api/v1/jobs/" + job.id}, {"cancel", "/api/v1/jobs/" + job.id + "/cancel"}}}};
}

JobRunner::JobRunner(store::Store& store, EventHub& hub, robot::RobotLink& robot, const perception::Backend& perception,
                     JobInputsLoader inputs, JobRunnerOptions options, RunPickDropFn run, WebhookDispatcher* webhooks)
    : store_(store),
      hub_(hub),
      robot_(robot),
      perception_(perception),
      inputs_(std::move(inputs)),
      options_(std::move(options)),
      run_(std::move(run)),
      webhooks_(webhooks) {}

JobRunner::~JobRunner() { shutdown(); }

void JobRunner::start() {
  std::vector<std::string> queued;
  bool interrupted = false;
  for (const auto& job : store_.unfinishedJobs()) {
    const auto state = parseJobState(job.state);
    if (state == JobState::queued) {
      queued.push_back(job.id);
      continue;
    }
    // executing or canceling: the process that ran it died. The robot may still hold the last command.
    store::JobPatch patch;
    patch.state = JobState::failed;
    patch.error_code = "interrupted";
    patch.error_msg = "the server stopped while this job ran (" + job.state + "); the robot was told to stop";
    patch.finished = store::nowSeconds();
    const nlohmann::json event = {{"event", "state"}, {"job_id", job.id}, {"state", "failed"},
                                  {"phase", job.phase}, {"error_code", "interrupted"}, {"error_msg", *patch.error_msg}};
    if (store_.updateJobIf(job.id, *state, patch, dumpJson(event))) {
      spdlog::warn("job {}: was {} when the server stopped: failed (interrupted)", job.id, job.state);
      announce(job.id, event);
      interrupted = true;
    }
  }
  {
    std::lock_guard lock(mutex_);
    for (auto& id : queued) queue_.push_back(id);
    stop_at_start_ = interrupted;
  }
  if (!queued.empty()) spdlog::info("jobs: {} queued job(s) from before the restart run on, in order", queued.size());
  thread_ = std::thread([this] { loop(); });
}

bool JobRunner::submit(const store::JobRow& job, const store::IdempotentInsert* idempotency) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) throw Error(Code::unavailable, "the server is shutting down");
    if (queue_.size() >= options_.queue_limit)
      throw Error(Code::overloaded, std::to_string(queue_.size()) + " jobs are already waiting (jobs.queue_limit)");
  }
  const nlohmann::json event = {{"event", "state"}, {"job_id", job.id}, {"state", job.state}, {"phase", job.phase},
                                {"progress", 0.0}, {"pick", job.pick}, {"place", job.place}, {"map_id", job.map_id}};
  if (!store_.insertJob(job, dumpJson(event), idempotency)) return false;
  // Announced before the runner can take it: `queued` reaches listeners and webhooks first.
  announce(job.id, event);
  {
    std::lock_guard lock(mutex_);
    queue_.push_back(job.id);
  }
  wake_.notify_all();
  return true;
}

store::JobRow JobRunner::cancel(const std::string& id) {
  auto job = store_.job(id);
  if (!job) throw Error(Code::not_found, "no job " + quoteInput(id), "id");
  const auto state = parseJobState(job->state);
  if (state == JobState::queued) {
    store::JobPatch patch;
    patch.state = JobState::canceled;
    patch.error_code = "canceled";
    patch.error_msg = "canceled before it started";
    patch.finished = store::nowSeconds();
    const nlohmann::json event = {{"event", "state"}, {"job_id", id}, {"state", "canceled"}, {"phase", job->phase},
                                  {"error_code", "canceled"}, {"error_msg", *patch.error_msg}};
    if (store_.updateJobIf(id, JobState::queued, patch, dumpJson(event))) {
      {
        std::lock_guard lock(mutex_);
        std::erase(queue_, id);
      }
      announce(id, event);
      return *store_.job(id);
    }
    job = store_.job(id);  // it started meanwhile: cancel it as executing
  }
  if (job && parseJobState(job->state) == JobState::executing) {
    store::JobPatch patch;
    patch.state = JobState::canceling;
    const nlohmann::json event = {{"event", "state"}, {"job_id", id}, {"state", "canceling"}, {"phase", job->phase}};
    // The running slot is set before a job turns executing, so a job seen executing here has its
    // token there (or has already finished, and the compare-and-set below fails).
    if (store_.updateJobIf(id, JobState::executing, patch, dumpJson(event))) {
      {
        std::lock_guard lock(mutex_);
        if (running_ && running_->id == id) running_->stop.requestStop();
      }
      announce(id, event);
      return *store_.job(id);
    }
    job = store_.job(id);
  }
  if (!job) throw Error(Code::not_found, "no job " + quoteInput(id), "id");
  throw Error(Code::conflict, "job " + id + " is " + job->state + ": only queued or executing jobs can be canceled", "id");
}

std::optional<std::string> JobRunner::running() const {
  std::lock_guard lock(mutex_);
  if (!running_) return std::nullopt;
  return running_->id;
}

std::size_t JobRunner::queued() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

void JobRunner::hold(bool held) {
  {
    std::lock_guard lock(mutex_);
    held_ = held;
  }
  wake_.notify_all();
}

void JobRunner::shutdown() {
  bool was_running = false;
  {
    std::lock_guard lock(mutex_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
    if (running_) {
      was_running = true;
      running_->shutdown_stop = true;
      running_->stop.requestStop();
    }
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (was_running) stopRobot("the server shut down during a job");
}

void JobRunner::stopRobot(const char* why) {
  try {
    robot_.stop();
  } catch (const Error& e) {
    // No robot (link none) or not connected: nothing is moving that this could stop.
    spdlog::info("jobs: robot stop ({}) not sent: {}", why, e.what());
  }
}

void JobRunner::publish(const std::string& id, const nlohmann::json& event) {
  try {
    hub_.publish("jobs", event);
    hub_.publish("jobs/" + id, event);
  } catch (const Error& e) {
    spdlog::error("job {}: event not published: {}", id, e.what());
  }
}

void JobRunner::announce(const std::string& id, const nlohmann::json& event) {
  publish(id, event);
  if (!webhooks_ || !webhooks_->enabled()) return;
  try {
    // The state the event announces (the job may already have moved on when this runs).
    if (const auto job = store_.job(id))
      webhooks_->jobChanged(id, event.is_object() && event.contains("state") && event["state"].is_string()
                                    ? event["state"].get<std::string>()
                                    : job->state,
                            jobJson(*job));
  } catch (const Error& e) {
    spdlog::error("job {}: webhook not queued: {}", id, e.what());
  }
}

std::optional<JobState> JobRunner::patchActive(const std::string& id, const store::JobPatch& patch,
                                               const nlohmann::json& event) {
  for (const JobState from : {JobState::executing, JobState::canceling}) {
    store::JobPatch p = patch;
    if (!p.state) p.state = from;  // a phase change keeps the state it finds
    // The stored event says the state it was recorded in, as the published one does.
    nlohmann::json stored = event;
    if (stored.is_object() && !stored.contains("state")) stored["state"] = std::string(toString(*p.state));
    if (store_.updateJobIf(id, from, p, stored.is_null() ? std::string() : dumpJson(stored))) return from;
  }
  return std::nullopt;
}

void JobRunner::loop() {
  if (stop_at_start_) {
    // A job was interrupted: the robot may still hold its last command. Right after start-up the
    // link is often still discovering the robot, so wait for it a little before the stop.
    for (int i = 0; i < 100 && !robot_.state().connected; ++i) {
      std::unique_lock lock(mutex_);
      if (wake_.wait_for(lock, std::chrono::milliseconds(50), [&] { return stopping_; })) break;
    }
    stopRobot("a job was interrupted by a restart");
  }
  for (;;) {
    std::string id;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || (!held_ && !queue_.empty()); });
      if (stopping_) return;
      id = queue_.front();
      queue_.pop_front();
      running_ = Running{id, StopToken{}, false};
    }
    try {
      runJob(id);
    } catch (const std::exception& e) {
      // runJob maps every expected failure to a state; this is a bug or a dead store.
      spdlog::error("job {}: runner failed: {}", id, e.what());
    }
    {
      std::lock_guard lock(mutex_);
      running_.reset();
    }
  }
}

void JobRunner::finish(const std::string& id, JobState state, const std::string& phase, const std::string& error_code,
                       const std::string& error_msg, const task::TaskOutcome* outcome) {
  store::JobPatch patch;
  patch.state = state;
  patch.phase = phase;
  patch.error_code = error_code;
  patch.error_msg = error_msg;
  patch.finished = store::nowSeconds();
  if (state == JobState::succeeded) patch.progress = 1.0;
  if (outcome) {
    patch.attempts = outcome->attempts;
    patch.plan_json = dumpJson(planJson(outcome->plan));
    patch.timings_json = dumpJson(timingsJson(outcome->timings));
  }
  nlohmann::json event = {{"event", "state"}, {"job_id", id},         {"state", std::string(toString(state))},
                          {"phase", phase},   {"error_code", error_code}, {"error_msg", error_msg}};
  if (state == JobState::succeeded) event["progress"] = 1.0;
  if (outcome) {
    event["attempts"] = outcome->attempts;
    event["plan"] = planJson(outcome->plan);
  }
  if (!patchActive(id, patch, event)) {
    spdlog::error("job {}: could not record its end ({}): it was neither executing nor canceling", id, toString(state));
    return;
  }
  spdlog::info("job {}: {}{}{}", id, toString(state), error_code.empty() ? "" : " (" + error_code + ")",
               error_msg.empty() ? "" : ": " + error_msg);
  announce(id, event);
}

void JobRunner::runJob(const std::string& id) {
  const auto row = store_.job(id);
  if (!row || row->state != toString(JobState::queued)) return;  // canceled while it waited
  StopToken stop;
  {
    std::lock_guard lock(mutex_);
    stop = running_->stop;
  }
  if (stop.stopRequested()) return;  // shut down before it started: it stays queued for the next start
  store::JobPatch start;
  start.state = JobState::executing;
  start.phase = task::phaseName(task::Phase::localizing);
  start.started = store::nowSeconds();
  start.progress = 0.0;
  const nlohmann::json started_event = {{"event", "state"}, {"job_id", id}, {"state", "executing"},
                                        {"phase", *start.phase}, {"progress", 0.0}};
  if (!store_.updateJobIf(id, JobState::queued, start, dumpJson(started_event))) return;  // a cancel won
  announce(id, started_event);

  const auto stopped_state = [&]() -> std::pair<JobState, std::string> {
    bool by_shutdown = false;
    {
      std::lock_guard lock(mutex_);
      by_shutdown = running_ && running_->shutdown_stop;
    }
    const auto now = store_.job(id);
    if (now && now->state == toString(JobState::canceling)) return {JobState::canceled, "canceled"};
    if (by_shutdown) return {JobState::failed, "interrupted"};
    return {JobState::canceled, "canceled"};
  };

  // Gates again: the robot may have been run-stopped or lost while the job waited.
  const robot::RobotState robot_state = robot_.state();
  if (const auto gate = task::checkGates(robot_state, options_.task)) {
    finish(id, JobState::failed, *start.phase, task::failCodeName(gate->code), gate->message, nullptr);
    return;
  }
  const auto alignment_row = store_.alignment(row->map_id);
  if (!alignment_row) {
    finish(id, JobState::failed, *start.phase, "not_aligned",
           "map " + row->map_id + " has no alignment: POST /api/v1/robot/alignment first", nullptr);
    return;
  }
  task::Alignment alignment{alignment_row->robot_in_map, alignment_row->robot_in_odom};

  const nlohmann::json request_json = parsed(row->request_json, nlohmann::json::object());
  task::PickDropRequest request;
  request.pick = row->pick;
  request.place = row->place;
  JobInputs inputs;
  try {
    request.confirm_pick = confirmedFrom(request_json, "confirm");
    request.confirm_place = confirmedFrom(request_json, "confirm_place");
    inputs = inputs_(row->map_id);
    if (!inputs.map) throw Error(Code::internal, "no map was loaded");
    if (!model_) {
      const std::string path =
          options_.urdf_path.empty() ? model::StretchModel::defaultUrdfPath() : options_.urdf_path;
      model_ = std::make_unique<model::StretchModel>(model::StretchModel::load(path));
    }
  } catch (const Error& e) {
    finish(id, JobState::failed, *start.phase, std::string(codeName(e.code())), e.what(), nullptr);
    return;
  } catch (const nlohmann::json::exception& e) {
    finish(id, JobState::failed, *start.phase, "invalid_argument", std::string("stored request: ") + e.what(), nullptr);
    return;
  }
  if (stop.stopRequested()) {
    const auto [state, code] = stopped_state();
    finish(id, state, *start.phase, code, code == "interrupted" ? "the server shut down" : "canceled", nullptr);
    return;
  }

  const task::TaskContext context{.map = *inputs.map,
                                  .perception = perception_,
                                  .head_detector = inputs.head_detector.get(),
                                  .robot = robot_,
                                  .model = *model_,
                                  .alignment = alignment};
  const task::Transform2D map_from_odom = alignment.mapFromOdom();
  std::string phase = *start.phase;
  double last_event = -1e9;
  const auto on_update = [&](const task::TaskUpdate& update) {
    try {
      const std::string name = task::phaseName(update.phase);
      nlohmann::json event = {{"event", update.phase_changed || name != phase ? "phase" : "progress"},
                              {"job_id", id},
                              {"phase", name},
                              {"progress", update.progress},
                              {"attempt", update.attempt},
                              {"message", update.message}};
      if (update.distance_remaining_m >= 0) event["distance_remaining"] = update.distance_remaining_m;
      const Pose2D odom = robot_.state().odom_pose;
      event["pose_map"] = pose(map_from_odom.apply(odom));
      if (update.phase_changed || name != phase) {
        phase = name;
        store::JobPatch patch;
        patch.phase = name;
        patch.progress = update.progress;
        const auto state = patchActive(id, patch, event);
        if (state) event["state"] = std::string(toString(*state));
        publish(id, event);
        last_event = steadySeconds();
        return;
      }
      store_.setJobProgress(id, update.progress);
      const double now = steadySeconds();
      if (now - last_event < options_.progress_event_interval_s) return;
      last_event = now;
      publish(id, event);
    } catch (const std::exception& e) {
      spdlog::error("job {}: update not recorded: {}", id, e.what());
    }
  };

  spdlog::info("job {}: {} -> {} on map {}", id, row->pick, row->place, row->map_id);
  task::TaskOutcome outcome;
  try {
    outcome = run_(context, request, options_.task, on_update, stop);
  } catch (const Error& e) {
    stopRobot("the task threw");
    if (e.code() == Code::canceled && stop.stopRequested()) {
      const auto [state, code] = stopped_state();
      finish(id, state, phase, code, code == "interrupted" ? "the server shut down" : "canceled", nullptr);
    } else {
      finish(id, JobState::failed, phase, std::string(codeName(e.code())), e.what(), nullptr);
    }
    return;
  } catch (const std::exception& e) {
    stopRobot("the task threw");
    finish(id, JobState::failed, phase, "internal", e.what(), nullptr);
    return;
  }
  const std::string end_phase = task::phaseName(outcome.phase);
  if (outcome.succeeded) {
    finish(id, JobState::succeeded, end_phase, "", outcome.message, &outcome);
  } else if (outcome.code == task::FailCode::canceled || stop.stopRequested()) {
    const auto [state, code] = stopped_state();
    finish(id, state, end_phase, code,
           code == "interrupted" ? "the server shut down" : (outcome.message.empty() ? "canceled" : outcome.message),
           &outcome);
  } else {
    finish(id, JobState::failed, end_phase, task::failCodeName(outcome.code), outcome.message, &outcome);
  }
}

}  // namespace okrobot::server
