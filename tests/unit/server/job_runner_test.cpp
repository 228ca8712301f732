// The job runner with a fake task (the run function is injected): FIFO, one at a time, cancel of
// queued and executing jobs, updates persisted, outcome mapping, gates, restart -> interrupted.
#include "server/job_runner.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/perception/perception.h"
#include "engine/robot/robot_link.h"
#include "server/event_hub.h"

namespace okrobot::server {
namespace {

using namespace std::chrono_literals;

/// The robot side of the runner: a state the test sets and a count of stop() calls.
class FakeLink : public robot::RobotLink {
 public:
  FakeLink() {
    state_.connected = true;
    state_.homed = true;
    state_.battery_percentage = 0.9;
  }
  robot::RobotState state() const override {
    std::lock_guard lock(mutex_);
    return state_;
  }
  void set(const std::function<void(robot::RobotState&)>& change) {
    std::lock_guard lock(mutex_);
    change(state_);
  }
  int subscribe(std::function<void(const robot::RobotState&)>) override { return 1; }
  void unsubscribe(int) override {}
  void setMode(const std::string&) override {}
  void stop() override { stops++; }
  void home() override {}
  void stow() override {}
  void setRunstop(bool) override {}
  void setBaseVelocity(double, double) override {}
  robot::DriveResult driveTo(const Pose2D&, const robot::DriveOptions&, const StopToken&) override { return {}; }
  robot::TrajectoryResult runTrajectory(const robot::JointTrajectory&,
                                        const std::function<void(const robot::TrajectoryFeedback&)>&, const StopToken&,
                                        double) override {
    return {};
  }
  robot::CameraFrame cameraFrame(double) override { throw Error(Code::unavailable, "no camera in this test"); }

  std::atomic<int> stops{0};

 private:
  mutable std::mutex mutex_;
  robot::RobotState state_;
};

/// A fake task: records the order jobs ran in and the most that ran at once; each job waits for
/// the test's release (or its stop token), then returns what `outcome_for` says.
struct FakeTask {
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<std::string> order;
  std::set<std::string> released;
  bool release_all = false;
  int active = 0;
  int max_active = 0;
  std::function<task::TaskOutcome(const std::string& pick, const StopToken&,
                                  const std::function<void(const task::TaskUpdate&)>&)>
      outcome_for;

  RunPickDropFn fn() {
    return [this](const task::TaskContext&, const task::PickDropRequest& request, const task::TaskOptions&,
                  const std::function<void(const task::TaskUpdate&)>& on_update, const StopToken& stop) {
      {
        std::lock_guard lock(mutex);
        order.push_back(request.pick);
        max_active = std::max(max_active, ++active);
      }
      cv.notify_all();
      {
        std::unique_lock lock(mutex);
        while (!release_all && !released.count(request.pick) && !stop.stopRequested())
          cv.wait_for(lock, 5ms);
      }
      task::TaskOutcome outcome;
      try {
        if (outcome_for) {
          outcome = outcome_for(request.pick, stop, on_update);
        } else if (stop.stopRequested()) {
          outcome.code = task::FailCode::canceled;
        } else {
          outcome.succeeded = true;
        }
      } catch (...) {
        std::lock_guard lock(mutex);
        --active;
        throw;
      }
      {
        std::lock_guard lock(mutex);
        --active;
      }
      return outcome;
    };
  }
  void release(const std::string& pick) {
    {
      std::lock_guard lock(mutex);
      released.insert(pick);
    }
    cv.notify_all();
  }
  bool waitStarted(std::size_t n) {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 5s, [&] { return order.size() >= n; });
  }
};

class JobRunnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / store::newId("okrobot-runner-test");
    std::filesystem::create_directories(dir_);
    store_ = std::make_unique<store::Store>((dir_ / "okrobot.db").string());
    hub_ = std::make_unique<EventHub>(store_.get(), 64);
    PerceptionConfig perception;
    perception.backend = "none";
    backend_ = perception::makeBackend(perception);
    map_ = std::make_shared<mapping::MapResult>();
    options_.urdf_path = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
    options_.progress_event_interval_s = 0.0;
    align("map_1");
  }
  void TearDown() override {
    runner_.reset();
    hub_.reset();
    store_.reset();
    std::filesystem::remove_all(dir_);
  }

  void align(const std::string& map_id) {
    store::AlignmentRow a;
    a.map_id = map_id;
    a.robot_in_map = {1, 2, 0.5};
    a.method = "pose";
    a.input_json = "{}";
    a.created = store::nowSeconds();
    store_->putAlignment(a);
  }

  JobRunner& makeRunner(RunPickDropFn run) {
    auto map = map_;
    runner_ = std::make_unique<JobRunner>(
        *store_, *hub_, link_, *backend_, [map](const std::string&) { return JobInputs{map, nullptr}; }, options_,
        std::move(run));
    return *runner_;
  }

  store::JobRow newJob(const std::string& pick, const std::string& map_id = "map_1") {
    store::JobRow job;
    job.id = store::newId("job");
    job.map_id = map_id;
    job.pick = pick;
    job.place = "sink";
    job.state = "queued";
    job.request_json = nlohmann::json({{"pick", pick}, {"place", "sink"}}).dump();
    job.plan_json = "{}";
    job.created = job.updated = store::nowSeconds();
    return job;
  }

  std::string submit(const std::string& pick, const std::string& map_id = "map_1") {
    auto job = newJob(pick, map_id);
    EXPECT_TRUE(runner_->submit(job));
    return job.id;
  }

  /// Wait until job `id` is in `state`; its row.
  store::JobRow waitState(const std::string& id, const std::string& state, std::chrono::milliseconds timeout = 5s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::optional<store::JobRow> row;
    while (std::chrono::steady_clock::now() < deadline) {
      row = store_->job(id);
      if (row && row->state == state) return *row;
      std::this_thread::sleep_for(2ms);
    }
    ADD_FAILURE() << "job " << id << " is " << (row ? row->state : "missing") << ", expected " << state;
    return row.value_or(store::JobRow{});
  }

  // The end is stored before it is published, so a test that saw the stored state waits for the hub too.
  void waitPublished(const std::string& topic, std::int64_t seq, std::chrono::milliseconds timeout = 5s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (hub_->lastSeq(topic) < seq && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(2ms);
  }

  std::filesystem::path dir_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<EventHub> hub_;
  std::unique_ptr<perception::Backend> backend_;
  std::shared_ptr<mapping::MapResult> map_;
  FakeLink link_;
  JobRunnerOptions options_;
  FakeTask fake_;  // outlives runner_ (TearDown ends the runner first)
  std::unique_ptr<JobRunner> runner_;
};

TEST(JobRunnerOptions, TheTaskPlansTheArmWithTheConfiguredPlanner) {
  PlanningConfig planning;
  planning.arm = "prm";
  planning.arm_time_budget_s = 2.5;
  const JobRunnerOptions o = jobRunnerOptionsFrom(JobsConfig{}, planning);
  EXPECT_EQ(o.task.arm_planner, "prm");
  EXPECT_EQ(o.task.arm_plan_budget_s, 2.5);
  const task::TaskOptions task_defaults;
  EXPECT_EQ(jobRunnerOptionsFrom(JobsConfig{}).task.arm_planner, task_defaults.arm_planner);
  EXPECT_EQ(jobRunnerOptionsFrom(JobsConfig{}).task.arm_plan_budget_s, task_defaults.arm_plan_budget_s);
}

TEST(JobRunnerOptions, DefaultsMatchTheTaskDefaults) {
  const task::TaskOptions from_config = taskOptionsFrom(JobsConfig{});
  const task::TaskOptions task_defaults;
  EXPECT_EQ(from_config.min_battery_fraction, task_defaults.min_battery_fraction);
  EXPECT_EQ(from_config.max_candidates, task_defaults.max_candidates);
  EXPECT_EQ(from_config.max_grasp_attempts, task_defaults.max_grasp_attempts);
  EXPECT_EQ(from_config.max_base_poses, task_defaults.max_base_poses);
  EXPECT_EQ(from_config.max_replans, task_defaults.max_replans);
  EXPECT_EQ(from_config.navigate_timeout_s, task_defaults.navigate_timeout_s);
  EXPECT_EQ(from_config.perceive_timeout_s, task_defaults.perceive_timeout_s);
  EXPECT_EQ(from_config.grasp_timeout_s, task_defaults.grasp_timeout_s);
  EXPECT_EQ(from_config.drop_timeout_s, task_defaults.drop_timeout_s);
  EXPECT_EQ(from_config.localize_timeout_s, task_defaults.localize_timeout_s);
  EXPECT_EQ(from_config.icp_max_fitness_m, task_defaults.icp_max_fitness_m);
  EXPECT_EQ(from_config.refine_localization, task_defaults.refine_localization);
  EXPECT_EQ(from_config.update_map, task_defaults.update_map);
}

TEST_F(JobRunnerTest, RunsOneJobAtATimeInSubmissionOrder) {
  FakeTask& fake = fake_;
  makeRunner(fake.fn()).start();
  const auto a = submit("a"), b = submit("b"), c = submit("c");
  ASSERT_TRUE(fake.waitStarted(1));
  EXPECT_EQ(waitState(a, "executing").state, "executing");
  EXPECT_EQ(store_->job(b)->state, "queued");
  EXPECT_EQ(runner_->queued(), 2u);
  EXPECT_EQ(runner_->running(), a);
  {
    std::lock_guard lock(fake.mutex);
    fake.release_all = true;
  }
  fake.cv.notify_all();
  waitState(c, "succeeded");
  waitState(a, "succeeded");
  waitState(b, "succeeded");
  EXPECT_EQ(fake.order, (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(fake.max_active, 1);
  const auto done = *store_->job(a);
  EXPECT_EQ(done.progress, 1.0);
  EXPECT_GT(done.started, 0);
  EXPECT_GE(done.finished, done.started);
}

TEST_F(JobRunnerTest, CancelOfAQueuedJobIsImmediateAndItNeverRuns) {
  FakeTask& fake = fake_;
  makeRunner(fake.fn()).start();
  const auto a = submit("a"), b = submit("b");
  ASSERT_TRUE(fake.waitStarted(1));
  const auto canceled = runner_->cancel(b);
  EXPECT_EQ(canceled.state, "canceled");
  EXPECT_EQ(canceled.error_code, "canceled");
  EXPECT_EQ(runner_->queued(), 0u);
  fake.release("a");
  waitState(a, "succeeded");
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(fake.order, (std::vector<std::string>{"a"}));
  // Terminal jobs cannot be canceled again; unknown ones are 404.
  try {
    runner_->cancel(b);
    ADD_FAILURE() << "canceled twice";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::conflict);
  }
  try {
    runner_->cancel("job_nope");
    ADD_FAILURE() << "unknown job canceled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::not_found);
  }
}

TEST_F(JobRunnerTest, CancelOfAnExecutingJobGoesThroughCanceling) {
  FakeTask& fake = fake_;
  std::atomic<bool> saw_canceling{false};
  fake.outcome_for = [&](const std::string&, const StopToken& stop, const auto&) {
    task::TaskOutcome o;
    o.code = stop.stopRequested() ? task::FailCode::canceled : task::FailCode::none;
    o.succeeded = !stop.stopRequested();
    o.phase = task::Phase::navigating_to_object;
    return o;
  };
  makeRunner(fake.fn()).start();
  const auto a = submit("a");
  ASSERT_TRUE(fake.waitStarted(1));
  waitState(a, "executing");
  // The fake holds the job until its token stops: the state reads canceling in between.
  const auto row = runner_->cancel(a);
  saw_canceling = row.state == "canceling";
  EXPECT_TRUE(saw_canceling);
  const auto done = waitState(a, "canceled");
  EXPECT_EQ(done.error_code, "canceled");
  EXPECT_EQ(done.phase, "navigating_to_object");
  // The history has queued, executing, canceling, canceled.
  std::vector<std::string> states;
  for (const auto& e : store_->jobEvents(a)) {
    const auto data = nlohmann::json::parse(e.data_json);
    if (data.value("event", "") == "state") states.push_back(data["state"]);
  }
  EXPECT_EQ(states, (std::vector<std::string>{"queued", "executing", "canceling", "canceled"}));
}

TEST_F(JobRunnerTest, PhaseChangesArePersistedAndProgressReachesTheHub) {
  FakeTask& fake = fake_;
  fake.release_all = true;
  fake.outcome_for = [&](const std::string&, const StopToken&, const std::function<void(const task::TaskUpdate&)>& up) {
    task::TaskUpdate u;
    u.phase = task::Phase::navigating_to_object;
    u.phase_changed = true;
    u.progress = 0.1;
    up(u);
    u.phase_changed = false;
    u.progress = 0.2;
    u.distance_remaining_m = 1.5;
    up(u);
    u.phase = task::Phase::grasping;
    u.phase_changed = true;
    u.progress = 0.4;
    u.attempt = 2;
    up(u);
    task::TaskOutcome o;
    o.code = task::FailCode::grasp_failed;
    o.message = "the gripper closed on nothing 3 times";
    o.phase = task::Phase::grasping;
    o.attempts = 2;
    o.plan.pick_target = Eigen::Vector3d(1, 2, 0.8);
    o.plan.path = {{0, 0, 0}, {1, 1, 0.5}};
    o.timings = {{task::Phase::navigating_to_object, 12.5}, {task::Phase::grasping, 30}};
    return o;
  };
  makeRunner(fake.fn()).start();
  const auto a = submit("mug");
  const auto done = waitState(a, "failed");
  EXPECT_EQ(done.error_code, "grasp_failed");
  EXPECT_EQ(done.error_msg, "the gripper closed on nothing 3 times");
  EXPECT_EQ(done.phase, "grasping");
  EXPECT_EQ(done.attempts, 2);
  EXPECT_DOUBLE_EQ(done.progress, 0.4);
  const auto plan = nlohmann::json::parse(done.plan_json);
  EXPECT_EQ(plan["pick_target"], nlohmann::json({1.0, 2.0, 0.8}));
  EXPECT_EQ(plan["path"].size(), 2u);
  EXPECT_EQ(plan["path"][1]["yaw"], 0.5);
  const auto timings = nlohmann::json::parse(done.timings_json);
  ASSERT_EQ(timings.size(), 2u);
  EXPECT_EQ(timings[1]["phase"], "grasping");
  std::vector<std::string> phases;
  for (const auto& e : store_->jobEvents(a)) {
    const auto data = nlohmann::json::parse(e.data_json);
    if (data.value("event", "") == "phase") phases.push_back(data["phase"]);
  }
  EXPECT_EQ(phases, (std::vector<std::string>{"navigating_to_object", "grasping"}));
  // Hub: queued, executing, 2 phases, 1 progress tick, failed on jobs/<id> (and the same on jobs).
  waitPublished("jobs/" + a, 6);
  waitPublished("jobs", 6);
  EXPECT_EQ(hub_->lastSeq("jobs/" + a), 6);
  EXPECT_EQ(hub_->lastSeq("jobs"), 6);
  const auto events = store_->eventsAfter("jobs/" + a, 0, 100);
  ASSERT_EQ(events.size(), 6u);
  const auto tick = nlohmann::json::parse(events[3].data_json);
  EXPECT_EQ(tick["event"], "progress");
  EXPECT_EQ(tick["distance_remaining"], 1.5);
  EXPECT_TRUE(tick.contains("pose_map"));
}

TEST_F(JobRunnerTest, OutcomesMapToStates) {
  FakeTask& fake = fake_;
  fake.release_all = true;
  fake.outcome_for = [&](const std::string& pick, const StopToken&, const auto&) -> task::TaskOutcome {
    if (pick == "throws") throw Error(Code::not_implemented, "the state machine is not written yet");
    if (pick == "bug") throw std::runtime_error("boom");
    task::TaskOutcome o;
    if (pick == "ok") {
      o.succeeded = true;
      o.plan.drop_point = Eigen::Vector3d(3, 4, 0.9);
    } else {
      o.code = task::FailCode::no_path;
      o.message = "no path";
    }
    return o;
  };
  makeRunner(fake.fn()).start();
  const auto ok = submit("ok"), no_path = submit("np"), throws = submit("throws"), bug = submit("bug");
  EXPECT_EQ(waitState(ok, "succeeded").phase, "done");
  EXPECT_EQ(nlohmann::json::parse(store_->job(ok)->plan_json)["drop_point"], nlohmann::json({3.0, 4.0, 0.9}));
  EXPECT_EQ(waitState(no_path, "failed").error_code, "no_path");
  const auto ni = waitState(throws, "failed");
  EXPECT_EQ(ni.error_code, "not_implemented");
  EXPECT_NE(ni.error_msg.find("not written"), std::string::npos);
  EXPECT_EQ(waitState(bug, "failed").error_code, "internal");
  EXPECT_GE(link_.stops.load(), 2);  // a task that throws leaves the robot told to stop
}

TEST_F(JobRunnerTest, GatesAndAlignmentAreCheckedWhenTheJobStarts) {
  FakeTask& fake = fake_;
  fake.release_all = true;
  makeRunner(fake.fn()).start();
  link_.set([](robot::RobotState& s) { s.runstopped = true; });
  const auto a = submit("a");
  EXPECT_EQ(waitState(a, "failed").error_code, "runstopped");
  link_.set([](robot::RobotState& s) {
    s.runstopped = false;
    s.battery_percentage = 0.05;
  });
  EXPECT_EQ(waitState(submit("b"), "failed").error_code, "low_battery");
  link_.set([](robot::RobotState& s) { s.battery_percentage = 0.9; });
  EXPECT_EQ(waitState(submit("c", "map_unaligned"), "failed").error_code, "not_aligned");
  EXPECT_TRUE(fake.order.empty());
}

TEST_F(JobRunnerTest, RestartFailsInterruptedJobsAndRunsQueuedOnesInOrder) {
  auto executing = newJob("was running");
  executing.state = "executing";
  executing.phase = "grasping";
  store_->insertJob(executing);
  auto canceling = newJob("was canceling");
  canceling.state = "canceling";
  canceling.created += 0.001;
  store_->insertJob(canceling);
  auto first = newJob("first");
  first.created += 0.002;
  store_->insertJob(first);
  auto second = newJob("second");
  second.created += 0.003;
  store_->insertJob(second);
  FakeTask& fake = fake_;
  fake.release_all = true;
  makeRunner(fake.fn()).start();
  const auto interrupted = waitState(executing.id, "failed");
  EXPECT_EQ(interrupted.error_code, "interrupted");
  EXPECT_EQ(waitState(canceling.id, "failed").error_code, "interrupted");
  waitState(second.id, "succeeded");
  EXPECT_GE(link_.stops.load(), 1);  // told to stop before the queued jobs ran
  EXPECT_EQ(fake.order, (std::vector<std::string>{"first", "second"}));
}

TEST_F(JobRunnerTest, ShutdownStopsTheRunningJobAsInterruptedAndKeepsQueuedOnes) {
  FakeTask& fake = fake_;
  makeRunner(fake.fn()).start();
  const auto a = submit("a"), b = submit("b");
  ASSERT_TRUE(fake.waitStarted(1));
  runner_->shutdown();
  const auto row = *store_->job(a);
  EXPECT_EQ(row.state, "failed");
  EXPECT_EQ(row.error_code, "interrupted");
  EXPECT_EQ(store_->job(b)->state, "queued");
  EXPECT_GE(link_.stops.load(), 1);
  try {
    runner_->submit(newJob("late"));
    ADD_FAILURE() << "submit after shutdown";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::unavailable);
  }
}

TEST_F(JobRunnerTest, QueueLimitRefusesWithOverloaded) {
  options_.queue_limit = 1;
  FakeTask& fake = fake_;
  makeRunner(fake.fn()).start();
  submit("a");
  ASSERT_TRUE(fake.waitStarted(1));
  submit("b");
  try {
    runner_->submit(newJob("c"));
    ADD_FAILURE() << "queue limit not applied";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::overloaded);
  }
  fake.release("a");
  fake.release("b");
}

TEST_F(JobRunnerTest, IdempotencyKeyIsTakenOnce) {
  FakeTask& fake = fake_;
  fake.release_all = true;
  makeRunner(fake.fn()).start();
  store::IdempotentInsert key{.scope = "POST /api/v1/jobs", .row = {"k1", "h", 202, "{}", store::nowSeconds()},
                              .replace_before = 0};
  EXPECT_TRUE(runner_->submit(newJob("a"), &key));
  const auto again = newJob("b");
  EXPECT_FALSE(runner_->submit(again, &key));
  EXPECT_FALSE(store_->job(again.id).has_value());
}

}  // namespace
}  // namespace okrobot::server
