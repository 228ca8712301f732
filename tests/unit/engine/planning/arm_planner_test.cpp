// Arm planning: the collision checker against hand-placed points, planners by name, plans in free
// space and over a table that blocks the straight joint-space motion, and reasons for bad ends.
#include "engine/planning/arm_planner.h"

#include <gtest/gtest.h>

#include <random>

#include "engine/core/error.h"

namespace okrobot::planning {
namespace {

const std::string kOwnUrdf = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";

const model::StretchModel& stretch() {
  static const model::StretchModel m = model::StretchModel::load(kOwnUrdf);
  return m;
}

// Every motion between consecutive waypoints is valid at 1 mm / 1 mrad steps. The planner checks
// every 5 mm with the default 2 cm margin, which guarantees clearance in between only for a
// slightly smaller margin (2 cm - 2.5 mm): callers pass a checker with 1.5 cm.
void expectValidMotion(const ArmCollisionChecker& checker, const std::vector<model::JointValues>& path) {
  for (std::size_t k = 1; k < path.size(); ++k) {
    double span = 0;
    for (const auto& name : armPlanJoints()) span = std::max(span, std::abs(path[k].at(name) - path[k - 1].at(name)));
    const int steps = std::max(1, static_cast<int>(std::ceil(span / 0.001)));
    for (int s = 0; s <= steps; ++s) {
      model::JointValues q;
      for (const auto& name : armPlanJoints())
        q[name] = path[k - 1].at(name) + (path[k].at(name) - path[k - 1].at(name)) * s / steps;
      ASSERT_TRUE(checker.valid(q)) << "segment " << k << " step " << s << ": " << checker.whyInvalid(q);
    }
  }
}

// Points on a horizontal 0.5 x 0.6 m plate at height z, centred under/over the extended arm.
std::vector<Eigen::Vector3d> plate(double z, double y_near, double y_far, double x_lo, double x_hi) {
  std::vector<Eigen::Vector3d> pts;
  for (double y = y_far; y <= y_near; y += 0.02)
    for (double x = x_lo; x <= x_hi; x += 0.02) pts.emplace_back(x, y, z);
  return pts;
}

TEST(ArmCollision, PointsOnTheGripperCollideAndLimitsAreChecked) {
  const auto& m = stretch();
  const model::JointValues q{{"joint_lift", 0.6}, {"joint_arm", 0.3}};
  const ArmCollisionChecker empty(m, {});
  EXPECT_TRUE(empty.valid(q));
  EXPECT_GT(empty.shapeCount(), 5u);
  // The gripper body's box centre at q.
  Eigen::Vector3d on_gripper = Eigen::Vector3d::Zero();
  for (const auto& s : m.collisionShapes())
    if (s.link == "link_gripper_s3_body") on_gripper = (m.linkPose(s.link, q) * s.T_link_shape).translation();
  const ArmCollisionChecker hit(m, {on_gripper});
  EXPECT_FALSE(hit.valid(q));
  EXPECT_NE(hit.whyInvalid(q).find("link_gripper"), std::string::npos) << hit.whyInvalid(q);
  // The same point is clear once the lift is 0.3 m lower.
  EXPECT_TRUE(hit.valid({{"joint_lift", 0.3}, {"joint_arm", 0.3}}));
  // A point inside the base's box is the robot itself, not an obstacle of the arm.
  const ArmCollisionChecker base_point(m, {Eigen::Vector3d(-0.11, 0, 0.09)});
  EXPECT_TRUE(base_point.valid(q));
  // Margin: a point 1.5 cm beyond the gripper body's +x face hits with the default 2 cm margin only.
  const model::CollisionShape* body = nullptr;
  for (const auto& s : m.collisionShapes())
    if (s.link == "link_gripper_s3_body") body = &s;
  ASSERT_NE(body, nullptr);
  const Eigen::Isometry3d T = m.linkPose(body->link, q) * body->T_link_shape;
  const Eigen::Vector3d near = T * Eigen::Vector3d(body->size.x() / 2 + 0.015, 0, 0);
  EXPECT_FALSE(ArmCollisionChecker(m, {near}).valid(q));
  EXPECT_TRUE(ArmCollisionChecker(m, {near}, {.margin_m = 0.01}).valid(q));
  // A link's own margin replaces the default for that link only.
  ArmCollisionOptions gripper_close;
  gripper_close.link_margin_m["link_gripper_s3_body"] = 0.01;
  EXPECT_TRUE(ArmCollisionChecker(m, {near}, gripper_close).valid(q));
  ArmCollisionOptions other_link;
  other_link.link_margin_m["link_arm_l0"] = 0.0;
  EXPECT_FALSE(ArmCollisionChecker(m, {near}, other_link).valid(q));
  ArmCollisionOptions negative;
  negative.link_margin_m["link_gripper_s3_body"] = -0.01;
  EXPECT_THROW(ArmCollisionChecker(m, {near}, negative), Error);
  // Limits.
  EXPECT_FALSE(empty.valid({{"joint_lift", 1.2}}));
  EXPECT_NE(empty.whyInvalid({{"joint_lift", 1.2}}).find("joint_lift"), std::string::npos);
}

TEST(ArmCollision, FingersArePosedAtTheGrippersAperture) {
  const auto& m = stretch();
  const model::JointValues q{{"joint_lift", 0.6}, {"joint_arm", 0.3}};
  // The left fingertip's centre with the gripper open (aperture 0.5).
  model::JointValues open = q;
  open["gripper_aperture"] = 0.5;
  const Eigen::Vector3d tip = m.linkPose("link_gripper_finger_left", model::withFingersAtAperture(open)) *
                              Eigen::Vector3d(0.17, 0, 0);
  const ArmCollisionChecker checker(m, {tip}, {.margin_m = 0.005});
  EXPECT_TRUE(checker.valid(q));        // no aperture: the finger joints' own values (closed)
  EXPECT_FALSE(checker.valid(open));    // the configuration's aperture
  const ArmCollisionChecker held_open(m, {tip}, {.margin_m = 0.005, .gripper_aperture = 0.5});
  EXPECT_FALSE(held_open.valid(q));     // the checker's aperture for states without one (OMPL's)
  model::JointValues closed = q;
  closed["gripper_aperture"] = 0.0;
  EXPECT_TRUE(held_open.valid(closed)); // the configuration's own aperture wins
}

TEST(ArmPlanner, PlannersAreChosenByName) {
  const auto& reg = armPlannerRegistry();
  EXPECT_EQ(reg.names(), (std::vector<std::string>{"rrtconnect", "prm"}));
  const ArmCollisionChecker checker(stretch(), {});
  EXPECT_EQ(reg.create("prm", stretch(), checker)->name(), "prm");
  try {
    reg.create("chomp", stretch(), checker);
    FAIL() << "unknown planner accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rrtconnect"), std::string::npos) << e.what();
  }
}

class ArmPlannerByName : public ::testing::TestWithParam<std::string> {};

TEST_P(ArmPlannerByName, PlansInFreeSpace) {
  const ArmCollisionChecker checker(stretch(), {});
  const auto planner = armPlannerRegistry().create(GetParam(), stretch(), checker);
  ArmPlanRequest r;
  r.start = {{"joint_lift", 0.3}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 0.0}};
  r.goal = {{"joint_lift", 0.9}, {"joint_arm", 0.4}, {"joint_wrist_yaw", 1.0}, {"joint_wrist_pitch", -0.5}};
  const ArmPlan p = planner->plan(r, StopToken());
  ASSERT_TRUE(p.ok()) << toString(p.status) << " " << p.message;
  ASSERT_GE(p.waypoints.size(), 2u);
  EXPECT_NEAR(p.waypoints.front().at("joint_lift"), 0.3, 1e-9);
  EXPECT_NEAR(p.waypoints.back().at("joint_arm"), 0.4, 1e-9);
  EXPECT_NEAR(p.waypoints.back().at("joint_wrist_pitch"), -0.5, 1e-9);
  EXPECT_LT(p.planning_s, 1.0);
  expectValidMotion(checker, p.waypoints);
}

TEST_P(ArmPlannerByName, GoesAroundATableEdge) {
  const auto& m = stretch();
  const ArmCollisionChecker none(m, {});
  // The gripper at lift 0.5 / 0.9 with the arm out 0.4: a plate half-way between blocks the
  // straight lift motion; the way round is to retract, lift, extend.
  const model::JointValues below{{"joint_lift", 0.5}, {"joint_arm", 0.4}};
  const model::JointValues above{{"joint_lift", 0.9}, {"joint_arm", 0.4}};
  const Eigen::Vector3d g_below = m.linkPose("link_grasp_center", below).translation();
  const Eigen::Vector3d g_retracted = m.linkPose("link_grasp_center", {{"joint_lift", 0.5}}).translation();
  const double z = m.linkPose("link_grasp_center", {{"joint_lift", 0.7}, {"joint_arm", 0.4}}).translation().z();
  // The plate reaches from 0.15 m beyond the retracted grasp centre to well past the extended one.
  const auto pts = plate(z, g_retracted.y() - 0.15, g_below.y() - 0.3, g_below.x() - 0.3, g_below.x() + 0.3);
  const ArmCollisionChecker checker(m, pts);
  ASSERT_TRUE(checker.valid(below)) << checker.whyInvalid(below);
  ASSERT_TRUE(checker.valid(above)) << checker.whyInvalid(above);
  ASSERT_FALSE(checker.valid({{"joint_lift", 0.7}, {"joint_arm", 0.4}}));  // the straight motion is blocked
  const auto planner = armPlannerRegistry().create(GetParam(), m, checker);
  ArmPlanRequest r;
  r.start = below;
  r.goal = above;
  r.time_budget_s = 2.0;
  const ArmPlan p = planner->plan(r, StopToken());
  ASSERT_TRUE(p.ok()) << toString(p.status) << " " << p.message;
  expectValidMotion(ArmCollisionChecker(m, pts, {.margin_m = 0.015}), p.waypoints);
  // The plan retracted the arm somewhere (below the plate's near edge).
  double min_arm = 1;
  for (const auto& q : p.waypoints) min_arm = std::min(min_arm, q.at("joint_arm"));
  EXPECT_LT(min_arm, 0.4);
  (void)none;
}

INSTANTIATE_TEST_SUITE_P(Planners, ArmPlannerByName, ::testing::Values("rrtconnect", "prm"));

TEST(ArmPlanner, BadEndsAndCancelAreReasons) {
  const auto& m = stretch();
  const model::JointValues q{{"joint_lift", 0.6}, {"joint_arm", 0.3}};
  const Eigen::Vector3d on_grasp = m.linkPose("link_gripper_s3_body", q).translation();
  const ArmCollisionChecker checker(m, {on_grasp});
  const auto planner = armPlannerRegistry().create("rrtconnect", m, checker);
  ArmPlanRequest r;
  r.start = q;
  r.goal = {{"joint_lift", 0.2}};
  ArmPlan p = planner->plan(r, StopToken());
  EXPECT_EQ(p.status, ArmPlanStatus::start_invalid);
  EXPECT_FALSE(p.message.empty());
  std::swap(r.start, r.goal);
  EXPECT_EQ(planner->plan(r, StopToken()).status, ArmPlanStatus::goal_invalid);
  r.goal = {{"joint_lift", 1.3}};
  p = planner->plan(r, StopToken());
  EXPECT_EQ(p.status, ArmPlanStatus::goal_invalid);
  EXPECT_NE(p.message.find("joint_lift"), std::string::npos);
  r.goal = {{"joint_lift", 0.9}};
  StopToken stop;
  stop.requestStop();
  EXPECT_EQ(planner->plan(r, stop).status, ArmPlanStatus::canceled);
  r.time_budget_s = 0;
  EXPECT_THROW(planner->plan(r, StopToken()), Error);
  EXPECT_EQ(toString(ArmPlanStatus::no_plan), "no_plan");
}

}  // namespace
}  // namespace okrobot::planning
