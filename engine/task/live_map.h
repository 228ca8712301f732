#pragma once
/// The obstacle grid a job plans on, kept up to date from head-camera frames (the paper's
/// "static map" open problem): cells where the camera sees points in the obstacle band become
/// obstacles (a chair pushed into a doorway), and obstacle cells whose whole band (up to the camera height) the camera sees
/// through, with nothing in it, become free (a chair taken away). Starts as a copy of the map's
/// grid; the map file itself is never changed.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/mapping/obstacle_grid.h"

namespace okrobot::task {

/// Knobs of LiveGrid::update.
struct LiveGridOptions {
  double obstacle_min_z = 0.1;   ///< obstacle band over the floor, metres (the map's options)
  double obstacle_max_z = 1.5;
  double floor_max_z = 0.04;     ///< points below this are floor
  int min_hits = 4;              ///< band points in one cell (one frame) that make it an obstacle
  double slice_m = 0.1;          ///< height slices of the see-through test
  double max_range_m = 3.0;      ///< points farther from the camera are not used
  double step_m = 0.05;          ///< ray-walk step of the see-through test
};

/// Counts of one update.
struct LiveGridChange {
  int added = 0;    ///< cells that became obstacles
  int cleared = 0;  ///< obstacle cells that became free
  int explored = 0; ///< unexplored cells that became free (floor seen)
  bool changed() const noexcept { return added + cleared + explored > 0; }
};

/// A disc (map frame) whose points the caller left out (the robot itself and what it carries).
struct BlindDisc {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius_m = 0;  ///< 0: none
};

/// A job's grid. Not thread-safe (one job owns it).
class LiveGrid {
 public:
  LiveGrid(const mapping::ObstacleGrid& map_grid, const LiveGridOptions& options = {});

  /// Folds one frame's points (map frame, z up from the floor) seen from `camera_map` into the
  /// grid, re-inflating when something changed. No cell reaching into `blind` is cleared: its
  /// points were left out, so rays crossing it to the floor beyond would clear the furniture
  /// beside the robot (seed 2's chair, 0.3 m from base_link, which the base then turned into).
  LiveGridChange update(const std::vector<Eigen::Vector3d>& points_map, const Eigen::Vector3d& camera_map,
                        const BlindDisc& blind = {});

  const mapping::ObstacleGrid& grid() const noexcept { return grid_; }
  /// Bumped by every update that changed a cell (planners rebuild when it moves).
  std::uint64_t version() const noexcept { return version_; }

 private:
  mapping::ObstacleGrid grid_;
  LiveGridOptions options_;
  std::uint64_t version_ = 0;
};

}  // namespace okrobot::task
