// Live obstacle-grid updates from head-camera points.
#include "engine/task/live_map.h"

#include <algorithm>
#include <cmath>

namespace okrobot::task {

LiveGrid::LiveGrid(const mapping::ObstacleGrid& map_grid, const LiveGridOptions& options)
    : grid_(map_grid), options_(options) {}

LiveGridChange LiveGrid::update(const std::vector<Eigen::Vector3d>& points_map, const Eigen::Vector3d& camera_map,
                               const BlindDisc& blind) {
  LiveGridChange change;
  if (grid_.width <= 0 || grid_.height <= 0) return change;
  // Rays from a camera cannot see through a column above the camera's own height: the
  // see-through test covers the band up to it.
  const double top = std::min(options_.obstacle_max_z, camera_map.z() - 0.05);
  const int slices = std::max(1, static_cast<int>(std::ceil((top - options_.obstacle_min_z) / options_.slice_m)));
  const std::size_t cells = grid_.cells.size();
  std::vector<std::uint16_t> hits(cells, 0), floor_hits(cells, 0);
  std::vector<std::uint32_t> seen(cells, 0);  // bit k: slice k seen through
  const std::uint32_t all_slices = slices >= 32 ? 0xffffffffu : ((1u << slices) - 1u);
  for (const auto& p : points_map) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d ray = p - camera_map;
    const double length = ray.norm();
    if (length < 1e-3 || length > options_.max_range_m) continue;
    const Eigen::Vector2i c = grid_.cellOf(p.head<2>());
    if (!grid_.inside(c.x(), c.y())) continue;
    const std::size_t end_index = grid_.index(c.x(), c.y());
    if (p.z() >= options_.obstacle_min_z && p.z() <= options_.obstacle_max_z) {
      if (hits[end_index] < 0xffff) ++hits[end_index];
    } else if (p.z() <= options_.floor_max_z) {
      if (floor_hits[end_index] < 0xffff) ++floor_hits[end_index];
    }
    // Walk the ray (stopping short of the point): every band slice it crosses in a cell is empty there.
    const int steps = static_cast<int>(length / options_.step_m);
    for (int s = 1; s < steps - 1; ++s) {
      const Eigen::Vector3d q = camera_map + ray * (static_cast<double>(s) / steps);
      if (q.z() < options_.obstacle_min_z || q.z() > top) continue;
      const Eigen::Vector2i qc = grid_.cellOf(q.head<2>());
      if (!grid_.inside(qc.x(), qc.y())) continue;
      const int slice = std::clamp(static_cast<int>((q.z() - options_.obstacle_min_z) / options_.slice_m), 0, slices - 1);
      if (slice < 32) seen[grid_.index(qc.x(), qc.y())] |= 1u << slice;
    }
  }
  // A cell reaches into the blind disc when its centre is within the radius and half a diagonal.
  const double blind_reach = blind.radius_m > 0 ? blind.radius_m + grid_.resolution * M_SQRT1_2 : -1.0;
  for (std::size_t k = 0; k < cells; ++k) {
    auto& state = grid_.cells[k];
    const bool in_blind =
        blind_reach > 0 &&
        (grid_.center(static_cast<int>(k % grid_.width), static_cast<int>(k / grid_.width)) - blind.center).norm() <
            blind_reach;
    if (hits[k] >= options_.min_hits) {
      if (state != mapping::CellState::obstacle) {
        state = mapping::CellState::obstacle;
        ++change.added;
      }
    } else if (hits[k] == 0 && !in_blind && state == mapping::CellState::obstacle &&
               (seen[k] & all_slices) == all_slices) {
      state = mapping::CellState::free;
      ++change.cleared;
    } else if (hits[k] == 0 && state == mapping::CellState::unexplored && floor_hits[k] >= options_.min_hits) {
      state = mapping::CellState::free;
      ++change.explored;
    }
  }
  if (change.changed()) {
    grid_.inflated = mapping::inflateObstacles(grid_, grid_.inflation_radius);
    grid_.largest_free_region_cells = mapping::largestFreeRegion(grid_.inflated, grid_.width, grid_.height);
    ++version_;
  }
  return change;
}

}  // namespace okrobot::task
