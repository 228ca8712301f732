#include "engine/core/rgbd_image.h"

#include <gtest/gtest.h>

namespace okrobot {
namespace {

TEST(PinholeIntrinsics, KScaleAndUnproject) {
  const PinholeIntrinsics depth{200, 210, 95.5, 127.5, 192, 256};
  const Eigen::Matrix3d K = depth.K();
  EXPECT_DOUBLE_EQ(K(0, 0), 200);
  EXPECT_DOUBLE_EQ(K(1, 2), 127.5);
  EXPECT_DOUBLE_EQ(K(2, 2), 1);
  const PinholeIntrinsics back = PinholeIntrinsics::fromK(K, 192, 256);
  EXPECT_DOUBLE_EQ(back.fy, 210);
  EXPECT_EQ(back.height, 256);
  const PinholeIntrinsics rgb = depth.scaledTo(720, 960);
  EXPECT_DOUBLE_EQ(rgb.fx, 200 * 720.0 / 192);
  EXPECT_DOUBLE_EQ(rgb.cy, 127.5 * 960.0 / 256);
  EXPECT_EQ(rgb.width, 720);
  // The principal point unprojects onto the optical axis; one focal length off-centre is 45 deg.
  const Eigen::Vector3d centre = depth.unproject(95.5, 127.5, 2.0);
  EXPECT_TRUE(centre.isApprox(Eigen::Vector3d(0, 0, 2)));
  const Eigen::Vector3d right = depth.unproject(95.5 + 200, 127.5, 1.5);
  EXPECT_DOUBLE_EQ(right.x(), 1.5);
  EXPECT_DOUBLE_EQ(right.y(), 0);
}

TEST(RgbdImage, ConsistencyChecksEveryBuffer) {
  RgbdImage image;
  image.intrinsics = {10, 10, 1.5, 1.5, 4, 3};
  EXPECT_EQ(image.depthPixels(), 12u);
  EXPECT_TRUE(image.consistent()) << "empty optional parts are fine";
  image.depth.assign(12, 1.0f);
  image.confidence.assign(12, 2);
  image.instance_ids.assign(12, 0);
  image.rgb_width = 8;
  image.rgb_height = 6;
  image.rgb.assign(8 * 6 * 3, 0);
  EXPECT_TRUE(image.consistent());
  image.instance_ids.resize(11);
  EXPECT_FALSE(image.consistent());
  image.instance_ids.resize(12);
  image.rgb.pop_back();
  EXPECT_FALSE(image.consistent());
}

}  // namespace
}  // namespace okrobot
