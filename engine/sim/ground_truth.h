#pragma once
/// Ground-truth 2-D occupancy of a synthetic home, for scoring the mapping stage and for planning
/// the scan walk: which floor cells hold an obstacle between two heights over the floor.

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/sim/scene.h"

namespace okrobot::sim {

/// Cell values of an OccupancyGrid.
enum class Cell : std::uint8_t {
  free = 0,      ///< floor with nothing in the height band
  occupied = 1,  ///< some part (walls included) overlaps the cell within the height band
  outside = 2,   ///< not part of the home's floor
};

/// A row-major grid over the scene's world x-y plane. Cell (i, j) covers
/// [origin.x + i*res, origin.x + (i+1)*res) x [origin.y + j*res, ...); row j = y index.
struct OccupancyGrid {
  double resolution = 0.1;                          ///< cell size, metres
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< world x, y of the corner of cell (0, 0)
  int width = 0;                                    ///< cells along x
  int height = 0;                                   ///< cells along y
  std::vector<Cell> cells;                          ///< width * height, index j * width + i

  Cell at(int i, int j) const { return cells[static_cast<std::size_t>(j) * width + i]; }
  bool inside(int i, int j) const { return i >= 0 && j >= 0 && i < width && j < height; }
  /// World x, y of the centre of cell (i, j).
  Eigen::Vector2d center(int i, int j) const {
    return origin + resolution * Eigen::Vector2d(i + 0.5, j + 0.5);
  }
  /// Cell containing world (x, y) (may be outside the grid; check with inside()).
  Eigen::Vector2i cellOf(const Eigen::Vector2d& xy) const {
    const Eigen::Vector2d q = (xy - origin) / resolution;
    return {static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y()))};
  }
};

/// Options of groundTruthGrid.
struct GridOptions {
  double resolution = 0.1;  ///< metres per cell
  double z_min = 0.1;       ///< obstacle band over the floor: parts reaching into [z_min, z_max] count
  double z_max = 1.5;
  std::uint16_t ignore_id = kNoInstance;  ///< one object to leave out
};

/// The true occupancy of `scene`, exact for boxes and round parts (a cell is occupied when the
/// part's footprint overlaps the cell square). Throws Error(invalid_argument) for a bad resolution
/// or band. Thread-safe.
OccupancyGrid groundTruthGrid(const Scene& scene, const GridOptions& options = {});

/// Greyscale PNG bytes of the grid, one pixel per cell, north (+y) up: free 255, occupied 0,
/// outside 128.
std::vector<std::uint8_t> gridToPng(const OccupancyGrid& grid);

/// JSON text: {"resolution", "origin": [x, y], "width", "height", "frame", "legend",
/// "rows": ["..."]} with one string per row j (y index, 0 first) of '.' free, '#' occupied, ' ' outside.
std::string gridToJson(const OccupancyGrid& grid);

}  // namespace okrobot::sim
