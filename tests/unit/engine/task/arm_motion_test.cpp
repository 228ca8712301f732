// The arm-motion check: the robot's own points dropped, the order of moves deciding whether the
// gripper comes up under a table top, the near margin along the approach, and the fingers posed
// at the gripper's aperture; the same check with a wider margin.
#include "engine/task/arm_motion.h"

#include <gtest/gtest.h>

namespace okrobot::task {
namespace {

const model::StretchModel& stretch() {
  static const model::StretchModel m = model::StretchModel::load(std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf");
  return m;
}

const model::JointValues kStart{{"joint_lift", 0.5}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 0.0},
                                {"joint_wrist_pitch", 0.0}, {"joint_wrist_roll", 0.0}};

Eigen::Vector3d graspCenter(const model::JointValues& q) { return stretch().linkPose("link_grasp_center", q).translation(); }

// A 0.3 x 0.25 m plate of points 0.15 m over where the grasp centre is with the arm out 0.4 m at lift 0.5.
std::vector<Eigen::Vector3d> plateOverTheReach() {
  const Eigen::Vector3d p = graspCenter(applyTargets(kStart, {{"joint_arm", 0.4}}));
  std::vector<Eigen::Vector3d> points;
  for (double dx = -0.15; dx <= 0.15; dx += 0.02)
    for (double dy = -0.15; dy <= 0.10; dy += 0.02) points.emplace_back(p.x() + dx, p.y() + dy, p.z() + 0.15);
  return points;
}

TEST(ArmMotion, TheOrderOfMovesDecidesWhetherTheGripperComesUpUnderATable) {
  const ArmMotionCheck check(stretch(), plateOverTheReach(), kStart);
  ASSERT_GT(check.pointCount(), 100u);
  const ArmMove out{{{"joint_arm", 0.4}}, "reach out"};
  const ArmMove up{{{"joint_lift", 0.95}}, "raise the lift"};
  const ArmMotionResult under = check.check({out, up});
  EXPECT_FALSE(under.clear);
  EXPECT_EQ(under.move, 1u);
  EXPECT_NE(under.why.find("raise the lift: "), std::string::npos) << under.why;
  EXPECT_NE(under.why.find(" hits a point at "), std::string::npos) << under.why;
  const ArmMotionResult over = check.check({up, out});
  EXPECT_TRUE(over.clear) << over.why;
}

TEST(ArmMotion, PointsOnTheRobotAtTheStartAreTheRobotItself) {
  // The camera sees the gripper: a point at its centre is not an obstacle of moves from there...
  const Eigen::Vector3d on_gripper = graspCenter(kStart);
  const ArmMotionCheck check(stretch(), {on_gripper}, kStart);
  EXPECT_EQ(check.pointCount(), 0u);
  EXPECT_TRUE(check.check({{{{"joint_arm", 0.3}}, "reach out"}}).clear);
  // ...but the same point seen from another pose is.
  const ArmMotionCheck elsewhere(stretch(), {on_gripper}, applyTargets(kStart, {{"joint_lift", 0.9}}));
  EXPECT_EQ(elsewhere.pointCount(), 1u);
  EXPECT_FALSE(elsewhere.check({{{{"joint_lift", 0.5}}, "lower the lift"}}).clear);
}

TEST(ArmMotion, PointsFilteredWhereTheyWereSeenStayObstaclesOfTheLiftAfterAGrasp) {
  // A point of a board just over the wrist at the grasp pose (2.5 cm clear of every link), seen
  // with the arm stowed.
  const model::JointValues grasp = applyTargets(kStart, {{"joint_arm", 0.4}});
  const Eigen::Vector3d wrist = stretch().linkPose("link_wrist_pitch", grasp).translation();
  ArmMotionOptions clear_by;
  clear_by.self_margin_m = 0.025;
  Eigen::Vector3d board = wrist;
  while (ArmMotionCheck(stretch(), {board}, grasp, clear_by).pointCount() == 0 && board.z() < wrist.z() + 0.5)
    board.z() += 0.005;
  ASSERT_LT(board.z(), wrist.z() + 0.5);
  const ArmMotionCheck seen(stretch(), {board}, kStart);
  ASSERT_EQ(seen.pointCount(), 1u);  // not the robot where it was seen
  const ArmMove up{{{"joint_lift", 0.55}}, "lift the object", true};
  // From the grasp pose the usual filter takes the board for the robot: the lift passes.
  const ArmMotionCheck from_here(stretch(), {board}, grasp);
  EXPECT_EQ(from_here.pointCount(), 0u);
  EXPECT_TRUE(from_here.check({up}).clear);
  // Filtered where it was seen, and nothing dropped from the grasp pose, it is in the way.
  ArmMotionOptions from_grasp;
  from_grasp.self_margin_m = 0;
  const ArmMotionResult r = ArmMotionCheck(stretch(), seen.obstaclePoints(), grasp, from_grasp).check({up});
  EXPECT_FALSE(r.clear);
  EXPECT_EQ(r.why.rfind("lift the object: link_", 0), 0u) << r.why;
}

TEST(ArmMotion, TheApproachUsesTheNearMargin) {
  // A point 1 cm below the lowest gripper shape at the end of a 5 cm reach.
  const model::JointValues end = applyTargets(kStart, {{"joint_arm", 0.35}});
  double lowest = 1e9;
  Eigen::Vector3d below = Eigen::Vector3d::Zero();
  for (const auto& s : stretch().collisionShapes()) {
    if (s.link.find("gripper") == std::string::npos && s.link.find("finger") == std::string::npos) continue;
    const Eigen::Isometry3d T = stretch().linkPose(s.link, end) * s.T_link_shape;
    const double bottom = T.translation().z() - (T.linear().cwiseAbs() * s.size / 2).z();
    if (bottom < lowest) lowest = bottom, below = Eigen::Vector3d(T.translation().x(), T.translation().y(), bottom - 0.01);
  }
  const model::JointValues from = applyTargets(kStart, {{"joint_arm", 0.30}});
  const ArmMotionCheck check(stretch(), {below}, kStart);  // (from `from` it would count as the robot itself)
  ASSERT_EQ(check.pointCount(), 1u);
  EXPECT_NE(check.checkSegment(from, end, false), "");
  EXPECT_EQ(check.checkSegment(from, end, true), "");
}

TEST(ArmMotion, TheGripperOpensAsFarAsTheObjectNeeds) {
  const double open = 0.5;
  EXPECT_LT(fingerGap(stretch(), 0.0), 0.02);  // about closed
  EXPECT_GT(fingerGap(stretch(), open), 0.15);
  EXPECT_LT(fingerGap(stretch(), 0.1), fingerGap(stretch(), 0.3));
  const double a = apertureForWidth(stretch(), 0.09, open);
  EXPECT_GT(a, 0.0);
  EXPECT_LT(a, open);
  EXPECT_NEAR(fingerGap(stretch(), a), 0.09, 1e-3);
  EXPECT_EQ(apertureForWidth(stretch(), 1.0, open), open);  // wider than the gripper: as wide as it may
}

TEST(ArmMotion, FingersArePosedAtTheAperture) {
  // A point beside the left fingertip of the wide-open gripper, 3 cm out along the jaw axis.
  const model::JointValues wide = applyTargets(kStart, {{"joint_arm", 0.3}, {"gripper_aperture", 0.5}});
  const model::JointValues posed = model::withFingersAtAperture(wide);
  const Eigen::Vector3d left = stretch().linkPose("link_gripper_finger_left", posed) * Eigen::Vector3d(0.17, 0, 0);
  const Eigen::Vector3d right = stretch().linkPose("link_gripper_finger_right", posed) * Eigen::Vector3d(-0.17, 0, 0);
  const Eigen::Vector3d point = left + 0.005 * (left - right).normalized();
  const model::JointValues from = applyTargets(kStart, {{"gripper_aperture", 0.5}});
  // Wide open, the finger reaches it; opened for a 4 cm object, it does not.
  const ArmMotionCheck open_check(stretch(), {point}, from);
  ASSERT_EQ(open_check.pointCount(), 1u);
  EXPECT_NE(open_check.check({{{{"joint_arm", 0.3}}, "reach out"}}).why, "");
  const model::JointValues narrow = applyTargets(kStart, {{"gripper_aperture", apertureForWidth(stretch(), 0.04, 0.5)}});
  const ArmMotionCheck narrow_check(stretch(), {point}, narrow);
  EXPECT_EQ(narrow_check.check({{{{"joint_arm", 0.3}}, "reach out"}}).why, "");
}

}  // namespace
}  // namespace okrobot::task

namespace okrobot::task {
namespace {

TEST(ArmMotion, AWiderMarginKeepsTheSamePointsAndMeetsThePlateTwoCentimetresSooner) {
  const ArmMotionCheck check(stretch(), plateOverTheReach(), kStart);
  const ArmMotionCheck wide = check.withMargin(0.04);
  EXPECT_EQ(wide.pointCount(), check.pointCount());
  // Reach out under the plate from ever higher lifts: the first lift at which each check hits.
  const auto firstHit = [](const ArmMotionCheck& c) {
    for (double lift = 0.5; lift <= 0.7; lift += 0.002)
      if (!c.check({{{{"joint_lift", lift}}, "lift"}, {{{"joint_arm", 0.4}}, "reach out"}}).clear) return lift;
    return 1.0;
  };
  const double usual = firstHit(check), wider = firstHit(wide);
  ASSERT_LT(usual, 0.7) << "the plate should stop the reach at some lift";
  EXPECT_NEAR(usual - wider, 0.02, 0.005);
}

}  // namespace
}  // namespace okrobot::task
