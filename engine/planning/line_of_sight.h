#pragma once
/// Line of sight on the inflated grid and the path shortcutting built on it (REFERENCE step 7:
/// "line-of-sight shortcutting of the path").

#include <functional>
#include <vector>

#include "engine/planning/grid_view.h"

namespace okrobot::planning {

/// Every cell the straight segment between the centres of `a` and `b` touches, in order from a
/// to b (a supercover line: where the segment passes exactly through a cell corner, both cells
/// beside the corner are included too, so a line can never slip between two diagonal obstacles).
std::vector<GridCell> supercoverLine(const GridCell& a, const GridCell& b);

/// True when every cell of supercoverLine(a, b) is passable.
bool lineOfSight(const GridView& grid, const GridCell& a, const GridCell& b);

/// Greedy shortcutting: from each kept cell, jump to the farthest later cell of `path` that is
/// still in line of sight (scanning forward until sight is lost). The result starts and ends
/// with path's ends, keeps a subset of its cells in order, and every segment between
/// consecutive cells passes lineOfSight. Consecutive cells of an A* path (8-connected, no corner
/// cutting) always see each other, so shortcutting never fails. With `clearance` (metres from a
/// cell to the nearest obstacle), a shortcut is taken only where none of its cells is nearer an
/// obstacle than the nearest cell of the path it replaces: through a doorway the path stays on the
/// A* cells down its middle instead of cutting the corner past the jamb.
std::vector<GridCell> smoothPath(const GridView& grid, const std::vector<GridCell>& path,
                                 const std::function<double(const GridCell&)>& clearance = {});

}  // namespace okrobot::planning
