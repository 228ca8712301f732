#include <gtest/gtest.h>

#include <cmath>

#include "engine/robot/state_history.h"

namespace okrobot::robot {
namespace {

TEST(StateHistory, JointsBetweenTwoSamplesAreInterpolatedAndClampedOutside) {
  StateHistory h;
  EXPECT_TRUE(h.jointsAt(1.0).empty());
  h.addJoints(10.0, {{"joint_head_pan", 0.0}, {"joint_lift", 0.5}});
  h.addJoints(10.2, {{"joint_head_pan", 1.0}, {"joint_lift", 0.5}, {"joint_head_tilt", -0.4}});
  const auto mid = h.jointsAt(10.05);
  EXPECT_NEAR(mid.at("joint_head_pan"), 0.25, 1e-12);
  EXPECT_NEAR(mid.at("joint_lift"), 0.5, 1e-12);
  EXPECT_NEAR(mid.at("joint_head_tilt"), -0.4, 1e-12) << "a joint only the later sample has takes its value";
  EXPECT_NEAR(h.jointsAt(9.0).at("joint_head_pan"), 0.0, 1e-12) << "before the first sample: the first";
  EXPECT_NEAR(h.jointsAt(11.0).at("joint_head_pan"), 1.0, 1e-12) << "after the last: the last";
  EXPECT_EQ(h.newestJoints(), 10.2);
}

TEST(StateHistory, OdometryYawIsInterpolatedTheShortWayRound) {
  StateHistory h;
  EXPECT_FALSE(h.odomAt(0).has_value());
  h.addOdom(1.0, {0.0, 0.0, M_PI - 0.1});
  h.addOdom(2.0, {1.0, -2.0, -M_PI + 0.1});
  const auto p = h.odomAt(1.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->x, 0.5, 1e-12);
  EXPECT_NEAR(p->y, -1.0, 1e-12);
  EXPECT_NEAR(std::abs(p->yaw), M_PI, 1e-9) << "through pi, not through 0";
}

TEST(StateHistory, OldSamplesAgeOutAndOutOfOrderOnesAreDropped) {
  StateHistory h(1.0, 4);
  for (int i = 0; i < 10; ++i) h.addJoints(i * 0.5, {{"j", double(i)}});
  // Span 1 s: the samples at 3.5, 4.0 and 4.5 are kept, so 3.0 reads the oldest kept.
  EXPECT_NEAR(h.jointsAt(3.0).at("j"), 7.0, 1e-12);
  h.addJoints(4.2, {{"j", 100.0}});
  EXPECT_NEAR(h.jointsAt(4.2).at("j"), 8.4, 1e-12) << "a sample older than the newest is ignored";
  StateHistory few(100.0, 2);
  for (int i = 0; i < 5; ++i) few.addOdom(i, {double(i), 0, 0});
  EXPECT_NEAR(few.odomAt(0)->x, 3.0, 1e-12) << "at most max_samples kept";
}

}  // namespace
}  // namespace okrobot::robot
