#include "engine/planning/base_placement.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/core/error.h"
#include "engine/planning/astar.h"

namespace okrobot::planning {

namespace {

void requireNonNegative(double value, const char* field) {
  if (!(value >= 0) || !std::isfinite(value))
    throw Error(Code::invalid_argument,
                std::string("base placement: ") + field + " must be finite and >= 0, got " + std::to_string(value),
                field);
}

}  // namespace

PlacementScore placementScore(const GridView& grid, const GridCell& cell, const Eigen::Vector2d& target_xy,
                              const BasePlacementOptions& options) {
  PlacementScore s;
  const Eigen::Vector2d x = grid.center(cell);
  s.distance_m = (x - target_xy).norm();
  s.standoff = options.standoff_weight * (options.standoff_m - std::min(s.distance_m, options.standoff_m));
  const int w = static_cast<int>(std::floor(options.clearance_window_m / grid.resolution + 1e-9));
  for (int dj = -w; dj <= w; ++dj) {
    for (int di = -w; di <= w; ++di) {
      if (di == 0 && dj == 0) continue;
      const int i = cell.i + di, j = cell.j + dj;
      if (!grid.inside(i, j) || grid.passable(i, j)) continue;
      const double r = grid.resolution * std::hypot(double(di), double(dj));
      s.clearance = std::max(s.clearance, options.clearance_weight_m2 / std::max(r, options.clearance_min_distance_m));
    }
  }
  s.total = s.distance_m + s.standoff + s.clearance;
  return s;
}

double armFacingYaw(const Eigen::Vector2d& base_xy, const Eigen::Vector2d& target_xy, double arm_x_offset_m) {
  const Eigen::Vector2d v = target_xy - base_xy;
  const double bearing = std::atan2(v.y(), v.x());
  const double d = v.norm();
  // In base_link the target must sit at (arm_x_offset, -sqrt(d^2 - offset^2)): its bearing there
  // is alpha = -acos(offset / d), and yaw = bearing - alpha. With no offset alpha = -pi/2.
  double alpha = -M_PI / 2;
  if (arm_x_offset_m != 0.0 && d > std::abs(arm_x_offset_m)) alpha = -std::acos(arm_x_offset_m / d);
  return wrapAngle(bearing - alpha);
}

std::vector<std::uint8_t> reachableFrom(const GridView& grid, const GridCell& start) {
  const std::size_t n = static_cast<std::size_t>(grid.width) * static_cast<std::size_t>(grid.height);
  std::vector<std::uint8_t> seen(n, 0);
  if (!grid.passable(start)) return seen;
  std::vector<GridCell> stack{start};
  seen[grid.index(start.i, start.j)] = 1;
  while (!stack.empty()) {
    const GridCell c = stack.back();
    stack.pop_back();
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        if (di == 0 && dj == 0) continue;
        const int i = c.i + di, j = c.j + dj;
        if (!grid.passable(i, j) || seen[grid.index(i, j)]) continue;
        if (di != 0 && dj != 0 && !(grid.passable(c.i + di, c.j) && grid.passable(c.i, c.j + dj))) continue;
        seen[grid.index(i, j)] = 1;
        stack.push_back({i, j});
      }
    }
  }
  return seen;
}

std::vector<BasePlacement> rankPlacements(const GridView& grid, const Eigen::Vector2d& target_xy, const Pose2D& start,
                                          const BasePlacementOptions& options, std::size_t limit,
                                          PlanReason* reason_out) {
  requireNonNegative(options.standoff_m, "standoff_m");
  requireNonNegative(options.standoff_weight, "standoff_weight");
  requireNonNegative(options.clearance_weight_m2, "clearance_weight_m2");
  requireNonNegative(options.clearance_min_distance_m, "clearance_min_distance_m");
  requireNonNegative(options.clearance_window_m, "clearance_window_m");
  requireNonNegative(options.max_distance_m, "max_distance_m");
  requireNonNegative(options.start_snap_radius_m, "start_snap_radius_m");
  if (!target_xy.allFinite()) throw Error(Code::invalid_argument, "base placement: target is not finite", "target");
  auto fail = [&](PlanReason r) {
    if (reason_out) *reason_out = r;
    return std::vector<BasePlacement>{};
  };
  const GridCell start_cell = grid.cellOf({start.x, start.y});
  if (!grid.inside(start_cell)) return fail(PlanReason::start_outside_grid);
  const auto snapped = nearestPassableCell(grid, start_cell, options.start_snap_radius_m);
  if (!snapped) return fail(PlanReason::start_blocked);
  const std::vector<std::uint8_t> reachable = reachableFrom(grid, *snapped);
  // Only the cells whose centres can lie within max_distance_m of the target.
  const GridCell t = grid.cellOf(target_xy);
  const int r = static_cast<int>(std::ceil(options.max_distance_m / grid.resolution)) + 1;
  const int j0 = std::max(t.j - r, 0), j1 = std::min(t.j + r, grid.height - 1);
  const int i0 = std::max(t.i - r, 0), i1 = std::min(t.i + r, grid.width - 1);
  std::vector<BasePlacement> all;
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      if (!reachable[grid.index(i, j)]) continue;
      if (options.stand_states && options.stand_states[grid.index(i, j)] != mapping::CellState::free) continue;
      if ((grid.center({i, j}) - target_xy).norm() > options.max_distance_m) continue;
      BasePlacement p;
      p.cell = {i, j};
      p.score = placementScore(grid, p.cell, target_xy, options);
      const Eigen::Vector2d xy = grid.center(p.cell);
      p.pose = {xy.x(), xy.y(), armFacingYaw(xy, target_xy, options.arm_x_offset_m)};
      all.push_back(p);
    }
  }
  if (all.empty()) return fail(PlanReason::no_free_cell_near_target);
  // Best first; scores are compared in whole nanometres so that equal distances rounded
  // differently tie, and ties keep the (j, i) order they were found in.
  auto key = [](const BasePlacement& p) { return std::llround(p.score.total * 1e9); };
  std::stable_sort(all.begin(), all.end(),
                   [&](const BasePlacement& a, const BasePlacement& b) { return key(a) < key(b); });
  for (auto& p : all) p.candidates = all.size();
  if (all.size() > limit) all.resize(limit);
  if (reason_out) *reason_out = PlanReason::ok;
  return all;
}

BasePlacement placeBase(const GridView& grid, const Eigen::Vector2d& target_xy, const Pose2D& start,
                        const BasePlacementOptions& options) {
  PlanReason reason = PlanReason::ok;
  const std::vector<BasePlacement> ranked = rankPlacements(grid, target_xy, start, options, 1, &reason);
  if (ranked.empty()) {
    BasePlacement out;
    out.reason = reason;
    return out;
  }
  return ranked.front();
}

ReachablePlacement placeBaseWithinReach(const GridView& grid, const Eigen::Vector3d& target_map, const Pose2D& start,
                                        const model::StretchIk& ik, const BasePlacementOptions& options,
                                        std::size_t max_candidates) {
  ReachablePlacement out;
  PlanReason reason = PlanReason::ok;
  const std::vector<BasePlacement> ranked =
      rankPlacements(grid, target_map.head<2>(), start, options, std::max<std::size_t>(max_candidates, 1), &reason);
  if (ranked.empty()) {
    out.placement.reason = reason;
    return out;
  }
  for (const BasePlacement& p : ranked) {
    // The target in base_link at this pose: rotate the map offset by -yaw; z is height over the floor.
    const double c = std::cos(p.pose.yaw), s = std::sin(p.pose.yaw);
    const double dx = target_map.x() - p.pose.x, dy = target_map.y() - p.pose.y;
    const model::IkSolution sol = ik.solve({Eigen::Vector3d(c * dx + s * dy, -s * dx + c * dy, target_map.z()), std::nullopt});
    ++out.tried;
    if (out.tried == 1 || sol.ok()) out.ik = sol;
    if (sol.ok()) {
      out.placement = p;
      return out;
    }
  }
  out.placement = ranked.front();
  out.placement.reason = PlanReason::target_out_of_reach;
  return out;
}

}  // namespace okrobot::planning
