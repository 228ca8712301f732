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
/// such a base drives out straight before it turns, and arrives along its final heading. Turns
/// check the box alone: the footprint disc is centred on the axis the base turns about, so a turn
/// does not move it.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/mapping/voxel_map.h"
#include "engine/planning/path_planner.h"
#include "engine/planning/proximity_cost.h"

namespace okrobot::planning {

/// Options of the lattice search.
struct LatticeOptions {
  double margin_m = 0.03;             ///< the footprint box grows by this on every side
  double turn_cost_m_per_rad = 0.4;   ///< a turn in place costs this many metres per radian
  /// > 0 allows straight steps backwards, each costing this many times a forward step (the base's
  /// camera looks ahead, so backing up is for where nothing else fits); 0: forwards only.
  double reverse_cost_factor = 0;
  /// Lattice positions per grid cell along each axis: 2 puts them 5 cm apart on 10 cm cells, so
  /// a box with 2 cm to spare in a passage of whole cells can drive down its middle; the search
  /// grows with its square.
  int subdivision = 2;
  /// A disc about base_link that is part of the footprint too (the Stretch's footprint radius,
  /// the mast and head column over it), grown by the same margin; 0 for none.
  double disc_radius_m = 0;
  /// Within this distance of the start (metres) only the box blocks straight moves, not the disc:
  /// a base that parked on the box's plan where the map's blur puts its disc into the furniture
  /// beside it, and can neither turn nor drive on with it, leaves on the box; beyond, the disc
  /// counts again. 0: the disc counts everywhere.
  double box_only_near_start_m = 0;
  ProximityCostOptions proximity;     ///< PathPlanner's penalty, on the raw grid's distances
  std::size_t max_expansions = 3'000'000;
  std::size_t stop_check_interval = 4096;
};

/// Plans on one ObstacleGrid for one footprint. The grid must outlive the planner and not change.
/// const methods are thread-safe.
class LatticePlanner {
 public:
  static constexpr int kHeadings = 16;  ///< the lattice's headings, 18-27 degrees apart

  /// `footprint`: the base's box seen from above, base frame (metres). Throws
  /// Error(Code::invalid_argument) for an empty box, an inconsistent grid or bad options.
  /// `subcells` (optional, see obstacleSubcells): per lattice cell, whether an obstacle lies in it;
  /// an obstacle cell of the grid then blocks only its lattice cells marked there (all of them when
  /// none is), so walls are where the map's points put them, not anywhere in a 10 cm cell.
  LatticePlanner(const mapping::ObstacleGrid& grid, const Eigen::AlignedBox2d& footprint,
                 const LatticeOptions& options = {}, const std::vector<std::uint8_t>& subcells = {});

  /// A path from `start` to `goal`, as waypoints where the heading or the direction of travel
  /// changes (start first, each yawed as the base drives to the next: towards it, or away from it
  /// when `backwards` marks the next one; the last at goal.yaw). The start's and goal's yaws are rounded to the
  /// nearest lattice heading (at most 13 degrees off). Reasons: start_outside_grid,
  /// goal_outside_grid, goal_blocked (the goal cell is not free), goal_unreachable (also when
  /// max_expansions ran out), canceled, timed_out. `cells` holds the grid cells the states pass.
  BasePath plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop = nullptr) const;

  /// The grid cells where the base can stand (some lattice position and heading in the cell) on
  /// the moves above from `start` (whose own cells block turns only). Per cell of the grid, 1 or 0.
  std::vector<std::uint8_t> reachableCells(const Pose2D& start, const StopToken* stop = nullptr) const;

  /// Where the box, grown by the margin, meets an obstacle cell while a base follows `waypoints`
  /// as BaseController drives them: from `start_yaw` it turns in place towards each next waypoint
  /// the short way round, drives straight to it, and at the end turns to the last waypoint's yaw.
  /// Turns under `min_turn_rad` are driven through and not checked. The start's and the goal's own
  /// cells count for turns only (as in plan()). Returns base_link's position where the box meets
  /// one, if it does.
  /// `backwards` (as BasePath's, may be empty) marks waypoints driven to backwards.
  std::optional<Eigen::Vector2d> sweepHits(const std::vector<Pose2D>& waypoints, double start_yaw,
                                           double min_turn_rad = 0.15,
                                           const std::vector<std::uint8_t>& backwards = {}) const;

  /// Whether the footprint (box and disc, grown by the margin) standing at `pose` meets an obstacle
  /// cell (where the subcells mark one). For a stand: one whose footprint lies in the furniture
  /// beside it cannot be driven to without touching it.
  bool footprintMeets(const Pose2D& pose) const;
  /// The 16 headings' angles (radians, counter-clockwise from +x), those of the lattice steps.
  const std::vector<double>& headings() const noexcept { return angles_; }

 private:
  struct Offset {
    int di;
    int dj;
  };
  struct Search {
    std::vector<float> cost;
    std::vector<std::int32_t> parent;
    std::vector<std::uint8_t> closed;
    std::size_t expanded = 0;
    bool found = false;
    PlanReason reason = PlanReason::ok;  ///< canceled / timed_out, else ok
  };
  /// A* from `start_s` to `goal_s` over the lattice's states; with no goal, Dijkstra over every
  /// state reachable (up to max_expansions).
  Search search(const std::vector<std::uint8_t>& blocked, std::size_t start_s, std::optional<std::size_t> goal_s,
                const StopToken* stop) const;
  /// Per cell: 0 (no obstacle), 1 (an obstacle the box meets at `start` or `goal`: it blocks turns
  /// only), 2 (any other obstacle).
  std::vector<std::uint8_t> blockedFor(const Pose2D& start, const Pose2D& goal) const;
  bool poseMeets(const std::vector<std::uint8_t>& blocked, const Eigen::Vector2d& at, double yaw,
                 std::uint8_t blocking, bool with_disc = true) const;
  bool movesClear(const std::vector<std::uint8_t>& blocked, int i, int j, const std::vector<Offset>& swept,
                  std::uint8_t blocking) const;
  int nearestHeading(double yaw) const;
  // The lattice's cells: the grid's, each split subdivision x subdivision times; the base stands
  // on their nodes, one per cell, placed so that the grid's cell centres are nodes (a cell's
  // centre for an odd subdivision, its lower corner for an even one).
  bool inside(int i, int j) const noexcept { return i >= 0 && j >= 0 && i < width_ && j < height_; }
  std::size_t index(int i, int j) const noexcept { return static_cast<std::size_t>(j) * width_ + i; }
  /// A search state: node (i, j) at heading k.
  std::size_t stateOf(int i, int j, int k) const noexcept { return index(i, j) * kHeadings + static_cast<std::size_t>(k); }
  Eigen::Vector2d corner(int i, int j) const { return grid_.origin + res_ * Eigen::Vector2d(i, j); }
  Eigen::Vector2i cellOf(const Eigen::Vector2d& xy) const {
    const Eigen::Vector2d q = (xy - grid_.origin) / res_;
    return {static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y()))};
  }
  Eigen::Vector2d node(int i, int j) const { return corner(i, j) + Eigen::Vector2d::Constant(node_shift_ * res_); }
  Eigen::Vector2i nodeOf(const Eigen::Vector2d& xy) const {
    const Eigen::Vector2d q = (xy - grid_.origin) / res_ - Eigen::Vector2d::Constant(node_shift_);
    return {static_cast<int>(std::lround(q.x())), static_cast<int>(std::lround(q.y()))};
  }
  /// Whether the grid cell holding node (i, j) is free.
  bool free(int i, int j) const {
    const Eigen::Vector2i c = grid_.cellOf(node(i, j));
    return grid_.inside(c.x(), c.y()) && grid_.at(c.x(), c.y()) == mapping::CellState::free;
  }

  const mapping::ObstacleGrid& grid_;
  std::vector<std::uint8_t> obstacles_;  ///< per lattice cell: kObstacle where an obstacle lies, else 0
  Eigen::Vector2d lo_, hi_;  ///< the grown box
  double disc_ = 0;          ///< the grown disc's radius (0: none)
  /// Whether the grown box or disc at (at, yaw) meets the cell whose lower corner is `cell_lo`.
  /// `with_disc` false: the box alone (a turn in place, which does not move the disc).
  bool meets(const Eigen::Vector2d& cell_lo, const Eigen::Vector2d& at, double yaw, bool with_disc = true) const;
  int sub_ = 1;              ///< lattice cells per grid cell along an axis
  int width_ = 0, height_ = 0;
  double res_ = 0.1;         ///< lattice cell size (metres)
  double node_shift_ = 0.5;  ///< a node's offset from its cell's lower corner, in cells
  LatticeOptions options_;
  ProximityCost proximity_;
  std::vector<Offset> steps_;                 ///< per heading: the lattice step
  std::vector<double> angles_;                ///< per heading
  std::vector<std::vector<Offset>> forward_;  ///< per heading: cells the box sweeps on its step
  std::vector<std::vector<Offset>> forward_box_, backward_box_;  ///< ... the box alone, without the disc
  std::vector<std::vector<Offset>> backward_; ///< per heading: the same for the step backwards
  std::vector<std::vector<Offset>> left_;     ///< per heading: cells swept turning to heading + 1
  std::vector<std::vector<Offset>> right_;    ///< per heading: cells swept turning to heading - 1
};

/// For LatticePlanner: which of the grid's cells, each split `subdivision` x `subdivision` times,
/// hold the mean position of a voxel of `voxels` between `min_z` and `max_z` over the floor (the
/// obstacle band). Index (j * width * subdivision + i) over the split grid.
std::vector<std::uint8_t> obstacleSubcells(const mapping::ObstacleGrid& grid, const mapping::VoxelMap& voxels,
                                           int subdivision, double min_z, double max_z);

}  // namespace okrobot::planning
