#pragma once
/// The 2-D obstacle grid every navigation plan uses: 10 cm cells over the map frame's floor
/// (z up, floor at z = 0), three states, and the same grid with obstacles inflated by the robot's
/// radius. A plain value; planners take it by const reference.

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace okrobot::mapping {

/// State of one cell.
enum class CellState : std::uint8_t {
  free = 0,        ///< floor seen, nothing in the obstacle band
  obstacle = 1,    ///< enough points in the obstacle band (after inflation: or within the radius)
  unexplored = 2,  ///< no floor and no obstacle seen: not navigable either
};

/// Row-major grid over the map frame's x-y plane. Cell (i, j) covers
/// [origin.x + i*resolution, origin.x + (i+1)*resolution) x [origin.y + j*resolution, ...);
/// row j is the y index (north = +y).
struct ObstacleGrid {
  double resolution = 0.1;                           ///< cell size, metres
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< map x, y of the corner of cell (0, 0)
  int width = 0;                                     ///< cells along x
  int height = 0;                                    ///< cells along y
  /// What was observed, width * height, index j * width + i.
  std::vector<CellState> cells;
  /// `cells` with every obstacle grown by `inflation_radius` (a symmetric disc: a free cell whose
  /// centre lies within the radius of an obstacle cell's centre becomes obstacle). Planners use
  /// this one; unexplored cells stay unexplored.
  std::vector<CellState> inflated;
  double inflation_radius = 0.2;                     ///< metres
  /// Cells of the largest 4-connected region of free cells in `inflated` (where the robot can go).
  std::int64_t largest_free_region_cells = 0;

  std::size_t index(int i, int j) const noexcept { return static_cast<std::size_t>(j) * width + i; }
  bool inside(int i, int j) const noexcept { return i >= 0 && j >= 0 && i < width && j < height; }
  CellState at(int i, int j) const { return cells[index(i, j)]; }
  CellState inflatedAt(int i, int j) const { return inflated[index(i, j)]; }
  /// Map x, y of the centre of cell (i, j).
  Eigen::Vector2d center(int i, int j) const {
    return origin + resolution * Eigen::Vector2d(i + 0.5, j + 0.5);
  }
  /// Cell containing map (x, y) (may be outside the grid; check with inside()).
  Eigen::Vector2i cellOf(const Eigen::Vector2d& xy) const {
    const Eigen::Vector2d q = (xy - origin) / resolution;
    return {static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y()))};
  }
};

/// `cells` with obstacles grown by a disc of `radius` metres (symmetric in every direction; the
/// public OK-Robot code grows i-2..i+1, a lopsided bug this avoids). Unexplored cells unchanged.
std::vector<CellState> inflateObstacles(const ObstacleGrid& grid, double radius);

/// Size (cells) of the largest 4-connected region of `free` cells in `states` (width x height).
std::int64_t largestFreeRegion(const std::vector<CellState>& states, int width, int height);

}  // namespace okrobot::mapping
