#include "engine/sim_robot/sim_stretch.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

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
#include "engine/robot/dds_wire.h"
#include "engine/robot/stretch_names.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim_robot/sim_collision.h"

namespace okrobot::sim {

namespace rb = okrobot::robot;
namespace dds = okrobot::robot::dds;
namespace names = okrobot::robot::names;

namespace {

using Clock = std::chrono::steady_clock;

// Stretch 3 base (REFERENCE.md section 4) and conservative driver limits.
constexpr double kWheelSeparation = 0.3153;
constexpr double kWheelRadius = 0.0508;
constexpr double kFootprintRadius = 0.21;
constexpr double kMaxLinear = 0.5, kMaxAngular = 1.0;    // m/s, rad/s
constexpr double kAccLinear = 1.0, kAccAngular = 2.5;    // m/s^2, rad/s^2
constexpr double kCmdVelTimeout = 0.5;                   // the driver's watchdog
constexpr double kGoalGap = 0.2;                         // goals this close to an active one are rejected
constexpr double kTick = 0.01;                           // control period, s
constexpr double kGripperMin = -0.3, kGripperMax = 0.6;  // gripper_aperture command range
constexpr double kFingerOpenWidth = 0.17;                // metres between fingertips at kGripperMax

// Joints the trajectory action moves (besides the incremental base joints).
enum Joint { kLift, kArm, kYaw, kPitch, kRoll, kPan, kTilt, kGrip, kJointCount };
const char* const kJointNames[kJointCount] = {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch",
                                              "joint_wrist_roll", "joint_head_pan", "joint_head_tilt",
                                              "gripper_aperture"};
// Realistic top speeds (Stretch: lift ~0.3 m/s, arm ~0.3 m/s under trajectory control).
const double kMaxSpeed[kJointCount] = {0.3, 0.3, 1.5, 1.5, 1.5, 2.0, 2.0, 0.8};
constexpr int kTranslate = -1, kRotate = -2;

int jointIndex(const std::string& name) {
  if (name == "wrist_extension") return kArm;
  if (name == "translate_mobile_base") return kTranslate;
  if (name == "rotate_mobile_base") return kRotate;
  for (int i = 0; i < kJointCount; ++i)
    if (name == kJointNames[i]) return i;
  return -100;
}


double approach(double current, double target, double max_step) {
  return current + std::clamp(target - current, -max_step, max_step);
}

double fingerWidth(double aperture) {
  return std::clamp((aperture - kGripperMin) / (kGripperMax - kGripperMin), 0.0, 1.0) * kFingerOpenWidth;
}

using Uuid = std::array<std::uint8_t, 16>;

struct Goal {
  Uuid id{};
  std::vector<int> joints;
  std::vector<double> times;
  std::vector<std::vector<double>> points;
  std::vector<double> start;   // position of each joint when accepted
  double t0 = 0;               // sim time at acceptance
  double accepted_at = 0;
  std::int8_t status = 1;      // action_msgs GoalStatus
  std::int32_t error_code = 0;
  std::string error_string;
  double base_done = 0;        // translate/rotate progress so far
  bool internal = false;       // stow: no action client behind it
};

char kEmpty[] = "";

struct TriggerServer {
  dds::ServiceServer<std_srvs_srv_dds__Trigger_Request_, std_srvs_srv_dds__Trigger_Response_> server;
  TriggerServer(const dds::Participant& pp, const char* name)
      : server(pp, std_srvs_srv_dds__Trigger_Request__desc, std_srvs_srv_dds__Trigger_Response__desc, name) {}
  void reply(const dds::RequestId& id, bool ok, const std::string& message) {
    std_srvs_srv_dds__Trigger_Response_ r{};
    r.success = ok;
    r.message = dds::cstr(message);
    server.reply(id, r);
  }
};

}  // namespace

SimFaults parseFaults(const std::string& text) {
  SimFaults f;
  // Split on commas; move_object=ID:X,Y and block_path=X,Y take the next piece as their Y.
  std::vector<std::string> pieces;
  {
    std::stringstream ss(text);
    std::string piece;
    while (std::getline(ss, piece, ',')) pieces.push_back(piece);
  }
  auto number = [&](const std::string& s, const std::string& item, bool allow_negative = false) {
    try {
      std::size_t used = 0;
      const double v = std::stod(s, &used);
      if (used != s.size() || !std::isfinite(v) || (!allow_negative && v < 0)) throw std::invalid_argument(s);
      return v;
    } catch (const std::exception&) {
      throw Error(Code::invalid_argument, "bad number '" + s + "' in fault '" + item + "'", "faults");
    }
  };
  const std::string valid =
      " (valid: drop_link=T:D, fail_next_grasp, runstop_at=T, slow_camera[=HZ], move_object=ID:X,Y, block_path=X,Y)";
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    std::string item = pieces[i];
    if (item.empty()) continue;
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    std::string value = eq == std::string::npos ? "" : item.substr(eq + 1);
    if (key == "move_object" || key == "block_path") {
      if (i + 1 >= pieces.size() || pieces[i + 1].find('=') != std::string::npos || pieces[i + 1].empty())
        throw Error(Code::invalid_argument,
                    "fault '" + item + "' needs " + (key == "block_path" ? "X,Y" : "ID:X,Y") + " (metres, world frame)",
                    "faults");
      value += "," + pieces[++i];
      item += "," + pieces[i];
    }
    if (key == "drop_link") {
      const auto colon = value.find(':');
      if (colon == std::string::npos)
        throw Error(Code::invalid_argument, "fault '" + item + "': drop_link needs T:D seconds", "faults");
      f.drop_link_at_s = number(value.substr(0, colon), item);
      f.drop_link_for_s = number(value.substr(colon + 1), item);
    } else if (key == "fail_next_grasp") {
      f.fail_next_grasp = true;
    } else if (key == "runstop_at") {
      f.runstop_at_s = number(value, item);
    } else if (key == "slow_camera") {
      f.camera_hz = value.empty() ? 1.0 : number(value, item);
      if (f.camera_hz <= 0) throw Error(Code::invalid_argument, "fault '" + item + "': rate must be > 0", "faults");
    } else if (key == "move_object") {
      const auto colon = value.find(':');
      const auto comma = value.find(',');
      if (colon == std::string::npos || colon > comma)
        throw Error(Code::invalid_argument, "fault '" + item + "': move_object needs ID:X,Y", "faults");
      const double id = number(value.substr(0, colon), item);
      if (id < 1 || id > 65535 || id != std::floor(id))
        throw Error(Code::invalid_argument, "fault '" + item + "': object id must be an integer 1..65535", "faults");
      MoveObjectFault m;
      m.id = static_cast<std::uint16_t>(id);
      m.x = number(value.substr(colon + 1, comma - colon - 1), item, true);
      m.y = number(value.substr(comma + 1), item, true);
      f.move_objects.push_back(m);
    } else if (key == "block_path") {
      const auto comma = value.find(',');
      f.block_paths.emplace_back(number(value.substr(0, comma), item, true), number(value.substr(comma + 1), item, true));
    } else {
      throw Error(Code::invalid_argument, "unknown fault '" + item + "'" + valid, "faults");
    }
  }
  return f;
}

struct SimStretch::Impl {
  SimStretchOptions options;
  okrobot::model::StretchModel model;
  RobotCollider collider;
  dds::Participant pp;
  dds::Writer<rosgraph_msgs_msg_dds__Clock_> clock_pub;

  // robot-side endpoints
  dds::Reader<geometry_msgs_msg_dds__Twist_> cmd_vel;
  dds::Writer<sensor_msgs_msg_dds__JointState_> joint_states;
  dds::Writer<nav_msgs_msg_dds__Odometry_> odom;
  dds::Writer<std_msgs_msg_dds__String_> mode_pub;
  dds::Writer<sensor_msgs_msg_dds__BatteryState_> battery_pub;
  dds::Writer<std_msgs_msg_dds__Bool_> homed_pub;
  dds::Writer<std_msgs_msg_dds__Bool_> runstop_pub;
  dds::Writer<sensor_msgs_msg_dds__Image_> color_pub;
  dds::Writer<sensor_msgs_msg_dds__Image_> depth_pub;
  dds::Writer<sensor_msgs_msg_dds__CameraInfo_> color_info_pub;
  dds::Writer<sensor_msgs_msg_dds__CameraInfo_> depth_info_pub;
  dds::Writer<okrobot_sim_msg_dds__InstanceImage_> instances_pub;
  dds::Writer<okrobot_sim_msg_dds__GroundTruth_> truth_pub;
  dds::Writer<control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage_> feedback_pub;
  dds::Writer<action_msgs_msg_dds__GoalStatusArray_> status_pub;
  TriggerServer to_navigation, to_position, to_trajectory, home_srv, stow_srv, stop_srv;
  dds::ServiceServer<std_srvs_srv_dds__SetBool_Request_, std_srvs_srv_dds__SetBool_Response_> runstop_srv;
  dds::ServiceServer<control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_,
                     control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response_>
      send_goal;
  dds::ServiceServer<control_msgs_action_dds__FollowJointTrajectory_GetResult_Request_,
                     control_msgs_action_dds__FollowJointTrajectory_GetResult_Response_>
      get_result;
  dds::ServiceServer<action_msgs_srv_dds__CancelGoal_Request_, action_msgs_srv_dds__CancelGoal_Response_> cancel_goal;

  // ---- simulated state (guarded by mutex; the control thread writes, the camera thread reads) ----
  mutable std::mutex mutex;
  // DDS writes queued while `mutex` is held (samples and replies built from copies of the
  // state), run by the control thread after it unlocks, in order: no subscriber or slow
  // transport ever holds up the state lock. Guarded by `mutex`.
  std::vector<std::function<void()>> outbox;
  Scene scene;
  std::uint64_t scene_version = 1;
  std::uint16_t floor_id = kNoInstance;
  double x = 0, y = 0, yaw = 0;          // base, world frame
  double start_x = 0, start_y = 0, start_yaw = 0;
  double v = 0, w = 0;                   // actual base velocity
  double cmd_v = 0, cmd_w = 0, last_cmd = -1e9;
  double wheel_left = 0, wheel_right = 0;
  std::array<double, kJointCount> q{};   // joint positions
  std::array<double, kJointCount> qd{};  // joint velocities
  std::string mode = "position";
  bool homed = true, runstopped = false;
  double homing_until = -1;
  std::vector<dds::RequestId> home_waiters;
  std::optional<dds::RequestId> stow_waiter;
  double battery_v = 12.6;
  bool blocked = false;                  // base currently held up by an obstacle
  ContactSet contacts_now;               // contacts of the current configuration
  std::uint64_t collider_version = 0;    // scene_version - held_moves when the collider last read the scene
  std::uint64_t held_moves = 0;          // scene_version bumps that only moved the held object
  std::uint16_t collider_held = kNoInstance;
  SimStats stats;
  Camera last_camera;

  // trajectory goals
  std::optional<Goal> active;
  std::deque<Goal> finished;             // last results, for get_result after the fact
  std::map<Uuid, std::vector<dds::RequestId>> result_waiters;
  double last_goal_time = -1e9;
  bool status_dirty = true;

  // grasping
  std::uint16_t held = kNoInstance;
  Eigen::Isometry3d T_grasp_object = Eigen::Isometry3d::Identity();
  double held_aperture = 0;
  std::map<std::uint16_t, bool> approach_collided;
  bool fail_next_grasp = false;
  std::uint32_t grasp_failures = 0;
  bool closing_attempt = false;

  // timing: sim_t is simulated seconds since start(); stamps and rt/clock say clock_origin + sim_t
  Clock::time_point t_start;
  double sim_t = 0;
  double clock_origin = 0;               // wall clock (Unix seconds) at start()
  std::atomic<double> stamp_now{0};      // clock_origin + sim_t of the current tick (for the outbox)
  bool runstop_fired = false;
  double busy_s = 0, loop_s = 0;         // control thread: time spent stepping / in total (wall)
  std::atomic<bool> running{false};
  std::mutex wake_mutex;                 // with `wake`: stop() wakes the camera thread at once
  std::condition_variable wake;
  bool started = false;                  // start() ran once (a stopped sim stays stopped)
  std::thread control_thread, camera_thread;

  Impl(Scene s, const SimStretchOptions& o)
      : options(o),
        model(okrobot::model::StretchModel::load(o.urdf_path.empty() ? okrobot::model::StretchModel::defaultUrdfPath() : o.urdf_path)),
        collider(model),
        pp(o.domain),
        clock_pub(pp, rosgraph_msgs_msg_dds__Clock__desc, names::kClock, dds::QosSpec{true, false, 1}),  // reliable: matches any reader
        cmd_vel(pp, geometry_msgs_msg_dds__Twist__desc, names::kCmdVel, dds::QosSpec{false, false, 1}),
        joint_states(pp, sensor_msgs_msg_dds__JointState__desc, names::kJointStates),
        odom(pp, nav_msgs_msg_dds__Odometry__desc, names::kOdom),
        mode_pub(pp, std_msgs_msg_dds__String__desc, names::kMode),
        battery_pub(pp, sensor_msgs_msg_dds__BatteryState__desc, names::kBattery),
        homed_pub(pp, std_msgs_msg_dds__Bool__desc, names::kIsHomed),
        runstop_pub(pp, std_msgs_msg_dds__Bool__desc, names::kIsRunstopped),
        color_pub(pp, sensor_msgs_msg_dds__Image__desc, names::kColorImage, dds::QosSpec{true, false, 1}),
        depth_pub(pp, sensor_msgs_msg_dds__Image__desc, names::kDepthImage, dds::QosSpec{true, false, 1}),
        color_info_pub(pp, sensor_msgs_msg_dds__CameraInfo__desc, names::kColorInfo, dds::QosSpec{true, false, 1}),
        depth_info_pub(pp, sensor_msgs_msg_dds__CameraInfo__desc, names::kDepthInfo, dds::QosSpec{true, false, 1}),
        instances_pub(pp, okrobot_sim_msg_dds__InstanceImage__desc, names::kSimInstances, dds::QosSpec{true, false, 1}),
        truth_pub(pp, okrobot_sim_msg_dds__GroundTruth__desc, names::kSimGroundTruth, dds::QosSpec{true, false, 1}),
        feedback_pub(pp, control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage__desc, names::kFeedback),
        status_pub(pp, action_msgs_msg_dds__GoalStatusArray__desc, names::kStatus, dds::latchedQos()),
        to_navigation(pp, names::kSwitchToNavigation),
        to_position(pp, names::kSwitchToPosition),
        to_trajectory(pp, names::kSwitchToTrajectory),
        home_srv(pp, names::kHome),
        stow_srv(pp, names::kStow),
        stop_srv(pp, names::kStop),
        runstop_srv(pp, std_srvs_srv_dds__SetBool_Request__desc, std_srvs_srv_dds__SetBool_Response__desc,
                    names::kRunstop),
        send_goal(pp, control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request__desc,
                  control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response__desc, names::kSendGoal),
        get_result(pp, control_msgs_action_dds__FollowJointTrajectory_GetResult_Request__desc,
                   control_msgs_action_dds__FollowJointTrajectory_GetResult_Response__desc, names::kGetResult),
        cancel_goal(pp, action_msgs_srv_dds__CancelGoal_Request__desc, action_msgs_srv_dds__CancelGoal_Response__desc,
                    names::kCancelGoal),
        scene(std::move(s)) {
    for (const auto& obj : scene.objects)
      if (obj.label == "floor") floor_id = obj.id;
    if (!(o.speed >= 1 && o.speed <= 50))
      throw Error(Code::invalid_argument, "speed must be 1..50, got " + std::to_string(o.speed), "speed");
    applySceneFaults(o.faults);
    if (o.has_start) {
      x = o.start_x, y = o.start_y, yaw = o.start_yaw;
      if (!baseFree(x, y))
        throw Error(Code::invalid_argument, "start pose is not free space in the scene", "start");
    } else {
      pickStart();
    }
    start_x = x, start_y = y, start_yaw = yaw;
    homed = o.start_homed;
    fail_next_grasp = o.faults.fail_next_grasp;
    // A stowed-ish start: lift low, arm in, wrist tucked, head looking ahead and down.
    q[kLift] = 0.5;
    q[kArm] = 0.0;
    q[kYaw] = 3.0;
    q[kPitch] = 0.0;
    q[kRoll] = 0.0;
    q[kPan] = 0.0;
    q[kTilt] = -0.6;
    q[kGrip] = 0.0;
    if (options.faults.camera_hz > 0) options.camera_hz = options.faults.camera_hz;
    stamp_now = dds::wallSeconds();
    refreshCollider();
    contacts_now = collider.contacts(worldBase(), collisionJoints(q));
    if (options.camera_width <= 0 || options.camera_height <= 0 || options.camera_hz <= 0)
      throw Error(Code::invalid_argument, "camera size and rate must be positive", "camera");
  }

  /// move_object / block_path: change the scene before the robot appears in it.
  void applySceneFaults(const SimFaults& f) {
    for (const auto& m : f.move_objects) {
      const std::string item = "move_object=" + std::to_string(m.id) + ":" + std::to_string(m.x) + "," + std::to_string(m.y);
      Object* obj = scene.find(m.id);
      if (!obj) throw Error(Code::invalid_argument, "fault " + item + ": no object with id " + std::to_string(m.id), "faults");
      if (obj->kind != ObjectKind::graspable && obj->kind != ObjectKind::receptacle)
        throw Error(Code::invalid_argument,
                    "fault " + item + ": object " + std::to_string(m.id) + " is a " + obj->label +
                        " (only graspable objects and receptacles can be moved)",
                    "faults");
      const auto hit = surfaceBelow(scene, Eigen::Vector3d(m.x, m.y, scene.wall_height - 0.05), m.id);
      if (!hit || !scene.roomAt(Eigen::Vector2d(m.x, m.y)))
        throw Error(Code::invalid_argument, "fault " + item + ": (x, y) is not inside a room", "faults");
      const Eigen::Matrix3d R = obj->T_world_object.linear();
      const double obj_yaw = std::atan2(R(1, 0), R(0, 0));
      obj->T_world_object = yawPose(Eigen::Vector3d(m.x, m.y, hit->z), obj_yaw);
      const Object* support = scene.find(hit->id);
      obj->support_id = support && support->label != "floor" ? hit->id : kNoInstance;
      if (const Room* room = scene.roomAt(Eigen::Vector2d(m.x, m.y))) obj->room = room->name;
    }
    for (const auto& xy : f.block_paths) {
      const std::string item = "block_path=" + std::to_string(xy.x()) + "," + std::to_string(xy.y());
      const Room* room = scene.roomAt(xy);
      if (!room) throw Error(Code::invalid_argument, "fault " + item + ": (x, y) is not inside a room", "faults");
      std::uint16_t id = 1;
      for (const auto& o : scene.objects) id = std::max<std::uint16_t>(id, static_cast<std::uint16_t>(o.id + 1));
      Object box;
      box.id = id;
      box.label = "obstacle";
      box.color_name = "orange";
      box.kind = ObjectKind::furniture;
      box.room = room->name;
      box.T_world_object = yawPose(Eigen::Vector3d(xy.x(), xy.y(), 0), 0);
      Part part;
      part.shape = Shape::box;
      part.center = Eigen::Vector3d(0, 0, 0.4);
      part.size = Eigen::Vector3d(0.4, 0.4, 0.8);
      part.color = Rgb{230, 120, 30};
      box.parts.push_back(part);
      box.surfaces.push_back({Eigen::Vector2d::Zero(), Eigen::Vector2d(0.36, 0.36), 0.8, false});
      scene.objects.push_back(std::move(box));
    }
  }

  /// Joint values for the collider (the gripper's aperture included: the fingers follow it).
  okrobot::model::JointValues collisionJoints(const std::array<double, kJointCount>& qq) const {
    okrobot::model::JointValues v = {{"joint_lift", qq[kLift]},         {"joint_arm", qq[kArm]},
                                     {"joint_wrist_yaw", qq[kYaw]},     {"joint_wrist_pitch", qq[kPitch]},
                                     {"joint_wrist_roll", qq[kRoll]},   {"joint_head_pan", qq[kPan]},
                                     {"joint_head_tilt", qq[kTilt]},    {"gripper_aperture", qq[kGrip]}};
    return v;
  }

  void refreshCollider() {
    if (collider_version == scene_version - held_moves && collider_held == held) return;
    collider.setScene(scene, held);
    collider_version = scene_version - held_moves;
    collider_held = held;
  }

  /// Counts the light contacts of `next` that `contacts_now` did not have, then makes it current.
  void acceptContacts(ContactSet next) {
    for (const auto& [key, c] : next)
      if (c.kind == ContactKind::light && !contacts_now.count(key)) ++stats.collisions;
    contacts_now = std::move(next);
  }

  /// A motion stopped by a hard contact: counted once per stop.
  std::string hardCollision(const Contact& c) {
    const std::string label = collider.objectLabel(c.object);
    countHard(collider.linkNames()[c.link] + " / " + label);
    return label.empty() ? "object " + std::to_string(c.object) : label;
  }

  /// Counts one hard collision ("<what> / <what it met>"), where the robot was.
  void countHard(const std::string& what) {
    ++stats.collisions;
    ++stats.hard_collisions;
    stats.last_hard_collision = what + where();
    if (std::getenv("OKROBOT_SIM_DEBUG"))  // developers: when in the task it happened
      std::fprintf(stderr, "  [sim] hard collision: %s\n", stats.last_hard_collision.c_str());
  }

  /// Where the robot was, for people reading a collision: " at (x, y) yaw a, v m/s w rad/s".
  std::string where() const {
    char text[96];
    std::snprintf(text, sizeof text, " at (%.2f, %.2f) yaw %.2f, v %.2f w %.2f", x, y, yaw, v, w);
    return text;
  }

  double stampNow() const { return stamp_now.load(); }

  /// Label of the object the footprint disc at (bx, by) runs into (only when a stop happens).
  std::string footprintCulprit(double bx, double by) const {
    Scene one;
    one.rooms = scene.rooms;
    FreeSpaceQuery query;
    query.z_min = 0.02;
    query.z_max = 1.5;
    for (const auto& o : scene.objects) {
      if (o.id == held || o.label == "floor" || o.label == "ceiling") continue;
      one.objects.assign(1, o);
      if (!isDiscFree(one, Eigen::Vector2d(bx, by), kFootprintRadius, query)) return o.label;
    }
    return "the edge of the rooms";
  }

  bool baseFree(double bx, double by) const {
    FreeSpaceQuery query;
    query.z_min = 0.02;
    query.z_max = 1.5;  // the mast and head: the robot cannot pass under tables
    query.ignore_id = held;
    return isDiscFree(scene, Eigen::Vector2d(bx, by), kFootprintRadius, query);
  }

  void pickStart() {
    if (scene.rooms.empty()) throw Error(Code::invalid_argument, "scene has no rooms", "scene");
    // Spiral out from the first room's centre to the first free spot.
    const Room& room = scene.rooms.front();
    const Eigen::Vector2d c = 0.5 * (room.min + room.max);
    for (double r = 0; r < 4; r += 0.1) {
      for (int k = 0; k < 16; ++k) {
        const double a = k * M_PI / 8;
        const double px = c.x() + r * std::cos(a), py = c.y() + r * std::sin(a);
        if (baseFree(px, py)) {
          x = px, y = py, yaw = 0;
          return;
        }
        if (r == 0) break;
      }
    }
    throw Error(Code::invalid_argument, "no free start pose in the first room", "start");
  }

  bool linkDropped(double t) const {
    const auto& f = options.faults;
    return f.drop_link_at_s >= 0 && t >= f.drop_link_at_s && t < f.drop_link_at_s + f.drop_link_for_s;
  }

  okrobot::model::JointValues jointValues() const {
    return {{"joint_lift", q[kLift]},       {"joint_arm", q[kArm]},          {"joint_wrist_yaw", q[kYaw]},
            {"joint_wrist_pitch", q[kPitch]}, {"joint_wrist_roll", q[kRoll]}, {"joint_head_pan", q[kPan]},
            {"joint_head_tilt", q[kTilt]}};
  }

  Eigen::Isometry3d worldBase() const { return yawPose(Eigen::Vector3d(x, y, 0), yaw); }

  std::optional<std::pair<double, double>> jointLimits(int j) const {
    if (j == kGrip) return std::make_pair(kGripperMin, kGripperMax);
    return model.limits(kJointNames[j]);
  }

  // ---------------------------------------------------------------- control loop
  void controlLoop() {
    // Wall tick: 10 ms at speed 1, shorter at higher speed (down to 2 ms) so that commands are
    // taken often enough in simulated time; each tick runs as many fixed 10 ms steps as the
    // simulated time owed (speed * wall time elapsed), at most kMaxSteps (then the clock slows
    // down rather than jumping).
    const double speed = options.speed;
    const double wall_tick = std::clamp(kTick / speed, 0.002, kTick);
    // Catch up after up to 50 ms of lateness (a busy machine), beyond that the clock slows.
    const int max_steps = static_cast<int>(std::ceil(speed * 0.05 / kTick)) + 1;
    auto next = Clock::now();
    auto last = next;
    double owed = 0;
    // Publication schedules: [sim period, minimum wall period] and the last times (sim, wall).
    struct Schedule {
      double sim_period, wall_period, last_sim = -1e9, last_wall = -1e9;
      bool due(double t, double wall) const { return t >= last_sim + sim_period && wall >= last_wall + wall_period; }
      void done(double t, double wall) {
        // A fixed schedule (not "this rate at most", which the tick would round down) that
        // restarts after a gap.
        last_sim = t - last_sim > 3 * sim_period ? t : last_sim + sim_period;
        last_wall = wall;
      }
    };
    Schedule state_pub{1.0 / 30, 1.0 / 200}, feedback_pub{0.05, 1.0 / 200}, slow_pub{0.2, 1.0 / 20},
        truth_pub{0.1, 1.0 / 50}, clock_sched{0.0, 1.0 / 200};
    std::vector<std::function<void()>> pending;
    while (running) {
      next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(wall_tick));
      const auto tick_start = Clock::now();
      owed += speed * std::min(0.05, std::chrono::duration<double>(tick_start - last).count());
      last = tick_start;
      const double wall = std::chrono::duration<double>(tick_start - t_start).count();
      {
        std::lock_guard lock(mutex);
        const double t0 = sim_t;
        if (!linkDropped(t0)) pollRequests(t0);
        int steps = 0;
        while (owed >= kTick && steps < max_steps) {
          sim_t += kTick;
          owed -= kTick;
          ++steps;
          const double t = sim_t;
          if (options.faults.runstop_at_s >= 0 && t >= options.faults.runstop_at_s && !runstop_fired) {
            runstop_fired = true;
            engageRunstop();
          }
          step(t, kTick);
        }
        if (steps == max_steps) owed = std::min(owed, kTick);  // behind: slow down, don't burst
        const double t = sim_t;
        stamp_now = clock_origin + t;
        if (!linkDropped(t)) {
          if (clock_sched.due(t, wall)) {
            clock_sched.done(t, wall);
            send([this, stamp = clock_origin + t] {
              rosgraph_msgs_msg_dds__Clock_ c{};
              dds::toRosTime(stamp, c.clock.sec, c.clock.nanosec);
              clock_pub.write(c);
            });
          }
          if (state_pub.due(t, wall)) {
            publishJointStates(t);
            publishOdom(t);
            state_pub.done(t, wall);
          }
          if (active && feedback_pub.due(t, wall)) {
            publishFeedback(t);
            feedback_pub.done(t, wall);
          }
          if (slow_pub.due(t, wall)) {
            publishSlow(t);
            slow_pub.done(t, wall);
          }
          if (truth_pub.due(t, wall)) {
            publishTruth(t);
            truth_pub.done(t, wall);
          }
          if (status_dirty) publishStatus();
        }
        pending.swap(outbox);
      }
      for (auto& write : pending) write();  // outside the lock
      pending.clear();
      const double busy = std::chrono::duration<double>(Clock::now() - tick_start).count();
      std::this_thread::sleep_until(next);
      const auto after = Clock::now();
      {
        std::lock_guard lock(mutex);
        busy_s += busy;
        loop_s += std::chrono::duration<double>(after - tick_start).count();
      }
      if (after > next + std::chrono::milliseconds(100)) next = after;  // fell behind: don't burst
    }
  }

  /// Queue a DDS write (call with `mutex` held; `fn` must own copies of what it sends).
  void send(std::function<void()> fn) { outbox.push_back(std::move(fn)); }

  void engageRunstop() {
    runstopped = true;
    cmd_v = cmd_w = 0;
    if (active) finishGoal(6, -4, "run-stopped");
  }

  void pollRequests(double t) {
    cmd_vel.takeEach([&](const geometry_msgs_msg_dds__Twist_& tw, const dds_sample_info_t&) {
      // stretch_driver honours cmd_vel only in navigation mode.
      if (mode != "navigation" || runstopped || !homed) return;
      if ((cmd_v != 0 || cmd_w != 0) && t - last_cmd <= kCmdVelTimeout)
        stats.max_cmd_vel_gap_s = std::max(stats.max_cmd_vel_gap_s, t - last_cmd);
      cmd_v = std::clamp(tw.linear.x, -kMaxLinear, kMaxLinear);
      cmd_w = std::clamp(tw.angular.z, -kMaxAngular, kMaxAngular);
      last_cmd = t;
    });
    auto switcher = [&](TriggerServer& srv, const char* new_mode) {
      srv.server.poll([&](const auto&, const dds::RequestId& id) {
        if (runstopped) return send([&srv, id] { srv.reply(id, false, "run-stopped"); });
        mode = new_mode;
        cmd_v = cmd_w = 0;
        send([&srv, id, msg = std::string("Now in ") + new_mode + " mode."] { srv.reply(id, true, msg); });
      });
    };
    switcher(to_navigation, "navigation");
    switcher(to_position, "position");
    switcher(to_trajectory, "trajectory");
    home_srv.server.poll([&](const auto&, const dds::RequestId& id) {
      if (runstopped) return send([this, id] { home_srv.reply(id, false, "run-stopped"); });
      if (homing_until < 0) homing_until = t + 2.0;  // homing takes a while on a robot
      home_waiters.push_back(id);
    });
    stow_srv.server.poll([&](const auto&, const dds::RequestId& id) {
      if (runstopped || !homed)
        return send([this, id, msg = std::string(runstopped ? "run-stopped" : "not homed")] {
          stow_srv.reply(id, false, msg);
        });
      Goal g;
      g.internal = true;
      g.joints = {kLift, kArm, kYaw, kPitch, kRoll, kPan, kTilt};
      g.times = {3.0};
      g.points = {{0.2, 0.0, 3.0, 0.0, 0.0, 0.0, -0.6}};
      startGoal(std::move(g), t);
      stow_waiter = id;
    });
    stop_srv.server.poll([&](const auto&, const dds::RequestId& id) {
      cmd_v = cmd_w = 0;
      if (active) finishGoal(5, 0, "stopped");
      send([this, id] { stop_srv.reply(id, true, "Stopped the robot."); });
    });
    runstop_srv.poll([&](const std_srvs_srv_dds__SetBool_Request_& req, const dds::RequestId& id) {
      if (req.data)
        engageRunstop();
      else
        runstopped = false;
      send([this, id, msg = std::string(req.data ? "Run-stop engaged." : "Run-stop released.")] {
        std_srvs_srv_dds__SetBool_Response_ r{};
        r.success = true;
        r.message = dds::cstr(msg);
        runstop_srv.reply(id, r);
      });
    });
    send_goal.poll([&](const control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_& req,
                       const dds::RequestId& id) { onSendGoal(req, id, t); });
    get_result.poll([&](const control_msgs_action_dds__FollowJointTrajectory_GetResult_Request_& req,
                        const dds::RequestId& id) {
      Uuid uuid;
      std::memcpy(uuid.data(), req.goal_id.uuid, 16);
      if (active && active->id == uuid && !active->internal) {
        result_waiters[uuid].push_back(id);
        return;
      }
      for (const auto& g : finished)
        if (g.id == uuid) return replyResult(g, id);
      Goal unknown;
      unknown.status = 0;
      unknown.error_string = "unknown goal";
      replyResult(unknown, id);
    });
    cancel_goal.poll([&](const action_msgs_srv_dds__CancelGoal_Request_& req, const dds::RequestId& id) {
      Uuid uuid;
      std::memcpy(uuid.data(), req.goal_info.goal_id.uuid, 16);
      const bool all = uuid == Uuid{} && req.goal_info.stamp.sec == 0 && req.goal_info.stamp.nanosec == 0;
      std::int8_t return_code = 0;
      std::vector<action_msgs_msg_dds__GoalInfo_> canceling;
      if (active && !active->internal && (all || active->id == uuid)) {
        action_msgs_msg_dds__GoalInfo_ info{};
        std::memcpy(info.goal_id.uuid, active->id.data(), 16);
        canceling.push_back(info);
        finishGoal(5, 0, "canceled");
        return_code = 0;
      } else {
        return_code = all ? 0 : 2;  // ERROR_UNKNOWN_GOAL_ID
      }
      send([this, id, return_code, canceling]() mutable {
        action_msgs_srv_dds__CancelGoal_Response_ r{};
        r.return_code = return_code;
        dds::viewSequence(r.goals_canceling, canceling);
        cancel_goal.reply(id, r);
      });
    });
  }

  void replyResult(const Goal& g, const dds::RequestId& id) {
    send([this, id, status = g.status, code = g.error_code, why = g.error_string] {
      control_msgs_action_dds__FollowJointTrajectory_GetResult_Response_ r{};
      r.status = status;
      r.result.error_code = code;
      r.result.error_string = dds::cstr(why);
      get_result.reply(id, r);
    });
  }

  void onSendGoal(const control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_& req,
                  const dds::RequestId& id, double t) {
    Goal g;
    std::memcpy(g.id.data(), req.goal_id.uuid, 16);
    std::string reason;
    const auto& traj = req.goal.trajectory;
    const auto joint_names = dds::toStrings(traj.joint_names);
    bool has_translate = false, has_rotate = false;
    for (const auto& name : joint_names) {
      const int j = jointIndex(name);
      if (j == -100) reason = "unknown joint " + name;
      has_translate |= j == kTranslate;
      has_rotate |= j == kRotate;
      g.joints.push_back(j);
    }
    if (runstopped) reason = "run-stopped";
    else if (!homed) reason = "not homed";
    else if (joint_names.empty() || traj.points._length == 0) reason = "empty trajectory";
    else if (has_translate && has_rotate) reason = "translate_mobile_base and rotate_mobile_base are mutually exclusive";
    else if ((has_translate || has_rotate) && mode != "position") reason = "base joints need position mode";
    else if (active && !active->internal && t - active->accepted_at < kGoalGap) reason = "goal within 0.2 s of the active goal";
    double last_time = -1;
    for (std::uint32_t i = 0; reason.empty() && i < traj.points._length; ++i) {
      const auto& p = traj.points._buffer[i];
      if (p.positions._length != joint_names.size()) {
        reason = "point " + std::to_string(i) + " has the wrong number of positions";
        break;
      }
      const double tt = dds::fromRosTime(p.time_from_start.sec, p.time_from_start.nanosec);
      if (tt <= last_time) {
        reason = "time_from_start must increase";
        break;
      }
      last_time = tt;
      std::vector<double> pos = dds::toVector<double>(p.positions);
      for (std::size_t k = 0; k < pos.size() && reason.empty(); ++k) {
        const int j = g.joints[k];
        if (j < 0) continue;
        auto lim = jointLimits(j);
        if (lim && (pos[k] < lim->first - 1e-6 || pos[k] > lim->second + 1e-6)) {
          std::ostringstream msg;
          msg << joint_names[k] << " = " << pos[k] << " outside [" << lim->first << ", " << lim->second << "]";
          reason = msg.str();
        }
      }
      g.times.push_back(tt);
      g.points.push_back(std::move(pos));
    }
    const double stamp_s = stampNow();
    auto answer = [this, id, stamp_s](bool accepted) {
      control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response_ r{};
      dds::toRosTime(stamp_s, r.stamp.sec, r.stamp.nanosec);
      r.accepted = accepted;
      send_goal.reply(id, r);
    };
    if (!reason.empty()) {
      ++stats.goals_rejected;
      send([answer] { answer(false); });
      return;
    }
    ++stats.goals_accepted;
    send([answer] { answer(true); });
    if (active) finishGoal(6, -1, "preempted by a new goal");
    startGoal(std::move(g), t);
  }

  void startGoal(Goal g, double t) {
    if (active) finishGoal(6, -1, "preempted");
    g.t0 = t;
    g.accepted_at = t;
    g.status = 2;  // EXECUTING
    for (int j : g.joints) g.start.push_back(j >= 0 ? q[j] : 0.0);
    active = std::move(g);
    last_goal_time = t;
    status_dirty = true;
    if (active->joints.size() && std::find(active->joints.begin(), active->joints.end(), kGrip) != active->joints.end())
      closing_attempt = false;
  }

  void finishGoal(std::int8_t status, std::int32_t code, const std::string& why) {
    if (!active) return;
    Goal g = std::move(*active);
    active.reset();
    g.status = status;
    g.error_code = code;
    g.error_string = why;
    if (g.joints.size() == 1 && (g.joints[0] == kTranslate || g.joints[0] == kRotate)) v = w = 0;
    if (g.internal) {
      if (stow_waiter)
        send([this, id = *stow_waiter, ok = status == 4, msg = status == 4 ? std::string("Stowed.") : why] {
          stow_srv.reply(id, ok, msg);
        });
      stow_waiter.reset();
      return;
    }
    if (auto it = result_waiters.find(g.id); it != result_waiters.end()) {
      for (const auto& id : it->second) replyResult(g, id);
      result_waiters.erase(it);
    }
    finished.push_back(std::move(g));
    while (finished.size() > 32) finished.pop_front();
    status_dirty = true;
  }

  /// Setpoint of goal joint k at goal time tau: linear between points, from the start position.
  double setpoint(const Goal& g, std::size_t k, double tau) const {
    double prev_t = 0, prev_p = g.start[k];
    for (std::size_t i = 0; i < g.times.size(); ++i) {
      if (tau <= g.times[i]) {
        const double span = g.times[i] - prev_t;
        const double a = span > 0 ? (tau - prev_t) / span : 1.0;
        return prev_p + a * (g.points[i][k] - prev_p);
      }
      prev_t = g.times[i];
      prev_p = g.points[i][k];
    }
    return prev_p;
  }

  void step(double t, double dt) {
    // homing
    if (homing_until >= 0 && t >= homing_until) {
      homing_until = -1;
      homed = true;
      for (const auto& id : home_waiters) send([this, id] { home_srv.reply(id, true, "Homed."); });
      home_waiters.clear();
    }
    // base command: cmd_vel (navigation mode, watchdog) or an incremental base goal
    double target_v = 0, target_w = 0;
    if (mode == "navigation" && !runstopped && t - last_cmd <= kCmdVelTimeout) {
      target_v = cmd_v;
      target_w = cmd_w;
    }
    std::array<double, kJointCount> target = q;
    bool goal_done_motion = true;
    if (active) {
      const Goal& g = *active;
      const double tau = t - g.t0;
      for (std::size_t k = 0; k < g.joints.size(); ++k) {
        const int j = g.joints[k];
        if (j >= 0) {
          target[j] = setpoint(g, k, tau);
          const double final_pos = g.points.back()[k];
          const bool stalled_on_object = j == kGrip && held != kNoInstance && final_pos < q[kGrip];
          if (!stalled_on_object && std::abs(q[j] - final_pos) > (j == kLift || j == kArm ? 0.002 : 0.01))
            goal_done_motion = false;
        } else {
          // translate / rotate: incremental, at a moderate speed
          const double total = g.points.back()[k];
          const double remaining = total - active->base_done;
          const double speed = j == kTranslate ? 0.2 : 0.5;
          if (std::abs(remaining) > (j == kTranslate ? 0.002 : 0.005)) {
            goal_done_motion = false;
            const double cmd = std::clamp(remaining / std::max(dt, 0.05), -speed, speed);
            (j == kTranslate ? target_v : target_w) = cmd;
          }
        }
      }
    }
    // accelerate toward the target velocities, integrate, stop at obstacles
    refreshCollider();
    v = approach(v, target_v, kAccLinear * dt);
    w = approach(w, target_w, kAccAngular * dt);
    if (v != 0 || w != 0) {
      const double nyaw = wrapAngle(yaw + w * dt);
      const double mid = yaw + 0.5 * w * dt;
      const double nx = x + v * std::cos(mid) * dt, ny = y + v * std::sin(mid) * dt;
      // The footprint disc up to the head (the base cannot pass under tables), then every link
      // (an extended arm sweeps with the base).
      ContactSet next;
      const Contact* hit = nullptr;
      bool free = baseFree(nx, ny);
      if (free) {
        next = collider.contacts(yawPose(Eigen::Vector3d(nx, ny, 0), nyaw), collisionJoints(q));
        hit = deeperHardContact(next, contacts_now);
        free = hit == nullptr;
      }
      if (free) {
        const double dl = (v - w * kWheelSeparation / 2) * dt, dr = (v + w * kWheelSeparation / 2) * dt;
        wheel_left += dl / kWheelRadius;
        wheel_right += dr / kWheelRadius;
        if (active) {
          for (int j : active->joints) {
            if (j == kTranslate) active->base_done += v * dt;
            if (j == kRotate) active->base_done += w * dt;
          }
        }
        x = nx, y = ny, yaw = nyaw;
        blocked = false;
        acceptContacts(std::move(next));
      } else {
        // A real base stalls against the obstacle: it stops and goes no further into it.
        if (!blocked) {
          if (hit) {
            hardCollision(*hit);
          } else {
            countHard("base footprint / " + footprintCulprit(nx, ny));
          }
          blocked = true;
        }
        v = w = 0;
        if (active && active->joints.size() == 1 && active->joints[0] < 0) finishGoal(6, -4, "base blocked");
      }
    }
    // joints follow their setpoints within their speed limits, unless that pushes a link into
    // furniture, a wall or a receptacle: then they stop and the trajectory is aborted
    std::array<double, kJointCount> nq = q;
    for (int j = 0; j < kJointCount; ++j) {
      if (runstopped) continue;
      double goal = target[j];
      if (j == kGrip && held != kNoInstance) goal = std::max(goal, held_aperture);  // fingers stop on the object
      nq[j] = approach(q[j], goal, kMaxSpeed[j] * dt);
    }
    bool joints_ok = true;
    if (nq != q) {
      ContactSet next = collider.contacts(worldBase(), collisionJoints(nq));
      if (const Contact* hit = deeperHardContact(next, contacts_now)) {
        joints_ok = false;
        const std::string what = hardCollision(*hit);
        if (active) finishGoal(6, -4, "collision with " + what);
      } else {
        acceptContacts(std::move(next));
      }
    }
    for (int j = 0; j < kJointCount; ++j) {
      qd[j] = joints_ok ? (nq[j] - q[j]) / dt : 0.0;
      if (joints_ok) q[j] = nq[j];
    }
    updateGrasp();
    if (active) {
      const double end = active->times.back();
      if (t - active->t0 >= end && goal_done_motion) finishGoal(4, 0, "");
      else if (t - active->t0 > end + 10.0) finishGoal(6, -5, "goal tolerance not reached in time");
    }
    battery_v = std::max(10.5, battery_v - dt * 2e-5);
  }

  Eigen::Isometry3d worldLink(const char* link) const { return worldBase() * model.linkPose(link, jointValues()); }

  void updateGrasp() {
    const Eigen::Isometry3d T_world_grasp = worldLink("link_grasp_center");
    const double width = fingerWidth(q[kGrip]);
    if (held != kNoInstance) {
      Object* obj = scene.find(held);
      if (!obj) {
        held = kNoInstance;
        return;
      }
      if (q[kGrip] > held_aperture + 0.05) {  // opened: release and let it fall
        releaseHeld(*obj);
        return;
      }
      const Eigen::Isometry3d moved = T_world_grasp * T_grasp_object;
      if (!moved.isApprox(obj->T_world_object, 1e-5)) {
        obj->T_world_object = moved;
        ++scene_version;
        ++held_moves;  // the collider ignores the held object: no need to re-read the scene
      }
      return;
    }
    const Eigen::Vector3d c = T_world_grasp.translation();
    const Eigen::Vector3d body = worldLink("link_gripper_s3_body").translation();
    const bool closing = qd[kGrip] < -1e-6;
    if (qd[kGrip] > 1e-6) approach_collided.clear();  // opening again starts a new approach
    for (auto& obj : scene.objects) {
      if (obj.kind != ObjectKind::graspable) continue;
      Aabb box = objectBounds(obj);
      if (!box.empty() && (body.array() >= box.min.array()).all() && (body.array() <= box.max.array()).all())
        approach_collided[obj.id] = true;  // the gripper body pushed into it: not a clean approach
      if (!closing) continue;
      box.min -= Eigen::Vector3d::Constant(0.015);
      box.max += Eigen::Vector3d::Constant(0.015);
      const bool between = (c.array() >= box.min.array()).all() && (c.array() <= box.max.array()).all();
      if (!between) continue;
      const Eigen::Vector3d ext = objectBounds(obj).max - objectBounds(obj).min;
      const double object_width = std::min(ext.x(), ext.y());
      if (width > object_width || object_width > kFingerOpenWidth) continue;  // fingers not yet touching / too big
      closing_attempt = true;
      if (fail_next_grasp || approach_collided[obj.id]) {
        fail_next_grasp = false;
        ++grasp_failures;
        approach_collided[obj.id] = true;  // slipped: no second chance in this close
        continue;
      }
      held = obj.id;
      held_aperture = q[kGrip];
      T_grasp_object = T_world_grasp.inverse() * obj.T_world_object;
      obj.support_id = kNoInstance;
      ++scene_version;
      return;
    }
    if (closing && q[kGrip] <= kGripperMin + 1e-6 && !closing_attempt) {
      closing_attempt = true;  // closed on nothing
      ++grasp_failures;
    }
    if (qd[kGrip] > 0) closing_attempt = false;
  }

  /// Let go: the object falls with its middle straight down (a bottle held level lands round
  /// where its middle hung, not where its base happened to point) and comes to rest upright.
  void releaseHeld(Object& obj) {
    const Eigen::Matrix3d R = obj.T_world_object.linear();
    const double obj_yaw = std::atan2(R(1, 0), R(0, 0));
    const Aabb hanging = objectBounds(obj);
    Object upright = obj;
    upright.T_world_object = yawPose(Eigen::Vector3d::Zero(), obj_yaw);
    const Aabb standing = objectBounds(upright);  // round its own origin
    const Eigen::Vector3d middle = 0.5 * (hanging.min + hanging.max) - 0.5 * (standing.min + standing.max);
    const Eigen::Vector3d p(middle.x(), middle.y(), hanging.min.z());  // onto what is under its lowest point
    const auto hit = surfaceBelow(scene, p + Eigen::Vector3d(0, 0, 0.01), obj.id);
    const double z = hit ? hit->z : 0.0;
    obj.T_world_object = yawPose(Eigen::Vector3d(p.x(), p.y(), z), obj_yaw);
    obj.support_id = hit && hit->id != floor_id ? hit->id : kNoInstance;
    held = kNoInstance;
    ++scene_version;
  }

  // ---------------------------------------------------------------- publishing
  void stamp(std_msgs_msg_dds__Header_& h, double wall, char* frame) {
    dds::toRosTime(wall, h.stamp.sec, h.stamp.nanosec);
    h.frame_id = frame;
  }

  // Stamped with the tick the values are from, not the (later) moment the outbox sends them: a
  // link poses camera frames from joint states by stamp.
  void publishJointStates(double t) {
    static const std::vector<std::string> names_list = {
        "joint_lift",       "joint_arm_l3",    "joint_arm_l2",   "joint_arm_l1",      "joint_arm_l0",
        "wrist_extension",  "joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll", "joint_head_pan",
        "joint_head_tilt",  "gripper_aperture", "joint_gripper_finger_left", "joint_gripper_finger_right",
        "joint_left_wheel", "joint_right_wheel"};
    static const dds::StringArray name_ptrs(names_list);
    const double finger = q[kGrip];
    std::vector<double> pos = {q[kLift], q[kArm] / 4, q[kArm] / 4, q[kArm] / 4, q[kArm] / 4, q[kArm],
                               q[kYaw],  q[kPitch],   q[kRoll],    q[kPan],     q[kTilt],    q[kGrip],
                               finger,   finger,      wheel_left,  wheel_right};
    std::vector<double> vel = {qd[kLift], qd[kArm] / 4, qd[kArm] / 4, qd[kArm] / 4, qd[kArm] / 4, qd[kArm],
                               qd[kYaw],  qd[kPitch],   qd[kRoll],    qd[kPan],     qd[kTilt],    qd[kGrip],
                               qd[kGrip], qd[kGrip],    (v - w * kWheelSeparation / 2) / kWheelRadius,
                               (v + w * kWheelSeparation / 2) / kWheelRadius};
    ++stats.joint_state_msgs;
    send([this, pos = std::move(pos), vel = std::move(vel), at = clock_origin + t]() mutable {
      std::vector<double> eff(pos.size(), 0.0);
      sensor_msgs_msg_dds__JointState_ js{};
      stamp(js.header, at, kEmpty);
      auto& ptrs = const_cast<std::vector<char*>&>(name_ptrs.pointers);
      dds::viewSequence(js.name, ptrs);
      dds::viewSequence(js.position, pos);
      dds::viewSequence(js.velocity, vel);
      dds::viewSequence(js.effort, eff);
      joint_states.write(js);
    });
  }

  void publishOdom(double t) {
    static char odom_frame[] = "odom";
    static char base_frame[] = "base_link";
    // odom = pose relative to the start pose
    const double c = std::cos(start_yaw), s = std::sin(start_yaw);
    const double ox = c * (x - start_x) + s * (y - start_y);
    const double oy = -s * (x - start_x) + c * (y - start_y);
    const double oyaw = wrapAngle(yaw - start_yaw);
    send([this, ox, oy, oyaw, lin = v, ang = w, at = clock_origin + t] {
      nav_msgs_msg_dds__Odometry_ o{};
      stamp(o.header, at, odom_frame);
      o.child_frame_id = base_frame;
      o.pose.pose.position.x = ox;
      o.pose.pose.position.y = oy;
      o.pose.pose.orientation.z = std::sin(oyaw / 2);
      o.pose.pose.orientation.w = std::cos(oyaw / 2);
      o.twist.twist.linear.x = lin;
      o.twist.twist.angular.z = ang;
      odom.write(o);
    });
  }

  void publishSlow(double) {
    std::string current = runstopped ? mode : (homing_until >= 0 ? "homing" : mode);
    send([this, current = std::move(current), is_homed = homed, is_runstopped = runstopped, volts = battery_v] {
      std_msgs_msg_dds__String_ m{};
      m.data = dds::cstr(current);
      mode_pub.write(m);
      std_msgs_msg_dds__Bool_ b{};
      b.data = is_homed;
      homed_pub.write(b);
      b.data = is_runstopped;
      runstop_pub.write(b);
      writeBattery(volts);
    });
  }

  void writeBattery(double volts) {
    sensor_msgs_msg_dds__BatteryState_ bat{};
    stamp(bat.header, stampNow(), kEmpty);
    bat.voltage = static_cast<float>(volts);
    bat.percentage = static_cast<float>(std::clamp((volts - 10.5) / (12.6 - 10.5), 0.0, 1.0));
    bat.temperature = NAN;
    bat.current = NAN;
    bat.charge = NAN;
    bat.capacity = NAN;
    bat.design_capacity = 18.0f;
    bat.present = true;
    bat.location = kEmpty;
    bat.serial_number = kEmpty;
    battery_pub.write(bat);
  }

  void publishFeedback(double t) {
    const Goal& g = *active;
    std::vector<std::string> joint_names;
    std::vector<double> desired, actual, error;
    for (std::size_t k = 0; k < g.joints.size(); ++k) {
      const int j = g.joints[k];
      if (j < 0) {
        joint_names.push_back(j == kTranslate ? "translate_mobile_base" : "rotate_mobile_base");
        desired.push_back(g.points.back()[k]);
        actual.push_back(g.base_done);
      } else {
        joint_names.push_back(kJointNames[j]);
        desired.push_back(setpoint(g, k, t - g.t0));
        actual.push_back(q[j]);
      }
      error.push_back(desired.back() - actual.back());
    }
    if (g.internal) return;
    send([this, uuid = g.id, joint_names = std::move(joint_names), desired = std::move(desired),
          actual = std::move(actual), error = std::move(error)]() mutable {
      dds::StringArray ptrs(joint_names);
      control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage_ fb{};
      std::memcpy(fb.goal_id.uuid, uuid.data(), 16);
      stamp(fb.feedback.header, stampNow(), kEmpty);
      dds::viewSequence(fb.feedback.joint_names, ptrs.pointers);
      dds::viewSequence(fb.feedback.desired.positions, desired);
      dds::viewSequence(fb.feedback.actual.positions, actual);
      dds::viewSequence(fb.feedback.error.positions, error);
      feedback_pub.write(fb);
    });
  }

  void publishStatus() {
    std::vector<action_msgs_msg_dds__GoalStatus_> list;
    auto add = [&](const Goal& g) {
      action_msgs_msg_dds__GoalStatus_ s{};
      std::memcpy(s.goal_info.goal_id.uuid, g.id.data(), 16);
      s.status = g.status;
      list.push_back(s);
    };
    for (const auto& g : finished) add(g);
    if (active && !active->internal) add(*active);
    status_dirty = false;
    send([this, list = std::move(list)]() mutable {
      action_msgs_msg_dds__GoalStatusArray_ arr{};
      dds::viewSequence(arr.status_list, list);
      status_pub.write(arr);
    });
  }

  void publishTruth(double) {
    std::vector<okrobot_sim_msg_dds__ObjectState_> objs;
    std::vector<std::string> labels;  // owned by the write below; objs point into it there
    for (const auto& o : scene.objects) {
      if (o.kind != ObjectKind::graspable && o.kind != ObjectKind::receptacle) continue;
      okrobot_sim_msg_dds__ObjectState_ s{};
      s.id = o.id;
      const Eigen::Vector3d p = o.T_world_object.translation();
      const Eigen::Quaterniond qq(o.T_world_object.linear());
      s.pose.position = {p.x(), p.y(), p.z()};
      s.pose.orientation = {qq.x(), qq.y(), qq.z(), qq.w()};
      objs.push_back(s);
      labels.push_back(o.label);
    }
    send([this, bx = x, by = y, byaw = yaw, objs = std::move(objs), labels = std::move(labels),
          held_id = held == kNoInstance ? -1 : static_cast<int>(held), collisions = stats.collisions,
          hard = stats.hard_collisions, failures = grasp_failures, now_s = sim_t]() mutable {
      okrobot_sim_msg_dds__GroundTruth_ gt{};
      stamp(gt.header, stampNow(), const_cast<char*>("world"));
      gt.base_pose.position.x = bx;
      gt.base_pose.position.y = by;
      gt.base_pose.orientation.z = std::sin(byaw / 2);
      gt.base_pose.orientation.w = std::cos(byaw / 2);
      for (std::size_t k = 0; k < objs.size(); ++k) objs[k].label = dds::cstr(labels[k]);
      dds::viewSequence(gt.objects, objs);
      gt.held_object = held_id;
      gt.collisions = collisions;
      gt.grasp_failures = failures;
      gt.hard_collisions = hard;
      gt.sim_time = now_s;
      truth_pub.write(gt);
    });
  }

  // ---------------------------------------------------------------- camera
  void cameraLoop() {
    SceneMesh mesh;
    std::uint64_t mesh_version = 0;
    std::vector<std::pair<std::uint16_t, std::string>> labels;
    std::optional<Scene> changed_scene;
    auto next = Clock::now();
    double render_ms_sum = 0;
    std::uint64_t renders = 0;
    while (running) {
      next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options.camera_hz));
      Camera cam;
      cam.width = options.camera_width;
      cam.height = options.camera_height;
      cam.fx = options.fx * options.camera_width / 640.0;
      cam.fy = options.fy * options.camera_height / 480.0;
      cam.cx = (options.camera_width - 1) / 2.0;
      cam.cy = (options.camera_height - 1) / 2.0;
      cam.near_m = 0.1;
      cam.far_m = 20.0;
      bool dropped;
      double stamp_s;
      {
        std::lock_guard lock(mutex);
        dropped = linkDropped(sim_t);
        stamp_s = clock_origin + sim_t;  // the frame is taken now, at this camera pose
        cam.T_world_camera = worldLink(names::kHeadCameraFrame);
        if (mesh_version != scene_version) {
          changed_scene = scene;  // copy under the lock; the mesh is built after unlocking
          mesh_version = scene_version;
        }
        last_camera = cam;
      }
      if (changed_scene) {
        labels.clear();
        for (const auto& o : changed_scene->objects) labels.emplace_back(o.id, o.label);
        mesh = buildSceneMesh(*changed_scene);
        changed_scene.reset();
      }
      if (!dropped) {
        const double wall = stamp_s;
        const auto t0 = Clock::now();
        RenderRequest req;
        const RenderResult img = render(mesh, cam, req);
        render_ms_sum += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        ++renders;
        publishCamera(img, cam, wall, labels);
        std::lock_guard lock(mutex);
        ++stats.camera_frames;
        stats.mean_render_ms = render_ms_sum / static_cast<double>(renders);
      }
      {
        // Wait for the next frame, or for stop() (so that stopping does not wait a camera period).
        std::unique_lock lock(wake_mutex);
        wake.wait_until(lock, next, [this] { return !running; });
      }
      if (Clock::now() > next + std::chrono::seconds(1)) next = Clock::now();  // fell behind: don't burst
    }
  }

  void publishCamera(const RenderResult& img, const Camera& cam, double wall,
                     const std::vector<std::pair<std::uint16_t, std::string>>& labels) {
    static char frame[] = "camera_color_optical_frame";
    static char rgb8[] = "rgb8";
    static char mono16[] = "16UC1";
    static char plumb[] = "plumb_bob";
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    std::vector<std::uint8_t> rgb = img.rgb;
    std::vector<std::uint8_t> depth(n * 2), ids(n * 2);
    for (std::size_t i = 0; i < n; ++i) {
      const float d = img.depth_m.empty() ? 0.f : img.depth_m[i];
      const std::uint16_t mm = d > 0 ? static_cast<std::uint16_t>(std::min(65535.0, std::round(d * 1000.0))) : 0;
      std::memcpy(&depth[i * 2], &mm, 2);
      const std::uint16_t id = img.instance_id.empty() ? 0 : img.instance_id[i];
      std::memcpy(&ids[i * 2], &id, 2);
    }
    auto fill = [&](sensor_msgs_msg_dds__Image_& m, char* enc, std::uint32_t bpp, std::vector<std::uint8_t>& data) {
      stamp(m.header, wall, frame);
      m.height = static_cast<std::uint32_t>(img.height);
      m.width = static_cast<std::uint32_t>(img.width);
      m.encoding = enc;
      m.is_bigendian = 0;
      m.step = m.width * bpp;
      dds::viewSequence(m.data, data);
    };
    sensor_msgs_msg_dds__CameraInfo_ info{};
    stamp(info.header, wall, frame);
    info.height = static_cast<std::uint32_t>(img.height);
    info.width = static_cast<std::uint32_t>(img.width);
    info.distortion_model = plumb;
    std::vector<double> dist(5, 0.0);
    dds::viewSequence(info.d, dist);
    const double K[9] = {cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1};
    std::memcpy(info.k, K, sizeof K);
    const double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    std::memcpy(info.r, R, sizeof R);
    const double P[12] = {cam.fx, 0, cam.cx, 0, 0, cam.fy, cam.cy, 0, 0, 0, 1, 0};
    std::memcpy(info.p, P, sizeof P);
    color_info_pub.write(info);
    depth_info_pub.write(info);

    okrobot_sim_msg_dds__InstanceImage_ inst{};
    fill(inst.image, mono16, 2, ids);
    std::vector<okrobot_sim_msg_dds__InstanceLabel_> lab;
    for (const auto& [id, label] : labels) lab.push_back({id, dds::cstr(label)});
    dds::viewSequence(inst.labels, lab);
    instances_pub.write(inst);
    sensor_msgs_msg_dds__Image_ d{};
    fill(d, mono16, 2, depth);
    depth_pub.write(d);
    sensor_msgs_msg_dds__Image_ c{};
    fill(c, rgb8, 3, rgb);
    color_pub.write(c);
  }
};

SimStretch::SimStretch(Scene scene, const SimStretchOptions& options)
    : impl_(std::make_unique<Impl>(std::move(scene), options)) {}

SimStretch::~SimStretch() { stop(); }

void SimStretch::start() {
  if (impl_->started || impl_->running.exchange(true)) return;
  impl_->started = true;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->t_start = Clock::now();
    impl_->clock_origin = dds::wallSeconds();
    impl_->stamp_now = impl_->clock_origin;
  }
  impl_->control_thread = std::thread([this] { impl_->controlLoop(); });
  impl_->camera_thread = std::thread([this] { impl_->cameraLoop(); });
}

void SimStretch::stop() {
  if (!impl_->running.exchange(false)) return;
  {
    std::lock_guard lock(impl_->wake_mutex);
  }
  impl_->wake.notify_all();
  if (impl_->control_thread.joinable()) impl_->control_thread.join();
  if (impl_->camera_thread.joinable()) impl_->camera_thread.join();
}

Eigen::Vector3d SimStretch::basePoseWorld() const {
  std::lock_guard lock(impl_->mutex);
  return {impl_->x, impl_->y, impl_->yaw};
}

Scene SimStretch::sceneNow() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->scene;
}

Camera SimStretch::lastCamera() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->last_camera;
}

SimStats SimStretch::stats() const {
  std::lock_guard lock(impl_->mutex);
  SimStats s = impl_->stats;
  s.grasp_failures = impl_->grasp_failures;
  s.held_object = impl_->held == kNoInstance ? -1 : impl_->held;
  s.sim_time_s = impl_->sim_t;
  s.control_load = impl_->loop_s > 0 ? impl_->busy_s / impl_->loop_s : 0.0;
  return s;
}

double SimStretch::clockNow() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->running || impl_->sim_t > 0 ? impl_->clock_origin + impl_->sim_t : dds::wallSeconds();
}

}  // namespace okrobot::sim
