#include "engine/core/pose2d.h"

#include <gtest/gtest.h>

namespace okrobot {
namespace {

TEST(Pose2D, WrapAngleStaysInMinusPiToPi) {
  EXPECT_DOUBLE_EQ(wrapAngle(0.0), 0.0);
  EXPECT_NEAR(wrapAngle(3 * M_PI / 2), -M_PI / 2, 1e-12);
  EXPECT_NEAR(wrapAngle(-3 * M_PI / 2), M_PI / 2, 1e-12);
  EXPECT_NEAR(wrapAngle(7 * M_PI + 0.1), -M_PI + 0.1, 1e-9);
  EXPECT_NEAR(wrapAngle(100.0), 100.0 - 32 * M_PI, 1e-9);
  for (double a = -20; a <= 20; a += 0.37) {
    const double w = wrapAngle(a);
    EXPECT_LE(std::abs(w), M_PI + 1e-12) << a;
    EXPECT_NEAR(std::cos(w), std::cos(a), 1e-9) << a;
    EXPECT_NEAR(std::sin(w), std::sin(a), 1e-9) << a;
  }
  EXPECT_TRUE(std::isnan(wrapAngle(NAN)));
}

TEST(Pose2D, AngleDiffIsTheShortWayRound) {
  EXPECT_NEAR(angleDiff(0.1, -0.1), 0.2, 1e-12);
  EXPECT_NEAR(angleDiff(-M_PI + 0.1, M_PI - 0.1), 0.2, 1e-12);
  EXPECT_NEAR(angleDiff(M_PI - 0.1, -M_PI + 0.1), -0.2, 1e-12);
  EXPECT_DOUBLE_EQ(distance({0, 0, 0}, {3, 4, 1}), 5.0);
}

}  // namespace
}  // namespace okrobot
