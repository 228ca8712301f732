#pragma once
/// Exact nearest neighbours among a fixed set of 3-D points: a k-d tree split at the median of
/// each range's widest axis. For ICP against a map's voxels: FLANN's search of one point (as PCL
/// calls it) enters an OpenMP parallel region per query, and that cost more than the search.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Core>

namespace okrobot::mapping {

class NearestPoints {
 public:
  struct Match {
    std::size_t index;  ///< into the points given to the constructor
    float squared_distance;
  };

  explicit NearestPoints(std::vector<Eigen::Vector3f> points);

  /// The point nearest `query` no farther than `max_distance` (inclusive); nullopt when none is
  /// that near. Of points at the same distance, any one. Thread-safe.
  std::optional<Match> nearest(const Eigen::Vector3f& query,
                               float max_distance = std::numeric_limits<float>::infinity()) const;

  std::size_t size() const noexcept { return points_.size(); }

 private:
  void build(std::size_t lo, std::size_t hi);
  void search(std::size_t lo, std::size_t hi, const Eigen::Vector3f& query, float& bound,
              std::optional<Match>& best) const;

  std::vector<Eigen::Vector3f> points_;  ///< in tree order
  std::vector<std::size_t> index_;       ///< per tree position: the point's index as given
  std::vector<std::uint8_t> axis_;       ///< per tree position: the split axis of the range whose median it is
};

}  // namespace okrobot::mapping
