#include "engine/planning/astar.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>

#include "engine/core/error.h"

namespace okrobot::planning {

namespace {

constexpr double kSqrt2 = 1.4142135623730951;

struct OpenEntry {
  double f;
  double h;
  std::int32_t index;
  // std::priority_queue is a max-heap: "less" means "worse" (larger f, then larger h).
  bool operator<(const OpenEntry& o) const { return f != o.f ? f > o.f : h > o.h; }
};

// Octile distance in metres: the shortest 8-connected length with no obstacles.
double octile(int di, int dj, double resolution) {
  const int a = std::abs(di), b = std::abs(dj);
  return resolution * (std::max(a, b) + (kSqrt2 - 1.0) * std::min(a, b));
}

PlanReason stopReason(const StopToken& stop) {
  return stop.reason() == StopReason::deadline ? PlanReason::timed_out : PlanReason::canceled;
}

}  // namespace

double stepLength(const GridView& grid, const GridCell& a, const GridCell& b) {
  return (a.i != b.i && a.j != b.j) ? grid.resolution * kSqrt2 : grid.resolution;
}

std::optional<GridCell> nearestPassableCell(const GridView& grid, const GridCell& cell, double radius_m) {
  if (grid.passable(cell)) return cell;
  if (!(radius_m > 0)) return std::nullopt;
  const int r = static_cast<int>(std::floor(radius_m / grid.resolution + 1e-9));
  const double r2 = (radius_m / grid.resolution) * (radius_m / grid.resolution) + 1e-9;
  std::optional<GridCell> best;
  double best_d2 = std::numeric_limits<double>::infinity();
  // Only the part of the window that lies on the grid.
  const int j0 = std::max(cell.j - r, 0), j1 = std::min(cell.j + r, grid.height - 1);
  const int i0 = std::max(cell.i - r, 0), i1 = std::min(cell.i + r, grid.width - 1);
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const double d2 = double(i - cell.i) * (i - cell.i) + double(j - cell.j) * (j - cell.j);
      if (d2 > r2 || d2 >= best_d2 || !grid.passable(i, j)) continue;
      best_d2 = d2;
      best = GridCell{i, j};
    }
  }
  return best;
}

GridPath searchAStar(const GridView& grid, const GridCell& start_in, const GridCell& goal_in,
                     const CellCost& penalty, const AStarOptions& options, const StopToken* stop) {
  if (!grid.states && grid.width * grid.height > 0)
    throw Error(Code::invalid_argument, "A*: grid view has no cell states", "grid");
  GridPath result;
  result.start = start_in;
  result.goal = goal_in;
  if (!grid.inside(start_in)) {
    result.reason = PlanReason::start_outside_grid;
    return result;
  }
  if (!grid.inside(goal_in)) {
    result.reason = PlanReason::goal_outside_grid;
    return result;
  }
  const auto start = nearestPassableCell(grid, start_in, options.snap_radius_m);
  if (!start) {
    result.reason = PlanReason::start_blocked;
    return result;
  }
  const auto goal = nearestPassableCell(grid, goal_in, options.snap_radius_m);
  if (!goal) {
    result.reason = PlanReason::goal_blocked;
    return result;
  }
  result.start = *start;
  result.goal = *goal;

  const std::size_t n = static_cast<std::size_t>(grid.width) * static_cast<std::size_t>(grid.height);
  std::vector<double> g(n, std::numeric_limits<double>::infinity());
  std::vector<std::int32_t> parent(n, -1);
  std::vector<std::uint8_t> closed(n, 0);
  std::priority_queue<OpenEntry> open;

  const auto goal_index = static_cast<std::int32_t>(grid.index(goal->i, goal->j));
  const auto start_index = static_cast<std::int32_t>(grid.index(start->i, start->j));
  auto heuristic = [&](int i, int j) { return octile(goal->i - i, goal->j - j, grid.resolution); };
  g[start_index] = 0;
  open.push({heuristic(start->i, start->j), heuristic(start->i, start->j), start_index});

  static constexpr int kDi[8] = {1, -1, 0, 0, 1, 1, -1, -1};
  static constexpr int kDj[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  const double straight = grid.resolution, diagonal = grid.resolution * kSqrt2;
  const std::size_t check_every = std::max<std::size_t>(options.stop_check_interval, 1);

  bool found = false;
  while (!open.empty()) {
    const OpenEntry top = open.top();
    open.pop();
    if (closed[top.index]) continue;  // a stale entry: this node was closed with a lower g
    closed[top.index] = 1;
    ++result.expanded;
    if (top.index == goal_index) {
      found = true;
      break;
    }
    if (stop && result.expanded % check_every == 0 && stop->stopRequested()) {
      result.reason = stopReason(*stop);
      return result;
    }
    const int ci = top.index % grid.width, cj = top.index / grid.width;
    for (int k = 0; k < 8; ++k) {
      const int ni = ci + kDi[k], nj = cj + kDj[k];
      if (!grid.passable(ni, nj)) continue;
      const bool diag = k >= 4;
      // No corner cutting: both cells beside a diagonal step must be passable.
      if (diag && !(grid.passable(ci + kDi[k], cj) && grid.passable(ci, cj + kDj[k]))) continue;
      const auto ni_index = static_cast<std::int32_t>(grid.index(ni, nj));
      if (closed[ni_index]) continue;
      const double step = (diag ? diagonal : straight) * (1.0 + penalty(ni, nj));
      const double candidate = g[top.index] + step;
      if (candidate < g[ni_index]) {
        g[ni_index] = candidate;
        parent[ni_index] = top.index;
        const double h = heuristic(ni, nj);
        open.push({candidate + h, h, ni_index});
      }
    }
  }
  if (!found) {
    result.reason = PlanReason::goal_unreachable;
    return result;
  }
  for (std::int32_t at = goal_index; at != -1; at = parent[at])
    result.cells.push_back({at % grid.width, at / grid.width});
  std::reverse(result.cells.begin(), result.cells.end());
  result.cost = g[goal_index];
  for (std::size_t k = 1; k < result.cells.size(); ++k)
    result.length_m += stepLength(grid, result.cells[k - 1], result.cells[k]);
  return result;
}

}  // namespace okrobot::planning
