#include "engine/manipulation/drop_point.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"

namespace okrobot::manipulation {

const char* dropFailureName(DropFailure failure) {
  switch (failure) {
    case DropFailure::none: return "none";
    case DropFailure::no_points: return "no_points";
    case DropFailure::empty_strip: return "empty_strip";
  }
  return "unknown";
}

namespace {

double median(std::vector<double> v) {
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(mid), v.end());
  if (v.size() % 2 == 1) return v[mid];
  const double upper = v[mid];
  return 0.5 * (upper + *std::max_element(v.begin(), v.begin() + std::ptrdiff_t(mid)));
}

}  // namespace

DropResult dropPointInRobotFrame(const std::vector<Eigen::Vector3d>& points, const DropOptions& options) {
  DropResult result;
  result.points = int(points.size());
  if (int(points.size()) < std::max(1, options.min_points)) {
    result.reason = DropFailure::no_points;
    result.message = "the receptacle mask holds " + std::to_string(points.size()) + " points with depth (need " +
                     std::to_string(std::max(1, options.min_points)) + ")";
    return result;
  }
  std::vector<double> xs, ys;
  xs.reserve(points.size());
  ys.reserve(points.size());
  for (const auto& p : points) {
    xs.push_back(p.x());
    ys.push_back(p.y());
  }
  const double x_m = median(xs), y_m = median(ys);
  double z_max = -1e30;
  for (const auto& p : points) {
    if (p.x() >= 0 && p.x() <= x_m && std::abs(p.y() - y_m) < options.strip_half_width) {
      z_max = std::max(z_max, p.z());
      ++result.strip_points;
    }
  }
  if (result.strip_points == 0) {
    result.reason = DropFailure::empty_strip;
    result.message = "no receptacle point lies between the robot and the median (x_m = " + std::to_string(x_m) + " m)";
    return result;
  }
  result.found = true;
  result.strip_max_z = z_max;
  result.point_robot = {x_m, y_m, z_max + options.clearance};
  result.point_world = result.point_robot;
  return result;
}

DropResult dropPoint(const RgbdImage& image, const std::vector<std::uint8_t>& mask, const DropOptions& options) {
  const std::size_t n = image.depthPixels();
  if (image.depth.size() != n || n == 0) {
    throw Error(Code::invalid_argument, "depth has " + std::to_string(image.depth.size()) +
                                            " pixels, intrinsics say " + std::to_string(n), "depth");
  }
  if (mask.size() != n) {
    throw Error(Code::invalid_argument, "mask has " + std::to_string(mask.size()) +
                                            " pixels, the depth image " + std::to_string(n), "mask");
  }
  Eigen::Isometry3d T_world_robot = Eigen::Isometry3d::Identity();
  if (options.T_world_robot) {
    T_world_robot = *options.T_world_robot;
  } else {
    const Eigen::Vector3d cam = image.T_world_camera.translation();
    Eigen::Vector3d forward = image.T_world_camera.linear().col(2);
    forward.z() = 0;
    if (forward.norm() < 1e-6) forward = -image.T_world_camera.linear().col(1);  // looking straight down
    forward.z() = 0;
    forward.normalize();
    const Eigen::Vector3d left = Eigen::Vector3d::UnitZ().cross(forward);
    T_world_robot.linear().col(0) = forward;
    T_world_robot.linear().col(1) = left;
    T_world_robot.linear().col(2) = Eigen::Vector3d::UnitZ();
    T_world_robot.translation() = Eigen::Vector3d(cam.x(), cam.y(), options.floor_z);
  }
  const Eigen::Isometry3d T_robot_camera = T_world_robot.inverse() * image.T_world_camera;
  std::vector<Eigen::Vector3d> points;
  const int w = image.depthWidth(), h = image.depthHeight();
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = std::size_t(v) * w + u;
      const float z = image.depth[i];
      if (!mask[i] || !std::isfinite(z) || z < options.min_depth || z > options.max_depth) continue;
      points.push_back(T_robot_camera * image.intrinsics.unproject(u, v, z));
    }
  }
  DropResult result = dropPointInRobotFrame(points, options);
  if (result.found) result.point_world = T_world_robot * result.point_robot;
  return result;
}

}  // namespace okrobot::manipulation
