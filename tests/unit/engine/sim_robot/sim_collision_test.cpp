// Collisions of the simulated Stretch's links with the scene: the RobotCollider on its own (the
// stowed robot on free floor touches nothing, an arm inside a table top is a hard contact, a
// gripper around a mug is a grasp, backing out is allowed), and end to end through DdsLink: a
// correct reach over a table to an object and a close count no collision, lowering the arm
// through the table top is aborted with "collision with <label>", lowering the gripper into a
// sink (pointing down) is no collision, down onto the basin's bottom is.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <thread>

#include "engine/model/stretch_model.h"
#include "engine/robot/robot_link.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim_robot/sim_collision.h"
#include "engine/sim_robot/sim_stretch.h"
#include "tests/unit/engine/sim_robot/sim_link_fixture.h"

namespace okrobot::sim {
namespace {

using namespace okrobot::sim::testing;
using robot::JointTrajectory;
using Clock = std::chrono::steady_clock;


const okrobot::model::StretchModel& model() {
  static const okrobot::model::StretchModel m = okrobot::model::StretchModel::load(urdf());
  return m;
}

okrobot::model::JointValues joints(double lift, double arm, double yaw, double pitch, double grip) {
  return {{"joint_lift", lift},          {"joint_arm", arm},        {"joint_wrist_yaw", yaw},
          {"joint_wrist_pitch", pitch},  {"joint_wrist_roll", 0.0}, {"joint_head_pan", 0.0},
          {"joint_head_tilt", -0.6},     {"gripper_aperture", grip}};
}

/// A base pose (world) from which the grasp centre at joints `q` lands on world `target` (x, y),
/// with a free footprint; `prefer` (optional) keeps bases on one side: a predicate on (x, y).
struct BaseFor {
  bool found = false;
  double x = 0, y = 0, yaw = 0;
};

template <class Prefer>
BaseFor baseReaching(const Scene& scene, const Eigen::Vector2d& target, const okrobot::model::JointValues& q,
                     Prefer prefer) {
  const Eigen::Vector3d off = model().linkPose("link_grasp_center", q).translation();
  FreeSpaceQuery fq;
  fq.z_max = 1.5;
  for (int k = 0; k < 32; ++k) {
    const double yaw = k * M_PI / 16;
    const Eigen::Vector2d r(std::cos(yaw) * off.x() - std::sin(yaw) * off.y(), std::sin(yaw) * off.x() + std::cos(yaw) * off.y());
    const Eigen::Vector2d base = target - r;
    if (!prefer(base)) continue;
    if (isDiscFree(scene, base, 0.24, fq)) return {true, base.x(), base.y(), yaw};
  }
  return {};
}

/// A graspable object standing on furniture (not in a receptacle), small enough for the gripper,
/// and a base pose and arm extension that put the grasp centre on its centre.
struct Reach {
  const Object* object = nullptr;
  BaseFor base;
  double lift = 0, arm = 0;
};

Reach objectOnFurniture(const Scene& scene) {
  // Tables and counters first: the arm reaches over their tops.
  for (int pass = 0; pass < 2; ++pass)
  for (const auto& o : scene.objects) {
    if (o.kind != ObjectKind::graspable || o.support_id == kNoInstance) continue;
    const Object* support = scene.find(o.support_id);
    if (!support || support->kind != ObjectKind::furniture) continue;
    const bool table = support->label.find("table") != std::string::npos ||
                       support->label.find("counter") != std::string::npos || support->label == "desk";
    if (pass == 0 && !table) continue;
    const Aabb b = objectBounds(o);
    const Eigen::Vector3d ext = b.max - b.min;
    if (std::min(ext.x(), ext.y()) > 0.12 || ext.z() < 0.06) continue;
    const Eigen::Vector3d c = 0.5 * (b.min + b.max);
    const double lift = c.z() - 0.11;
    if (lift < 0.3 || lift > 1.0) continue;
    for (double arm = 0.1; arm <= 0.45; arm += 0.05) {
      const BaseFor base = baseReaching(scene, c.head<2>(), joints(lift, arm, 0.0, 0.0, 0.6),
                                        [](const Eigen::Vector2d&) { return true; });
      if (base.found) return {&o, base, lift, arm};
    }
  }
  return {};
}

TEST(RobotCollider, StowedOnFreeFloorTouchesNothingAndAnArmInATableIsHard) {
  const Scene scene = generateScene({});
  RobotCollider collider(model());
  collider.setScene(scene, kNoInstance);
  const Reach setup = objectOnFurniture(scene);
  ASSERT_NE(setup.object, nullptr);
  const Object* mug = setup.object;
  const double lift = setup.lift;
  const BaseFor base = setup.base;
  const auto reach = joints(lift, setup.arm, 0.0, 0.0, 0.6);
  const Eigen::Isometry3d T_world_base = yawPose(Eigen::Vector3d(base.x, base.y, 0), base.yaw);
  // Stowed at that spot: nothing.
  EXPECT_TRUE(collider.contacts(T_world_base, joints(0.2, 0.0, 3.0, 0.0, 0.0)).empty());
  // Reaching to the object at its height: the gripper is around it (a grasp contact at most).
  const ContactSet at_object = collider.contacts(T_world_base, reach);
  for (const auto& [key, contact] : at_object)
    EXPECT_NE(contact.kind, ContactKind::hard)
        << collider.linkNames()[contact.link] << " / " << collider.objectLabel(contact.object);
  // 15 cm lower the gripper is in the table top: hard, and deeper than before.
  const ContactSet in_table = collider.contacts(T_world_base, joints(lift - 0.15, setup.arm, 0.0, 0.0, 0.6));
  const Contact* hit = deeperHardContact(in_table, at_object);
  ASSERT_NE(hit, nullptr);
  EXPECT_EQ(hit->object, mug->support_id) << collider.objectLabel(hit->object);
  // Backing out of it (going up again) is allowed.
  EXPECT_EQ(deeperHardContact(collider.contacts(T_world_base, joints(lift - 0.1, setup.arm, 0.0, 0.0, 0.6)), in_table),
            nullptr);
}

class SimCollision : public ::testing::Test {
 protected:
  void startAt(const BaseFor& base, int salt, Scene scene) {
    useLoopbackDds();
    const int domain = uniqueDomain(salt);
    SimStretchOptions opt;
    opt.domain = domain;
    opt.urdf_path = urdf();
    opt.has_start = true;
    opt.start_x = base.x;
    opt.start_y = base.y;
    opt.start_yaw = base.yaw;
    opt.camera_hz = 2;
    opt.speed = 4;  // trajectories in simulated seconds: 4x quicker
    sim_ = std::make_unique<SimStretch>(std::move(scene), opt);
    sim_->start();
    robot::RobotLinkOptions o;
    o.link = "dds";
    o.domain = domain;
    o.urdf_path = urdf();
    link_ = robot::makeRobotLink(o);
    const auto end = Clock::now() + std::chrono::seconds(15);
    while (!link_->state().connected && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ASSERT_TRUE(link_->state().connected);
  }
  robot::TrajectoryResult move(const std::vector<std::pair<std::string, double>>& targets, double seconds) {
    return link_->runTrajectory(JointTrajectory::to(targets, seconds), {}, StopToken{}, 10);
  }
  std::unique_ptr<SimStretch> sim_;
  std::unique_ptr<robot::RobotLink> link_;
};

TEST_F(SimCollision, CorrectReachOverATableIsNoCollisionButLoweringThroughItAborts) {
  Scene scene = generateScene({});
  const Reach setup = objectOnFurniture(scene);
  ASSERT_NE(setup.object, nullptr);
  const std::uint16_t mug_id = setup.object->id;
  const std::string table = scene.find(setup.object->support_id)->label;
  const double lift = setup.lift;
  std::printf("[ setup    ] %s on the %s, lift %.3f, arm %.2f\n", setup.object->label.c_str(), table.c_str(), lift,
              setup.arm);
  startAt(setup.base, 51, std::move(scene));
  // Lift first (the wrist tucked: swinging it out below the top would hit the table), then the
  // pre-grasp with the arm in, then out over the table to the object, then close: no collision.
  ASSERT_TRUE(move({{"joint_lift", lift + 0.02}}, 2).succeeded()) << sim_->stats().last_hard_collision;
  ASSERT_TRUE(move({{"joint_lift", lift}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 0.0}, {"joint_wrist_pitch", 0.0},
                    {"joint_wrist_roll", 0.0}, {"gripper_aperture", 0.6}}, 4)
                  .succeeded())
      << sim_->stats().last_hard_collision;
  ASSERT_TRUE(move({{"joint_arm", setup.arm}}, 2).succeeded()) << sim_->stats().last_hard_collision;
  ASSERT_TRUE(move({{"gripper_aperture", -0.3}}, 2).succeeded());
  EXPECT_EQ(sim_->stats().held_object, mug_id);
  EXPECT_EQ(sim_->stats().collisions, 0u) << sim_->stats().last_hard_collision;
  EXPECT_EQ(sim_->stats().hard_collisions, 0u) << sim_->stats().last_hard_collision;
  // Release, then push the open gripper down through the table top.
  ASSERT_TRUE(move({{"gripper_aperture", 0.6}}, 1.5).succeeded());
  const robot::TrajectoryResult r = move({{"joint_lift", lift - 0.3}}, 3);
  EXPECT_EQ(r.status, robot::GoalStatus::aborted);
  EXPECT_NE(r.error_string.find("collision with " + table), std::string::npos) << r.error_string;
  EXPECT_EQ(sim_->stats().hard_collisions, 1u);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GT(link_->state().joint("joint_lift").value_or(0), lift - 0.2) << "the lift went on into the table";
  // Going back up is allowed.
  EXPECT_TRUE(move({{"joint_lift", lift + 0.05}}, 2).succeeded());
}

TEST_F(SimCollision, LoweringTheGripperIntoASinkIsNoCollision) {
  Scene scene = generateScene({});
  const Object* sink = nullptr;
  for (const auto& o : scene.objects)
    if (o.label == "sink") sink = &o;
  if (!sink) GTEST_SKIP() << "no sink in seed 1";
  const Eigen::Isometry3d T_world_sink = sink->T_world_object;
  const Aabb basin = partBounds(*sink, sink->parts.front());
  const double rim = basin.max.z();
  const Eigen::Vector2d centre = T_world_sink.translation().head<2>();
  // Gripper pointing down (wrist pitch -1.57).
  const double pitch = -1.57;
  const Eigen::Vector3d down_off = model().linkPose("link_grasp_center", joints(0.0, 0.0, 0.0, pitch, 0.6)).translation();
  // As high as the lift goes (1.1 m): the grasp centre then is about 5 cm above the rim.
  const double lift_above = std::min(1.09, rim + 0.15 - down_off.z());
  // Stand in front of the sink (its +y side; the tap is behind it), as close as the counter allows.
  BaseFor base;
  double arm = 0;
  for (arm = 0.2; arm <= 0.5 && !base.found; arm += 0.02)
    base = baseReaching(scene, centre, joints(lift_above, arm, 0.0, pitch, 0.6), [&](const Eigen::Vector2d& p) {
      return (T_world_sink.inverse() * Eigen::Vector3d(p.x(), p.y(), 0)).y() > 0.2;
    });
  arm -= 0.02;
  if (!base.found) GTEST_SKIP() << "no free base pose in front of the sink";
  std::printf("[ setup    ] sink rim at %.3f m, arm %.2f, lift %.3f\n", rim, arm, lift_above);
  startAt(base, 52, std::move(scene));
  ASSERT_TRUE(move({{"joint_lift", lift_above}}, 3).succeeded()) << sim_->stats().last_hard_collision;
  ASSERT_TRUE(move({{"joint_lift", lift_above}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 0.0},
                    {"joint_wrist_pitch", pitch}, {"joint_wrist_roll", 0.0}, {"gripper_aperture", 0.6}}, 4)
                  .succeeded())
      << sim_->stats().last_hard_collision;
  ASSERT_TRUE(move({{"joint_arm", arm}}, 2).succeeded()) << sim_->stats().last_hard_collision;
  // Down into the basin: the grasp centre 8 cm below the rim.
  const double lift_in = rim - 0.08 - down_off.z();
  ASSERT_LT(lift_in, lift_above - 0.1);
  const robot::TrajectoryResult r = move({{"joint_lift", lift_in}}, 2);
  EXPECT_TRUE(r.succeeded()) << r.error_string;
  EXPECT_EQ(sim_->stats().hard_collisions, 0u) << sim_->stats().last_hard_collision;
  // The grasp centre is inside the basin, below the rim.
  const Eigen::Vector3d p = sim_->basePoseWorld();
  const Eigen::Vector3d grasp = yawPose(Eigen::Vector3d(p.x(), p.y(), 0), p.z()) *
                                model().linkPose("link_grasp_center", joints(lift_in, arm, 0.0, pitch, 0.6)).translation();
  EXPECT_LT(grasp.z(), rim - 0.05);
  EXPECT_GT(grasp.x(), basin.min.x() + 0.05);
  EXPECT_LT(grasp.x(), basin.max.x() - 0.05);
  EXPECT_GT(grasp.y(), basin.min.y() + 0.05);
  EXPECT_LT(grasp.y(), basin.max.y() - 0.05);
  // Further down the fingers meet the basin's bottom: that is a collision.
  const robot::TrajectoryResult deeper = move({{"joint_lift", rim - 0.3 - down_off.z()}}, 2);
  EXPECT_EQ(deeper.status, robot::GoalStatus::aborted);
  EXPECT_NE(deeper.error_string.find("collision with sink"), std::string::npos) << deeper.error_string;
}

}  // namespace
}  // namespace okrobot::sim
