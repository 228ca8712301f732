// The only translation unit that includes PCL (RANSAC plane fit); PCL headers cost seconds each.
#include "engine/mapping/floor.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_perpendicular_plane.h>

#include "engine/core/error.h"

namespace okrobot::mapping {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Mean of the normals within `max_angle` of `axis` (a mean-shift step on the sphere).
Eigen::Vector3d refineUp(const FloorSamples& s, const Eigen::Vector3d& axis, double max_angle_rad) {
  const double min_cos = std::cos(max_angle_rad);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& n : s.normals) {
    const Eigen::Vector3d nd = n.cast<double>();
    if (nd.dot(axis) >= min_cos) sum += nd;
  }
  return sum.norm() > 1e-9 ? Eigen::Vector3d(sum.normalized()) : axis;
}

}  // namespace

FloorFit fitFloor(const FloorSamples& s) {
  if (s.points.size() != s.normals.size())
    throw Error(Code::internal, "fitFloor: points and normals differ in count");
  // 1. Up: floors and table tops share their normal; walls are perpendicular to it. Mean-shift
  // from the phone's up guess with a shrinking window.
  Eigen::Vector3d up = s.up_guess.normalized();
  for (double deg : {40.0, 25.0, 15.0, 8.0, 8.0}) up = refineUp(s, up, deg * kPi / 180.0);

  // 2. Heights of horizontal points along up; the floor is the lowest band with a sizeable share.
  const double min_cos = std::cos(10.0 * kPi / 180.0);
  std::vector<double> heights;
  for (std::size_t i = 0; i < s.points.size(); ++i)
    if (s.normals[i].cast<double>().dot(up) >= min_cos) heights.push_back(s.points[i].cast<double>().dot(up));
  if (heights.size() < 200)
    throw Error(Code::corrupt_input,
                "no floor found: only " + std::to_string(heights.size()) +
                    " points on horizontal surfaces (the scan must see the floor; or give options.floor_plane)",
                "floor");
  const auto [lo_it, hi_it] = std::minmax_element(heights.begin(), heights.end());
  const double bin = 0.02, lo = *lo_it;
  const int bins = std::min(100000, static_cast<int>((*hi_it - lo) / bin) + 1);
  std::vector<int> hist(static_cast<std::size_t>(bins), 0);
  for (double h : heights) ++hist[std::min(bins - 1, static_cast<int>((h - lo) / bin))];
  // Smooth over 3 bins (noise spreads the floor over a few cm) and take the lowest local peak
  // holding at least 8% of the horizontal points: stray points below the floor and a rug's few
  // centimetres do not qualify; a table higher up never comes first.
  const int need = std::max(100, static_cast<int>(0.08 * heights.size()));
  int floor_bin = -1;
  for (int b = 0; b < bins; ++b) {
    int c = 0;
    for (int k = std::max(0, b - 1); k <= std::min(bins - 1, b + 1); ++k) c += hist[k];
    if (c >= need) {
      // climb to the peak of this mode
      int best = b;
      for (int k = b; k < std::min(bins, b + 6); ++k)
        if (hist[k] > hist[best]) best = k;
      floor_bin = best;
      break;
    }
  }
  if (floor_bin < 0)
    throw Error(Code::corrupt_input, "no floor found: no horizontal height band holds enough points", "floor");
  const double floor_h = lo + (floor_bin + 0.5) * bin;

  // 3. RANSAC: a plane perpendicular to up (within 10 degrees) among the points near that height.
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const Eigen::Vector3d p = s.points[i].cast<double>();
    if (std::abs(p.dot(up) - floor_h) < 0.08 && s.normals[i].cast<double>().dot(up) >= min_cos)
      cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  }
  if (cloud->size() < 50) throw Error(Code::corrupt_input, "no floor found: too few floor points", "floor");
  std::srand(12345);  // PCL's RANSAC draws samples with rand(): fix it so every build is the same
  auto model = std::make_shared<pcl::SampleConsensusModelPerpendicularPlane<pcl::PointXYZ>>(cloud, false);
  model->setAxis(Eigen::Vector3f(up.cast<float>()));
  model->setEpsAngle(10.0 * kPi / 180.0);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model);
  ransac.setDistanceThreshold(0.02);
  ransac.setMaxIterations(500);
  ransac.setProbability(0.999);
  if (!ransac.computeModel())
    throw Error(Code::corrupt_input, "no floor found: RANSAC found no plane", "floor");
  std::vector<int> inliers;
  ransac.getInliers(inliers);

  // 4. Least squares over the inliers (centroid + smallest eigenvector), normal pointing up.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int i : inliers) centroid += (*cloud)[i].getVector3fMap().cast<double>();
  centroid /= static_cast<double>(inliers.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int i : inliers) {
    const Eigen::Vector3d d = (*cloud)[i].getVector3fMap().cast<double>() - centroid;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0).normalized();
  if (n.dot(up) < 0) n = -n;
  const double d = -n.dot(centroid);
  double ss = 0;
  for (int i : inliers) {
    const double e = n.dot((*cloud)[i].getVector3fMap().cast<double>()) + d;
    ss += e * e;
  }
  FloorFit fit;
  fit.plane_scan = Eigen::Vector4d(n.x(), n.y(), n.z(), d);
  fit.residual_m = std::sqrt(ss / static_cast<double>(inliers.size()));
  fit.inliers = static_cast<std::int64_t>(inliers.size());
  fit.tilt_deg = std::acos(std::clamp(n.dot(s.up_guess.normalized()), -1.0, 1.0)) * 180.0 / kPi;
  return fit;
}

Eigen::Isometry3d mapFrameFromFloor(const Eigen::Vector4d& plane_scan, const Eigen::Isometry3d& T_scan_camera0) {
  const Eigen::Vector3d n = plane_scan.head<3>().normalized();
  const double d = plane_scan[3] / plane_scan.head<3>().norm();
  const Eigen::Vector3d c = T_scan_camera0.translation();
  const Eigen::Vector3d origin = c - (n.dot(c) + d) * n;
  Eigen::Vector3d x = T_scan_camera0.linear().col(2);  // optical axis
  x -= x.dot(n) * n;
  if (x.norm() < 1e-6) {  // looking straight down: use the camera's x axis
    x = T_scan_camera0.linear().col(0);
    x -= x.dot(n) * n;
  }
  x.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = n.cross(x);
  T.linear().col(2) = n;
  T.translation() = origin;
  return T;
}

double dominantWallYaw(const FloorSamples& s, const Eigen::Isometry3d& T_map_scan) {
  const Eigen::Matrix3d R = T_map_scan.linear();
  const double max_vertical = std::sin(6.0 * kPi / 180.0);
  // Angles modulo 90 degrees, in 1-degree bins; the angle times four wraps them onto a circle.
  std::vector<double> angles;
  std::array<int, 90> hist{};
  for (const auto& nf : s.normals) {
    const Eigen::Vector3d n = R * nf.cast<double>();
    if (std::abs(n.z()) > max_vertical) continue;
    double a = std::fmod(std::atan2(n.y(), n.x()), kPi / 2);
    if (a < 0) a += kPi / 2;
    angles.push_back(a);
    ++hist[std::min(89, static_cast<int>(a * 180.0 / kPi))];
  }
  if (angles.size() < 300) return 0.0;
  int peak = 0, peak_count = -1, total = 0;
  for (int b = 0; b < 90; ++b) {
    int c = 0;
    for (int k = -2; k <= 2; ++k) c += hist[(b + k + 90) % 90];
    total += hist[b];
    if (c > peak_count) {
      peak_count = c;
      peak = b;
    }
  }
  // A clear peak: the 5-degree window around it holds at least three times its uniform share.
  if (peak_count * 90 < 3 * 5 * total) return 0.0;
  const double centre = (peak + 0.5) * kPi / 180.0;
  double sx = 0, sy = 0;
  for (double a : angles) {
    double diff = std::remainder(a - centre, kPi / 2);
    if (std::abs(diff) > 4.0 * kPi / 180.0) continue;
    sx += std::cos(4 * a);
    sy += std::sin(4 * a);
  }
  double yaw = std::atan2(sy, sx) / 4;  // in (-pi/4, pi/4]
  if (yaw >= kPi / 4) yaw -= kPi / 2;
  return yaw;
}

}  // namespace okrobot::mapping
