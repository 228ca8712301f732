// Planar ICP of head-camera points against the map's voxel cloud. PCL stays in this file.
#include "engine/task/localizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include <pcl/common/transforms.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_2D.h>
#include <pcl/search/kdtree.h>

#include "engine/mapping/nearest_points.h"
#include "engine/mapping/voxel_map.h"

namespace okrobot::task {

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

Cloud::Ptr toCloud(const std::vector<Eigen::Vector3d>& points, const Transform2D& T) {
  auto cloud = std::make_shared<Cloud>();
  cloud->reserve(points.size());
  for (const auto& p : points) {
    const Eigen::Vector2d q = T.apply(Eigen::Vector2d(p.x(), p.y()));
    cloud->push_back(pcl::PointXYZ(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(p.z())));
  }
  return cloud;
}

/// ICP's correspondences: each source point's nearest map point within the pass's distance, as
/// PCL's CorrespondenceEstimation finds them, on mapping::NearestPoints instead of FLANN (which
/// entered an OpenMP region per point: most of a task's CPU time went there).
class NearestCorrespondences : public pcl::registration::CorrespondenceEstimationBase<pcl::PointXYZ, pcl::PointXYZ, float> {
 public:
  explicit NearestCorrespondences(std::shared_ptr<const mapping::NearestPoints> target)
      : target_points_(std::move(target)) {
    corr_name_ = "NearestCorrespondences";
  }

  void determineCorrespondences(pcl::Correspondences& out, double max_distance) override {
    out.clear();
    if (!pcl::PCLBase<pcl::PointXYZ>::initCompute()) return;  // the source's indices (not the base's FLANN tree)
    out.reserve(indices_->size());
    const auto limit = static_cast<float>(std::min<double>(max_distance, std::numeric_limits<float>::max()));
    for (const auto idx : *indices_) {
      const pcl::PointXYZ& p = (*input_)[idx];
      if (const auto m = target_points_->nearest(Eigen::Vector3f(p.x, p.y, p.z), limit))
        out.emplace_back(idx, static_cast<int>(m->index), m->squared_distance);
    }
    deinitCompute();
  }

  /// ICP asks for these only when told to use reciprocal correspondences (this file never does).
  void determineReciprocalCorrespondences(pcl::Correspondences& out, double max_distance) override {
    determineCorrespondences(out, max_distance);
  }

  Ptr clone() const override { return std::make_shared<NearestCorrespondences>(*this); }

 private:
  std::shared_ptr<const mapping::NearestPoints> target_points_;
};

/// Mean nearest-neighbour distance of the inliers and the inlier fraction.
std::pair<double, double> fitness(const Cloud& source, const mapping::NearestPoints& tree, double inlier_m) {
  double sum = 0;
  int inliers = 0;
  for (const auto& p : source)
    if (const auto m = tree.nearest(Eigen::Vector3f(p.x, p.y, p.z), static_cast<float>(inlier_m))) {
      sum += std::sqrt(static_cast<double>(m->squared_distance));
      ++inliers;
    }
  if (source.empty()) return {0.0, 0.0};
  return {inliers > 0 ? sum / inliers : 0.0, static_cast<double>(inliers) / static_cast<double>(source.size())};
}

}  // namespace

LocalizationResult refineAlignment(const mapping::VoxelMap& map, const std::vector<Eigen::Vector3d>& points_odom,
                                   const Transform2D& map_from_odom, const Eigen::Vector2d& robot_map_xy,
                                   const LocalizerOptions& options) {
  LocalizationResult result;
  result.map_from_odom = map_from_odom;
  // The floor carries no planar information and dominates a downward-looking camera: leave out
  // points near it (both clouds), keep structure up to the ceiling.
  std::vector<Eigen::Vector3d> source_points;
  source_points.reserve(points_odom.size());
  for (const auto& p : points_odom)
    if (p.allFinite() && p.z() > 0.08 && p.z() < 2.2) source_points.push_back(p);
  result.points = static_cast<int>(source_points.size());
  auto target = std::make_shared<Cloud>();
  const double range = options.max_range_m + 1.0;
  for (const auto& v : map.voxels) {
    if (v.position.z() < 0.08 || v.position.z() > 2.2) continue;
    if ((v.position.head<2>().cast<double>() - robot_map_xy).norm() > range) continue;
    target->push_back(pcl::PointXYZ(v.position.x(), v.position.y(), v.position.z()));
  }
  if (result.points < options.min_points || target->size() < static_cast<std::size_t>(options.min_points)) {
    std::ostringstream m;
    m << "too little structure to localise: " << result.points << " camera points, " << target->size()
      << " map points (need " << options.min_points << ")";
    result.message = m.str();
    return result;
  }
  std::vector<Eigen::Vector3f> target_points;
  target_points.reserve(target->size());
  for (const auto& p : *target) target_points.emplace_back(p.x, p.y, p.z);
  const auto nearest = std::make_shared<const mapping::NearestPoints>(std::move(target_points));
  const mapping::NearestPoints& tree = *nearest;
  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setCorrespondenceEstimation(std::make_shared<NearestCorrespondences>(nearest));
  // Registration would build its own FLANN tree over the target for the estimation above, which
  // never reads it: an empty one, never built.
  icp.setSearchMethodTarget(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>(), true);
  icp.setTransformationEstimation(
      std::make_shared<pcl::registration::TransformationEstimation2D<pcl::PointXYZ, pcl::PointXYZ>>());
  icp.setInputTarget(target);
  icp.setMaximumIterations(options.iterations_per_pass);
  icp.setTransformationEpsilon(1e-8);
  icp.setEuclideanFitnessEpsilon(1e-8);
  const Cloud::Ptr source = toCloud(source_points, map_from_odom);
  // Starts are compared on a thinned cloud (at most 3000 points); the best is refined with all.
  Cloud::Ptr thin = source;
  if (source->size() > 3000) {
    thin = std::make_shared<Cloud>();
    const std::size_t stride = (source->size() + 2999) / 3000;
    for (std::size_t k = 0; k < source->size(); k += stride) thin->push_back((*source)[k]);
  }
  auto run = [&](const Cloud::Ptr& cloud, Eigen::Matrix4f guess) {
    Cloud aligned;
    for (double distance_m : options.max_correspondence_m) {
      icp.setMaxCorrespondenceDistance(distance_m);
      icp.setInputSource(cloud);
      icp.align(aligned, guess);
      if (icp.hasConverged()) guess = icp.getFinalTransformation();
    }
    return guess;
  };
  // Starts: the given alignment, then the robot moved and turned about itself by the offsets.
  std::vector<Eigen::Vector3d> starts = {Eigen::Vector3d::Zero()};
  if (options.multi_start_m > 0)
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        if (i != 0 || j != 0) starts.emplace_back(i * options.multi_start_m, j * options.multi_start_m, 0.0);
  if (options.multi_start_rad > 0) {
    starts.emplace_back(0.0, 0.0, options.multi_start_rad);
    starts.emplace_back(0.0, 0.0, -options.multi_start_rad);
  }
  Eigen::Matrix4f total = Eigen::Matrix4f::Identity();
  double best_fraction = -1, best_fit = 0;
  for (const Eigen::Vector3d& offset : starts) {
    // Turn by offset.z() about the robot, then move by offset.xy(), as a map-frame transform.
    const double c = std::cos(offset.z()), s = std::sin(offset.z());
    const Eigen::Vector2d about = robot_map_xy;
    Eigen::Matrix4f guess = Eigen::Matrix4f::Identity();
    guess(0, 0) = static_cast<float>(c);
    guess(0, 1) = static_cast<float>(-s);
    guess(1, 0) = static_cast<float>(s);
    guess(1, 1) = static_cast<float>(c);
    guess(0, 3) = static_cast<float>(about.x() - (c * about.x() - s * about.y()) + offset.x());
    guess(1, 3) = static_cast<float>(about.y() - (s * about.x() + c * about.y()) + offset.y());
    if (starts.size() == 1) {
      total = run(source, guess);
      break;
    }
    guess = run(thin, guess);
    Cloud moved;
    pcl::transformPointCloud(*thin, moved, guess);
    const auto [fit, fraction] = fitness(moved, tree, options.inlier_m);
    if (fraction > best_fraction + 1e-9 || (std::abs(fraction - best_fraction) <= 1e-9 && fit < best_fit)) {
      best_fraction = fraction;
      best_fit = fit;
      total = guess;
    }
  }
  if (starts.size() > 1) total = run(source, total);
  // The correction in the map frame: q = R p + t applied after map_from_odom.
  const double dyaw = std::atan2(total(1, 0), total(0, 0));
  const Transform2D correction{total(0, 3), total(1, 3), dyaw};
  // Express the correction as a change of the robot's position (what a person reads).
  const Eigen::Vector2d robot_after = correction.apply(robot_map_xy);
  result.dx = robot_after.x() - robot_map_xy.x();
  result.dy = robot_after.y() - robot_map_xy.y();
  result.dyaw = dyaw;
  Transform2D refined = correction.compose(map_from_odom);
  const Cloud::Ptr moved = toCloud(source_points, refined);
  auto [fit, fraction] = fitness(*moved, tree, options.inlier_m);
  const auto [fit_given, fraction_given] = fitness(*source, tree, options.inlier_m);
  if (fraction < fraction_given + options.min_gain) {
    result.kept = true;
    result.dx = result.dy = result.dyaw = 0;
    refined = map_from_odom;
    fit = fit_given;
    fraction = fraction_given;
  }
  result.fitness_m = fit;
  result.inlier_fraction = fraction;
  std::ostringstream m;
  m.precision(3);
  if (std::hypot(result.dx, result.dy) > options.max_correction_m || std::abs(result.dyaw) > options.max_correction_rad) {
    m << "ICP wanted a correction of " << std::hypot(result.dx, result.dy) << " m / " << result.dyaw * 180 / M_PI
      << " deg, more than the " << options.max_correction_m << " m / " << options.max_correction_rad * 180 / M_PI
      << " deg believed";
  } else if (fraction < options.min_inlier_fraction) {
    m << "only " << fraction * 100 << "% of the camera points match the map (need "
      << options.min_inlier_fraction * 100 << "%)";
  } else if (fit > options.max_fitness_m) {
    m << "mean distance to the map " << fit << " m exceeds " << options.max_fitness_m << " m";
  } else {
    result.accepted = true;
    result.map_from_odom = refined;
  }
  result.message = m.str();
  return result;
}

}  // namespace okrobot::task
