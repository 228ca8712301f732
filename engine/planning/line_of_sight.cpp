#include "engine/planning/line_of_sight.h"

#include <algorithm>
#include <limits>

#include <cstdlib>

namespace okrobot::planning {

namespace {

// Walks the supercover line, calling visit(cell) for each cell; stops early (returns false)
// when visit returns false.
template <class Visit>
bool walkSupercover(const GridCell& a, const GridCell& b, Visit&& visit) {
  const int nx = std::abs(b.i - a.i), ny = std::abs(b.j - a.j);
  const int sx = b.i > a.i ? 1 : -1, sy = b.j > a.j ? 1 : -1;
  int x = a.i, y = a.j;
  if (!visit(GridCell{x, y})) return false;
  for (int ix = 0, iy = 0; ix < nx || iy < ny;) {
    // Compare where the segment crosses the next vertical cell edge, (ix + 0.5) / nx, with the
    // next horizontal one, (iy + 0.5) / ny, in integers.
    const long long decision = (1LL + 2 * ix) * ny - (1LL + 2 * iy) * nx;
    if (decision == 0) {
      // Through a corner: the two cells beside it are touched as well.
      if (!visit(GridCell{x + sx, y}) || !visit(GridCell{x, y + sy})) return false;
      x += sx;
      y += sy;
      ++ix;
      ++iy;
    } else if (decision < 0) {
      x += sx;
      ++ix;
    } else {
      y += sy;
      ++iy;
    }
    if (!visit(GridCell{x, y})) return false;
  }
  return true;
}

}  // namespace

std::vector<GridCell> supercoverLine(const GridCell& a, const GridCell& b) {
  std::vector<GridCell> cells;
  walkSupercover(a, b, [&](const GridCell& c) {
    cells.push_back(c);
    return true;
  });
  return cells;
}

bool lineOfSight(const GridView& grid, const GridCell& a, const GridCell& b) {
  return walkSupercover(a, b, [&](const GridCell& c) { return grid.passable(c); });
}

std::vector<GridCell> smoothPath(const GridView& grid, const std::vector<GridCell>& path,
                                 const std::function<double(const GridCell&)>& clearance) {
  if (path.size() <= 2) return path;
  std::vector<GridCell> out{path.front()};
  std::size_t anchor = 0;
  while (anchor + 1 < path.size()) {
    std::size_t next = anchor + 1;  // always visible (see the header)
    // The nearest the stretch of path a shortcut to next + 1 replaces (path[anchor + 1..next])
    // comes to an obstacle: the shortcut may not pass nearer (its ends aside: a start or goal
    // beside furniture does not license the whole line to graze it).
    double stretch_min = std::numeric_limits<double>::infinity();
    auto keepsClearance = [&](const GridCell& a, const GridCell& b) {
      if (!clearance) return true;
      for (const GridCell& c : supercoverLine(a, b))
        if (c != a && c != b && clearance(c) < stretch_min - 1e-6) return false;
      return true;
    };
    while (next + 1 < path.size()) {
      if (clearance) stretch_min = std::min(stretch_min, clearance(path[next]));
      if (!lineOfSight(grid, path[anchor], path[next + 1]) || !keepsClearance(path[anchor], path[next + 1])) break;
      ++next;
    }
    out.push_back(path[next]);
    anchor = next;
  }
  return out;
}

}  // namespace okrobot::planning
