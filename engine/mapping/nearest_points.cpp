#include "engine/mapping/nearest_points.h"

#include <algorithm>
#include <numeric>
#include <utility>

namespace okrobot::mapping {

namespace {

constexpr std::size_t kLeaf = 8;  ///< ranges this small are scanned, not split

}  // namespace

NearestPoints::NearestPoints(std::vector<Eigen::Vector3f> points) : points_(std::move(points)) {
  index_.resize(points_.size());
  std::iota(index_.begin(), index_.end(), std::size_t{0});
  axis_.assign(points_.size(), 0);
  build(0, points_.size());
}

void NearestPoints::build(std::size_t lo, std::size_t hi) {
  if (hi - lo <= kLeaf) return;
  Eigen::Vector3f min = points_[lo], max = points_[lo];
  for (std::size_t k = lo + 1; k < hi; ++k) {
    min = min.cwiseMin(points_[k]);
    max = max.cwiseMax(points_[k]);
  }
  int axis = 0;
  (max - min).maxCoeff(&axis);
  const std::size_t mid = lo + (hi - lo) / 2;
  // Order positions lo..hi by the axis, the median at mid; points and indices move together.
  std::vector<std::size_t> order(hi - lo);
  std::iota(order.begin(), order.end(), lo);
  std::nth_element(order.begin(), order.begin() + static_cast<long>(mid - lo), order.end(),
                   [&](std::size_t a, std::size_t b) { return points_[a][axis] < points_[b][axis]; });
  std::vector<Eigen::Vector3f> points(hi - lo);
  std::vector<std::size_t> index(hi - lo);
  for (std::size_t k = 0; k < order.size(); ++k) {
    points[k] = points_[order[k]];
    index[k] = index_[order[k]];
  }
  std::copy(points.begin(), points.end(), points_.begin() + static_cast<long>(lo));
  std::copy(index.begin(), index.end(), index_.begin() + static_cast<long>(lo));
  axis_[mid] = static_cast<std::uint8_t>(axis);
  build(lo, mid);
  build(mid + 1, hi);
}

std::optional<NearestPoints::Match> NearestPoints::nearest(const Eigen::Vector3f& query, float max_distance) const {
  std::optional<Match> best;
  if (!(max_distance >= 0)) return best;
  float bound = max_distance * max_distance;
  search(0, points_.size(), query, bound, best);
  return best;
}

void NearestPoints::search(std::size_t lo, std::size_t hi, const Eigen::Vector3f& query, float& bound,
                           std::optional<Match>& best) const {
  // A point is taken when nearer than the best so far, or (none yet) within the bound itself.
  const auto consider = [&](std::size_t k) {
    const float d2 = (points_[k] - query).squaredNorm();
    if (d2 < bound || (!best && d2 <= bound)) {
      bound = d2;
      best = Match{index_[k], d2};
    }
  };
  if (hi - lo <= kLeaf) {
    for (std::size_t k = lo; k < hi; ++k) consider(k);
    return;
  }
  const std::size_t mid = lo + (hi - lo) / 2;
  const int axis = axis_[mid];
  const float diff = query[axis] - points_[mid][axis];
  consider(mid);
  // The half the query lies in first, the other only where it can hold a nearer point.
  if (diff < 0) {
    search(lo, mid, query, bound, best);
    if (diff * diff <= bound) search(mid + 1, hi, query, bound, best);
  } else {
    search(mid + 1, hi, query, bound, best);
    if (diff * diff <= bound) search(lo, mid, query, bound, best);
  }
}

}  // namespace okrobot::mapping
