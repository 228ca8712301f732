#pragma once
/// The simulated Stretch: a DDS participant that serves stretch_driver's ROS 2 interface (the
/// names and types of engine/robot/stretch_names.h) over a synthetic scene, so a RobotLink cannot
/// tell it from a robot. Kinematic, not dynamic: the base follows cmd_vel through velocity and
/// acceleration limits (differential drive), joints follow FollowJointTrajectory goals at
/// realistic speeds, the robot's collision shapes stop at furniture and walls (sim_collision.h:
/// the base stalls, a trajectory is aborted "collision with <label>"), the head camera is
/// rendered from the scene, a grasp attaches an object that lies between the fingers, and the
/// ground truth goes out on its own topic. Its clock (rt/clock) may run up to 50x real time
/// (SimStretchOptions::speed); everything robot-side follows it. docs/sim.md has the details.
///
/// Frames: the scene's world frame (z up, floor z = 0); odom = the start pose (x forward).
/// Thread-safety: construct, then start()/stop() from one thread; accessors are thread-safe.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/sim/renderer.h"
#include "engine/sim/scene.h"

namespace okrobot::sim {

/// "move_object=ID:X,Y": at start, object ID stands at world (x, y) on whatever surface lies
/// there (or the floor); the scan and its map no longer show where it is.
struct MoveObjectFault {
  std::uint16_t id = 0;
  double x = 0, y = 0;  ///< world frame, metres
};

/// Faults injected for tests. Times are seconds of the simulator's clock after start() (which
/// runs SimStretchOptions::speed times faster than the wall clock).
struct SimFaults {
  double drop_link_at_s = -1;    ///< from then on publish nothing and answer nothing ...
  double drop_link_for_s = 0;    ///< ... for this long (the link sees the robot vanish)
  bool fail_next_grasp = false;  ///< the next close attaches nothing, whatever lies between the fingers
  double runstop_at_s = -1;      ///< engage the run-stop then
  double camera_hz = 0;          ///< >0: camera rate override (a "slow camera", e.g. 1)
  std::vector<MoveObjectFault> move_objects;  ///< applied when the SimStretch is constructed
  /// "block_path=X,Y": a 0.4 x 0.4 x 0.8 m box ("obstacle") stands at world (x, y) from the start:
  /// seen by the head camera, in the base's way, not in the scan. Applied at construction.
  std::vector<Eigen::Vector2d> block_paths;
};

/// Parses "--faults" text: comma-separated `drop_link=T:D`, `fail_next_grasp`, `runstop_at=T`,
/// `slow_camera[=HZ]` (default 1 Hz), `move_object=ID:X,Y`, `block_path=X,Y` (each of the last
/// two may repeat). Throws Error(Code::invalid_argument) naming the bad item. Object ids and
/// positions are checked against the scene when the SimStretch is built.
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
  /// The simulator's clock runs this many times faster than the wall clock (1..50). Everything
  /// on the robot side follows it (motion, the 0.5 s cmd_vel watchdog, trajectory times, homing,
  /// fault times) and it goes out on rt/clock; the head camera renders at camera_hz of *wall*
  /// time at most (so at high speed fewer frames per simulated second).
  double speed = 1;
  SimFaults faults;
};

/// Counters for tests and the CLI's exit summary.
struct SimStats {
  std::uint64_t joint_state_msgs = 0;
  std::uint64_t camera_frames = 0;
  /// Contacts of the robot's collision shapes with the scene (each new touching pair counts
  /// once): light ones (an arm link brushing a graspable object) and hard ones. The gripper
  /// touching a graspable object (a grasp) is none.
  std::uint32_t collisions = 0;
  /// Contacts with furniture, walls or receptacles that stopped a motion: the base stalled, or a
  /// trajectory was aborted ("collision with <label>"). Also counted in `collisions`.
  std::uint32_t hard_collisions = 0;
  std::string last_hard_collision;   ///< "<robot link> / <object label>" of the last hard one
  std::uint32_t goals_accepted = 0;
  std::uint32_t goals_rejected = 0;
  std::uint32_t grasp_failures = 0;   ///< closes that attached nothing
  int held_object = -1;               ///< instance id in the gripper, -1 when none
  double mean_render_ms = 0;
  double sim_time_s = 0;              ///< simulated seconds since start()
  double control_load = 0;            ///< busy fraction of the control thread (0..1, wall time)
  /// The longest the base drove on one cmd_vel (simulated seconds between two commands while the
  /// last one moved it): a controller that falls behind the clock shows here first.
  double max_cmd_vel_gap_s = 0;
};

class SimStretch {
 public:
  /// Joins the DDS domain and prepares the robot in `scene`. Throws Error(Code::invalid_argument)
  /// when the start pose is not free, Error(Code::unavailable) when DDS cannot start.
  SimStretch(Scene scene, const SimStretchOptions& options);
  ~SimStretch();
  SimStretch(const SimStretch&) = delete;
  SimStretch& operator=(const SimStretch&) = delete;

  /// Starts the control thread (a fixed 10 ms simulation step, speed steps per 10 ms of wall
  /// time) and the camera thread. Idempotent; a stopped SimStretch cannot be restarted.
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
  /// The simulator's clock as published on rt/clock: the wall clock (Unix seconds) at start()
  /// plus the simulated time since. Before start(): the wall clock now.
  double clockNow() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace okrobot::sim
