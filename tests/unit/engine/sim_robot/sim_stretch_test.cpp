// The simulated Stretch in-process, driven through DdsLink on a loopback domain of its own:
// head-camera depth equals the renderer's truth, the camera pose agrees with the URDF, a grasp
// attaches an object between the fingers, the object moves with the gripper and falls back to its
// surface on release, and the fail_next_grasp fault makes a close attach nothing.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <thread>

#include "api/dds/geometry_msgs.h"
#include "engine/core/error.h"
#include "engine/robot/dds_wire.h"
#include "engine/robot/stretch_names.h"
#include "engine/robot/robot_link.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim_robot/sim_stretch.h"
#include "tests/unit/engine/sim_robot/sim_link_fixture.h"

namespace okrobot::sim {
namespace {

using namespace okrobot::sim::testing;
using robot::JointTrajectory;



TEST(SimFaults, Parse) {
  const SimFaults f = parseFaults("drop_link=5:2,fail_next_grasp,runstop_at=7.5,slow_camera");
  EXPECT_DOUBLE_EQ(f.drop_link_at_s, 5);
  EXPECT_DOUBLE_EQ(f.drop_link_for_s, 2);
  EXPECT_TRUE(f.fail_next_grasp);
  EXPECT_DOUBLE_EQ(f.runstop_at_s, 7.5);
  EXPECT_DOUBLE_EQ(f.camera_hz, 1);
  EXPECT_THROW(parseFaults("drop_link=5"), Error);
  EXPECT_THROW(parseFaults("asteroid"), Error);
  EXPECT_THROW(parseFaults("runstop_at=-1"), Error);
}

TEST(SimStretch, HeadCameraDepthIsTheRenderersTruth) {
  useLoopbackDds();
  const int domain = uniqueDomain(21);
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  SimStretch sim(generateScene({}), opt);
  sim.start();
  auto link = connect(domain);
  const robot::CameraFrame frame = link->cameraFrame(5);
  const Camera cam = sim.lastCamera();  // the robot stands still: every frame has this camera
  ASSERT_EQ(frame.width, cam.width);
  EXPECT_DOUBLE_EQ(frame.fx, cam.fx);
  // The link's camera pose (URDF FK at the reported head joints) is the sim's.
  const Eigen::Vector3d base = sim.basePoseWorld();
  const Eigen::Isometry3d T_world_camera = yawPose(Eigen::Vector3d(base.x(), base.y(), 0), base.z()) * frame.T_base_camera;
  EXPECT_LT((T_world_camera.translation() - cam.T_world_camera.translation()).norm(), 1e-4);
  EXPECT_LT(Eigen::AngleAxisd(T_world_camera.linear().transpose() * cam.T_world_camera.linear()).angle(), 1e-4);
  RenderRequest req;
  req.rgb = false;
  req.instance_ids = true;
  const RenderResult truth = render(sim.sceneNow(), cam, req);
  std::size_t same = 0, valid = 0, ids_same = 0;
  for (std::size_t i = 0; i < truth.depth_m.size(); ++i) {
    const int expected = truth.depth_m[i] > 0 ? static_cast<int>(std::lround(truth.depth_m[i] * 1000.0)) : 0;
    if (expected > 0) ++valid;
    if (std::abs(frame.depth_mm[i] - expected) <= 1) ++same;
    if (frame.instance_ids[i] == truth.instance_id[i]) ++ids_same;
  }
  EXPECT_GT(valid, truth.depth_m.size() / 2);
  EXPECT_GE(same, truth.depth_m.size() * 999 / 1000);
  EXPECT_GE(ids_same, truth.depth_m.size() * 999 / 1000);
  const SimStats st = sim.stats();
  std::printf("[ measured ] render %.1f ms per 640x480 frame\n", st.mean_render_ms);
}

TEST(SimStretch, CmdVelOnlyInNavigationModeAndWallsStopTheBase) {
  useLoopbackDds();
  const int domain = uniqueDomain(24);
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  opt.camera_hz = 2;
  SimStretch sim(generateScene({}), opt);
  sim.start();
  auto link = connect(domain);
  const Eigen::Vector3d p0 = sim.basePoseWorld();
  // Position mode (the start mode): cmd_vel is ignored, as stretch_driver does.
  link->setMode("position");
  link->setBaseVelocity(0.3, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  link->setBaseVelocity(0, 0);
  EXPECT_LT((sim.basePoseWorld() - p0).head<2>().norm(), 1e-6);
  // Navigation mode: drive straight until something stops the base; it must not pass through.
  link->setMode("navigation");
  const robot::Pose2D o0 = link->state().odom_pose;
  const robot::Pose2D far{o0.x + 30 * std::cos(o0.yaw), o0.y + 30 * std::sin(o0.yaw), o0.yaw};
  robot::DriveOptions d;
  d.max_linear_mps = 0.5;
  d.final_yaw = false;
  d.timeout_s = 120;
  const robot::DriveResult r = link->driveTo(far, d, StopToken{});
  EXPECT_FALSE(r.reached);
  EXPECT_NE(r.reason.find("stalled"), std::string::npos) << r.reason;
  EXPECT_GE(sim.stats().collisions, 1u);
  const Eigen::Vector3d p1 = sim.basePoseWorld();
  FreeSpaceQuery q;
  q.z_max = 1.5;
  EXPECT_TRUE(isDiscFree(sim.sceneNow(), p1.head<2>(), 0.2, q)) << "the base ended inside an obstacle";
  // The watchdog: one cmd_vel (no re-sends) turns the base for about 0.5 s, then it stops.
  robot::dds::Participant pp(domain);
  robot::dds::Writer<geometry_msgs_msg_dds__Twist_> raw(pp, geometry_msgs_msg_dds__Twist__desc,
                                                         robot::names::kCmdVel);
  ASSERT_TRUE(waitFor([&] { return raw.matched() > 0; }, 5));
  const double yaw0 = sim.basePoseWorld().z();
  geometry_msgs_msg_dds__Twist_ twist{};
  twist.angular.z = 0.5;
  raw.write(twist);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const double turned = std::abs(std::remainder(sim.basePoseWorld().z() - yaw0, 2 * M_PI));
  EXPECT_GT(turned, 0.1);
  EXPECT_LT(turned, 0.35);  // 0.5 s at 0.5 rad/s plus the ramps, not 1.5 s worth
}

TEST(SimStretch, DropLinkAndRunstopFaults) {
  useLoopbackDds();
  const int domain = uniqueDomain(25);
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  opt.camera_hz = 2;
  opt.faults = parseFaults("drop_link=2:2.5,runstop_at=6");
  SimStretch sim(generateScene({}), opt);
  sim.start();
  auto link = connect(domain);
  const auto t0 = std::chrono::steady_clock::now();
  auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  ASSERT_TRUE(waitFor([&] { return !link->state().connected; }, 5)) << "drop_link did not drop the link";
  const double lost_at = since();
  ASSERT_TRUE(waitFor([&] { return link->state().connected; }, 6)) << "link did not come back";
  EXPECT_GT(since() - lost_at, 1.0);
  ASSERT_TRUE(waitFor([&] { return link->state().runstopped; }, 6));
  const auto r = link->runTrajectory(JointTrajectory::to({{"joint_lift", 0.6}}, 1.0), {}, StopToken{}, 5);
  EXPECT_EQ(r.status, robot::GoalStatus::rejected);
  link->setRunstop(false);
  ASSERT_TRUE(waitFor([&] { return !link->state().runstopped; }, 2));
  EXPECT_TRUE(link->runTrajectory(JointTrajectory::to({{"joint_lift", 0.6}}, 1.0), {}, StopToken{}, 5).succeeded());
}

TEST(SimStretch, UnhomedRefusesMotionUntilHomedThenStows) {
  useLoopbackDds();
  const int domain = uniqueDomain(26);
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  opt.camera_hz = 2;
  opt.start_homed = false;
  SimStretch sim(generateScene({}), opt);
  sim.start();
  auto link = connect(domain);
  ASSERT_TRUE(waitFor([&] { return link->state().battery_percentage > 0; }, 2));
  EXPECT_FALSE(link->state().homed);
  EXPECT_EQ(link->runTrajectory(JointTrajectory::to({{"joint_lift", 0.9}}, 1.0), {}, StopToken{}, 5).status,
            robot::GoalStatus::rejected);
  link->home();
  ASSERT_TRUE(waitFor([&] { return link->state().homed; }, 2));
  ASSERT_TRUE(link->runTrajectory(JointTrajectory::to({{"joint_lift", 0.9}, {"joint_arm", 0.2}}, 2.0), {},
                                  StopToken{}, 5).succeeded());
  link->stow();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const robot::RobotState s = link->state();
  EXPECT_NEAR(s.joint("joint_lift").value_or(-1), 0.2, 0.01);
  EXPECT_NEAR(s.joint("wrist_extension").value_or(-1), 0.0, 0.01);
  EXPECT_GT(s.battery_voltage, 10.0);
}

/// A graspable object and a base pose from which the arm (wrist yaw 0, pointing along -y of the
/// base) reaches its centre with `arm` extension, on free floor.
struct GraspSetup {
  const Object* object = nullptr;
  double x = 0, y = 0, yaw = 0, lift = 0;
};

GraspSetup findGraspSetup(const Scene& scene, double arm) {
  // Grasp centre in base_link at wrist yaw 0: (-0.021, -0.415 - arm, lift + 0.11) (URDF FK).
  for (const auto& o : scene.objects) {
    if (o.kind != ObjectKind::graspable) continue;
    const Aabb b = objectBounds(o);
    const Eigen::Vector3d ext = b.max - b.min;
    if (std::min(ext.x(), ext.y()) > 0.12) continue;
    const Eigen::Vector3d c = 0.5 * (b.min + b.max);
    const double lift = c.z() - 0.11;
    if (lift < 0.05 || lift > 1.05) continue;
    for (int k = 0; k < 16; ++k) {
      const double yaw = k * M_PI / 8;
      const Eigen::Vector2d off(-0.021, -0.415 - arm);
      const Eigen::Vector2d r(std::cos(yaw) * off.x() - std::sin(yaw) * off.y(),
                              std::sin(yaw) * off.x() + std::cos(yaw) * off.y());
      const Eigen::Vector2d base = c.head<2>() - r;
      FreeSpaceQuery q;
      q.z_max = 1.5;
      if (isDiscFree(scene, base, 0.23, q)) return {&o, base.x(), base.y(), yaw, lift};
    }
  }
  return {};
}

class SimGrasp : public ::testing::Test {
 protected:
  void startSim(bool fail_next_grasp, int salt) {
    useLoopbackDds();
    const int domain = uniqueDomain(salt);
    Scene scene = generateScene({});
    setup_ = findGraspSetup(scene, kArm);
    if (!setup_.object) GTEST_SKIP() << "no reachable graspable object in seed 1";
    object_id_ = setup_.object->id;
    object_z0_ = setup_.object->T_world_object.translation().z();
    SimStretchOptions opt;
    opt.domain = domain;
    opt.urdf_path = urdf();
    opt.has_start = true;
    opt.start_x = setup_.x;
    opt.start_y = setup_.y;
    opt.start_yaw = setup_.yaw;
    opt.faults.fail_next_grasp = fail_next_grasp;
    opt.camera_hz = 2;  // not under test here
    sim_ = std::make_unique<SimStretch>(std::move(scene), opt);
    sim_->start();
    link_ = connect(domain);
  }
  robot::TrajectoryResult move(const std::vector<std::pair<std::string, double>>& targets, double seconds) {
    return link_->runTrajectory(JointTrajectory::to(targets, seconds), {}, StopToken{}, 10);
  }
  /// Lift and wrist to the object with the gripper open, the arm out to it; the close's result.
  robot::TrajectoryResult reachAndClose() {
    EXPECT_TRUE(move({{"joint_lift", setup_.lift}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 0.0},
                      {"joint_wrist_pitch", 0.0}, {"joint_wrist_roll", 0.0}, {"gripper_aperture", 0.6}}, 4)
                    .succeeded());
    EXPECT_TRUE(move({{"joint_arm", kArm}}, 2).succeeded());
    return move({{"gripper_aperture", -0.3}}, 2);
  }
  double objectZ() const {
    const Scene s = sim_->sceneNow();
    return s.find(object_id_)->T_world_object.translation().z();
  }
  static constexpr double kArm = 0.25;
  GraspSetup setup_;
  std::uint16_t object_id_ = 0;
  double object_z0_ = 0;
  std::unique_ptr<SimStretch> sim_;
  std::unique_ptr<robot::RobotLink> link_;
};

TEST_F(SimGrasp, CloseAttachesLiftCarriesOpenDrops) {
  startSim(false, 22);
  if (!sim_) return;
  ASSERT_TRUE(reachAndClose().succeeded());
  EXPECT_EQ(sim_->stats().held_object, object_id_) << setup_.object->label;
  ASSERT_TRUE(move({{"joint_lift", setup_.lift + 0.1}}, 1.5).succeeded());
  EXPECT_NEAR(objectZ() - object_z0_, 0.1, 0.01);
  ASSERT_TRUE(move({{"gripper_aperture", 0.6}}, 1.5).succeeded());
  EXPECT_EQ(sim_->stats().held_object, -1);
  EXPECT_NEAR(objectZ(), object_z0_, 0.01) << "released object should fall back onto its surface";
}

TEST_F(SimGrasp, AnObjectLetGoTiltedComesToRestUprightUnderWhereItsMiddleHung) {
  startSim(false, 24);
  if (!sim_) return;
  ASSERT_TRUE(reachAndClose().succeeded());
  ASSERT_EQ(sim_->stats().held_object, object_id_) << setup_.object->label;
  ASSERT_TRUE(move({{"joint_lift", setup_.lift + 0.15}}, 2).succeeded());
  ASSERT_TRUE(move({{"joint_wrist_pitch", -1.0}}, 2).succeeded());
  const Scene hanging = sim_->sceneNow();
  const Object& held = *hanging.find(object_id_);
  const Aabb hung = objectBounds(held);
  const Eigen::Vector2d middle = (0.5 * (hung.min + hung.max)).head<2>();
  if ((held.T_world_object.translation().head<2>() - middle).norm() < 0.02)
    GTEST_SKIP() << held.label << " is too flat for its origin and its middle to hang apart";
  ASSERT_TRUE(move({{"gripper_aperture", 0.6}}, 1.5).succeeded());
  ASSERT_EQ(sim_->stats().held_object, -1);
  const Scene after = sim_->sceneNow();  // kept: find() points into it
  const Object& landed = *after.find(object_id_);
  const Aabb rest = objectBounds(landed);
  EXPECT_LT(((0.5 * (rest.min + rest.max)).head<2>() - middle).norm(), 0.01);
  EXPECT_NEAR(landed.T_world_object.linear()(2, 2), 1.0, 1e-9);  // upright
}

TEST_F(SimGrasp, FailNextGraspFaultAttachesNothing) {
  startSim(true, 23);
  if (!sim_) return;
  reachAndClose();
  EXPECT_EQ(sim_->stats().held_object, -1);
  EXPECT_GE(sim_->stats().grasp_failures, 1u);
}

}  // namespace
}  // namespace okrobot::sim
