#pragma once
/// The method's obstacle-proximity penalty for A* (REFERENCE step 7), in metric form.
///
/// The public OK-Robot code, in 10 cm cells, adds 12 / max(d, 1) to a step's cost when the cell
/// lies within 3 cells of an obstacle (d in cells). Here every length is in metres and the
/// penalty is charged per metre travelled: a step of length L into a cell at distance d (metres,
/// centre to centre, from the nearest non-free cell of the inflated grid) costs
///     L * (1 + weight_m / max(d, min_distance_m))   when d <= range_m, else L.
/// With the defaults (weight 1.2 m, min distance 0.1 m, range 0.3 m) a straight 10 cm step costs
/// 0.1 + 0.12 / max(d, 0.1) metres = 0.1 * (1 + 12 / max(d / 0.1, 1)): exactly the public cost in
/// cells times 0.1 m; a diagonal step pays sqrt(2) times the penalty, as a per-length charge should.
/// Cells off the grid do not count as obstacles.

#include <vector>

#include "engine/planning/astar.h"
#include "engine/planning/grid_view.h"

namespace okrobot::planning {

/// Penalty parameters (metres).
struct ProximityCostOptions {
  double weight_m = 1.2;         ///< penalty numerator: 12 cells' worth at 10 cm cells
  double min_distance_m = 0.1;   ///< distances below this count as this (one 10 cm cell)
  double range_m = 0.3;          ///< cells farther than this from every obstacle pay nothing (3 cells)
};

/// Distance-to-obstacle field and penalty for one grid, computed once at construction (a
/// static map is planned on many times). Immutable afterwards: const methods are thread-safe.
/// The viewed grid may be destroyed after construction.
class ProximityCost {
 public:
  /// Throws Error(Code::invalid_argument) for negative or non-finite options.
  ProximityCost(const GridView& grid, const ProximityCostOptions& options = {});

  /// Distance (metres) from the centre of (i, j) to the centre of the nearest non-free cell, if
  /// that is within range_m; +infinity otherwise (and for non-free cells themselves: 0).
  double distance(int i, int j) const { return distance_[index(i, j)]; }
  /// Penalty per metre travelled for entering (i, j): weight / max(d, min) within range, else 0.
  double penalty(int i, int j) const { return penalty_[index(i, j)]; }
  /// penalty() as the A* cost function. The returned function refers to this object.
  CellCost function() const;

  int width() const noexcept { return width_; }
  int height() const noexcept { return height_; }
  const ProximityCostOptions& options() const noexcept { return options_; }

 private:
  std::size_t index(int i, int j) const noexcept { return static_cast<std::size_t>(j) * width_ + i; }
  int width_ = 0;
  int height_ = 0;
  ProximityCostOptions options_;
  std::vector<float> distance_;
  std::vector<float> penalty_;
};

}  // namespace okrobot::planning
