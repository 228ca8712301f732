#include "engine/manipulation/antipodal.h"

#include <algorithm>
#include <cmath>

namespace okrobot::manipulation {

double antipodality(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& q,
                    const Eigen::Vector3d& m) {
  const Eigen::Vector3d r = q - p;
  const double len = r.norm();
  if (len <= 0) return 0.0;
  const Eigen::Vector3d e = r / len;
  return std::min(std::abs(n.dot(e)), std::abs(m.dot(e)));
}

std::vector<AntipodalPair> findAntipodalPairs(const std::vector<Eigen::Vector3d>& points,
                                              const std::vector<Eigen::Vector3d>& normals,
                                              const AntipodalOptions& options) {
  std::vector<AntipodalPair> pairs;
  const std::size_t n = std::min(points.size(), normals.size());
  if (n < 2 || options.seeds <= 0) return pairs;
  const double min_cos = std::cos(options.max_angle);
  const std::size_t stride = std::max<std::size_t>(1, n / std::size_t(options.seeds));
  const double min2 = options.min_width * options.min_width, max2 = options.max_width * options.max_width;
  for (std::size_t i = 0; i < n; i += stride) {
    if (normals[i].squaredNorm() == 0) continue;
    AntipodalPair best;
    for (std::size_t j = 0; j < n; ++j) {
      const Eigen::Vector3d r = points[j] - points[i];
      const double d2 = r.squaredNorm();
      if (d2 < min2 || d2 > max2 || normals[j].squaredNorm() == 0) continue;
      // Cheap test on the seed's normal first: most points fail it.
      const double len = std::sqrt(d2);
      if (std::abs(normals[i].dot(r)) < min_cos * len) continue;
      const double a = antipodality(points[i], normals[i], points[j], normals[j]);
      if (a >= min_cos && a > best.antipodality) {
        best.first = int(i);
        best.second = int(j);
        best.antipodality = a;
        best.width = len;
        best.closing = r / len;
        best.center = 0.5 * (points[i] + points[j]);
      }
    }
    if (best.first >= 0) pairs.push_back(best);
  }
  std::stable_sort(pairs.begin(), pairs.end(),
            [](const AntipodalPair& a, const AntipodalPair& b) { return a.antipodality > b.antipodality; });
  if (options.max_pairs >= 0 && int(pairs.size()) > options.max_pairs) pairs.resize(std::size_t(options.max_pairs));
  return pairs;
}

}  // namespace okrobot::manipulation
