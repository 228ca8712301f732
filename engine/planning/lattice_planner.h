#pragma once
/// Base paths for the base's box, not its disc. PathPlanner searches cells for base_link's centre
/// over the grid inflated by a disc; the Stretch's box sits behind base_link and swings its back
/// corners through 0.37 m when it turns in place, so through a bending passage the disc path is a
/// staircase of turns in place whose corners meet the furniture beside it. This planner searches
/// (cell, heading) states with the two moves BaseController drives: a straight step along the
/// heading to a lattice neighbour, or a turn in place to the next of 16 headings, each allowed only
/// where the box swept by it (grown by a margin) meets no obstacle cell of the raw grid. The cost
/// is the step's length with PathPlanner's proximity penalty (on the raw grid), plus a charge per
/// radian turned. The search is 16 times larger than the disc's, so it is the fallback for paths
/// whose sweeps hit, not the first plan.
///
/// Cells the box meets where the base stands at the start, or where it will park at the goal, do
/// not block straight moves: a base parked beside furniture lies within a cell's blur of it, and
/// must be able to leave and arrive. They block turns, which would swing the box deeper into them:
/// such a base drives out straight before it turns, and arrives along its final heading.

#include <cstddef>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/planning/path_planner.h"
#include "engine/planning/proximity_cost.h"

namespace okrobot::planning {

/// Options of the lattice search.
struct LatticeOptions {
  double margin_m = 0.03;             ///< the footprint box grows by this on every side
  double turn_cost_m_per_rad = 0.4;   ///< a turn in place costs this many metres per radian
  ProximityCostOptions proximity;     ///< PathPlanner's penalty, on the raw grid's distances
  std::size_t max_expansions = 3'000'000;
  std::size_t stop_check_interval = 4096;
};

/// Plans on one ObstacleGrid for one footprint. The grid must outlive the planner and not change.
/// const methods are thread-safe.
class LatticePlanner {
 public:
  /// `footprint`: the base's box seen from above, base frame (metres). Throws
  /// Error(Code::invalid_argument) for an empty box, an inconsistent grid or bad options.
  LatticePlanner(const mapping::ObstacleGrid& grid, const Eigen::AlignedBox2d& footprint,
                 const LatticeOptions& options = {});

  /// A path from `start` to `goal`, as waypoints where the heading changes (start first, each yawed
  /// towards the next, the last at goal.yaw). The start's and goal's yaws are rounded to the
  /// nearest lattice heading (at most 13 degrees off). Reasons: start_outside_grid,
  /// goal_outside_grid, goal_blocked (the goal cell is not free), goal_unreachable (also when
  /// max_expansions ran out), canceled, timed_out. `cells` holds the states' cells.
  BasePath plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop = nullptr) const;

  /// Where the box, grown by the margin, meets an obstacle cell while a base follows `waypoints`
  /// as BaseController drives them: from `start_yaw` it turns in place towards each next waypoint
  /// the short way round, drives straight to it, and at the end turns to the last waypoint's yaw.
  /// Turns under `min_turn_rad` are driven through and not checked. The start's and the goal's own
  /// cells count for turns only (as in plan()). Returns base_link's position where the box meets
  /// one, if it does.
  std::optional<Eigen::Vector2d> sweepHits(const std::vector<Pose2D>& waypoints, double start_yaw,
                                           double min_turn_rad = 0.15) const;

  /// The 16 headings' angles (radians, counter-clockwise from +x), those of the lattice steps.
  const std::vector<double>& headings() const noexcept { return angles_; }

 private:
  struct Offset {
    int di;
    int dj;
  };
  /// Obstacle cells (1) and others (0), less those the box meets at `start` and `goal`.
  /// Per cell: 0 (no obstacle), 1 (an obstacle the box meets at `start` or `goal`: it blocks turns
  /// only), 2 (any other obstacle).
  std::vector<std::uint8_t> blockedFor(const Pose2D& start, const Pose2D& goal) const;
  bool poseMeets(const std::vector<std::uint8_t>& blocked, const Eigen::Vector2d& at, double yaw,
                 std::uint8_t blocking) const;
  bool movesClear(const std::vector<std::uint8_t>& blocked, int i, int j, const std::vector<Offset>& swept,
                  std::uint8_t blocking) const;
  int nearestHeading(double yaw) const;

  const mapping::ObstacleGrid& grid_;
  Eigen::Vector2d lo_, hi_;  ///< the grown box
  LatticeOptions options_;
  ProximityCost proximity_;
  std::vector<Offset> steps_;                 ///< per heading: the lattice step
  std::vector<double> angles_;                ///< per heading
  std::vector<std::vector<Offset>> forward_;  ///< per heading: cells the box sweeps on its step
  std::vector<std::vector<Offset>> left_;     ///< per heading: cells swept turning to heading + 1
  std::vector<std::vector<Offset>> right_;    ///< per heading: cells swept turning to heading - 1
};

}  // namespace okrobot::planning
