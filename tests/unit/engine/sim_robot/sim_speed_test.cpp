// The simulator faster than real time, through DdsLink in the same process on a loopback domain
// of its own: rt/clock runs N times faster and DdsLink::clockNow follows it; driveTo and
// followPath reach a goal metres away at speed 10 in about a tenth of the wall time of speed 1;
// a wall (or a block_path box) stops the base, followPath says "blocked" and a hard collision is
// counted; the move_object / block_path faults change the scene; fault text errors name the item;
// many SimStretch + DdsLink pairs come and go in one process without leaking threads.
#include <gtest/gtest.h>

#include <dirent.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <thread>

#include "engine/core/error.h"
#include "engine/robot/dds_link.h"
#include "engine/robot/robot_link.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim_robot/sim_stretch.h"
#include "tests/unit/engine/sim_robot/sim_link_fixture.h"

namespace okrobot::sim {
namespace {

using namespace okrobot::sim::testing;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// A start pose with `length` metres of free floor straight ahead (footprint disc + margin).
struct Lane {
  bool found = false;
  double x = 0, y = 0, yaw = 0;
};

Lane findLane(const Scene& scene, double length) {
  FreeSpaceQuery q;
  q.z_max = 1.5;
  for (const auto& room : scene.rooms) {
    for (double x = room.min.x() + 0.4; x < room.max.x() - 0.4; x += 0.2)
      for (double y = room.min.y() + 0.4; y < room.max.y() - 0.4; y += 0.2)
        for (int k = 0; k < 8; ++k) {
          const double yaw = k * M_PI / 4;
          bool free = true;
          for (double s = 0; s <= length + 0.3 && free; s += 0.05)
            free = isDiscFree(scene, Eigen::Vector2d(x + s * std::cos(yaw), y + s * std::sin(yaw)), 0.26, q);
          if (free) return {true, x, y, yaw};
        }
  }
  return {};
}

SimStretchOptions options(int domain, const Lane& lane, double speed) {
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  opt.camera_hz = 2;
  opt.speed = speed;
  opt.has_start = lane.found;
  opt.start_x = lane.x;
  opt.start_y = lane.y;
  opt.start_yaw = lane.yaw;
  return opt;
}

robot::DriveOptions quick() {
  robot::DriveOptions d;
  d.max_linear_mps = 0.5;
  d.max_angular_radps = 1.0;
  d.position_tolerance_m = 0.02;
  d.yaw_tolerance_rad = 0.02;
  d.timeout_s = 120;
  return d;
}

TEST(SimSpeed, ClockRunsNTimesFasterAndTheLinkFollowsIt) {
  useLoopbackDds();
  const int domain = uniqueDomain(31);
  SimStretchOptions opt;
  opt.domain = domain;
  opt.urdf_path = urdf();
  opt.camera_hz = 2;
  opt.speed = 10;
  SimStretch sim(generateScene({}), opt);
  sim.start();
  auto link = connect(domain);
  ASSERT_TRUE(waitFor([&] { return std::abs(link->clockNow() - sim.clockNow()) < 0.5; }, 3));
  const double sim0 = sim.clockNow(), link0 = link->clockNow();
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const double wall = since(t0);
  const double sim_rate = (sim.clockNow() - sim0) / wall;
  const double link_rate = (link->clockNow() - link0) / wall;
  std::printf("[ measured ] speed 10: sim clock %.2fx, link clock %.2fx, observed rate %.2f, control load %.0f%%\n",
              sim_rate, link_rate, link->clockRate(), 100 * sim.stats().control_load);
  EXPECT_GT(sim_rate, 7.5);  // 10 on a quiet machine; less when the cores are busy
  EXPECT_LT(sim_rate, 10.5);
  EXPECT_NEAR(link_rate, sim_rate, 1.0);
  EXPECT_NEAR(link->clockRate(), sim_rate, 1.5);
  EXPECT_LT(std::abs(link->clockNow() - sim.clockNow()), 0.3);
  // Stamps are sim time too.
  EXPECT_LT(std::abs(link->state().stamp_s - sim.clockNow()), 0.5);
  // sleepFor counts robot seconds: 2 robot seconds take about 0.2 s of wall time.
  const auto t1 = Clock::now();
  link->sleepFor(2.0, StopToken{});
  EXPECT_LT(since(t1), 0.6);
  // A stopped simulator: the link's clock goes on at real time, without going backwards.
  sim.stop();
  const double before = link->clockNow();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const double after = link->clockNow();
  EXPECT_GE(after, before);
  EXPECT_LT(after - before, 4.0);  // not 15 s (extrapolating at 10x)
  EXPECT_NEAR(link->clockRate(), 1.0, 1e-9);
}

/// Drives `distance` metres straight ahead with driveTo or followPath; returns the wall seconds.
double driveAhead(double speed, double distance, bool follow, int salt, double* error_m) {
  const int domain = uniqueDomain(salt);
  const Scene scene = generateScene({});
  const Lane lane = findLane(scene, distance);
  EXPECT_TRUE(lane.found);
  SimStretch sim(scene, options(domain, lane, speed));
  sim.start();
  auto link = connect(domain);
  link->setMode("navigation");
  const robot::Pose2D o = link->state().odom_pose;
  const robot::Pose2D goal{o.x + distance * std::cos(o.yaw), o.y + distance * std::sin(o.yaw), o.yaw};
  const auto t0 = Clock::now();
  robot::DriveResult r;
  int progress = 0;
  if (follow) {
    const robot::Pose2D mid{o.x + 0.5 * distance * std::cos(o.yaw), o.y + 0.5 * distance * std::sin(o.yaw), o.yaw};
    r = link->followPath({mid, goal}, quick(), StopToken{}, [&](const robot::FollowProgress& p) {
      ++progress;
      EXPECT_LE(p.remaining_m, distance + 0.1);
    });
    EXPECT_GT(progress, 10);
  } else {
    r = link->driveTo(goal, quick(), StopToken{});
  }
  const double wall = since(t0);
  EXPECT_TRUE(r.reached) << r.reason;
  const Eigen::Vector3d p = sim.basePoseWorld();
  *error_m = std::hypot(p.x() - (lane.x + distance * std::cos(lane.yaw)), p.y() - (lane.y + distance * std::sin(lane.yaw)));
  EXPECT_EQ(sim.stats().hard_collisions, 0u);
  return wall;
}

TEST(SimSpeed, DriveAndFollowAtSpeed10TakeATenthOfTheWallTime) {
  useLoopbackDds();
  double e1 = 0, e10 = 0, ef = 0;
  const double w1 = driveAhead(1, 2.5, false, 32, &e1);
  const double w10 = driveAhead(10, 2.5, false, 33, &e10);
  const double wf = driveAhead(10, 2.5, true, 34, &ef);
  std::printf("[ measured ] driveTo 2.5 m: %.2f s wall at speed 1 (error %.3f m), %.2f s at speed 10 (error %.3f m); "
              "followPath at speed 10: %.2f s (error %.3f m)\n",
              w1, e1, w10, e10, wf, ef);
  EXPECT_LT(w10, 0.3 * w1);
  EXPECT_LT(wf, 0.3 * w1);
  EXPECT_LT(e1, 0.03);
  EXPECT_LT(e10, 0.03);
  EXPECT_LT(ef, 0.03);
}

TEST(SimSpeed, WallStopsFollowPathAsBlockedAndCountsAHardCollision) {
  useLoopbackDds();
  const int domain = uniqueDomain(35);
  const Scene scene = generateScene({});
  const Lane lane = findLane(scene, 1.0);
  ASSERT_TRUE(lane.found);
  SimStretch sim(scene, options(domain, lane, 5));
  sim.start();
  auto link = connect(domain);
  link->setMode("navigation");
  const robot::Pose2D o = link->state().odom_pose;
  const robot::Pose2D far{o.x + 30 * std::cos(o.yaw), o.y + 30 * std::sin(o.yaw), o.yaw};
  const robot::DriveResult r = link->followPath({far}, quick(), StopToken{}, {});
  EXPECT_FALSE(r.reached);
  EXPECT_EQ(r.reason, "blocked");
  const SimStats st = sim.stats();
  EXPECT_GE(st.hard_collisions, 1u);
  EXPECT_GE(st.collisions, st.hard_collisions);
  EXPECT_FALSE(st.last_hard_collision.empty());
  std::printf("[ measured ] blocked by: %s\n", st.last_hard_collision.c_str());
  FreeSpaceQuery q;
  q.z_max = 1.5;
  EXPECT_TRUE(isDiscFree(sim.sceneNow(), sim.basePoseWorld().head<2>(), 0.2, q)) << "the base ended inside an obstacle";
}

TEST(SimFaults, ParseMoveObjectAndBlockPath) {
  const SimFaults f = parseFaults("move_object=7:1.5,-2,block_path=0.5,3.25,fail_next_grasp,block_path=-1,2");
  ASSERT_EQ(f.move_objects.size(), 1u);
  EXPECT_EQ(f.move_objects[0].id, 7);
  EXPECT_DOUBLE_EQ(f.move_objects[0].x, 1.5);
  EXPECT_DOUBLE_EQ(f.move_objects[0].y, -2);
  ASSERT_EQ(f.block_paths.size(), 2u);
  EXPECT_DOUBLE_EQ(f.block_paths[0].x(), 0.5);
  EXPECT_DOUBLE_EQ(f.block_paths[0].y(), 3.25);
  EXPECT_DOUBLE_EQ(f.block_paths[1].x(), -1);
  EXPECT_TRUE(f.fail_next_grasp);
  auto message = [](const std::string& text) {
    try {
      parseFaults(text);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("move_object=7:1.5").find("move_object=7:1.5"), std::string::npos) << message("move_object=7:1.5");
  EXPECT_NE(message("move_object=x:1,2").find("move_object=x:1,2"), std::string::npos);
  EXPECT_NE(message("move_object=0:1,2").find("1..65535"), std::string::npos);
  EXPECT_NE(message("block_path=1").find("block_path=1"), std::string::npos);
  EXPECT_NE(message("block_path=1,y").find("block_path=1,y"), std::string::npos);
  EXPECT_NE(message("fail_next_grasp,teleport=1").find("teleport"), std::string::npos);
  EXPECT_NE(message("drop_link=5").find("drop_link=5"), std::string::npos);
}

TEST(SimFaults, MoveObjectAndBlockPathChangeTheScene) {
  useLoopbackDds();
  const int domain = uniqueDomain(36);
  const Scene scene = generateScene({});
  const Lane lane = findLane(scene, 2.0);
  ASSERT_TRUE(lane.found);
  const Object* mug = nullptr;
  for (const auto& o : scene.objects)
    if (o.kind == ObjectKind::graspable && o.support_id != kNoInstance) mug = &o;
  ASSERT_NE(mug, nullptr);
  const Eigen::Vector2d block(lane.x + 1.2 * std::cos(lane.yaw), lane.y + 1.2 * std::sin(lane.yaw));
  // The object goes onto the floor 0.6 m to the side of the lane's start.
  const Eigen::Vector2d to(lane.x - 0.6 * std::sin(lane.yaw), lane.y + 0.6 * std::cos(lane.yaw));
  SimStretchOptions opt = options(domain, lane, 5);
  opt.camera_hz = 5;
  opt.faults = parseFaults("move_object=" + std::to_string(mug->id) + ":" + std::to_string(to.x()) + "," +
                           std::to_string(to.y()) + ",block_path=" + std::to_string(block.x()) + "," +
                           std::to_string(block.y()));
  SimStretch sim(scene, opt);
  const Scene now = sim.sceneNow();
  const Object* moved = now.find(mug->id);
  ASSERT_NE(moved, nullptr);
  EXPECT_NEAR(moved->T_world_object.translation().x(), to.x(), 1e-9);
  EXPECT_NEAR(moved->T_world_object.translation().y(), to.y(), 1e-9);
  const auto below = surfaceBelow(now, Eigen::Vector3d(to.x(), to.y(), 2.0), mug->id);
  ASSERT_TRUE(below.has_value());
  EXPECT_NEAR(moved->T_world_object.translation().z(), below->z, 1e-9);
  ASSERT_EQ(now.objects.size(), scene.objects.size() + 1);
  const Object& box = now.objects.back();
  EXPECT_EQ(box.label, "obstacle");
  const Aabb b = objectBounds(box);
  EXPECT_NEAR(b.max.x() - b.min.x(), 0.4, 1e-6);
  EXPECT_NEAR(b.max.z() - b.min.z(), 0.8, 1e-6);
  EXPECT_NEAR(0.5 * (b.min.x() + b.max.x()), block.x(), 1e-6);
  // Bad ids and places are refused, naming the item.
  SimStretchOptions bad = opt;
  bad.domain = uniqueDomain(37);
  bad.faults = parseFaults("move_object=9999:1,1");
  EXPECT_THROW((SimStretch{scene, bad}), Error);
  bad.faults = parseFaults("block_path=500,500");
  EXPECT_THROW((SimStretch{scene, bad}), Error);

  sim.start();
  auto link = connect(domain);
  // The head camera sees the box (it is 1.2 m ahead).
  const robot::CameraFrame frame = link->cameraFrame(5);
  std::size_t box_pixels = 0;
  for (auto id : frame.instance_ids) box_pixels += id == box.id;
  EXPECT_GT(box_pixels, 1000u);
  bool labelled = false;
  for (const auto& [id, label] : frame.instance_labels) labelled |= id == box.id && label == "obstacle";
  EXPECT_TRUE(labelled);
  // The base runs into it.
  link->setMode("navigation");
  const robot::Pose2D o = link->state().odom_pose;
  const robot::Pose2D goal{o.x + 2.0 * std::cos(o.yaw), o.y + 2.0 * std::sin(o.yaw), o.yaw};
  const robot::DriveResult r = link->followPath({goal}, quick(), StopToken{}, {});
  EXPECT_FALSE(r.reached);
  EXPECT_EQ(r.reason, "blocked");
  EXPECT_GE(sim.stats().hard_collisions, 1u);
  EXPECT_NE(sim.stats().last_hard_collision.find("obstacle"), std::string::npos) << sim.stats().last_hard_collision;
  const Eigen::Vector3d p = sim.basePoseWorld();
  EXPECT_LT(std::hypot(p.x() - block.x(), p.y() - block.y()), 1.0);  // it got there...
  EXPECT_GT(std::hypot(p.x() - block.x(), p.y() - block.y()), 0.2 + 0.21 - 0.01);  // ...and not into it
}

int threadCount() {
  int n = 0;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d))
      if (e->d_name[0] != '.') ++n;
    closedir(d);
  }
  return n;
}

TEST(SimLifecycle, ManySimsAndLinksInOneProcess) {
  useLoopbackDds();
  const Scene scene = generateScene({});
  // Warm-up pair (Cyclone's process-wide threads start with the first participant).
  {
    SimStretchOptions opt;
    opt.domain = uniqueDomain(40);
    opt.urdf_path = urdf();
    SimStretch sim(scene, opt);
    sim.start();
  }
  const int threads0 = threadCount();
  const int n = 6;
  double construct_s = 0, connect_s = 0, destroy_s = 0;
  for (int i = 0; i < n; ++i) {
    const int domain = uniqueDomain(41 + i);
    SimStretchOptions opt;
    opt.domain = domain;
    opt.urdf_path = urdf();
    opt.camera_hz = 2;
    opt.speed = 10;
    auto t0 = Clock::now();
    auto sim = std::make_unique<SimStretch>(scene, opt);
    sim->start();
    construct_s += since(t0);
    t0 = Clock::now();
    auto link = connect(domain);
    ASSERT_TRUE(link->state().connected);
    connect_s += since(t0);
    t0 = Clock::now();
    link.reset();
    sim.reset();
    destroy_s += since(t0);
  }
  std::printf("[ measured ] per SimStretch+DdsLink: construct+start %.3f s, connect %.3f s, destroy %.3f s\n",
              construct_s / n, connect_s / n, destroy_s / n);
  EXPECT_TRUE(waitFor([&] { return threadCount() <= threads0; }, 5)) << threadCount() << " threads, was " << threads0;
  EXPECT_LT(construct_s / n, 2.0);
  EXPECT_LT(destroy_s / n, 2.0);
}

}  // namespace
}  // namespace okrobot::sim
