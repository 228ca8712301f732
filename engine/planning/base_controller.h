#pragma once
/// Base motion control for a differential-drive base (Stretch): turn towards the goal, drive
/// to it, then turn to the goal's yaw. A pure controller: pose in, velocity command out, no
/// transport, no clock, no robot. The robot link (or a path follower) calls step() at its
/// control rate (about 50 Hz) and sends the command as cmd_vel.

#include <string>

#include "engine/core/pose2d.h"

namespace okrobot::planning {

/// Controller gains, named for what they do. The defaults are the values tuned on the
/// simulated Stretch (drive 1 m + turn 90 deg ends within 5 mm / 0.3 deg of odometry).
struct BaseControllerGains {
  /// Heading P gain while driving (rad/s per rad of heading error): steers onto the goal bearing.
  double heading_kp = 2.0;
  /// Drive forward only while the heading error is below this (rad); above it, turn in place.
  double drive_heading_window_rad = 0.15;
  /// Linear speed as a fraction of the remaining distance (1/s): slows down on approach.
  double distance_kp = 0.8;
  /// Comfortable deceleration (m/s^2): speed is capped at sqrt(2 * a * distance) so the base can
  /// stop at the goal.
  double decel_mps2 = 0.3;
  /// Inside this distance (m) the base creeps straight along its heading (forward or back) with
  /// no turning, so it never spins around a goal it is almost on...
  double fine_radius_m = 0.08;
  /// ...provided the goal lies on its heading line: a sideways error above this fraction of the
  /// position tolerance cannot be driven out straight, so the base steers towards the goal first.
  /// 0.7 keeps the final error (sideways and along, each <= 0.7 tol) within the tolerance.
  double fine_lateral_fraction = 0.7;
  /// P gain of the fine approach (1/s) and its speed limits (m/s): above the driver's deadband,
  /// slow enough to stop within the tolerance.
  double fine_kp = 1.2;
  double fine_max_mps = 0.05;
  double fine_min_mps = 0.01;
  /// The fine approach ends when the along-heading error is below this fraction of the position
  /// tolerance (the sideways error cannot be removed without turning).
  double fine_done_fraction = 0.7;
  /// Final-turn P gain (rad/s per rad) and the smallest turn rate (rad/s) that still moves the base.
  double yaw_kp = 1.5;
  double yaw_min_radps = 0.04;
};

/// What the motion must achieve and how fast it may go.
struct BaseControllerOptions {
  double max_linear_mps = 0.3;
  double max_angular_radps = 0.6;
  double position_tolerance_m = 0.005;
  double yaw_tolerance_rad = 0.005;
  bool final_yaw = true;  ///< also turn to goal.yaw at the end
  BaseControllerGains gains;
};

/// The controller's stage of the motion.
enum class BasePhase { position, final_yaw, done };

/// One control step's output.
struct BaseCommand {
  double linear_mps = 0;     ///< forward speed (negative = backwards)
  double angular_radps = 0;  ///< counter-clockwise turn rate
  BasePhase phase = BasePhase::position;
  bool done = false;         ///< goal reached: send (0, 0) and stop stepping
  double distance_m = 0;     ///< remaining distance to the goal position
  double yaw_error_rad = 0;  ///< remaining yaw error (meaningful in final_yaw)
};

/// Turn-drive-turn controller towards one goal. Both poses are in the same frame (odom).
/// Stateful only in its phase (position -> final_yaw -> done never goes back). Not thread-safe:
/// one controller per motion.
class BaseController {
 public:
  BaseController(const Pose2D& goal, const BaseControllerOptions& options);

  /// The command for the current `pose`. Call repeatedly; once `done` is returned it stays done.
  BaseCommand step(const Pose2D& pose);

  BasePhase phase() const noexcept { return phase_; }
  const Pose2D& goal() const noexcept { return goal_; }
  const BaseControllerOptions& options() const noexcept { return options_; }

 private:
  Pose2D goal_;
  BaseControllerOptions options_;
  BasePhase phase_ = BasePhase::position;
};

/// Stable name of a phase ("position", "final_yaw", "done").
std::string toString(BasePhase phase);

}  // namespace okrobot::planning
