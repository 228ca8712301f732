// Drop points: hand-built flat and concave receptacles in the robot frame, and rendered receptacles
// of the tasks of seeds 1-5 checked against the scene's ground truth.
#include <cstdio>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "engine/manipulation/drop_point.h"
#include "grasp_views.h"

namespace okrobot::manipulation {
namespace {

using Eigen::Vector3d;

TEST(DropPoint, FlatTable) {
  std::vector<Vector3d> pts;
  for (double x = 0.5; x <= 1.1001; x += 0.02)
    for (double y = -0.3; y <= 0.3001; y += 0.02) pts.push_back({x, y, 0.75});
  const DropResult r = dropPointInRobotFrame(pts);
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.point_robot.x(), 0.8, 1e-9);
  EXPECT_NEAR(r.point_robot.y(), 0.0, 1e-9);
  EXPECT_NEAR(r.point_robot.z(), 0.95, 1e-9);
}

TEST(DropPoint, ConcaveBinUsesTheNearRim) {
  // A bin 0.3 m deep seen from the robot: near wall at x = 0.6 (top at 0.32), bottom at 0.02,
  // far wall at x = 0.9 up to 0.32; a tall object far to the side (|y - y_m| > 0.1) is ignored.
  std::vector<Vector3d> pts;
  for (double y = -0.15; y <= 0.1501; y += 0.01) {
    for (double z = 0.02; z <= 0.3201; z += 0.01) {
      pts.push_back({0.6, y, z});
      pts.push_back({0.9, y, z});
    }
    for (double x = 0.6; x <= 0.9001; x += 0.01) pts.push_back({x, y, 0.02});
  }
  const DropResult r = dropPointInRobotFrame(pts);
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.point_robot.x(), 0.75, 0.02);
  EXPECT_NEAR(r.point_robot.y(), 0.0, 0.01);
  EXPECT_NEAR(r.strip_max_z, 0.32, 1e-6);
  EXPECT_NEAR(r.point_robot.z(), 0.52, 1e-6);
  // Points behind the median or outside the strip do not raise it: a post at x = 0.95 and one at y = 0.3.
  pts.push_back({0.95, 0.0, 1.0});
  pts.push_back({0.7, 0.3, 1.0});
  EXPECT_NEAR(dropPointInRobotFrame(pts).strip_max_z, 0.32, 1e-6);
}

TEST(DropPoint, FailureReasons) {
  EXPECT_EQ(dropPointInRobotFrame({}).reason, DropFailure::no_points);
  std::vector<Vector3d> behind;
  for (int i = 0; i < 20; ++i) behind.push_back({-0.5 - 0.01 * i, 0, 0.5});
  const DropResult r = dropPointInRobotFrame(behind);
  EXPECT_EQ(r.reason, DropFailure::empty_strip);
  EXPECT_FALSE(r.found);
  EXPECT_STREQ(dropFailureName(r.reason), "empty_strip");
}

TEST(DropPoint, RenderedReceptaclesOfSeedsOneToFive) {
  int checked = 0, good = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    sim::SceneOptions so;
    so.seed = seed;
    const sim::Scene scene = sim::generateScene(so);
    const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
    sim::TaskOptions to;
    to.seed = seed;
    std::set<std::uint16_t> seen;
    for (const auto& task : sim::generateTasks(scene, to)) {
      const sim::Object* place = scene.find(task.place_id);
      if (!place || place->kind != sim::ObjectKind::receptacle || !seen.insert(task.place_id).second) continue;
      const auto view = testing::viewObject(scene, mesh, task.place_id, task.place_stand_xy);
      if (!view) continue;
      ++checked;
      const DropResult r = dropPoint(view->image, view->mask);
      const sim::Aabb box = sim::objectBounds(*place);
      const bool over = r.found && r.point_world.x() >= box.min.x() - 0.02 && r.point_world.x() <= box.max.x() + 0.02 &&
                        r.point_world.y() >= box.min.y() - 0.02 && r.point_world.y() <= box.max.y() + 0.02;
      // The strip's highest point is the receptacle's rim (or its top when flat): 0.2 m above it.
      const bool height = r.found && std::abs(r.point_world.z() - (box.max.z() + 0.2)) < 0.03;
      good += over && height;
      if (!(over && height)) {
        std::printf("seed %llu %s: %s at (%.3f %.3f %.3f), box x %.3f..%.3f y %.3f..%.3f top %.3f\n",
                    (unsigned long long)seed, place->label.c_str(), dropFailureName(r.reason), r.point_world.x(),
                    r.point_world.y(), r.point_world.z(), box.min.x(), box.max.x(), box.min.y(), box.max.y(),
                    box.max.z());
      }
    }
  }
  std::printf("drop points over the receptacle at the right height: %d / %d\n", good, checked);
  ASSERT_GE(checked, 5);
  EXPECT_EQ(good, checked);
}

}  // namespace
}  // namespace okrobot::manipulation
