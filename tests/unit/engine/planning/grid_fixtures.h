#pragma once
// Hand-built obstacle grids for the planning tests. Text rows are read top to bottom as j = 0, 1,
// ...; '.' free, '#' obstacle, '?' unexplored. `cells` and `inflated` get the same states (the
// tests play the inflation's part themselves).

#include <random>
#include <string>
#include <vector>

#include "engine/mapping/obstacle_grid.h"

namespace okrobot::planning::test {

inline mapping::ObstacleGrid gridFromText(const std::vector<std::string>& rows, double resolution = 0.1) {
  mapping::ObstacleGrid g;
  g.resolution = resolution;
  g.height = static_cast<int>(rows.size());
  g.width = rows.empty() ? 0 : static_cast<int>(rows[0].size());
  g.cells.resize(static_cast<std::size_t>(g.width) * g.height);
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const char c = rows[j].at(i);
      g.cells[g.index(i, j)] = c == '#'   ? mapping::CellState::obstacle
                               : c == '?' ? mapping::CellState::unexplored
                                          : mapping::CellState::free;
    }
  g.inflated = g.cells;
  return g;
}

inline mapping::ObstacleGrid openGrid(int width, int height, double resolution = 0.1) {
  return gridFromText(std::vector<std::string>(height, std::string(width, '.')), resolution);
}

inline void setBlocked(mapping::ObstacleGrid& g, int i, int j) {
  g.cells[g.index(i, j)] = mapping::CellState::obstacle;
  g.inflated[g.index(i, j)] = mapping::CellState::obstacle;
}

inline mapping::ObstacleGrid randomGrid(std::mt19937& rng, int width, int height, double obstacle_fraction) {
  mapping::ObstacleGrid g = openGrid(width, height);
  std::bernoulli_distribution blocked(obstacle_fraction);
  for (int j = 0; j < height; ++j)
    for (int i = 0; i < width; ++i)
      if (blocked(rng)) setBlocked(g, i, j);
  return g;
}

}  // namespace okrobot::planning::test
