// The project's Stretch URDF: loads with urdfdom, FK is sane, limits are checked, and it agrees
// with Hello Robot's own SE3 URDF on the arm chain within 1 mm.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/model/stretch_model.h"

namespace okrobot::model {
namespace {

const std::string kOwnUrdf = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
const std::string kReferenceUrdf = std::string(OKROBOT_SHARED_DIR) + "/reference/stretch_se3.urdf";

TEST(StretchModel, LoadsOwnUrdfWithDriverJoints) {
  const StretchModel m = StretchModel::load(kOwnUrdf);
  EXPECT_EQ(m.rootLink(), "base_link");
  for (const char* j : {"joint_lift", "joint_arm_l0", "joint_arm_l3", "joint_wrist_yaw", "joint_wrist_pitch",
                        "joint_wrist_roll", "joint_head_pan", "joint_head_tilt", "joint_left_wheel"})
    EXPECT_NE(m.joint(j), nullptr) << j;
  ASSERT_TRUE(m.limits("joint_lift"));
  EXPECT_DOUBLE_EQ(m.limits("joint_lift")->second, 1.1);
  ASSERT_TRUE(m.limits("joint_arm"));
  EXPECT_NEAR(m.limits("joint_arm")->second, 0.52, 1e-9);
  EXPECT_TRUE(m.hasLink("camera_color_optical_frame"));
  EXPECT_TRUE(m.hasLink("link_grasp_center"));
}

TEST(StretchModel, ForwardKinematicsMovesTheGripperAsExpected) {
  const StretchModel m = StretchModel::load(kOwnUrdf);
  const Eigen::Vector3d p0 = m.linkPose("link_grasp_center", {{"joint_lift", 0.2}, {"joint_arm", 0.0}}).translation();
  const Eigen::Vector3d p1 = m.linkPose("link_grasp_center", {{"joint_lift", 0.7}, {"joint_arm", 0.3}}).translation();
  // Lift raises z one for one; the arm extends along -y of base_link.
  EXPECT_NEAR(p1.z() - p0.z(), 0.5, 1e-4);  // the URDF rounds pi/2 to 1.5708
  EXPECT_NEAR(p1.y() - p0.y(), -0.3, 1e-4);
  EXPECT_NEAR(p1.x() - p0.x(), 0.0, 1e-4);
  // The head camera sits about 1.3 m up the mast, looking forward at zero pan/tilt.
  const Eigen::Isometry3d cam = m.linkPose("camera_color_optical_frame", {});
  EXPECT_GT(cam.translation().z(), 1.2);
  EXPECT_LT(cam.translation().z(), 1.4);
  const Eigen::Vector3d optical_axis = cam.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_GT(optical_axis.x(), 0.95);
  EXPECT_THROW(m.linkPose("no_such_link", {}), Error);
}

TEST(StretchModel, LimitsAreChecked) {
  const StretchModel m = StretchModel::load(kOwnUrdf);
  EXPECT_FALSE(m.checkLimits({{"joint_lift", 0.8}, {"joint_arm", 0.3}, {"joint_wrist_yaw", 3.9}}));
  auto bad = m.checkLimits({{"joint_lift", 1.2}});
  ASSERT_TRUE(bad);
  EXPECT_NE(bad->find("joint_lift"), std::string::npos);
  EXPECT_TRUE(m.checkLimits({{"joint_arm", 0.6}}));
  EXPECT_TRUE(m.checkLimits({{"joint_head_tilt", -1.6}}));
  EXPECT_TRUE(m.checkLimits({{"joint_elbow", 0.0}}));
  EXPECT_FALSE(m.checkLimits({{"translate_mobile_base", 5.0}, {"gripper_aperture", 0.2}}));
}

TEST(StretchModel, BadFilesAreRefused) {
  EXPECT_THROW(StretchModel::load("/nonexistent/stretch.urdf"), Error);
  EXPECT_THROW(StretchModel::parse("<robot name='x'><link name='a'/><joint name='j' type='bogus'/></robot>"), Error);
}

TEST(StretchModel, AgreesWithHelloRobotSe3UrdfOnArmAndHead) {
  if (!std::filesystem::exists(kReferenceUrdf)) GTEST_SKIP() << "no " << kReferenceUrdf;
  const StretchModel own = StretchModel::load(kOwnUrdf);
  const StretchModel ref = StretchModel::load(kReferenceUrdf);  // meshes are referenced but never needed
  const JointValues poses[] = {
      {},
      {{"joint_lift", 0.8}, {"joint_arm", 0.3}},
      {{"joint_lift", 1.1}, {"joint_arm", 0.52}, {"joint_wrist_yaw", 1.2}, {"joint_wrist_pitch", -0.7},
       {"joint_wrist_roll", 0.4}},
      {{"joint_lift", 0.3}, {"joint_arm", 0.1}, {"joint_wrist_yaw", -1.5}, {"joint_head_pan", -1.2},
       {"joint_head_tilt", -0.6}},
  };
  for (const auto& q : poses) {
    for (const char* link : {"link_lift", "link_arm_l0", "link_wrist_yaw", "link_wrist_pitch", "link_wrist_roll",
                             "link_grasp_center", "camera_color_optical_frame"}) {
      const Eigen::Isometry3d a = own.linkPose(link, q);
      const Eigen::Isometry3d b = ref.linkPose(link, q);
      EXPECT_LT((a.translation() - b.translation()).norm(), 1e-3) << link;
      EXPECT_LT(Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle(), 1e-3) << link;
    }
  }
}

}  // namespace
}  // namespace okrobot::model

namespace okrobot::model {
namespace {

TEST(StretchModel, CollisionShapesAndMovingLinksComeFromTheUrdf) {
  const StretchModel m = StretchModel::load(kOwnUrdf);
  // config/stretch.urdf: base_link has a 0.34 x 0.33 x 0.18 box at (-0.11, 0, 0.09).
  const CollisionShape* base = nullptr;
  int gripper_shapes = 0;
  for (const auto& s : m.collisionShapes()) {
    if (s.link == "base_link") base = &s;
    if (s.link.rfind("link_gripper", 0) == 0) ++gripper_shapes;
  }
  ASSERT_NE(base, nullptr);
  EXPECT_EQ(base->type, CollisionShape::Type::box);
  EXPECT_TRUE(base->size.isApprox(Eigen::Vector3d(0.34, 0.33, 0.18)));
  EXPECT_TRUE(base->T_link_shape.translation().isApprox(Eigen::Vector3d(-0.11, 0, 0.09)));
  EXPECT_EQ(gripper_shapes, 3);  // body + two fingers
  const auto moving = m.linksBelow("joint_lift");
  auto has = [&](const char* l) { return std::find(moving.begin(), moving.end(), l) != moving.end(); };
  EXPECT_TRUE(has("link_lift"));
  EXPECT_TRUE(has("link_arm_l0"));
  EXPECT_TRUE(has("link_grasp_center"));
  EXPECT_FALSE(has("base_link"));
  EXPECT_FALSE(has("link_head"));
  EXPECT_TRUE(m.linksBelow("no_such_joint").empty());
}

TEST(StretchModel, LinkPosesAgreeWithLinkPose) {
  const StretchModel m = StretchModel::load(kOwnUrdf);
  const JointValues q{{"joint_lift", 0.7}, {"joint_arm", 0.25}, {"joint_wrist_yaw", 0.8}, {"joint_wrist_pitch", -0.4},
                      {"joint_wrist_roll", 1.1}, {"joint_head_pan", -0.5}};
  const std::vector<std::string> links{"link_gripper_finger_left", "link_lift", "base_link", "link_wrist_roll",
                                       "camera_color_optical_frame", "link_grasp_center"};
  const auto poses = m.linkPoses(links, q);
  ASSERT_EQ(poses.size(), links.size());
  for (std::size_t k = 0; k < links.size(); ++k)
    EXPECT_TRUE(poses[k].isApprox(m.linkPose(links[k], q), 1e-12)) << links[k];
  EXPECT_THROW(m.linkPoses({"nope"}, q), Error);
}

}  // namespace
}  // namespace okrobot::model
