// Record3D poses are OpenGL-axes camera-to-world; Frame poses are OpenCV-axes.
#include <gtest/gtest.h>

#include "engine/scan/frame.h"

namespace okrobot::scan {
namespace {

TEST(PoseConvention, IdentityGlCameraSeesMinusZAsForward) {
  const double identity[7] = {0, 0, 0, 1, 0, 0, 0};
  const Eigen::Isometry3d T_world_camera = poseFromRecord3d(identity);
  // An OpenGL camera at the origin looks down world -Z: a point 2 m in front of it ...
  const Eigen::Vector3d in_front = T_world_camera.inverse() * Eigen::Vector3d(0, 0, -2);
  EXPECT_NEAR(in_front.z(), 2.0, 1e-12);  // ... is at +z in OpenCV camera coordinates
  EXPECT_NEAR(in_front.x(), 0.0, 1e-12);
  EXPECT_NEAR(in_front.y(), 0.0, 1e-12);
  // World up (+Y, the GL camera's up) is image-up, i.e. OpenCV -y; right stays right.
  EXPECT_LT((T_world_camera.inverse() * Eigen::Vector3d(0, 1, -2)).y(), 0.0);
  EXPECT_GT((T_world_camera.inverse() * Eigen::Vector3d(1, 0, -2)).x(), 0.0);
}

TEST(PoseConvention, TranslationAndRotationAreApplied) {
  // GL camera at (1, 2, 3), turned +90 degrees about world Y: it looks down world -X.
  const double s = std::sqrt(0.5);
  const double pose[7] = {0, s, 0, s, 1, 2, 3};
  const Eigen::Isometry3d T = poseFromRecord3d(pose);
  const Eigen::Vector3d p = T.inverse() * Eigen::Vector3d(1 - 5, 2, 3);
  EXPECT_NEAR(p.z(), 5.0, 1e-9);
  EXPECT_NEAR(p.x(), 0.0, 1e-9);
  EXPECT_NEAR(p.y(), 0.0, 1e-9);
  EXPECT_TRUE(T.translation().isApprox(Eigen::Vector3d(1, 2, 3)));
}

TEST(PoseConvention, RoundTripsThroughRecord3dLayout) {
  const double pose[7] = {0.1, -0.2, 0.3, 0.9, 0.5, -1.5, 2.5};
  const Eigen::Isometry3d T = poseFromRecord3d(pose);
  double back[7];
  poseToRecord3d(T, back);
  const double norm = std::sqrt(0.01 + 0.04 + 0.09 + 0.81);
  const double sign = back[3] * pose[3] < 0 ? -1.0 : 1.0;  // q and -q are the same rotation
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(back[i], sign * pose[i] / norm, 1e-12);
  for (int i = 4; i < 7; ++i) EXPECT_NEAR(back[i], pose[i], 1e-12);
}

}  // namespace
}  // namespace okrobot::scan
