#pragma once
/// The robot as the rest of okrobot sees it: a state stream and a few blocking commands.
/// Implementations: "none" (no robot: state says connected=false, commands fail with
/// Code::unavailable) and "dds" (stretch_driver's ROS 2 interface over Cyclone DDS, see
/// dds_link.cpp; `okrobot sim` serves the same interface). No DDS type appears here.
///
/// Frames: `odom` is the robot's odometry frame (x forward at start, y left, z up, metres,
/// radians, yaw counter-clockwise from +x); `base_link` is the robot base (x forward, y left);
/// camera frames follow ROS optical conventions (x right, y down, z forward).

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/core/pose2d.h"
#include "engine/core/rgbd_image.h"
#include "engine/core/registry.h"
#include "engine/core/thread_pool.h"

namespace okrobot::robot {

/// A planar pose (engine/core/pose2d.h); robot poses are in the odom frame unless named otherwise.
using okrobot::Pose2D;

/// One joint as reported by the robot (joint_states): metres for prismatic joints, radians for
/// revolute ones; velocity per second; effort in the driver's units (unitless for Stretch).
struct JointSample {
  std::string name;
  double position = 0;
  double velocity = 0;
  double effort = 0;
};

/// Snapshot of everything the robot reports. A plain value; copy it freely.
struct RobotState {
  bool connected = false;         ///< joint_states arrived within link_timeout_s
  std::string mode = "unknown";   ///< stretch_driver mode: position|navigation|trajectory|homing|stowing|runstopped|unknown
  bool runstopped = false;        ///< the run-stop is engaged (motion refused)
  bool homed = false;             ///< the joints are calibrated (motion refused otherwise)
  double battery_voltage = 0;     ///< volts; 0 when never reported
  double battery_percentage = -1; ///< 0..1, -1 when unknown
  Pose2D odom_pose;               ///< base_link in the odom frame
  double linear_velocity = 0;     ///< forward base speed, m/s (odom twist)
  double angular_velocity = 0;    ///< base turn rate, rad/s (odom twist)
  std::vector<JointSample> joints;///< last joint_states, in the robot's order
  double stamp_s = 0;             ///< robot time of the last joint_states, seconds
  std::uint64_t updates = 0;      ///< number of joint_states received since the link started

  /// Position of a joint by name; nullopt when the robot did not report it.
  std::optional<double> joint(const std::string& name) const;
};

/// A joint trajectory in stretch_driver's joint names: joint_lift, joint_arm (telescoping
/// extension, metres; alias wrist_extension), joint_wrist_yaw|pitch|roll, joint_head_pan|tilt,
/// gripper_aperture, and in position mode translate_mobile_base / rotate_mobile_base
/// (incremental, mutually exclusive).
struct TrajectoryPoint {
  std::vector<double> positions;  ///< one per joint name
  double time_from_start_s = 0;   ///< when this point must be reached, from goal start
};

struct JointTrajectory {
  std::vector<std::string> joint_names;
  std::vector<TrajectoryPoint> points;

  /// A single-point trajectory reaching `targets` (name, position) after `duration_s`.
  static JointTrajectory to(const std::vector<std::pair<std::string, double>>& targets,
                            double duration_s);
};

/// ROS 2 action goal states (action_msgs/GoalStatus) as reported in a result.
enum class GoalStatus { unknown = 0, accepted = 1, executing = 2, canceling = 3, succeeded = 4,
                        canceled = 5, aborted = 6, rejected = 100 /* not accepted by the server */ };

/// Stable lower-case name of a goal status ("succeeded", "rejected", ...).
const char* goalStatusName(GoalStatus status);

/// Outcome of a trajectory (expected outcomes are values, not exceptions).
struct TrajectoryResult {
  GoalStatus status = GoalStatus::unknown;
  int error_code = 0;            ///< control_msgs FollowJointTrajectory result code (0 = SUCCESSFUL)
  std::string error_string;      ///< the server's reason, if any
  int feedback_count = 0;        ///< feedback messages received while it ran
  bool succeeded() const { return status == GoalStatus::succeeded; }
};

/// One feedback message of a running trajectory: desired and actual positions per joint.
struct TrajectoryFeedback {
  std::vector<std::string> joint_names;
  std::vector<double> desired;
  std::vector<double> actual;
};

/// One head-camera RGB-D frame. Depth is aligned to colour (same size and intrinsics).
struct CameraFrame {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;       ///< width*height*3, row-major, RGB order
  std::vector<std::uint16_t> depth_mm; ///< width*height, millimetres, 0 = no reading
  std::vector<std::uint16_t> instance_ids; ///< width*height instance ids (simulator only; empty otherwise), 0 = background
  std::vector<std::pair<std::uint16_t, std::string>> instance_labels; ///< id -> label (simulator only)
  double fx = 0, fy = 0, cx = 0, cy = 0; ///< pinhole intrinsics in pixels
  double stamp_s = 0;                  ///< robot time of the colour image
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity(); ///< camera optical frame -> base_link (URDF FK at the head joints then)
  Pose2D odom_pose;                    ///< base pose in odom when the frame was taken
};

/// The frame as the engine-wide camera-frame type: depth converted to metres (0 stays "no
/// reading"), intrinsics at the (aligned) depth resolution, T_world_camera = camera -> odom
/// (odom_pose composed with T_base_camera), ids kept when the simulator sent them.
RgbdImage toRgbdImage(const CameraFrame& frame);

/// Options for driveTo: turn-drive-turn control on odometry in navigation mode (the controller
/// is planning::BaseController; its gains are planning::BaseControllerGains).
struct DriveOptions {
  double max_linear_mps = 0.3;
  double max_angular_radps = 0.6;
  double position_tolerance_m = 0.005;
  double yaw_tolerance_rad = 0.005;
  /// followPath: an intermediate waypoint counts as passed within this (metres; at least
  /// position_tolerance_m). A path whose turns were checked at its corners wants it small.
  double waypoint_tolerance_m = 0.05;
  double timeout_s = 60;            ///< the whole motion; Error(Code::timeout) after it
  bool final_yaw = true;            ///< also turn to goal.yaw at the end
};

/// Result of a base motion: reached, or why not (collision/stall shows as not reached).
struct DriveResult {
  bool reached = false;
  std::string reason;                ///< empty when reached
  Pose2D final_pose;                 ///< odom pose at the end
};

/// Progress of followPath, reported at the control rate.
struct FollowProgress {
  std::size_t waypoint = 0;   ///< index of the waypoint being driven to
  double remaining_m = 0;     ///< along the rest of the path
  Pose2D pose;                ///< odom pose now
};

/// How to reach the robot. `link` is chosen by name; unknown names fail in makeRobotLink.
struct RobotLinkOptions {
  std::string link = "none";     ///< none|dds
  int domain = 0;                ///< DDS domain id (ROS_DOMAIN_ID), 0..232
  double link_timeout_s = 1.0;   ///< no joint_states for this long -> connected=false
  double call_timeout_s = 5.0;   ///< default timeout of service calls and goal acceptance
  std::string urdf_path;         ///< the Stretch model for camera poses; empty = config/stretch.urdf in the source tree
};

/// The robot link interface. All methods are thread-safe. Blocking commands throw
/// Error(Code::unavailable) when not connected at the start, Error(Code::robot_link_lost) when
/// the link drops while they run, Error(Code::timeout) when the robot does not answer in time,
/// Error(Code::canceled) when `stop` is requested.
class RobotLink {
 public:
  virtual ~RobotLink() = default;

  /// The latest state (a copy).
  virtual RobotState state() const = 0;

  /// Calls `callback` on the link's own thread after every state change (up to ~30 Hz, and once
  /// on every connected/disconnected transition). The callback must be cheap and must not call
  /// back into the link's blocking commands. Returns an id for unsubscribe.
  virtual int subscribe(std::function<void(const RobotState&)> callback) = 0;
  /// Removes a subscription; after it returns the callback is not running and won't run again.
  virtual void unsubscribe(int id) = 0;

  /// Switches stretch_driver's mode: "navigation", "position" or "trajectory".
  virtual void setMode(const std::string& mode) = 0;
  /// Stops everything: zero velocity, cancels the active trajectory, calls stop_the_robot.
  virtual void stop() = 0;
  /// Homes the joints (blocking until the driver answers; homing itself takes ~30 s on a robot).
  virtual void home() = 0;
  /// Stows the arm (stow_the_robot).
  virtual void stow() = 0;
  /// Engages (true) or releases (false) the run-stop.
  virtual void setRunstop(bool engaged) = 0;

  /// Sets the base velocity (navigation mode). The link re-sends it at 20 Hz until the next
  /// call; (0, 0) stops and sends zero once more. Non-blocking.
  virtual void setBaseVelocity(double linear_mps, double angular_radps) = 0;
  /// Drives the base to `goal` (odom frame) with cmd_vel in navigation mode; blocking.
  virtual DriveResult driveTo(const Pose2D& goal, const DriveOptions& options,
                              const StopToken& stop) = 0;

  /// Follows `waypoints_odom` (odom frame, each with a heading; the last pose's yaw is reached
  /// when options.final_yaw) with planning::PathFollower in navigation mode; blocking, like
  /// driveTo. `on_progress` may be empty. The base default drives to each waypoint in turn with
  /// driveTo; links with their own control loop override it.
  virtual DriveResult followPath(const std::vector<Pose2D>& waypoints_odom, const DriveOptions& options,
                                 const StopToken& stop,
                                 const std::function<void(const FollowProgress&)>& on_progress);

  /// The robot's clock in seconds: the simulator's `rt/clock` when it publishes one (it may run
  /// faster than real time), else a steady clock. Timeouts and progress rates of robot work use it.
  virtual double clockNow() const;
  /// Waits `seconds` of the robot's clock; throws Error(Code::canceled) when `stop` is asked.
  virtual void sleepFor(double seconds, const StopToken& stop) const;

  /// Runs a trajectory through FollowJointTrajectory and waits for its result (goal time plus
  /// `extra_timeout_s`). `on_feedback` is called on the link thread for each feedback message.
  /// Limit violations, a busy robot (a goal within 0.2 s of the active one), run-stop or not homed
  /// come back as GoalStatus::rejected. One trajectory at a time: a concurrent call preempts the
  /// running goal on the robot (which then reports aborted).
  virtual TrajectoryResult runTrajectory(const JointTrajectory& trajectory,
                                         const std::function<void(const TrajectoryFeedback&)>& on_feedback,
                                         const StopToken& stop, double extra_timeout_s = 10) = 0;

  /// The next head-camera frame received after the call (colour, aligned depth, camera_info).
  virtual CameraFrame cameraFrame(double timeout_s) = 0;
};

/// The robot links by name (config key robot.link): "none" and "dds", each with the config keys
/// it reads. Built once; read-only and thread-safe afterwards.
using LinkRegistry = Registry<RobotLink, const RobotLinkOptions&>;
const LinkRegistry& linkRegistry();

/// Builds the link named by `options.link` from linkRegistry(); throws Error(Code::invalid_config)
/// listing the registered links for anything else.
std::unique_ptr<RobotLink> makeRobotLink(const RobotLinkOptions& options);

}  // namespace okrobot::robot
