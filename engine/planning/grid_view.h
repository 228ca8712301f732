#pragma once
/// What the navigation planners search over: a read-only view of which grid cells the base may
/// occupy (the inflated ObstacleGrid), plus the reasons a navigation plan can fail. Expected
/// failures are values of PlanReason, never exceptions.

#include <cstddef>
#include <ostream>
#include <string>

#include <Eigen/Core>

#include "engine/mapping/obstacle_grid.h"

namespace okrobot::planning {

/// Why a navigation plan ended the way it did. `ok` is the only success.
enum class PlanReason {
  ok,
  start_outside_grid,        ///< the start position is not on the grid
  start_blocked,             ///< no free cell within the snap radius of the start
  goal_outside_grid,         ///< the goal position is not on the grid
  goal_blocked,              ///< no free cell within the snap radius of the goal
  goal_unreachable,          ///< start and goal are free but not connected
  no_free_cell_near_target,  ///< base placement: no reachable free cell close enough to the target
  target_out_of_reach,       ///< base placement: the arm reaches the target from no candidate cell
  canceled,                  ///< the stop token was asked to stop
  timed_out,                 ///< the stop token's deadline passed
};

/// Stable name of a reason ("ok", "start_blocked", ...), used in results and logs.
std::string toString(PlanReason reason);
/// Lets test frameworks and logs print a reason by name.
inline void PrintTo(PlanReason reason, std::ostream* os) { *os << toString(reason); }

/// A cell index pair: i along x, j along y (ObstacleGrid's convention).
struct GridCell {
  int i = 0;
  int j = 0;
  friend bool operator==(const GridCell&, const GridCell&) = default;
};

/// Non-owning view of a grid's cell states for search. The viewed vector must outlive the view
/// and not change while a search runs. Only `free` cells are passable; `obstacle` and
/// `unexplored` are not. Cheap to copy; const methods are thread-safe.
struct GridView {
  int width = 0;
  int height = 0;
  double resolution = 0.1;                           ///< metres per cell
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< map x, y of the corner of cell (0, 0)
  const mapping::CellState* states = nullptr;        ///< width * height, index j * width + i

  /// The view planners use: `grid.inflated`. Throws Error(Code::invalid_argument) when
  /// `inflated` does not hold width * height cells or the resolution is not positive.
  static GridView inflatedOf(const mapping::ObstacleGrid& grid);
  /// The same over `grid.cells` (what was observed, not inflated): the lattice planner's view.
  static GridView cellsOf(const mapping::ObstacleGrid& grid);

  std::size_t index(int i, int j) const noexcept { return static_cast<std::size_t>(j) * width + i; }
  bool inside(int i, int j) const noexcept { return i >= 0 && j >= 0 && i < width && j < height; }
  bool inside(const GridCell& c) const noexcept { return inside(c.i, c.j); }
  /// True for a cell on the grid whose state is `free`.
  bool passable(int i, int j) const noexcept {
    return inside(i, j) && states[index(i, j)] == mapping::CellState::free;
  }
  bool passable(const GridCell& c) const noexcept { return passable(c.i, c.j); }
  /// Map x, y of the centre of a cell.
  Eigen::Vector2d center(const GridCell& c) const {
    return origin + resolution * Eigen::Vector2d(c.i + 0.5, c.j + 0.5);
  }
  /// The cell containing map (x, y) (may be outside; check with inside()).
  GridCell cellOf(const Eigen::Vector2d& xy) const;
};

}  // namespace okrobot::planning
