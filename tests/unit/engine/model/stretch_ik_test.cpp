// Stretch IK against the model's own forward kinematics: hand-worked lift/arm targets, round
// trips from random joint values (with and without orientation), base rotation for targets in
// front, and the reachability report for targets out of reach.
#include "engine/model/stretch_ik.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "engine/core/error.h"

namespace okrobot::model {
namespace {

const std::string kOwnUrdf = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";

class StretchIkTest : public ::testing::Test {
 protected:
  StretchIkTest() : model_(StretchModel::load(kOwnUrdf)), ik_(model_) {}
  Eigen::Vector3d p0() const { return ik_.graspPose(0, 0, {}).translation(); }
  StretchModel model_;
  StretchIk ik_;
};

TEST_F(StretchIkTest, LiftAndArmTargetIsSolvedInClosedForm) {
  // The lift moves the grasp centre along +z and the arm along -y one for one (see the model
  // test), so p0 + (0, -0.2, 0.6) is lift 0.6, arm 0.2, no base motion.
  const IkSolution s = ik_.solve({p0() + Eigen::Vector3d(0, -0.2, 0.6), std::nullopt});
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_NEAR(s.joints.at("joint_lift"), 0.6, 1e-3);
  EXPECT_NEAR(s.joints.at("joint_arm"), 0.2, 1e-3);
  EXPECT_NEAR(s.base_rotation_rad, 0.0, 1e-3);
  EXPECT_NEAR(s.base_translation_m, 0.0, 1e-3);
  EXPECT_LT(s.position_error_m, 0.005);
  EXPECT_TRUE(s.message.empty());
}

TEST_F(StretchIkTest, RoundTripsFromRandomJointValues) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> lift(0.1, 1.0), arm(0.05, 0.48), yaw(-1.5, 3.5), pitch(-1.4, 0.4),
      roll(-3.0, 3.0), base_rot(-1.0, 1.0), base_x(-0.08, 0.08);
  int ok_pose = 0, ok_position = 0;
  const int n = 40;
  for (int k = 0; k < n; ++k) {
    const JointValues q{{"joint_lift", lift(rng)}, {"joint_arm", arm(rng)}, {"joint_wrist_yaw", yaw(rng)},
                        {"joint_wrist_pitch", pitch(rng)}, {"joint_wrist_roll", roll(rng)}};
    const Eigen::Isometry3d T = ik_.graspPose(base_x(rng), base_rot(rng), q);
    const IkSolution position_only = ik_.solve({T.translation(), std::nullopt});
    if (position_only.ok()) ++ok_position;
    const IkSolution full = ik_.solve({T.translation(), T.linear()});
    if (!full.ok()) continue;
    ++ok_pose;
    // The solution's own FK lands on the target, within limits.
    const Eigen::Isometry3d got = ik_.graspPose(full.base_translation_m, full.base_rotation_rad, full.joints);
    EXPECT_LT((got.translation() - T.translation()).norm(), 0.005 + 1e-9);
    EXPECT_LT(Eigen::AngleAxisd(got.linear().transpose() * T.linear()).angle(), 0.05 + 1e-9);
    EXPECT_FALSE(model_.checkLimits(full.joints));
    EXPECT_LE(std::abs(full.base_translation_m), 0.1 + 1e-12);
  }
  // Every sampled pose is reachable by construction; the local solver must find nearly all.
  EXPECT_EQ(ok_position, n);
  EXPECT_GE(ok_pose, n * 9 / 10);
  RecordProperty("ok_pose", ok_pose);
  std::printf("IK round trips: %d/%d position-only, %d/%d full pose\n", ok_position, n, ok_pose, n);
}

TEST_F(StretchIkTest, AWristSeedFromANearbySolutionIsTriedFirst) {
  // An approach's waypoints with the base only sliding along x (as the task solves them): the
  // orientation set by the wrist alone. Seeded with the true wrist angles the solver finds every
  // pose; its own seeds miss some.
  IkOptions sliding;
  sliding.max_base_translation_m = 0.3;
  sliding.max_base_rotation_rad = 1e-4;
  const StretchIk ik(model_, sliding);
  std::mt19937 rng(7);
  // The wrist turned past its half turn and rolled nearly over: where the solver's own seeds
  // settle in a local minimum now and then.
  std::uniform_real_distribution<double> lift(0.2, 1.0), arm(0.05, 0.5), yaw(3.1, 3.9), pitch(-1.45, -0.75),
      roll(-3.1, -2.6), base_x(-0.2, 0.2);
  int seeded = 0, unseeded = 0;
  const int n = 60;
  for (int k = 0; k < n; ++k) {
    const JointValues q{{"joint_lift", lift(rng)}, {"joint_arm", arm(rng)}, {"joint_wrist_yaw", yaw(rng)},
                        {"joint_wrist_pitch", pitch(rng)}, {"joint_wrist_roll", roll(rng)}};
    const Eigen::Isometry3d T = ik.graspPose(base_x(rng), 0, q);
    IkRequest request{T.translation(), T.linear()};
    if (ik.solve(request).ok()) ++unseeded;
    request.wrist_seed = {q.at("joint_wrist_yaw"), q.at("joint_wrist_pitch"), q.at("joint_wrist_roll")};
    const IkSolution s = ik.solve(request);
    EXPECT_TRUE(s.ok()) << k << ": " << s.message;
    if (s.ok()) ++seeded;
  }
  std::printf("sliding base: %d/%d seeded, %d/%d with the solver's own seeds\n", seeded, n, unseeded, n);
  EXPECT_EQ(seeded, n);
  EXPECT_LT(unseeded, n) << "the poses no longer show what the seed is for";
  IkRequest bad{p0(), std::nullopt};
  bad.wrist_seed = {0, std::nan(""), 0};
  EXPECT_THROW(ik.solve(bad), Error);
}

TEST_F(StretchIkTest, TargetInFrontIsReachedByRotatingTheBase) {
  const IkSolution s = ik_.solve({Eigen::Vector3d(0.6, 0.0, 0.7), std::nullopt});
  ASSERT_TRUE(s.ok()) << s.message;
  // The arm points along -y: a target straight ahead needs about +90 degrees of base rotation.
  EXPECT_GT(s.base_rotation_rad, 1.0);
  EXPECT_LT(s.base_rotation_rad, 2.2);
}

TEST_F(StretchIkTest, ReportsWhyATargetIsOutOfReach) {
  // Far outside: the conservative bounds answer at once.
  IkSolution s = ik_.solve({p0() + Eigen::Vector3d(0, -0.2, 2.0), std::nullopt});
  EXPECT_EQ(s.status, IkStatus::too_high) << s.message;
  EXPECT_NE(s.message.find("above"), std::string::npos);
  s = ik_.solve({p0() + Eigen::Vector3d(0, -0.2, -0.6), std::nullopt});
  EXPECT_EQ(s.status, IkStatus::too_low) << s.message;
  s = ik_.solve({Eigen::Vector3d(0.0, -1.6, 0.8), std::nullopt});
  EXPECT_EQ(s.status, IkStatus::too_far) << s.message;
  EXPECT_NE(s.message.find("beyond"), std::string::npos);
  // The shortfall as a number, the one the message gives (a next stand must be nearer by it).
  EXPECT_GT(s.beyond_m, 0.5);
  EXPECT_NEAR(s.beyond_m, std::stod(s.message.substr(s.message.find("target is ") + 10)), 1e-3) << s.message;
  EXPECT_EQ(ik_.solve({p0() + Eigen::Vector3d(0, -0.2, 0), std::nullopt}).beyond_m, 0.0);
  EXPECT_EQ(toString(IkStatus::too_far), "too_far");
  EXPECT_THROW(ik_.solve({Eigen::Vector3d(std::nan(""), 0, 0), std::nullopt}), Error);
  // Just above the top (0.2 m over the grasp centre at full lift with a level wrist; pitching up
  // by at most 0.56 rad gains ~0.12 m): inside the conservative bound, so the solver decides, with
  // the lift at its limit.
  s = ik_.solve({p0() + Eigen::Vector3d(0, -0.2, 1.1 + 0.2), std::nullopt});
  EXPECT_EQ(s.status, IkStatus::too_high) << s.message;
  ASSERT_TRUE(s.joints.count("joint_lift"));
  EXPECT_NEAR(s.joints.at("joint_lift"), 1.1, 1e-6);
  // The bounds themselves are sane: the wrist spans the lift's 1.1 m.
  EXPECT_NEAR(ik_.reach().wrist_z_max - ik_.reach().wrist_z_min, 1.1, 1e-3);
  EXPECT_GT(ik_.reach().gripper_reach, 0.1);
}

TEST_F(StretchIkTest, NoBaseMotionMeansNoRotationToFixAFrontTarget) {
  IkOptions o;
  o.max_base_rotation_rad = 0;
  o.max_base_translation_m = 0;
  const StretchIk fixed(model_, o);
  const IkSolution s = fixed.solve({Eigen::Vector3d(0.6, 0.0, 0.7), std::nullopt});
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.base_rotation_rad, 0.0);
}

}  // namespace
}  // namespace okrobot::model
