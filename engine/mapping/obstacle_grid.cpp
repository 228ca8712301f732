#include "engine/mapping/obstacle_grid.h"

#include <algorithm>
#include <deque>

namespace okrobot::mapping {

std::vector<CellState> inflateObstacles(const ObstacleGrid& grid, double radius) {
  std::vector<CellState> out = grid.cells;
  if (grid.width <= 0 || grid.height <= 0 || radius <= 0) return out;
  // The disc's cell offsets: every (di, dj) whose centre distance is within the radius. Centre to
  // centre distance makes the disc symmetric under x/y mirroring and 90-degree turns.
  const int r = static_cast<int>(std::floor(radius / grid.resolution + 1e-9));
  const double r2 = (radius / grid.resolution) * (radius / grid.resolution) + 1e-9;
  std::vector<std::pair<int, int>> disc;
  for (int dj = -r; dj <= r; ++dj)
    for (int di = -r; di <= r; ++di)
      if (di * di + dj * dj <= r2) disc.emplace_back(di, dj);
  for (int j = 0; j < grid.height; ++j) {
    for (int i = 0; i < grid.width; ++i) {
      if (grid.cells[grid.index(i, j)] != CellState::obstacle) continue;
      for (const auto& [di, dj] : disc) {
        const int a = i + di, b = j + dj;
        if (!grid.inside(a, b)) continue;
        CellState& c = out[grid.index(a, b)];
        if (c == CellState::free) c = CellState::obstacle;
      }
    }
  }
  return out;
}

std::int64_t largestFreeRegion(const std::vector<CellState>& states, int width, int height) {
  if (width <= 0 || height <= 0) return 0;
  std::vector<std::uint8_t> seen(states.size(), 0);
  std::int64_t best = 0;
  std::vector<int> stack;
  for (int start = 0; start < width * height; ++start) {
    if (seen[start] || states[start] != CellState::free) continue;
    std::int64_t size = 0;
    stack.assign(1, start);
    seen[start] = 1;
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      ++size;
      const int i = c % width, j = c / width;
      const int next[4][2] = {{i - 1, j}, {i + 1, j}, {i, j - 1}, {i, j + 1}};
      for (const auto& n : next) {
        if (n[0] < 0 || n[1] < 0 || n[0] >= width || n[1] >= height) continue;
        const int k = n[1] * width + n[0];
        if (seen[k] || states[k] != CellState::free) continue;
        seen[k] = 1;
        stack.push_back(k);
      }
    }
    best = std::max(best, size);
  }
  return best;
}

}  // namespace okrobot::mapping
