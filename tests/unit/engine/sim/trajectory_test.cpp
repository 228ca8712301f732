#include <gtest/gtest.h>

#include <cmath>

#include "engine/scan/frame.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim/synth.h"
#include "engine/sim/trajectory.h"

namespace okrobot::sim {
namespace {

Trajectory walk(std::uint64_t seed, int frames = 1800, int fps = 30) {
  SceneOptions so;
  so.seed = seed;
  const Scene scene = generateScene(so);
  TrajectoryOptions to;
  to.seed = seed;
  to.frames = frames;
  to.fps = fps;
  return planScanTrajectory(scene, to);
}

double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

TEST(Trajectory, HeightBandSmoothAndDeterministic) {
  for (std::uint64_t seed : {1, 4}) {
    const Trajectory t = walk(seed);
    ASSERT_EQ(t.T_world_camera.size(), 1800u);
    ASSERT_EQ(t.timestamps.size(), 1800u);
    EXPECT_NEAR(t.timestamps.back(), 1799.0 / 30, 1e-9);
    EXPECT_GT(t.path_length_m, 10.0) << "the walk covers the rooms";
    double max_step = 0, max_turn = 0;
    for (std::size_t k = 0; k < t.T_world_camera.size(); ++k) {
      const double z = t.T_world_camera[k].translation().z();
      EXPECT_GE(z, 1.0);
      EXPECT_LE(z, 1.6);
      if (k) {
        max_step = std::max(max_step, (t.T_world_camera[k].translation() - t.T_world_camera[k - 1].translation()).norm());
        max_turn = std::max(max_turn, angleBetween(t.T_world_camera[k].linear(), t.T_world_camera[k - 1].linear()));
      }
    }
    EXPECT_LT(max_step, 1.5 / 30) << "faster than 1.5 m/s somewhere";
    EXPECT_LT(max_turn, 90.0 * M_PI / 180 / 30) << "turns faster than 90 deg/s somewhere";
    const Trajectory again = walk(seed);
    for (std::size_t k = 0; k < t.T_world_camera.size(); k += 97)
      EXPECT_TRUE(t.T_world_camera[k].isApprox(again.T_world_camera[k], 0.0));
  }
}

TEST(Trajectory, LooksDownAtTheRoomAndStaysOnFreeFloor) {
  SceneOptions so;
  so.seed = 1;
  const Scene scene = generateScene(so);
  TrajectoryOptions to;
  to.frames = 900;
  const Trajectory t = planScanTrajectory(scene, to);
  for (std::size_t k = 0; k < t.T_world_camera.size(); k += 10) {
    const Eigen::Vector3d forward = t.T_world_camera[k].linear().col(2);
    EXPECT_LT(forward.z(), 0.0) << "camera looks downwards a little";
    EXPECT_GT(forward.z(), -0.9);
    const Eigen::Vector3d p = t.T_world_camera[k].translation();
    EXPECT_TRUE(isDiscFree(scene, p.head<2>(), 0.15)) << "frame " << k << " at " << p.transpose();
  }
}

TEST(Trajectory, EveryRoomIsScannedEvenWhereFurnitureNarrowsADoor) {
  // Seeds 2-4 have a door that furniture narrows below the walker's 0.3 m clearance; the walk used
  // to skip the rooms behind it (seed 4: its bedroom, and the objects the tasks ask for there).
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    SceneOptions so;
    so.seed = seed;
    const Scene scene = generateScene(so);
    TrajectoryOptions to;
    to.seed = seed;
    const Trajectory t = planScanTrajectory(scene, to);
    std::vector<int> frames(scene.rooms.size(), 0);
    for (std::size_t k = 0; k < t.T_world_camera.size(); ++k) {
      const Eigen::Vector2d p = t.T_world_camera[k].translation().head<2>();
      EXPECT_TRUE(isDiscFree(scene, p, 0.05)) << "seed " << seed << " frame " << k << " at " << p.transpose();
      for (std::size_t r = 0; r < scene.rooms.size(); ++r)
        if ((p.array() >= scene.rooms[r].min.array()).all() && (p.array() <= scene.rooms[r].max.array()).all()) ++frames[r];
    }
    for (std::size_t r = 0; r < scene.rooms.size(); ++r)
      EXPECT_GE(frames[r], 150) << "seed " << seed << ": the " << scene.rooms[r].name << " is walked for under 5 s";
  }
}

TEST(Trajectory, FilePosesUseRecord3dConvention) {
  const Trajectory t = walk(1, 300);
  const Eigen::Isometry3d T_world_file = fileFrame(t);
  const Eigen::Isometry3d T0 = T_world_file.inverse() * t.T_world_camera[0];
  double pose[7];
  scan::poseToRecord3d(T0, pose);
  EXPECT_NEAR(pose[0], 0.0, 1e-9);
  EXPECT_NEAR(pose[1], 0.0, 1e-9);
  EXPECT_NEAR(pose[2], 0.0, 1e-9);
  EXPECT_NEAR(std::abs(pose[3]), 1.0, 1e-9);
  EXPECT_NEAR(Eigen::Vector3d(pose[4], pose[5], pose[6]).norm(), 0.0, 1e-9);
  // Gravity in the file frame is not along any axis: the floor is not level there.
  const Eigen::Vector3d down_file = T_world_file.linear().transpose() * Eigen::Vector3d(0, 0, -1);
  EXPECT_LT(std::abs(down_file.y()), 0.99);
  EXPECT_GT(std::abs(down_file.z()), 0.1);
}

TEST(Trajectory, RejectsBadOptions) {
  SceneOptions so;
  const Scene scene = generateScene(so);
  TrajectoryOptions to;
  to.frames = 0;
  EXPECT_ANY_THROW(planScanTrajectory(scene, to));
  to.frames = 10;
  to.fps = 0;
  EXPECT_ANY_THROW(planScanTrajectory(scene, to));
}

/// Calls fn(instance id, world point) for every pixel the phone's LiDAR sees with high confidence
/// in every 5th frame of the walk, rendered at the depth camera's full size.
template <class Fn>
void forEachGoodPixel(const SceneMesh& mesh, const Trajectory& t, Fn fn) {
  const SynthOptions syn;
  RenderRequest req;
  req.rgb = false;
  req.incidence = true;
  for (std::size_t k = 0; k < t.T_world_camera.size(); k += 5) {
    const Camera cam = phoneCamera(syn, t.T_world_camera[k]).scaledTo(syn.depth_width, syn.depth_height);
    const RenderResult r = render(mesh, cam, req);
    for (int v = 0; v < r.height; ++v)
      for (int u = 0; u < r.width; ++u) {
        const std::size_t p = static_cast<std::size_t>(v) * r.width + u;
        const double d = r.depth_m[p];
        if (!(d >= 0.1 && d <= syn.sensor.conf_high_depth_m && r.cos_incidence[p] >= syn.sensor.conf_high_cos)) continue;
        fn(r.instance_id[p], cam.T_world_camera * Eigen::Vector3d((u - cam.cx) / cam.fx * d, (v - cam.cy) / cam.fy * d, d));
      }
  }
}

/// Objects (not walls or floor) with fewer than 30 such pixels over the walk (the benchmarks'
/// "seen by the scan").
std::vector<std::uint16_t> barelySeen(const Scene& scene, const Trajectory& t) {
  std::vector<long> px(65536, 0);
  forEachGoodPixel(buildSceneMesh(scene), t, [&](std::uint16_t id, const Eigen::Vector3d&) { ++px[id]; });
  std::vector<std::uint16_t> out;
  for (const Object& o : scene.objects)
    if (o.kind != ObjectKind::structure && px[o.id] < 30) out.push_back(o.id);
  return out;
}

TEST(Trajectory, TurnsToTheObjectsTheWalkWouldBarelySee) {
  // Seeds 1-5 walked without looks leave 11 objects (a mug on a counter behind the walker, a box
  // by the wall, a banana on a TV stand in a corner) under 30 high-confidence pixels; every one of
  // them is in plain view from some place the walk passes.
  std::size_t missed_without = 0, missed_with = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SceneOptions so;
    so.seed = seed;
    const Scene scene = generateScene(so);
    TrajectoryOptions to = walkOptions([&] {
      SynthOptions syn;
      syn.seed = seed;
      return syn;
    }());
    const Trajectory with = planScanTrajectory(scene, to);
    to.look_at_missed = false;
    const Trajectory without = planScanTrajectory(scene, to);
    EXPECT_TRUE(without.looked_at.empty());
    EXPECT_FALSE(with.looked_at.empty()) << "seed " << seed;
    const auto before = barelySeen(scene, without), after = barelySeen(scene, with);
    missed_without += before.size();
    missed_with += after.size();
    for (const std::uint16_t id : after)
      EXPECT_TRUE(std::find(before.begin(), before.end(), id) != before.end())
          << "seed " << seed << ": the looks lost object " << id << " (" << scene.find(id)->label << ")";
    // The walk itself is the same: only where the phone points changes.
    ASSERT_EQ(with.T_world_camera.size(), without.T_world_camera.size());
    for (std::size_t k = 0; k < with.T_world_camera.size(); ++k)
      ASSERT_LT((with.T_world_camera[k].translation() - without.T_world_camera[k].translation()).norm(), 1e-12);
  }
  EXPECT_GE(missed_without, 8u) << "the walk without looks barely sees fewer objects than it did";
  EXPECT_LE(missed_with, 1u) << "of " << missed_without << " barely seen without looks";
}

TEST(Trajectory, SeesTheFloorOfEveryDoorway) {
  // The walk looks into the room it enters, not down: crossing a door it used to leave the floor
  // there unseen, and the map then closed the doorway (seed 1's bedroom could not be reached).
  // Counted here at the depth camera's full size: floor pixels within 0.4 m of the door's centre
  // that the LiDAR sees with high confidence, over every 5th frame.
  const SynthOptions syn;
  int doors = 0, bare_without = 0, bare_with = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SceneOptions so;
    so.seed = seed;
    const Scene scene = generateScene(so);
    const SceneMesh mesh = buildSceneMesh(scene);
    SynthOptions s = syn;
    s.seed = seed;
    TrajectoryOptions to = walkOptions(s);
    const Trajectory with = planScanTrajectory(scene, to);
    to.look_at_missed = false;
    const Trajectory without = planScanTrajectory(scene, to);
    auto floorSeen = [&](const Trajectory& t) {
      std::vector<long> px(scene.doors.size(), 0);
      forEachGoodPixel(mesh, t, [&](std::uint16_t, const Eigen::Vector3d& w) {
        if (std::abs(w.z()) > 0.02) return;
        for (std::size_t i = 0; i < scene.doors.size(); ++i) px[i] += (w.head<2>() - scene.doors[i].center).norm() <= 0.4;
      });
      return px;
    };
    const auto a = floorSeen(with), b = floorSeen(without);
    for (std::size_t i = 0; i < scene.doors.size(); ++i) {
      ++doors;
      bare_with += a[i] < 2000;
      bare_without += b[i] < 2000;
      EXPECT_GE(a[i], 2000) << "seed " << seed << " door " << i << " at " << scene.doors[i].center.transpose()
                            << ": floor pixels " << a[i] << " (without looks " << b[i] << ")";
    }
  }
  EXPECT_GE(bare_without, 1) << "every doorway's floor was seen without looks too: the test shows nothing";
  EXPECT_EQ(bare_with, 0) << "of " << doors << " doors";
}

}  // namespace
}  // namespace okrobot::sim
