#pragma once
/// A* over a GridView: the pure search core of base navigation (Nav2 smac's AStarAlgorithm is the
/// model: a grid and a cost function in, a cell path out; no map building, no robot, no config).
///
/// Motion model: 8-connected; a diagonal step is allowed only when both orthogonal cells it
/// passes between are passable (no corner cutting past an obstacle). The cost of a step from
/// cell a to its neighbour b is `length * (1 + penalty(b))` where length is the distance between
/// the cell centres in metres (resolution or resolution * sqrt(2)) and penalty(b) >= 0 is the
/// caller's cost function (ProximityCost gives the method's obstacle-proximity penalty). Because
/// every step costs at least its length, the octile distance is an admissible, consistent
/// heuristic and the returned path is optimal for that cost.

#include <cstddef>
#include <functional>
#include <optional>
#include <vector>

#include "engine/core/stop_token.h"
#include "engine/planning/grid_view.h"

namespace okrobot::planning {

/// Extra cost per metre travelled for entering cell (i, j); must be finite and >= 0. Called
/// from the searching thread only.
using CellCost = std::function<double(int i, int j)>;

/// Search options.
struct AStarOptions {
  /// Start and goal cells that are not passable are moved to the nearest passable cell whose
  /// centre lies within this distance (metres) of the requested cell's centre.
  double snap_radius_m = 0.5;
  /// The stop token is polled every this many expansions.
  std::size_t stop_check_interval = 4096;
};

/// A search result. `cells` is empty unless reason == ok.
struct GridPath {
  PlanReason reason = PlanReason::ok;
  std::vector<GridCell> cells;  ///< start .. goal inclusive, each step 8-connected
  GridCell start;               ///< the start cell after snapping
  GridCell goal;                ///< the goal cell after snapping
  double cost = 0;              ///< sum of step costs (metres, penalty included)
  double length_m = 0;          ///< sum of step lengths
  std::size_t expanded = 0;     ///< nodes taken off the open list (for benchmarks)
  bool ok() const noexcept { return reason == PlanReason::ok; }
};

/// The passable cell nearest to `cell` (by centre distance) within `radius_m`; `cell` itself
/// when it is passable; nullopt when none. `cell` may lie outside the grid. Ties go to the
/// lowest (j, i).
std::optional<GridCell> nearestPassableCell(const GridView& grid, const GridCell& cell, double radius_m);

/// The cheapest path from `start` to `goal` (both snapped first). Reasons: start_outside_grid,
/// goal_outside_grid, start_blocked / goal_blocked (nothing passable within the snap radius),
/// goal_unreachable, canceled / timed_out (from `stop`, may be null). Never throws for these;
/// throws Error(Code::invalid_argument) only for a view without states. Thread-safe for
/// concurrent calls on the same view.
GridPath searchAStar(const GridView& grid, const GridCell& start, const GridCell& goal, const CellCost& penalty,
                     const AStarOptions& options = {}, const StopToken* stop = nullptr);

/// Length (metres) of one step between neighbouring cells `a` and `b` (resolution or
/// resolution * sqrt(2)).
double stepLength(const GridView& grid, const GridCell& a, const GridCell& b);

}  // namespace okrobot::planning
