#include <gtest/gtest.h>

#include <cmath>

#include "engine/robot/robot_link.h"

namespace okrobot::robot {
namespace {

TEST(CameraFrame, ConvertsToRgbdImageInMetresAndOdom) {
  CameraFrame f;
  f.width = 3;
  f.height = 2;
  f.rgb.assign(3 * 2 * 3, 7);
  f.depth_mm = {0, 1000, 1500, 65535, 1, 250};
  f.instance_ids = {0, 1, 1, 2, 2, 0};
  f.fx = 100;
  f.fy = 101;
  f.cx = 1;
  f.cy = 0.5;
  f.stamp_s = 42.0;
  f.T_base_camera.translation() = Eigen::Vector3d(0.1, 0.0, 1.2);
  f.odom_pose = {2.0, 1.0, M_PI / 2};
  const RgbdImage image = toRgbdImage(f);
  EXPECT_TRUE(image.consistent());
  ASSERT_EQ(image.depth.size(), 6u);
  EXPECT_EQ(image.depth[0], 0.0f) << "no reading stays no reading";
  EXPECT_FLOAT_EQ(image.depth[1], 1.0f);
  EXPECT_FLOAT_EQ(image.depth[2], 1.5f);
  EXPECT_FLOAT_EQ(image.depth[3], 65.535f);
  EXPECT_FLOAT_EQ(image.depth[5], 0.25f);
  EXPECT_EQ(image.instance_ids, f.instance_ids);
  EXPECT_EQ(image.intrinsics.width, 3);
  EXPECT_DOUBLE_EQ(image.intrinsics.fy, 101);
  EXPECT_DOUBLE_EQ(image.timestamp_s, 42.0);
  // Camera origin: 0.1 m ahead of a base at (2, 1) facing +y, 1.2 m up.
  const Eigen::Vector3d origin = image.T_world_camera.translation();
  EXPECT_NEAR(origin.x(), 2.0, 1e-12);
  EXPECT_NEAR(origin.y(), 1.1, 1e-12);
  EXPECT_NEAR(origin.z(), 1.2, 1e-12);
}

}  // namespace
}  // namespace okrobot::robot
