#pragma once
/// The simulated Stretch: a DDS participant that serves stretch_driver's ROS 2 interface (the
/// names and types of engine/robot/stretch_names.h) over a synthetic scene, so a RobotLink cannot
/// tell it from a robot. Kinematic, not dynamic: the base follows cmd_vel through velocity and
/// acceleration limits (differential drive), joints follow FollowJointTrajectory goals at
/// realistic speeds, the head camera is rendered from the scene, a grasp attaches an object that
/// lies between the fingers, and the ground truth goes out on its own topic.
///
/// Frames: the scene's world frame (z up, floor z = 0); odom = the start pose (x forward).
/// Thread-safety: construct, then start()/stop() from one thread; accessors are thread-safe.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "engine/sim/renderer.h"
#include "engine/sim/scene.h"

namespace okrobot::sim {

/// Faults injected for tests (times in seconds after start()).
struct SimFaults {
  double drop_link_at_s = -1;    ///< from then on publish nothing and answer nothing ...
  double drop_link_for_s = 0;    ///< ... for this long (the link sees the robot vanish)
  bool fail_next_grasp = false;  ///< the next close attaches nothing, whatever lies between the fingers
  double runstop_at_s = -1;      ///< engage the run-stop then
  double camera_hz = 0;          ///< >0: camera rate override (a "slow camera", e.g. 1)
};

/// Parses "--faults" text: comma-separated `drop_link=T:D`, `fail_next_grasp`, `runstop_at=T`,
/// `slow_camera[=HZ]` (default 1 Hz). Throws Error(Code::invalid_argument) naming the bad item.
SimFaults parseFaults(const std::string& text);

struct SimStretchOptions {
  int domain = 0;                 ///< DDS domain id
  bool has_start = false;         ///< use `start_*` instead of a free spot near the first room's centre
  double start_x = 0, start_y = 0, start_yaw = 0;  ///< world frame
  int camera_width = 640;
  int camera_height = 480;
  double camera_hz = 10;          ///< head-camera colour + depth + info + instances rate
  double fx = 605, fy = 605;      ///< D435i-like colour intrinsics at 640x480 (cx, cy at the centre)
  bool start_homed = true;        ///< false: motion is refused until home_the_robot
  std::string urdf_path;          ///< empty: StretchModel::defaultUrdfPath()
  SimFaults faults;
};

/// Counters for tests and the CLI's exit summary.
struct SimStats {
  std::uint64_t joint_state_msgs = 0;
  std::uint64_t camera_frames = 0;
  std::uint32_t collisions = 0;
  std::uint32_t goals_accepted = 0;
  std::uint32_t goals_rejected = 0;
  std::uint32_t grasp_failures = 0;   ///< closes that attached nothing
  int held_object = -1;               ///< instance id in the gripper, -1 when none
  double mean_render_ms = 0;
};

class SimStretch {
 public:
  /// Joins the DDS domain and prepares the robot in `scene`. Throws Error(Code::invalid_argument)
  /// when the start pose is not free, Error(Code::unavailable) when DDS cannot start.
  SimStretch(Scene scene, const SimStretchOptions& options);
  ~SimStretch();
  SimStretch(const SimStretch&) = delete;
  SimStretch& operator=(const SimStretch&) = delete;

  /// Starts the control (100 Hz) and camera threads. Idempotent.
  void start();
  /// Stops both threads (the base stops). Idempotent; also done by the destructor.
  void stop();

  /// Current base pose in the world frame: x, y, yaw.
  Eigen::Vector3d basePoseWorld() const;
  /// A copy of the scene as it is now (held objects moved, dropped ones fallen).
  Scene sceneNow() const;
  /// The camera as the last published frame saw it (OpenCV axes, world frame).
  Camera lastCamera() const;
  SimStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace okrobot::sim
