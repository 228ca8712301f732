#pragma once
/// Turns a base path (waypoints with headings, from PathPlanner) into base velocity commands:
/// one BaseController per waypoint, in order. Intermediate waypoints are passed at a loose
/// tolerance without turning to their yaw; the last is reached at the controller's own
/// tolerance and final yaw. A pure controller like BaseController: pose in, command out, no
/// clock, no robot; the caller sends each command as cmd_vel at its control rate.

#include <cstddef>
#include <optional>
#include <vector>

#include "engine/core/pose2d.h"
#include "engine/planning/base_controller.h"

namespace okrobot::planning {

/// Options of the follower.
struct PathFollowerOptions {
  /// Controller and limits for every segment (max_linear_mps / max_angular_radps bound every
  /// command); its tolerances and final_yaw apply to the last waypoint.
  BaseControllerOptions controller;
  /// An intermediate waypoint counts as passed within this distance (metres).
  double waypoint_tolerance_m = 0.05;
};

/// One step's output: a Twist-like command plus progress.
struct FollowCommand {
  double linear_mps = 0;     ///< forward speed (negative = backwards), |.| <= max_linear_mps
  double angular_radps = 0;  ///< counter-clockwise turn rate, |.| <= max_angular_radps
  std::size_t waypoint = 0;  ///< index of the waypoint being driven to
  double remaining_m = 0;    ///< distance to that waypoint plus the path after it
  bool done = false;         ///< the last waypoint is reached (position and yaw): stop
};

/// Follows one path. Stateful (the current waypoint only moves forward). Not thread-safe.
class PathFollower {
 public:
  /// `waypoints` in the same frame as the poses given to step(). An empty path is done at once.
  /// Throws Error(Code::invalid_argument) for a non-positive limit or tolerance.
  PathFollower(std::vector<Pose2D> waypoints, const PathFollowerOptions& options = {});

  /// The command for the current `pose`. Once `done` is returned it stays done (zero command).
  FollowCommand step(const Pose2D& pose);

  std::size_t currentWaypoint() const noexcept { return current_; }
  bool done() const noexcept { return done_; }
  const std::vector<Pose2D>& waypoints() const noexcept { return waypoints_; }

 private:
  BaseController controllerFor(std::size_t index) const;
  std::vector<Pose2D> waypoints_;
  PathFollowerOptions options_;
  std::size_t current_ = 0;
  bool done_ = false;
  std::optional<BaseController> controller_;
  std::vector<double> tail_m_;  ///< tail_m_[k]: path length from waypoint k to the end
};

}  // namespace okrobot::planning
