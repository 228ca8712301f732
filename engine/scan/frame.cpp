#include "engine/scan/frame.h"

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

}  // namespace okrobot::scan
