// ICP localisation against a map cloud: recovers clicks 0.3 m / 10 degrees off, refuses nonsense.
#include <gtest/gtest.h>

#include <cmath>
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
