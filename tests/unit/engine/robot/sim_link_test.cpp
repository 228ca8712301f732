// End to end over DDS on loopback: spawns `okrobot sim` (OKROBOT_BINARY) on a domain of its own and
// drives it through DdsLink, as the server does: navigation mode, 1 m forward and a 90 degree
// turn, lift + arm through FollowJointTrajectory, a head-camera frame checked against the scene's
// floor plane, limits rejected, link loss within 1.5 s of killing the sim, reconnection.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <thread>

#include "api/dds/okrobot_sim.h"
#include "engine/core/error.h"
#include "engine/robot/dds_wire.h"
#include "engine/robot/robot_link.h"
#include "engine/robot/stretch_names.h"
#include "tests/unit/engine/robot/dds_test_env.h"

extern char** environ;

namespace okrobot::robot {
namespace {

using Clock = std::chrono::steady_clock;

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

/// A child `okrobot sim` process; killed on destruction.
class SimProcess {
 public:
  explicit SimProcess(int domain) {
    const std::string d = std::to_string(domain);
    std::vector<std::string> args{OKROBOT_BINARY, "sim", "--seed", "1", "--domain", d};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    if (posix_spawn(&pid_, OKROBOT_BINARY, &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~SimProcess() { kill(SIGKILL); }
  bool ok() const { return pid_ > 0; }
  void kill(int sig) {
    if (pid_ <= 0) return;
    ::kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

template <class Pred>
bool waitFor(Pred pred, double seconds) {
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return pred();
}

/// The simulator's ground truth (world-frame base pose), read straight off its topic.
class GroundTruth {
 public:
  explicit GroundTruth(int domain)
      : pp_(domain), reader_(pp_, okrobot_sim_msg_dds__GroundTruth__desc, names::kSimGroundTruth, dds::sensorQos(1)) {}
  /// Latest base pose (x, y, yaw); waits up to 2 s for a fresh sample.
  std::optional<Pose2D> base() {
    std::optional<Pose2D> out;
    waitFor([&] {
      reader_.takeEach([&](const okrobot_sim_msg_dds__GroundTruth_& gt, const dds_sample_info_t&) {
        const auto& q = gt.base_pose.orientation;
        out = Pose2D{gt.base_pose.position.x, gt.base_pose.position.y,
                     std::atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))};
      });
      return out.has_value();
    }, 2);
    return out;
  }

 private:
  dds::Participant pp_;
  dds::Reader<okrobot_sim_msg_dds__GroundTruth_> reader_;
};

/// Floor pixels of `f` (every 4th row and column) back-projected with the frame's own pose on a
/// base at `base_world`: how many there are, and how many land within 2 cm of z = 0.
struct FloorFit {
  int floor_pixels = 0, on_plane = 0, valid = 0;
};
FloorFit floorFit(const CameraFrame& f, const Pose2D& base_world) {
  std::vector<std::uint16_t> floor_ids;
  for (const auto& [id, label] : f.instance_labels)
    if (label == "floor") floor_ids.push_back(id);
  const Eigen::Isometry3d T_world_base =
      Eigen::Translation3d(base_world.x, base_world.y, 0) * Eigen::AngleAxisd(base_world.yaw, Eigen::Vector3d::UnitZ());
  const Eigen::Isometry3d T_world_camera = T_world_base * f.T_base_camera;
  FloorFit fit;
  for (int v = 0; v < f.height; v += 4) {
    for (int u = 0; u < f.width; u += 4) {
      const std::size_t i = static_cast<std::size_t>(v) * f.width + u;
      if (f.depth_mm[i] > 0) ++fit.valid;
      if (std::find(floor_ids.begin(), floor_ids.end(), f.instance_ids[i]) == floor_ids.end() || f.depth_mm[i] == 0)
        continue;
      const double z = f.depth_mm[i] / 1000.0;
      const Eigen::Vector3d pc((u - f.cx) / f.fx * z, (v - f.cy) / f.fy * z, z);
      ++fit.floor_pixels;
      if (std::abs((T_world_camera * pc).z()) < 0.02) ++fit.on_plane;
    }
  }
  return fit;
}

class SimLink : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(OKROBOT_BINARY)) GTEST_SKIP() << "build the okrobot binary first: " << OKROBOT_BINARY;
    testing::useLoopbackDds();
    domain_ = testing::uniqueDomain(3);
    RobotLinkOptions o;
    o.link = "dds";
    o.domain = domain_;
    o.link_timeout_s = 1.0;
    o.urdf_path = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
    link_ = makeRobotLink(o);
  }
  int domain_ = 0;
  std::unique_ptr<RobotLink> link_;
};

TEST_F(SimLink, DrivesMovesJointsSeesAndNoticesLoss) {
  auto sim = std::make_unique<SimProcess>(domain_);
  ASSERT_TRUE(sim->ok());
  GroundTruth truth(domain_);
  ASSERT_TRUE(waitFor([&] { return link_->state().connected; }, 20)) << "sim never connected";
  ASSERT_TRUE(waitFor([&] { return link_->state().homed; }, 2));

  // Navigation mode.
  link_->setMode("navigation");
  ASSERT_TRUE(waitFor([&] { return link_->state().mode == "navigation"; }, 2));

  // 1 m forward, then 90 degrees left; odometry and ground truth agree.
  const Pose2D p0 = link_->state().odom_pose;
  const auto w0 = truth.base();
  ASSERT_TRUE(w0);
  DriveOptions opt;
  opt.final_yaw = false;
  const Pose2D ahead{p0.x + std::cos(p0.yaw), p0.y + std::sin(p0.yaw), p0.yaw};
  const DriveResult r1 = link_->driveTo(ahead, opt, StopToken{});
  ASSERT_TRUE(r1.reached) << r1.reason;
  opt.final_yaw = true;
  const Pose2D turned{ahead.x, ahead.y, wrap(p0.yaw + M_PI / 2)};
  const DriveResult r2 = link_->driveTo(turned, opt, StopToken{});
  ASSERT_TRUE(r2.reached) << r2.reason;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Pose2D p1 = link_->state().odom_pose;
  EXPECT_NEAR(std::hypot(p1.x - p0.x, p1.y - p0.y), 1.0, 0.02);
  EXPECT_NEAR(wrap(p1.yaw - p0.yaw), M_PI / 2, 2 * M_PI / 180);
  const auto w1 = truth.base();
  ASSERT_TRUE(w1);
  EXPECT_NEAR(std::hypot(w1->x - w0->x, w1->y - w0->y), std::hypot(p1.x - p0.x, p1.y - p0.y), 0.02);
  EXPECT_NEAR(wrap(w1->yaw - w0->yaw), wrap(p1.yaw - p0.yaw), 2 * M_PI / 180);
  std::printf("[ measured ] drive: odom %.4f m / %.3f deg, truth - odom %.4f m / %.3f deg\n",
              std::hypot(p1.x - p0.x, p1.y - p0.y), wrap(p1.yaw - p0.yaw) * 180 / M_PI,
              std::hypot(w1->x - w0->x, w1->y - w0->y) - std::hypot(p1.x - p0.x, p1.y - p0.y),
              (wrap(w1->yaw - w0->yaw) - wrap(p1.yaw - p0.yaw)) * 180 / M_PI);

  // Lift to 0.8 m and extend the arm 0.3 m through the action.
  int feedback = 0;
  const TrajectoryResult tr = link_->runTrajectory(
      JointTrajectory::to({{"joint_lift", 0.8}, {"joint_arm", 0.3}}, 3.0),
      [&](const TrajectoryFeedback& fb) { feedback += fb.actual.size() == 2 ? 1 : 0; }, StopToken{}, 10);
  EXPECT_EQ(tr.status, GoalStatus::succeeded) << tr.error_string;
  EXPECT_GT(feedback, 0);
  EXPECT_GT(tr.feedback_count, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const RobotState s = link_->state();
  ASSERT_TRUE(s.joint("joint_lift"));
  EXPECT_NEAR(*s.joint("joint_lift"), 0.8, 0.005);
  ASSERT_TRUE(s.joint("wrist_extension"));
  EXPECT_NEAR(*s.joint("wrist_extension"), 0.3, 0.005);

  // Limits are enforced at goal time.
  const TrajectoryResult bad = link_->runTrajectory(JointTrajectory::to({{"joint_lift", 1.5}}, 1.0), {}, StopToken{}, 5);
  EXPECT_EQ(bad.status, GoalStatus::rejected);

  // A head-camera frame whose depth agrees with the scene: floor pixels back-project to z = 0.
  const auto cam_t0 = Clock::now();
  const CameraFrame f = link_->cameraFrame(5);
  const double cam_wait = std::chrono::duration<double>(Clock::now() - cam_t0).count();
  const auto rate_t0 = Clock::now();
  for (int i = 0; i < 5; ++i) link_->cameraFrame(5);
  std::printf("[ measured ] camera: first frame after %.3f s, %.1f frames/s through cameraFrame()\n", cam_wait,
              5 / std::chrono::duration<double>(Clock::now() - rate_t0).count());
  ASSERT_EQ(f.width, 640);
  ASSERT_EQ(f.height, 480);
  ASSERT_EQ(f.depth_mm.size(), 640u * 480u);
  ASSERT_EQ(f.instance_ids.size(), 640u * 480u);
  const auto w2 = truth.base();
  ASSERT_TRUE(w2);
  const FloorFit fit = floorFit(f, *w2);
  EXPECT_GT(fit.valid, 1000);
  ASSERT_GT(fit.floor_pixels, 200) << "the head camera should see the floor";
  EXPECT_GT(fit.on_plane, 0.95 * fit.floor_pixels) << fit.on_plane << " of " << fit.floor_pixels << " floor pixels on z=0";

  // Kill the sim during a trajectory: the command fails with robot_link_lost and connected goes
  // false within 1.5 s.
  auto running = std::async(std::launch::async, [&] {
    try {
      link_->runTrajectory(JointTrajectory::to({{"joint_lift", 0.3}}, 6.0), {}, StopToken{}, 10);
      return std::string("finished");
    } catch (const Error& e) {
      return std::string(codeName(e.code()));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  const auto killed = Clock::now();
  sim->kill(SIGKILL);
  ASSERT_TRUE(waitFor([&] { return !link_->state().connected; }, 3));
  const double lost_after = std::chrono::duration<double>(Clock::now() - killed).count();
  EXPECT_LT(lost_after, 1.5);
  ASSERT_EQ(running.wait_for(std::chrono::seconds(3)), std::future_status::ready);
  EXPECT_EQ(running.get(), "robot_link_lost");
  EXPECT_THROW(link_->setMode("position"), Error);
  std::printf("[ measured ] link lost %.3f s after kill\n", lost_after);

  // Restart: the link reconnects on its own.
  sim = std::make_unique<SimProcess>(domain_);
  ASSERT_TRUE(waitFor([&] { return link_->state().connected; }, 20)) << "no reconnection";
  link_->setMode("position");
  EXPECT_TRUE(waitFor([&] { return link_->state().mode == "position"; }, 2));
}

// A frame taken while the head tilts is posed with the joints of its stamp, not of when it
// arrived (rendering and transport take tens of milliseconds, in which the head tilts on): its
// floor pixels still land on the floor.
TEST_F(SimLink, AFrameTakenWhileTheHeadTiltsIsPosedWhereTheHeadWasThen) {
  SimProcess sim(domain_);
  ASSERT_TRUE(sim.ok());
  GroundTruth truth(domain_);
  ASSERT_TRUE(waitFor([&] { return link_->state().connected && link_->state().homed; }, 20)) << "sim never connected";
  link_->setMode("position");
  ASSERT_EQ(link_->runTrajectory(JointTrajectory::to({{"joint_head_pan", 0.0}, {"joint_head_tilt", -0.3}}, 1.0), {},
                                 StopToken{}, 10).status,
            GoalStatus::succeeded);
  const auto base = truth.base();
  ASSERT_TRUE(base);
  // Tilting down at 0.5 rad/s: 50 ms of lag would put the floor 5 cm off at 2 m.
  auto tilting = std::async(std::launch::async, [&] {
    return link_->runTrajectory(JointTrajectory::to({{"joint_head_tilt", -1.3}}, 2.0), {}, StopToken{}, 10).status;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  int frames = 0, floor_pixels = 0, on_plane = 0;
  while (tilting.wait_for(std::chrono::milliseconds(0)) != std::future_status::ready && frames < 8) {
    const CameraFrame f = link_->cameraFrame(5);
    const FloorFit fit = floorFit(f, *base);
    if (tilting.wait_for(std::chrono::milliseconds(0)) == std::future_status::ready) break;  // taken after the tilt
    ++frames;
    floor_pixels += fit.floor_pixels;
    on_plane += fit.on_plane;
  }
  EXPECT_EQ(tilting.get(), GoalStatus::succeeded);
  ASSERT_GE(frames, 2) << "too few frames while the head moved";
  ASSERT_GT(floor_pixels, 200);
  std::printf("[ measured ] %d frames while tilting: %d of %d floor pixels within 2 cm of the floor\n", frames,
              on_plane, floor_pixels);
  EXPECT_GT(on_plane, 0.95 * floor_pixels);
}

TEST_F(SimLink, NoRobotLinkRefusesCommands) {
  RobotLinkOptions o;
  auto none = makeRobotLink(o);
  EXPECT_FALSE(none->state().connected);
  EXPECT_THROW(none->setMode("navigation"), Error);
  o.link = "serial";
  try {
    makeRobotLink(o);
    FAIL() << "unknown link accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_NE(std::string(e.what()).find("none, dds"), std::string::npos);
  }
}

}  // namespace
}  // namespace okrobot::robot
