// Planar transforms, the alignment from two clicked points, names and gates.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "engine/robot/robot_link.h"
#include "engine/task/pick_drop.h"

namespace okrobot::task {
namespace {

TEST(Transform2D, InverseAndComposeRoundTrip) {
  const Transform2D a{1.5, -2.0, 0.7};
  const Transform2D b{-0.3, 0.4, -2.9};
  const Pose2D p{0.2, 0.9, 1.1};
  const Pose2D back = a.inverse().apply(a.apply(p));
  EXPECT_NEAR(back.x, p.x, 1e-12);
  EXPECT_NEAR(back.y, p.y, 1e-12);
  EXPECT_NEAR(angleDiff(back.yaw, p.yaw), 0, 1e-12);
  const Pose2D ab = a.compose(b).apply(p);
  const Pose2D a_then = a.apply(b.apply(p));
  EXPECT_NEAR(ab.x, a_then.x, 1e-12);
  EXPECT_NEAR(ab.y, a_then.y, 1e-12);
  EXPECT_NEAR(angleDiff(ab.yaw, a_then.yaw), 0, 1e-12);
}

TEST(Transform2D, RotatesAboutTheOrigin) {
  const Transform2D quarter{0, 0, M_PI / 2};
  const Eigen::Vector2d q = quarter.apply(Eigen::Vector2d(1, 0));
  EXPECT_NEAR(q.x(), 0, 1e-12);
  EXPECT_NEAR(q.y(), 1, 1e-12);
}

TEST(Alignment, MapsTheRobotsOdomPoseOntoTheClickedPose) {
  Alignment alignment;
  alignment.robot_in_map = {5.0, -1.0, 1.2};
  alignment.robot_in_odom = {1.0, 2.0, 0.3};
  const Transform2D map_from_odom = alignment.mapFromOdom();
  const Pose2D mapped = map_from_odom.apply(alignment.robot_in_odom);
  EXPECT_NEAR(mapped.x, 5.0, 1e-12);
  EXPECT_NEAR(mapped.y, -1.0, 1e-12);
  EXPECT_NEAR(mapped.yaw, 1.2, 1e-12);
  // A point one metre ahead of the robot in odom lies one metre ahead of it in the map.
  const Eigen::Vector2d ahead_odom(1.0 + std::cos(0.3), 2.0 + std::sin(0.3));
  const Eigen::Vector2d ahead_map = map_from_odom.apply(ahead_odom);
  EXPECT_NEAR(ahead_map.x(), 5.0 + std::cos(1.2), 1e-12);
  EXPECT_NEAR(ahead_map.y(), -1.0 + std::sin(1.2), 1e-12);
}

TEST(Alignment, TwoPointsGiveTheHeadingTowardsTheSecond) {
  const Pose2D p = poseFromTwoPoints({1, 1}, {1, 3});
  EXPECT_DOUBLE_EQ(p.x, 1);
  EXPECT_DOUBLE_EQ(p.y, 1);
  EXPECT_NEAR(p.yaw, M_PI / 2, 1e-12);
  try {
    poseFromTwoPoints({1, 1}, {1.01, 1});
    FAIL() << "points 1 cm apart were accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_argument);
    EXPECT_EQ(e.field(), "face");
  }
  EXPECT_THROW(poseFromTwoPoints({NAN, 1}, {2, 2}), Error);
}

TEST(Names, EveryCodeAndPhaseHasAStableName) {
  EXPECT_STREQ(failCodeName(FailCode::object_not_found), "object_not_found");
  EXPECT_STREQ(failCodeName(FailCode::robot_link_lost), "robot_link_lost");
  EXPECT_STREQ(failCodeName(FailCode::none), "");
  EXPECT_STREQ(phaseName(Phase::navigating_to_receptacle), "navigating_to_receptacle");
  EXPECT_STREQ(phaseName(Phase::dropping), "dropping");
}

TEST(Gates, RefuseWhatARobotMustNotDo) {
  robot::RobotState s;
  TaskOptions o;
  EXPECT_EQ(checkGates(s, o)->code, FailCode::robot_link_lost);
  s.connected = true;
  s.runstopped = true;
  s.homed = true;
  EXPECT_EQ(checkGates(s, o)->code, FailCode::runstopped);
  s.runstopped = false;
  s.homed = false;
  EXPECT_EQ(checkGates(s, o)->code, FailCode::not_homed);
  s.homed = true;
  s.battery_percentage = 0.05;
  const auto low = checkGates(s, o);
  ASSERT_TRUE(low);
  EXPECT_EQ(low->code, FailCode::low_battery);
  EXPECT_NE(low->message.find("5%"), std::string::npos) << low->message;
  s.battery_percentage = -1;  // unknown battery passes
  EXPECT_FALSE(checkGates(s, o));
  s.battery_percentage = 0.8;
  EXPECT_FALSE(checkGates(s, o));
}

}  // namespace
}  // namespace okrobot::task
