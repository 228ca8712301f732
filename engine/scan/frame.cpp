#include "engine/scan/frame.h"

#include <type_traits>
#include <utility>

namespace okrobot::scan {

namespace {
// Record3D camera axes are OpenGL's (y up, looking down -z); OpenCV's are y down, z forward.
const Eigen::Matrix3d& glToCv() {
  static const Eigen::Matrix3d flip = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  return flip;
}
}  // namespace

Eigen::Isometry3d poseFromRecord3d(const double pose[7]) {
  Eigen::Quaterniond q(pose[3], pose[0], pose[1], pose[2]);  // Eigen's constructor is w, x, y, z
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix() * glToCv();
  T.translation() = Eigen::Vector3d(pose[4], pose[5], pose[6]);
  return T;
}

void poseToRecord3d(const Eigen::Isometry3d& T_world_camera, double pose[7]) {
  const Eigen::Matrix3d R_gl = T_world_camera.linear() * glToCv();
  Eigen::Quaterniond q(R_gl);
  q.normalize();
  pose[0] = q.x();
  pose[1] = q.y();
  pose[2] = q.z();
  pose[3] = q.w();
  pose[4] = T_world_camera.translation().x();
  pose[5] = T_world_camera.translation().y();
  pose[6] = T_world_camera.translation().z();
}

std::string instanceIdsEntry(std::size_t n) { return "okrobot/instances/" + std::to_string(n) + ".ids"; }

namespace {
template <class F>
RgbdImage convert(F&& frame) {
  RgbdImage image;
  image.timestamp_s = frame.timestamp;
  image.rgb_width = frame.rgb_width;
  image.rgb_height = frame.rgb_height;
  image.intrinsics = PinholeIntrinsics::fromK(frame.K, frame.depth_width, frame.depth_height);
  image.T_world_camera = frame.T_world_camera;
  // std::forward_like is C++23: move each buffer out only when `frame` is an rvalue.
  if constexpr (std::is_rvalue_reference_v<F&&>) {
    image.rgb = std::move(frame.rgb);
    image.depth = std::move(frame.depth);
    image.confidence = std::move(frame.confidence);
    image.instance_ids = std::move(frame.instance_ids);
  } else {
    image.rgb = frame.rgb;
    image.depth = frame.depth;
    image.confidence = frame.confidence;
    image.instance_ids = frame.instance_ids;
  }
  return image;
}
}  // namespace

RgbdImage toRgbdImage(const Frame& frame) { return convert(frame); }
RgbdImage toRgbdImage(Frame&& frame) { return convert(std::move(frame)); }

}  // namespace okrobot::scan
