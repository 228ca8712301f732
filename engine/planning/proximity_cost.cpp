#include "engine/planning/proximity_cost.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/core/error.h"

namespace okrobot::planning {

namespace {

void requireNonNegative(double value, const char* field) {
  if (!(value >= 0) || !std::isfinite(value))
    throw Error(Code::invalid_argument,
                std::string("proximity cost: ") + field + " must be finite and >= 0, got " + std::to_string(value),
                field);
}

}  // namespace

ProximityCost::ProximityCost(const GridView& grid, const ProximityCostOptions& options)
    : width_(grid.width), height_(grid.height), options_(options) {
  requireNonNegative(options.weight_m, "weight_m");
  requireNonNegative(options.min_distance_m, "min_distance_m");
  requireNonNegative(options.range_m, "range_m");
  const std::size_t n = static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  distance_.assign(n, std::numeric_limits<float>::infinity());
  penalty_.assign(n, 0.0f);
  const int r = static_cast<int>(std::floor(options.range_m / grid.resolution + 1e-9));
  const double r2 = (options.range_m / grid.resolution) * (options.range_m / grid.resolution);
  // Stamp the window around every non-free cell that touches a free one. The nearest non-free
  // cell of a free cell always has a free 8-neighbour (its neighbour towards the free cell is
  // closer, so it would otherwise not be the nearest), so interior obstacle cells can be skipped.
  for (int j = 0; j < height_; ++j) {
    for (int i = 0; i < width_; ++i) {
      if (grid.passable(i, j)) continue;
      distance_[index(i, j)] = 0;
      bool border = false;
      for (int dj = -1; dj <= 1 && !border; ++dj)
        for (int di = -1; di <= 1 && !border; ++di) border = grid.passable(i + di, j + dj);
      if (!border) continue;
      for (int dj = -r; dj <= r; ++dj) {
        for (int di = -r; di <= r; ++di) {
          const double d2 = double(di) * di + double(dj) * dj;
          if (d2 > r2 + 1e-9 || !grid.passable(i + di, j + dj)) continue;
          float& d = distance_[index(i + di, j + dj)];
          d = std::min(d, static_cast<float>(std::sqrt(d2) * grid.resolution));
        }
      }
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    const float d = distance_[k];
    if (d > 0 && std::isfinite(d))
      penalty_[k] = static_cast<float>(options.weight_m / std::max<double>(d, options.min_distance_m));
  }
}

CellCost ProximityCost::function() const {
  return [this](int i, int j) { return static_cast<double>(penalty_[index(i, j)]); };
}

}  // namespace okrobot::planning
