// ICP localisation against a map cloud: recovers clicks 0.3 m / 10 degrees off, refuses nonsense.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "engine/mapping/voxel_map.h"
#include "engine/task/localizer.h"

namespace okrobot::task {
namespace {

/// Surface points of a furnished 6 x 5 m room every `step` metres (map frame, floor z = 0).
std::vector<Eigen::Vector3d> room(double step, double jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> noise(-jitter, jitter);
  std::vector<Eigen::Vector3d> p;
  auto add = [&](double x, double y, double z) { p.emplace_back(x + noise(rng), y + noise(rng), z + noise(rng)); };
  for (double z = 0.0; z <= 2.4; z += step) {
    for (double x = 0; x <= 6.0; x += step) add(x, 0, z), add(x, 5.0, z);
    for (double y = 0; y <= 5.0; y += step) add(0, y, z), add(6.0, y, z);
  }
  // A table (top at 0.75 m) in one corner, a cabinet against a wall, a pillar.
  for (double x = 4.0; x <= 5.2; x += step)
    for (double y = 3.4; y <= 4.2; y += step) add(x, y, 0.75);
  for (double x = 0.8; x <= 2.0; x += step)
    for (double z = 0.0; z <= 1.0; z += step) add(x, 0.5, z);
  for (double a = 0; a < 2 * M_PI; a += step / 0.15)
    for (double z = 0; z <= 2.4; z += step) add(2.5 + 0.15 * std::cos(a), 3.5 + 0.15 * std::sin(a), z);
  return p;
}

mapping::VoxelMap mapOf(const std::vector<Eigen::Vector3d>& points) {
  mapping::VoxelMap map;
  for (const auto& q : points) {
    mapping::Voxel v;
    v.position = q.cast<float>();
    v.points = 1;
    map.voxels.push_back(v);
  }
  return map;
}

/// Camera points seen by a robot at `robot_map` (the room sampled differently from the map),
/// expressed in an odom frame related to the map by `map_from_odom`.
std::vector<Eigen::Vector3d> seenFrom(const Pose2D& robot_map, const Transform2D& map_from_odom) {
  std::vector<Eigen::Vector3d> out;
  const Transform2D odom_from_map = map_from_odom.inverse();
  for (const auto& q : room(0.04, 0.01, 7)) {
    const Eigen::Vector2d d = q.head<2>() - Eigen::Vector2d(robot_map.x, robot_map.y);
    if (d.norm() > 3.5) continue;
    const Eigen::Vector2d o = odom_from_map.apply(Eigen::Vector2d(q.x(), q.y()));
    out.emplace_back(o.x(), o.y(), q.z());
  }
  return out;
}

TEST(Localizer, RecoversAClickThirtyCentimetresAndTenDegreesOff) {
  const mapping::VoxelMap map = mapOf(room(0.05, 0.0, 1));
  const Transform2D truth{1.0, -2.0, 0.4};  // map <- odom, what the robot really is
  const Pose2D robot{3.0, 2.5, 0.0};
  const auto points = seenFrom(robot, truth);
  // The user's click is off: the initial map <- odom is wrong by 0.3 m and 10 degrees at the robot.
  const Transform2D error{0.0, 0.0, 10 * M_PI / 180};
  Transform2D shift{robot.x, robot.y, 0};
  Transform2D wrong = Transform2D{0.25, -0.17, 0}.compose(shift.compose(error.compose(shift.inverse()))).compose(truth);
  const LocalizationResult r = refineAlignment(map, points, wrong, {robot.x, robot.y});
  ASSERT_TRUE(r.accepted) << r.message;
  const Pose2D corrected = r.map_from_odom.apply(truth.inverse().apply(robot));
  EXPECT_NEAR(corrected.x, robot.x, 0.03);
  EXPECT_NEAR(corrected.y, robot.y, 0.03);
  EXPECT_NEAR(angleDiff(corrected.yaw, robot.yaw), 0, 1.0 * M_PI / 180);
  EXPECT_LT(r.fitness_m, 0.03);
  EXPECT_GT(r.inlier_fraction, 0.8);
  EXPECT_GT(std::hypot(r.dx, r.dy), 0.2) << "the correction is reported";
}

/// A 1.4 m wide hallway along x (0..8 m) with door casings (15 cm wide, 10 cm deep) every 1.6 m.
std::vector<Eigen::Vector3d> hallway(double step) {
  std::vector<Eigen::Vector3d> p;
  for (double z = 0.1; z <= 2.2; z += step) {
    for (double x = 0; x <= 8.0; x += step) {
      const bool frame = std::fmod(x, 1.6) < 0.15;
      p.emplace_back(x, frame ? 0.1 : 0.0, z);
      p.emplace_back(x, frame ? 1.3 : 1.4, z);
    }
    for (double x0 = 0; x0 <= 8.0; x0 += 1.6)  // the casings' sides
      for (double d = step; d < 0.1; d += step)
        for (double x : {x0, x0 + 0.15}) p.emplace_back(x, d, z), p.emplace_back(x, 1.4 - d, z);
  }
  return p;
}

TEST(Localizer, StartsRoundTheClickFindWhatOneStartAlongAHallwayMisses) {
  const mapping::VoxelMap map = mapOf(hallway(0.05));
  const Pose2D robot{4.0, 0.7, 0.0};
  // Seen from the robot: the hallway sampled differently, within 3 m and 60 degrees of ahead,
  // in an odom frame that is the map shifted (the truth).
  const Transform2D truth{0.5, 0.2, 0.0};
  std::vector<Eigen::Vector3d> points;
  for (const auto& q : hallway(0.04)) {
    const Eigen::Vector2d d = q.head<2>() - Eigen::Vector2d(robot.x, robot.y);
    if (d.norm() > 3.0 || std::abs(std::atan2(d.y(), d.x())) > M_PI / 3) continue;
    const Eigen::Vector2d o = truth.inverse().apply(Eigen::Vector2d(q.x(), q.y()));
    points.emplace_back(o.x(), o.y(), q.z());
  }
  // The click: 0.2 m along the hallway and 6 degrees off.
  const Transform2D shift{robot.x, robot.y, 0};
  const Transform2D wrong =
      Transform2D{0.2, 0.05, 0}.compose(shift.compose(Transform2D{0, 0, 0.1}.compose(shift.inverse()))).compose(truth);
  auto error = [&](const LocalizationResult& r) {
    const Pose2D at = r.map_from_odom.apply(truth.inverse().apply(robot));
    return std::hypot(at.x - robot.x, at.y - robot.y);
  };
  LocalizerOptions one;
  auto t0 = std::chrono::steady_clock::now();
  const LocalizationResult single = refineAlignment(map, points, wrong, {robot.x, robot.y}, one);
  const double single_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LocalizerOptions many;
  many.multi_start_m = 0.15;
  many.multi_start_rad = 0.1;
  t0 = std::chrono::steady_clock::now();
  const LocalizationResult multi = refineAlignment(map, points, wrong, {robot.x, robot.y}, many);
  const double multi_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ measured ] hallway, %zu points: one start %.3f m off (inliers %.2f, %.2f s), starts round it %.3f m off (inliers %.2f, %.2f s)\n",
              points.size(), error(single), single.inlier_fraction, single_s, error(multi), multi.inlier_fraction, multi_s);
  ASSERT_TRUE(multi.accepted) << multi.message;
  EXPECT_LT(error(multi), 0.05);
  EXPECT_LT(error(multi), 0.5 * error(single)) << "one start slides along the hallway only part of the way";
  EXPECT_GE(multi.inlier_fraction, single.inlier_fraction);
}

TEST(Localizer, FacingOnlyAShelfsFrontTheGivenAlignmentStands) {
  // A plain wall along x at y = 2 and a shelf's front 0.3 m before it: seen from 0.8 m, nothing
  // fixes x, and ICP's pairs drift along the planes. The given alignment is right: it must stand.
  auto front = [](double step) {
    std::vector<Eigen::Vector3d> p;
    for (double z = 0.1; z <= 2.0; z += step)
      for (double x = 0; x <= 6.0; x += step) p.emplace_back(x, x >= 2.0 && x <= 3.5 && z <= 1.4 ? 1.7 : 2.0, z);
    return p;
  };
  const mapping::VoxelMap map = mapOf(front(0.05));
  const Pose2D robot{2.7, 0.9, M_PI / 2};
  std::vector<Eigen::Vector3d> points;
  for (const auto& q : front(0.037)) {
    const Eigen::Vector2d d = q.head<2>() - Eigen::Vector2d(robot.x, robot.y);
    if (d.norm() < 1.6 && std::abs(d.x()) < 0.6) points.push_back(q);  // map = odom
  }
  LocalizerOptions lo;
  lo.max_correspondence_m = {0.2, 0.1, 0.06};
  const LocalizationResult r = refineAlignment(map, points, Transform2D{0, 0, 0}, {robot.x, robot.y}, lo);
  ASSERT_TRUE(r.accepted) << r.message;
  EXPECT_TRUE(r.kept);
  EXPECT_EQ(r.dx, 0.0);
  EXPECT_EQ(r.dy, 0.0);
  const Pose2D at = r.map_from_odom.apply(robot);
  EXPECT_EQ(at.x, robot.x);
  // A real offset (8 cm across the planes) still gains and is corrected.
  const LocalizationResult moved = refineAlignment(map, points, Transform2D{0, 0.08, 0}, {robot.x, robot.y}, lo);
  ASSERT_TRUE(moved.accepted) << moved.message;
  EXPECT_FALSE(moved.kept);
  EXPECT_NEAR(moved.map_from_odom.apply(robot).y, robot.y, 0.02);
}

TEST(Localizer, RefusesPointsThatMatchNothing) {
  const mapping::VoxelMap map = mapOf(room(0.05, 0.0, 1));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 6.0), h(0.2, 2.0);
  std::vector<Eigen::Vector3d> noise;
  for (int k = 0; k < 3000; ++k) noise.emplace_back(u(rng), u(rng) * 5 / 6, h(rng));
  const LocalizationResult r = refineAlignment(map, noise, Transform2D{}, {3.0, 2.5});
  EXPECT_FALSE(r.accepted);
  EXPECT_FALSE(r.message.empty());
}

TEST(Localizer, RefusesTooFewPoints) {
  const mapping::VoxelMap map = mapOf(room(0.05, 0.0, 1));
  const LocalizationResult r = refineAlignment(map, {{1, 1, 1}, {2, 2, 1}}, Transform2D{}, {3.0, 2.5});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.message.find("too little structure"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace okrobot::task
