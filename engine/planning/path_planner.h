#pragma once
/// Base navigation on one map: A* with the obstacle-proximity cost over the inflated grid, then
/// line-of-sight shortcutting, then waypoints with headings. The thin layer over the pure
/// pieces (astar.h, proximity_cost.h, line_of_sight.h) that the task stage and the plan preview
/// call.

#include <cstdint>
#include <vector>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/planning/astar.h"
#include "engine/planning/proximity_cost.h"

namespace okrobot::planning {

/// Options of a base path plan.
struct PathPlannerOptions {
  AStarOptions search;
  ProximityCostOptions proximity;
  bool smooth = true;  ///< apply line-of-sight shortcutting
};

/// A base path in the map frame. Empty waypoints unless reason == ok.
struct BasePath {
  PlanReason reason = PlanReason::ok;
  /// Cell centres of the (smoothed) path, start first. Each waypoint's yaw points towards the
  /// next one; the last takes the goal's yaw. A path whose start and goal share a cell is one
  /// waypoint.
  std::vector<Pose2D> waypoints;
  std::vector<GridCell> cells;     ///< the A* cells before smoothing
  std::vector<GridCell> smoothed;  ///< the cells the waypoints sit on
  /// Per waypoint: 1 when the base drives backwards to it from the one before (then the earlier
  /// waypoint's yaw faces away from it). Only lattice paths have any; empty means all forwards.
  std::vector<std::uint8_t> backwards;
  /// Per waypoint: the turn in place (radians, counter-clockwise positive) the lattice search
  /// checked there, at the start before its first step, at the goal to its yaw. BaseController
  /// turns the short way round; a half turn the search may have checked the other way. Only
  /// lattice paths have it; empty: the short way everywhere.
  std::vector<double> turns;
  double length_m = 0;             ///< length of the waypoint polyline
  /// How near the base must pass each intermediate waypoint for the plan to hold: the lattice
  /// checks its turns at the corners themselves.
  double waypoint_tolerance_m = 0.05;
  double cost = 0;                 ///< A* cost of the unsmoothed path
  std::size_t expanded = 0;
  bool ok() const noexcept { return reason == PlanReason::ok; }
};

/// Plans base paths on one ObstacleGrid. Builds the proximity field once; plan() may then be
/// called many times, concurrently (const). The grid must outlive the planner and not change.
class PathPlanner {
 public:
  /// Throws Error(Code::invalid_argument) for an inconsistent grid or bad options.
  PathPlanner(const mapping::ObstacleGrid& grid, const PathPlannerOptions& options = {});

  /// A path from `start` (its yaw is ignored) to `goal`'s position, ending with `goal.yaw`.
  /// Failures are reasons (start_outside_grid, start_blocked, goal_blocked, goal_unreachable,
  /// canceled, timed_out), never exceptions. `stop` may be null.
  BasePath plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop = nullptr) const;

  const GridView& view() const noexcept { return view_; }
  const ProximityCost& proximity() const noexcept { return proximity_; }
  const PathPlannerOptions& options() const noexcept { return options_; }

 private:
  GridView view_;
  PathPlannerOptions options_;
  ProximityCost proximity_;
};

/// Poses at the given cells' centres, each yawed towards the next, the last one at `final_yaw`.
std::vector<Pose2D> waypointsWithHeadings(const GridView& grid, const std::vector<GridCell>& cells, double final_yaw);

}  // namespace okrobot::planning
