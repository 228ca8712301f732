#include "engine/robot/dds_link.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>

#include "api/dds/action_msgs.h"
#include "api/dds/control_msgs.h"
#include "api/dds/geometry_msgs.h"
#include "api/dds/nav_msgs.h"
#include "api/dds/okrobot_sim.h"
#include "api/dds/rosgraph_msgs.h"
#include "api/dds/sensor_msgs.h"
#include "api/dds/std_msgs.h"
#include "api/dds/std_srvs.h"
#include "engine/core/error.h"
#include "engine/core/pose2d.h"
#include "engine/model/stretch_model.h"
#include "engine/planning/base_controller.h"
#include "engine/planning/path_follower.h"
#include "engine/robot/dds_wire.h"
#include "engine/robot/state_history.h"
#include "engine/robot/stretch_names.h"

namespace okrobot::robot {

namespace {

using Clock = std::chrono::steady_clock;
using okrobot::model::JointValues;
using okrobot::model::StretchModel;
using TriggerClient = dds::ServiceClient<std_srvs_srv_dds__Trigger_Request_, std_srvs_srv_dds__Trigger_Response_>;
using SetBoolClient = dds::ServiceClient<std_srvs_srv_dds__SetBool_Request_, std_srvs_srv_dds__SetBool_Response_>;
using SendGoalClient = dds::ServiceClient<control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_,
                                          control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response_>;
using GetResultClient = dds::ServiceClient<control_msgs_action_dds__FollowJointTrajectory_GetResult_Request_,
                                           control_msgs_action_dds__FollowJointTrajectory_GetResult_Response_>;
using CancelClient = dds::ServiceClient<action_msgs_srv_dds__CancelGoal_Request_, action_msgs_srv_dds__CancelGoal_Response_>;

constexpr double kCmdVelPeriod = 0.05;  // robot seconds (20 Hz); the driver stops after 0.5 s
constexpr double kControlPeriod = 0.05;  // robot seconds: driveTo / followPath step at 20 Hz robot time
constexpr double kClockStale = 1.0;      // wall seconds without rt/clock -> steady clock
constexpr double kMaxExtrapolation = 0.05;  // wall seconds past the newest clock sample (the sim sends every 5-10 ms)
char kEmpty[] = "";

double yawOf(const geometry_msgs_msg_dds__Quaternion_& q) {
  return std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

struct Image {
  double stamp = 0;
  int width = 0, height = 0;
  std::string encoding;
  std::uint32_t step = 0;
  std::vector<std::uint8_t> data;
  std::vector<std::pair<std::uint16_t, std::string>> labels;
};

Image copyImage(const sensor_msgs_msg_dds__Image_& img) {
  Image out;
  out.stamp = dds::fromRosTime(img.header.stamp.sec, img.header.stamp.nanosec);
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.encoding = img.encoding ? img.encoding : "";
  out.step = img.step;
  out.data.assign(img.data._buffer, img.data._buffer + img.data._length);
  return out;
}

}  // namespace

struct DdsLink::Impl {
  RobotLinkOptions options;
  StretchModel model;
  dds::Participant pp;

  dds::Writer<geometry_msgs_msg_dds__Twist_> cmd_vel;
  dds::Reader<sensor_msgs_msg_dds__JointState_> joint_states;
  dds::Reader<nav_msgs_msg_dds__Odometry_> odom;
  dds::Reader<std_msgs_msg_dds__String_> mode;
  dds::Reader<sensor_msgs_msg_dds__BatteryState_> battery;
  dds::Reader<std_msgs_msg_dds__Bool_> homed;
  dds::Reader<std_msgs_msg_dds__Bool_> runstopped;
  dds::Reader<control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage_> feedback;
  dds::Reader<action_msgs_msg_dds__GoalStatusArray_> status;
  dds::Reader<sensor_msgs_msg_dds__Image_> color;
  dds::Reader<sensor_msgs_msg_dds__Image_> depth;
  dds::Reader<sensor_msgs_msg_dds__CameraInfo_> color_info;
  dds::Reader<okrobot_sim_msg_dds__InstanceImage_> instances;
  // The same camera topics read reliably too: a best-effort reader alone matches any camera
  // driver but loses a large image whenever one UDP fragment is dropped (CPU load, small socket
  // buffers); the reliable one gets repairs from reliable writers (the sim, realsense defaults).
  dds::Reader<sensor_msgs_msg_dds__Image_> color_rel;
  dds::Reader<sensor_msgs_msg_dds__Image_> depth_rel;
  dds::Reader<okrobot_sim_msg_dds__InstanceImage_> instances_rel;
  dds::Reader<rosgraph_msgs_msg_dds__Clock_> clock_reader;

  TriggerClient to_navigation, to_position, to_trajectory, home_srv, stow_srv, stop_srv;
  SetBoolClient runstop_srv;
  SendGoalClient send_goal;
  GetResultClient get_result;
  CancelClient cancel_goal;

  // state
  mutable std::mutex state_mutex;
  RobotState state;
  StateHistory history;  // joints and odometry by stamp, for posing camera frames
  Clock::time_point last_joint_states{};
  std::atomic<bool> connected{false};
  std::atomic<std::uint64_t> link_epoch{0};  // +1 on every disconnect

  // subscribers (callback_mutex is held while callbacks run, so unsubscribe waits for them)
  std::mutex callback_mutex;
  std::map<int, std::function<void(const RobotState&)>> callbacks;
  int next_callback_id = 1;

  // cmd_vel
  std::mutex drive_mutex;
  double drive_v = 0, drive_w = 0;
  bool driving = false;
  double last_cmd_vel = -1e18;  // robot seconds
  std::atomic<std::uint64_t> stop_epoch{0};  // +1 on every stop(): running base loops end

  // robot clock (rt/clock), all guarded by clock_mutex
  mutable std::mutex clock_mutex;
  mutable bool clock_live = false;            // following rt/clock (a sample within kClockStale)
  mutable double clock_base = 0;              // robot seconds at clock_base_wall
  mutable Clock::time_point clock_base_wall{};
  mutable Clock::time_point clock_last_sample{};
  mutable double clock_rate = 1;              // robot seconds per wall second (observed)
  mutable double window_robot = 0;            // start of the rate-estimation window
  mutable Clock::time_point window_wall{};
  mutable bool steady_mode_anchored = false;  // steady fallback continues from clock_base
  mutable double last_clock = -1e300;         // last value returned (monotonic within 1 s)

  // active goal feedback
  std::mutex goal_mutex;
  std::array<std::uint8_t, 16> goal_id{};
  bool goal_active = false;
  int goal_feedback = 0;
  std::function<void(const TrajectoryFeedback&)> goal_callback;

  std::atomic<bool> running{true};
  std::thread thread;

  explicit Impl(const RobotLinkOptions& o)
      : options(o),
        model(StretchModel::load(o.urdf_path.empty() ? StretchModel::defaultUrdfPath() : o.urdf_path)),
        pp(o.domain),
        cmd_vel(pp, geometry_msgs_msg_dds__Twist__desc, names::kCmdVel, dds::QosSpec{true, false, 1}),
        joint_states(pp, sensor_msgs_msg_dds__JointState__desc, names::kJointStates, dds::sensorQos(5)),
        odom(pp, nav_msgs_msg_dds__Odometry__desc, names::kOdom, dds::sensorQos(5)),
        mode(pp, std_msgs_msg_dds__String__desc, names::kMode, dds::sensorQos(1)),
        battery(pp, sensor_msgs_msg_dds__BatteryState__desc, names::kBattery, dds::sensorQos(1)),
        homed(pp, std_msgs_msg_dds__Bool__desc, names::kIsHomed, dds::sensorQos(1)),
        runstopped(pp, std_msgs_msg_dds__Bool__desc, names::kIsRunstopped, dds::sensorQos(1)),
        feedback(pp, control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage__desc, names::kFeedback,
                 dds::QosSpec{true, false, 100}),
        status(pp, action_msgs_msg_dds__GoalStatusArray__desc, names::kStatus, dds::latchedQos()),
        color(pp, sensor_msgs_msg_dds__Image__desc, names::kColorImage, dds::sensorQos(1)),
        depth(pp, sensor_msgs_msg_dds__Image__desc, names::kDepthImage, dds::sensorQos(1)),
        color_info(pp, sensor_msgs_msg_dds__CameraInfo__desc, names::kColorInfo, dds::sensorQos(1)),
        instances(pp, okrobot_sim_msg_dds__InstanceImage__desc, names::kSimInstances, dds::sensorQos(1)),
        color_rel(pp, sensor_msgs_msg_dds__Image__desc, names::kColorImage, dds::QosSpec{true, false, 1}),
        depth_rel(pp, sensor_msgs_msg_dds__Image__desc, names::kDepthImage, dds::QosSpec{true, false, 1}),
        instances_rel(pp, okrobot_sim_msg_dds__InstanceImage__desc, names::kSimInstances, dds::QosSpec{true, false, 1}),
        clock_reader(pp, rosgraph_msgs_msg_dds__Clock__desc, names::kClock, dds::sensorQos(4)),
        to_navigation(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc,
                      names::kSwitchToNavigation),
        to_position(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc,
                    names::kSwitchToPosition),
        to_trajectory(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc,
                      names::kSwitchToTrajectory),
        home_srv(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc, names::kHome),
        stow_srv(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc, names::kStow),
        stop_srv(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc, names::kStop),
        runstop_srv(pp, std_srvs_srv_dds__SetBool_Request__desc, std_srvs_srv_dds__SetBool_Response__desc,
                    names::kRunstop),
        send_goal(pp, control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request__desc,
                  control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response__desc, names::kSendGoal),
        get_result(pp, control_msgs_action_dds__FollowJointTrajectory_GetResult_Request__desc,
                   control_msgs_action_dds__FollowJointTrajectory_GetResult_Response__desc, names::kGetResult),
        cancel_goal(pp, action_msgs_srv_dds__CancelGoal_Request__desc, action_msgs_srv_dds__CancelGoal_Response__desc,
                    names::kCancelGoal) {
    if (!(o.link_timeout_s > 0)) throw Error(Code::invalid_config, "robot.link_timeout_s must be > 0", "robot.link_timeout_s");
    thread = std::thread([this] { loop(); });
  }

  ~Impl() {
    running = false;
    if (thread.joinable()) thread.join();
  }

  // ---- link thread ----
  void loop() {
    while (running) {
      const bool changed = pollState();
      heartbeat(changed);
      resendCmdVel();
      pollFeedback();
      status.takeEach([](const auto&, const auto&) {});  // keep the cache small; results come via get_result
      // 10 ms of wall time, shorter when the robot clock runs fast (cmd_vel every 50 ms robot time).
      const double rate = robotClock().second;
      std::this_thread::sleep_for(std::chrono::duration<double>(std::clamp(0.01 / rate, 0.001, 0.01)));
    }
  }

  bool pollState() {
    bool changed = false;
    std::lock_guard lock(state_mutex);
    joint_states.takeEach([&](const sensor_msgs_msg_dds__JointState_& js, const dds_sample_info_t&) {
      state.joints.clear();
      for (std::uint32_t i = 0; i < js.name._length; ++i) {
        JointSample s;
        s.name = js.name._buffer[i] ? js.name._buffer[i] : "";
        if (i < js.position._length) s.position = js.position._buffer[i];
        if (i < js.velocity._length) s.velocity = js.velocity._buffer[i];
        if (i < js.effort._length) s.effort = js.effort._buffer[i];
        state.joints.push_back(std::move(s));
      }
      state.stamp_s = dds::fromRosTime(js.header.stamp.sec, js.header.stamp.nanosec);
      std::map<std::string, double> positions;
      for (const JointSample& j : state.joints) positions[j.name] = j.position;
      history.addJoints(state.stamp_s, std::move(positions));
      ++state.updates;
      last_joint_states = Clock::now();
      changed = true;
    });
    odom.takeEach([&](const nav_msgs_msg_dds__Odometry_& o, const dds_sample_info_t&) {
      state.odom_pose = Pose2D{o.pose.pose.position.x, o.pose.pose.position.y, yawOf(o.pose.pose.orientation)};
      state.linear_velocity = o.twist.twist.linear.x;
      state.angular_velocity = o.twist.twist.angular.z;
      history.addOdom(dds::fromRosTime(o.header.stamp.sec, o.header.stamp.nanosec), state.odom_pose);
      changed = true;
    });
    mode.takeEach([&](const std_msgs_msg_dds__String_& m, const dds_sample_info_t&) {
      std::string value = m.data ? m.data : "";
      if (value != state.mode) changed = true;
      state.mode = value;
    });
    battery.takeEach([&](const sensor_msgs_msg_dds__BatteryState_& b, const dds_sample_info_t&) {
      state.battery_voltage = b.voltage;
      state.battery_percentage = std::isnan(b.percentage) ? -1.0 : b.percentage;
    });
    homed.takeEach([&](const std_msgs_msg_dds__Bool_& b, const dds_sample_info_t&) {
      if (state.homed != b.data) changed = true;
      state.homed = b.data;
    });
    runstopped.takeEach([&](const std_msgs_msg_dds__Bool_& b, const dds_sample_info_t&) {
      if (state.runstopped != b.data) changed = true;
      state.runstopped = b.data;
    });
    return changed;
  }

  void heartbeat(bool changed) {
    bool transition = false;
    {
      std::lock_guard lock(state_mutex);
      const bool fresh = state.updates > 0 &&
                         Clock::now() - last_joint_states < std::chrono::duration<double>(options.link_timeout_s);
      if (fresh != state.connected) {
        state.connected = fresh;
        transition = true;
        if (!fresh) ++link_epoch;
        connected = fresh;
      }
    }
    if (transition && !connected) {
      // A lost link stops driving: a reconnecting robot must not resume an old velocity.
      std::lock_guard lock(drive_mutex);
      driving = false;
      drive_v = drive_w = 0;
    }
    if (changed || transition) notify();
  }

  void notify() {
    const RobotState snapshot = copyState();
    std::lock_guard lock(callback_mutex);
    for (auto& [id, fn] : callbacks) fn(snapshot);
  }

  RobotState copyState() const {
    std::lock_guard lock(state_mutex);
    return state;
  }

  void writeTwist(double v, double w) {
    geometry_msgs_msg_dds__Twist_ twist{};
    twist.linear.x = v;
    twist.angular.z = w;
    cmd_vel.write(twist);
  }

  void resendCmdVel() {
    std::lock_guard lock(drive_mutex);
    if (!driving) return;
    const double now = robotClock().first;
    if (now - last_cmd_vel >= kCmdVelPeriod || now < last_cmd_vel) {
      writeTwist(drive_v, drive_w);
      last_cmd_vel = now;
    }
  }

  void pollFeedback() {
    feedback.takeEach([&](const control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage_& msg,
                          const dds_sample_info_t&) {
      std::lock_guard lock(goal_mutex);
      if (!goal_active || std::memcmp(msg.goal_id.uuid, goal_id.data(), 16) != 0) return;
      ++goal_feedback;
      if (!goal_callback) return;
      TrajectoryFeedback fb;
      fb.joint_names = dds::toStrings(msg.feedback.joint_names);
      fb.desired = dds::toVector<double>(msg.feedback.desired.positions);
      fb.actual = dds::toVector<double>(msg.feedback.actual.positions);
      goal_callback(fb);
    });
  }

  // ---- robot clock ----
  /// (robot seconds now, robot seconds per wall second). Takes pending rt/clock samples.
  std::pair<double, double> robotClock() const {
    std::lock_guard lock(clock_mutex);
    const auto now = Clock::now();
    bool got = false;
    double value = 0;
    Clock::time_point at{};
    clock_reader.takeEach([&](const rosgraph_msgs_msg_dds__Clock_& c, const dds_sample_info_t& info) {
      const double v = dds::fromRosTime(c.clock.sec, c.clock.nanosec);
      // When it was written (source timestamp: the writer's wall clock), at most 0.1 s ago.
      const double age = std::clamp(dds::wallSeconds() - static_cast<double>(info.source_timestamp) * 1e-9, 0.0, 0.1);
      if (!got || v >= value) {
        value = v;
        at = now - std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(age));
        got = true;
      }
    });
    auto seconds = [](Clock::duration d) { return std::chrono::duration<double>(d).count(); };
    if (got) {
      const double predicted = clock_base + clock_rate * std::min(seconds(at - clock_base_wall), kMaxExtrapolation);
      if (!clock_live || std::abs(predicted - value) > 1.0) {
        // First sample, or a new clock (restarted simulator, or back after a pause): re-anchor.
        if (!clock_live) clock_rate = 1;
        window_robot = value;
        window_wall = at;
      } else if (seconds(at - window_wall) >= 0.2) {
        clock_rate = std::clamp((value - window_robot) / seconds(at - window_wall), 0.01, 1000.0);
        window_robot = value;
        window_wall = at;
      }
      clock_base = value;
      clock_base_wall = at;
      clock_last_sample = now;
      clock_live = true;
      steady_mode_anchored = false;
    } else if (clock_live && seconds(now - clock_last_sample) > kClockStale) {
      // The clock stopped: go on at real time from where it was.
      // (From the last value handed out: it may be extrapolated past the last sample.)
      clock_base = std::max(last_clock, clock_base);
      clock_base_wall = now;
      clock_rate = 1;
      clock_live = false;
      steady_mode_anchored = true;
    }
    double t;
    if (clock_live) {
      t = clock_base + clock_rate * std::min(seconds(now - clock_base_wall), kMaxExtrapolation);
    } else if (steady_mode_anchored) {
      t = clock_base + seconds(now - clock_base_wall);
    } else {
      t = seconds(now.time_since_epoch());  // never had a clock: the steady clock
    }
    if (t < last_clock && t > last_clock - 1.0) t = last_clock;
    last_clock = t;
    return {t, clock_live ? clock_rate : 1.0};
  }

  /// Sleeps about `robot_seconds` of robot time (one wall slice, at the current rate).
  void sleepRobot(double robot_seconds) const {
    const double rate = robotClock().second;
    std::this_thread::sleep_for(std::chrono::duration<double>(std::clamp(robot_seconds / rate, 0.0005, 0.1)));
  }

  // ---- commands ----
  void requireConnected(const char* what) const {
    if (!connected) throw Error(Code::unavailable, std::string("robot not connected: cannot ") + what);
  }

  /// keep_waiting predicate for a command started in `epoch`: false once the link dropped.
  std::function<bool()> aliveSince(std::uint64_t epoch) {
    return [this, epoch] { return connected && link_epoch == epoch; };
  }

  void throwIfLost(std::uint64_t epoch, const std::string& what) const {
    if (!connected || link_epoch != epoch)
      throw Error(Code::robot_link_lost, "robot link lost during " + what);
  }

  void trigger(TriggerClient& client, double timeout_s) {
    requireConnected(client.name().c_str());
    const auto epoch = link_epoch.load();
    std_srvs_srv_dds__Trigger_Request_ req{};
    bool success = false;
    std::string message;
    const bool got = client.call(req, std::chrono::duration<double>(timeout_s),
                                 [&](const std_srvs_srv_dds__Trigger_Response_& r) {
                                   success = r.success;
                                   message = r.message ? r.message : "";
                                 },
                                 aliveSince(epoch));
    throwIfLost(epoch, client.name());
    if (!got) throw Error(Code::timeout, client.name() + " did not answer within " + std::to_string(timeout_s) + " s");
    if (!success) throw Error(Code::conflict, client.name() + " refused: " + message);
  }
};

DdsLink::DdsLink(const RobotLinkOptions& options) : impl_(std::make_unique<Impl>(options)) {}
DdsLink::~DdsLink() = default;

RobotState DdsLink::state() const { return impl_->copyState(); }

int DdsLink::subscribe(std::function<void(const RobotState&)> callback) {
  std::lock_guard lock(impl_->callback_mutex);
  const int id = impl_->next_callback_id++;
  impl_->callbacks[id] = std::move(callback);
  return id;
}

void DdsLink::unsubscribe(int id) {
  std::lock_guard lock(impl_->callback_mutex);
  impl_->callbacks.erase(id);
}

void DdsLink::setMode(const std::string& mode) {
  if (mode == "navigation") return impl_->trigger(impl_->to_navigation, impl_->options.call_timeout_s);
  if (mode == "position") return impl_->trigger(impl_->to_position, impl_->options.call_timeout_s);
  if (mode == "trajectory") return impl_->trigger(impl_->to_trajectory, impl_->options.call_timeout_s);
  throw Error(Code::invalid_argument, "mode must be navigation|position|trajectory, got '" + mode + "'", "mode");
}

void DdsLink::stop() {
  ++impl_->stop_epoch;
  setBaseVelocity(0, 0);
  if (!impl_->connected) return;  // nothing to stop; a lost robot stops itself (cmd_vel watchdog)
  // Cancel every goal: a zero goal id with a zero stamp means "all goals" in ROS 2 actions.
  action_msgs_srv_dds__CancelGoal_Request_ cancel{};
  impl_->cancel_goal.call(cancel, std::chrono::duration<double>(impl_->options.call_timeout_s),
                          [](const action_msgs_srv_dds__CancelGoal_Response_&) {});
  impl_->trigger(impl_->stop_srv, impl_->options.call_timeout_s);
}

void DdsLink::home() { impl_->trigger(impl_->home_srv, std::max(impl_->options.call_timeout_s, 120.0)); }
void DdsLink::stow() { impl_->trigger(impl_->stow_srv, std::max(impl_->options.call_timeout_s, 60.0)); }

void DdsLink::setRunstop(bool engaged) {
  impl_->requireConnected("runstop");
  const auto epoch = impl_->link_epoch.load();
  std_srvs_srv_dds__SetBool_Request_ req{};
  req.data = engaged;
  bool success = false;
  std::string message;
  const bool got = impl_->runstop_srv.call(req, std::chrono::duration<double>(impl_->options.call_timeout_s),
                                           [&](const std_srvs_srv_dds__SetBool_Response_& r) {
                                             success = r.success;
                                             message = r.message ? r.message : "";
                                           },
                                           impl_->aliveSince(epoch));
  impl_->throwIfLost(epoch, "runstop");
  if (!got) throw Error(Code::timeout, "runstop did not answer");
  if (!success) throw Error(Code::conflict, "runstop refused: " + message);
}

void DdsLink::setBaseVelocity(double linear_mps, double angular_radps) {
  if (!std::isfinite(linear_mps) || !std::isfinite(angular_radps))
    throw Error(Code::invalid_argument, "base velocity must be finite", "velocity");
  std::lock_guard lock(impl_->drive_mutex);
  const bool zero = linear_mps == 0 && angular_radps == 0;
  impl_->drive_v = linear_mps;
  impl_->drive_w = angular_radps;
  impl_->driving = !zero;
  // Send at once (and once more for a stop); the link thread keeps re-sending while driving.
  impl_->writeTwist(linear_mps, angular_radps);
  impl_->last_cmd_vel = impl_->robotClock().first;
}

namespace {

/// One control step of a base motion: the command, and whether the motion is complete.
struct BaseStep {
  double linear_mps = 0;
  double angular_radps = 0;
  bool done = false;
};

}  // namespace

/// The base control loop shared by driveTo and followPath: odometry in, `step` out as cmd_vel,
/// every kControlPeriod of robot time; ends reached (done), or not reached after `stall_s`
/// robot seconds without motion while commanded (`stall_reason`) or on the run-stop; throws on
/// timeout (robot seconds), stop and link loss. Always leaves the base commanded to zero.
static DriveResult baseLoop(DdsLink& link, const std::function<BaseStep(const RobotState&)>& step,
                            const DriveOptions& opt, const StopToken& stop, double stall_s,
                            const std::string& stall_reason, const std::function<double()>& clock,
                            const std::function<void(double)>& sleep_robot, const std::function<void()>& check_alive,
                            const std::function<bool()>& stop_called) {
  const double start = clock();
  DriveResult result;
  Pose2D last_progress_pose = link.state().odom_pose;
  double last_progress = start;
  auto cleanup = [&] { link.setBaseVelocity(0, 0); };
  try {
    for (;;) {
      check_alive();
      if (const StopReason why = stop.reason(); why != StopReason::none) {
        cleanup();
        if (why == StopReason::deadline) throw Error(Code::timeout, "drive stopped: its deadline passed");
        throw Error(Code::canceled, "drive canceled");
      }
      if (stop_called()) {
        cleanup();
        throw Error(Code::canceled, "drive canceled by stop()");
      }
      const double now = clock();
      if (now - start > opt.timeout_s) {
        cleanup();
        throw Error(Code::timeout, "drive did not reach the goal within " + std::to_string(opt.timeout_s) +
                                       " s (robot time)");
      }
      const RobotState s = link.state();
      if (s.runstopped) {
        cleanup();
        result.reason = "runstopped";
        result.final_pose = s.odom_pose;
        return result;
      }
      const BaseStep cmd = step(s);
      if (cmd.done) {
        cleanup();
        // Let the base settle, then report where it ended.
        sleep_robot(0.15);
        result.reached = true;
        result.final_pose = link.state().odom_pose;
        return result;
      }
      link.setBaseVelocity(cmd.linear_mps, cmd.angular_radps);
      const Pose2D now_pose = s.odom_pose;
      const bool commanded = std::abs(cmd.linear_mps) > 1e-3 || std::abs(cmd.angular_radps) > 1e-3;
      if (!commanded || std::hypot(now_pose.x - last_progress_pose.x, now_pose.y - last_progress_pose.y) > 0.01 ||
          std::abs(wrapAngle(now_pose.yaw - last_progress_pose.yaw)) > 0.02) {
        last_progress_pose = now_pose;
        last_progress = now;
      } else if (now - last_progress > stall_s) {
        cleanup();
        result.reason = stall_reason;
        result.final_pose = now_pose;
        return result;
      }
      sleep_robot(kControlPeriod);
    }
  } catch (...) {
    cleanup();
    throw;
  }
}

DriveResult DdsLink::driveTo(const Pose2D& goal, const DriveOptions& opt, const StopToken& stop) {
  impl_->requireConnected("drive");
  const auto epoch = impl_->link_epoch.load();
  const auto stops = impl_->stop_epoch.load();
  // The motion itself is planning's controller; the loop is transport: odometry in, cmd_vel out.
  planning::BaseControllerOptions control;
  control.max_linear_mps = opt.max_linear_mps;
  control.max_angular_radps = opt.max_angular_radps;
  control.position_tolerance_m = opt.position_tolerance_m;
  control.yaw_tolerance_rad = opt.yaw_tolerance_rad;
  control.final_yaw = opt.final_yaw;
  planning::BaseController controller(goal, control);
  auto& impl = *impl_;
  return baseLoop(
      *this,
      [&](const RobotState& s) {
        const planning::BaseCommand cmd = controller.step(s.odom_pose);
        return BaseStep{cmd.linear_mps, cmd.angular_radps, cmd.done};
      },
      opt, stop, 2.0, "stalled (blocked by an obstacle, wrong mode or run-stopped)",
      [&] { return impl.robotClock().first; }, [&](double dt) { impl.sleepRobot(dt); },
      [&] { impl.throwIfLost(epoch, "drive"); }, [&] { return impl.stop_epoch.load() != stops; });
}

DriveResult DdsLink::followPath(const std::vector<Pose2D>& waypoints_odom, const DriveOptions& opt,
                                const StopToken& stop,
                                const std::function<void(const FollowProgress&)>& on_progress) {
  impl_->requireConnected("follow a path");
  const auto epoch = impl_->link_epoch.load();
  const auto stops = impl_->stop_epoch.load();
  planning::PathFollowerOptions follow;
  follow.controller.max_linear_mps = opt.max_linear_mps;
  follow.controller.max_angular_radps = opt.max_angular_radps;
  follow.controller.position_tolerance_m = opt.position_tolerance_m;
  follow.controller.yaw_tolerance_rad = opt.yaw_tolerance_rad;
  follow.controller.final_yaw = opt.final_yaw;
  follow.waypoint_tolerance_m = std::max(opt.waypoint_tolerance_m, opt.position_tolerance_m);
  planning::PathFollower follower(waypoints_odom, follow);
  auto& impl = *impl_;
  return baseLoop(
      *this,
      [&](const RobotState& s) {
        const planning::FollowCommand cmd = follower.step(s.odom_pose);
        if (on_progress) on_progress(FollowProgress{cmd.waypoint, cmd.remaining_m, s.odom_pose});
        return BaseStep{cmd.linear_mps, cmd.angular_radps, cmd.done};
      },
      opt, stop, 1.5, "blocked", [&] { return impl.robotClock().first; }, [&](double dt) { impl.sleepRobot(dt); },
      [&] { impl.throwIfLost(epoch, "follow path"); }, [&] { return impl.stop_epoch.load() != stops; });
}

double DdsLink::clockNow() const { return impl_->robotClock().first; }

double DdsLink::clockRate() const { return impl_->robotClock().second; }

void DdsLink::sleepFor(double seconds, const StopToken& stop) const {
  const double end = clockNow() + seconds;
  for (;;) {
    if (stop.stopRequested()) throw Error(Code::canceled, "stopped while waiting");
    const double left = end - clockNow();
    if (left <= 0) return;
    impl_->sleepRobot(std::min(left, 0.05));
  }
}

TrajectoryResult DdsLink::runTrajectory(const JointTrajectory& trajectory,
                                        const std::function<void(const TrajectoryFeedback&)>& on_feedback,
                                        const StopToken& stop, double extra_timeout_s) {
  if (trajectory.joint_names.empty() || trajectory.points.empty())
    throw Error(Code::invalid_argument, "trajectory needs joint names and at least one point", "trajectory");
  for (const auto& pt : trajectory.points)
    if (pt.positions.size() != trajectory.joint_names.size())
      throw Error(Code::invalid_argument, "every trajectory point needs one position per joint", "trajectory");
  impl_->requireConnected("run a trajectory");
  auto& impl = *impl_;
  const auto epoch = impl.link_epoch.load();

  // Goal sample, pointing into local storage.
  control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_ req{};
  std::array<std::uint8_t, 16> uuid{};
  {
    std::random_device rd;
    std::mt19937_64 rng((static_cast<std::uint64_t>(rd()) << 32) ^ rd() ^
                        static_cast<std::uint64_t>(Clock::now().time_since_epoch().count()));
    for (int i = 0; i < 16; i += 8) {
      const std::uint64_t r = rng();
      std::memcpy(uuid.data() + i, &r, 8);
    }
    uuid[6] = static_cast<std::uint8_t>((uuid[6] & 0x0f) | 0x40);  // RFC 4122 version 4
    uuid[8] = static_cast<std::uint8_t>((uuid[8] & 0x3f) | 0x80);
  }
  std::memcpy(req.goal_id.uuid, uuid.data(), 16);
  dds::StringArray joint_names(trajectory.joint_names);
  std::vector<std::vector<double>> positions;
  std::vector<trajectory_msgs_msg_dds__JointTrajectoryPoint_> points(trajectory.points.size());
  positions.reserve(trajectory.points.size());
  for (std::size_t i = 0; i < trajectory.points.size(); ++i) {
    positions.push_back(trajectory.points[i].positions);
    dds::viewSequence(points[i].positions, positions.back());
    dds::toRosTime(trajectory.points[i].time_from_start_s, points[i].time_from_start.sec,
                   points[i].time_from_start.nanosec);
  }
  auto& traj = req.goal.trajectory;
  traj.header.frame_id = kEmpty;
  dds::viewSequence(traj.joint_names, joint_names.pointers);
  dds::viewSequence(traj.points, points);
  req.goal.multi_dof_trajectory.header.frame_id = kEmpty;

  {
    std::lock_guard lock(impl.goal_mutex);
    impl.goal_id = uuid;
    impl.goal_active = true;
    impl.goal_feedback = 0;
    impl.goal_callback = on_feedback;
  }
  struct Clear {
    Impl& impl;
    ~Clear() {
      std::lock_guard lock(impl.goal_mutex);
      impl.goal_active = false;
      impl.goal_callback = nullptr;
    }
  } clear{impl};

  TrajectoryResult result;
  bool accepted = false;
  const bool answered = impl.send_goal.call(
      req, std::chrono::duration<double>(impl.options.call_timeout_s),
      [&](const control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response_& r) { accepted = r.accepted; },
      impl.aliveSince(epoch));
  impl.throwIfLost(epoch, "send_goal");
  if (!answered) throw Error(Code::timeout, "follow_joint_trajectory send_goal not answered");
  if (!accepted) {
    result.status = GoalStatus::rejected;
    result.error_string = "goal rejected by the robot (limits, mode, or another goal within 0.2 s)";
    return result;
  }

  // Wait for the result; cancel on stop; fail on link loss.
  control_msgs_action_dds__FollowJointTrajectory_GetResult_Request_ get{};
  std::memcpy(get.goal_id.uuid, uuid.data(), 16);
  const double duration = trajectory.points.back().time_from_start_s;
  bool cancel_sent = false;
  auto cancel = [&] {
    action_msgs_srv_dds__CancelGoal_Request_ c{};
    std::memcpy(c.goal_info.goal_id.uuid, uuid.data(), 16);
    impl.cancel_goal.call(c, std::chrono::duration<double>(impl.options.call_timeout_s),
                          [](const action_msgs_srv_dds__CancelGoal_Response_&) {}, impl.aliveSince(epoch));
    cancel_sent = true;
  };
  // The result is due `duration + extra_timeout_s` robot seconds from now; the wall-time limit
  // below is only a safety net for a robot clock running far slower than real time.
  const double result_deadline = impl.robotClock().first + duration + extra_timeout_s;
  const bool got = impl.get_result.call(
      get, std::chrono::duration<double>(20 * (duration + extra_timeout_s) + 60),
      [&](const control_msgs_action_dds__FollowJointTrajectory_GetResult_Response_& r) {
        result.status = static_cast<GoalStatus>(r.status);
        result.error_code = r.result.error_code;
        result.error_string = r.result.error_string ? r.result.error_string : "";
      },
      [&] {
        if (!impl.connected || impl.link_epoch != epoch) return false;
        if (stop.stopRequested() && !cancel_sent) cancel();
        return impl.robotClock().first < result_deadline;
      });
  {
    std::lock_guard lock(impl.goal_mutex);
    result.feedback_count = impl.goal_feedback;
  }
  impl.throwIfLost(epoch, "follow_joint_trajectory");
  if (!got) {
    if (!cancel_sent) cancel();
    throw Error(Code::timeout, "follow_joint_trajectory did not finish within " +
                                   std::to_string(duration + extra_timeout_s) + " s (robot time)");
  }
  if (cancel_sent && stop.stopRequested()) throw Error(Code::canceled, "trajectory canceled");
  return result;
}

CameraFrame DdsLink::cameraFrame(double timeout_s) {
  impl_->requireConnected("read the camera");
  auto& impl = *impl_;
  const auto epoch = impl.link_epoch.load();
  // The frame must be taken after this call: what is cached is discarded, and a frame stamped
  // before the newest joint state now (one taken while the head still turned, delivered late)
  // is passed over while there is time for the next.
  const std::optional<double> not_before = [&] {
    std::lock_guard lock(impl.state_mutex);
    return impl.history.newestJoints();
  }();
  // Stamps more than this from the joint states' are on another clock: then no stamp is compared.
  constexpr double kSameClock = 5.0;
  const auto sameClock = [&](double stamp) { return not_before && std::abs(stamp - *not_before) < kSameClock; };
  for (auto* r : {&impl.color, &impl.depth, &impl.color_rel, &impl.depth_rel}) r->takeEach([](const auto&, const auto&) {});
  for (auto* r : {&impl.instances, &impl.instances_rel}) r->takeEach([](const auto&, const auto&) {});
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  std::optional<Image> color, depth, inst;
  std::optional<std::array<double, 4>> K;
  std::vector<std::pair<std::uint16_t, std::string>> labels;
  for (;;) {
    impl.throwIfLost(epoch, "camera frame");
    if (Clock::now() > deadline) throw Error(Code::timeout, "no head-camera frame within " + std::to_string(timeout_s) + " s");
    // Newest of the two readers; the pair check below needs equal stamps anyway.
    auto keepNewest = [](std::optional<Image>& slot, Image img) {
      if (!slot || img.stamp >= slot->stamp) slot = std::move(img);
    };
    for (auto* r : {&impl.color, &impl.color_rel})
      r->takeEach([&](const sensor_msgs_msg_dds__Image_& img, const dds_sample_info_t&) { keepNewest(color, copyImage(img)); });
    for (auto* r : {&impl.depth, &impl.depth_rel})
      r->takeEach([&](const sensor_msgs_msg_dds__Image_& img, const dds_sample_info_t&) { keepNewest(depth, copyImage(img)); });
    auto takeInstances = [&] {
      for (auto* r : {&impl.instances, &impl.instances_rel})
        r->takeEach([&](const okrobot_sim_msg_dds__InstanceImage_& msg, const dds_sample_info_t&) {
          Image img = copyImage(msg.image);
          for (std::uint32_t i = 0; i < msg.labels._length; ++i)
            img.labels.emplace_back(msg.labels._buffer[i].id, msg.labels._buffer[i].label ? msg.labels._buffer[i].label : "");
          keepNewest(inst, std::move(img));
        });
    };
    takeInstances();
    impl.color_info.takeEach([&](const sensor_msgs_msg_dds__CameraInfo_& info, const dds_sample_info_t&) {
      K = std::array<double, 4>{info.k[0], info.k[4], info.k[2], info.k[5]};
    });
    if (color && depth && K && std::abs(color->stamp - depth->stamp) < 0.05 && color->width == depth->width &&
        color->height == depth->height) {
      if (sameClock(color->stamp) && color->stamp < *not_before - 1e-6 &&
          Clock::now() + std::chrono::milliseconds(400) < deadline) {
        color.reset();
        depth.reset();
        continue;
      }
      // The simulator publishes the instance image with the colour stamp; give it a moment.
      const bool sim_instances = impl.instances.matched() + impl.instances_rel.matched() > 0;
      const auto matched = [&] { return inst && std::abs(inst->stamp - color->stamp) <= 1e-3; };
      const auto grace = Clock::now() + std::chrono::milliseconds(sim_instances ? 150 : 0);
      while (sim_instances && !matched() && Clock::now() < grace) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        takeInstances();
      }
      // On a loaded machine this frame's instance image may not come: then the next frame, while
      // the deadline leaves room (a frame without ids is taken only at the end).
      if (!sim_instances || matched() || Clock::now() + std::chrono::milliseconds(400) > deadline) break;
      color.reset();
      depth.reset();
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  CameraFrame frame;
  frame.width = color->width;
  frame.height = color->height;
  frame.stamp_s = color->stamp;
  const std::size_t n = static_cast<std::size_t>(frame.width) * frame.height;
  frame.rgb.resize(n * 3);
  const bool bgr = color->encoding == "bgr8";
  if (color->encoding != "rgb8" && !bgr)
    throw Error(Code::corrupt_input, "unsupported colour encoding '" + color->encoding + "'");
  for (int y = 0; y < frame.height; ++y) {
    const std::uint8_t* row = color->data.data() + static_cast<std::size_t>(y) * color->step;
    if (color->data.size() < static_cast<std::size_t>(y) * color->step + frame.width * 3u)
      throw Error(Code::corrupt_input, "colour image shorter than height*step");
    for (int x = 0; x < frame.width; ++x) {
      std::uint8_t* out = frame.rgb.data() + (static_cast<std::size_t>(y) * frame.width + x) * 3;
      out[0] = row[x * 3 + (bgr ? 2 : 0)];
      out[1] = row[x * 3 + 1];
      out[2] = row[x * 3 + (bgr ? 0 : 2)];
    }
  }
  auto copy16 = [&](const Image& img, std::vector<std::uint16_t>& out) {
    if (img.encoding != "16UC1" && img.encoding != "mono16")
      throw Error(Code::corrupt_input, "unsupported 16-bit encoding '" + img.encoding + "'");
    out.resize(n);
    for (int y = 0; y < frame.height; ++y) {
      if (img.data.size() < static_cast<std::size_t>(y) * img.step + frame.width * 2u)
        throw Error(Code::corrupt_input, "16-bit image shorter than height*step");
      std::memcpy(out.data() + static_cast<std::size_t>(y) * frame.width,
                  img.data.data() + static_cast<std::size_t>(y) * img.step, frame.width * 2u);
    }
  };
  copy16(*depth, frame.depth_mm);
  if (inst && std::abs(inst->stamp - color->stamp) < 1e-3 && inst->width == frame.width && inst->height == frame.height) {
    copy16(*inst, frame.instance_ids);
    frame.instance_labels = inst->labels;
  }
  frame.fx = (*K)[0];
  frame.fy = (*K)[1];
  frame.cx = (*K)[2];
  frame.cy = (*K)[3];
  // Posed where the robot was at the frame's stamp: wait a little for the joint state and the
  // odometry of that moment (they come at the state rate, the frame may be ahead of them; a link
  // that has had no odometry at all does not wait for it).
  JointValues q;
  std::optional<Pose2D> odom;
  if (sameClock(frame.stamp_s)) {
    const auto give_up = Clock::now() + std::chrono::milliseconds(100);
    for (;;) {
      {
        std::lock_guard lock(impl.state_mutex);
        const auto joints = impl.history.newestJoints(), base = impl.history.newestOdom();
        if ((joints && *joints >= frame.stamp_s && (!base || *base >= frame.stamp_s)) || Clock::now() > give_up) {
          q = impl.history.jointsAt(frame.stamp_s);
          odom = impl.history.odomAt(frame.stamp_s);
          break;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  const RobotState s = state();
  if (q.empty())
    for (const auto& j : s.joints) q[j.name] = j.position;
  // joint_states carries both the arm segments and wrist_extension; FK needs the segments only.
  q.erase("wrist_extension");
  q.erase("joint_arm");
  frame.T_base_camera = impl.model.linkPose(names::kHeadCameraFrame, q);
  frame.odom_pose = odom.value_or(s.odom_pose);
  return frame;
}

}  // namespace okrobot::robot
