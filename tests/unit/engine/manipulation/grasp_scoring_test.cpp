// Hand-built clouds: rescoring S - theta^4/10, waypoints, antipodal pairs, PCL normals, the
// gripper box model and the proposer's failure reasons.
#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "engine/manipulation/antipodal.h"
#include "engine/manipulation/grasp.h"
#include "engine/manipulation/grasp_cloud.h"
#include "engine/manipulation/grasp_proposer.h"
#include "engine/manipulation/gripper_model.h"

namespace okrobot::manipulation {
namespace {

using Eigen::Vector3d;

TEST(Rescore, HandWorkedAngles) {
  EXPECT_NEAR(approachTheta({1, 0, 0}), 0.0, 1e-12);
  EXPECT_NEAR(approachTheta({0, 0, -1}), std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(approachTheta({1, 0, -1}), std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(rescore(0.9, {0, 1, 0}), 0.9, 1e-12);
  // (pi/2)^4 / 10 = 0.608806...
  EXPECT_NEAR(rescore(0.9, {0, 0, -1}), 0.9 - 0.6088068, 1e-6);
  // (pi/4)^4 / 10 = 0.0380504...
  EXPECT_NEAR(rescore(0.5, Vector3d(0, 1, -1).normalized()), 0.5 - 0.0380504, 1e-6);
  // A horizontal grasp of S = 0.5 beats a perfect top-down one (1 - 0.61 = 0.39).
  EXPECT_GT(rescore(0.5, {1, 0, 0}), rescore(1.0, {0, 0, -1}));
}

TEST(Grasp, WaypointsAlongApproach) {
  Grasp g;
  g.center = {1, 2, 3};
  g.approach = {0, 0, -1};
  g.score = 0.7;
  finishGrasp(g);
  EXPECT_TRUE(g.waypoints[0].isApprox(Vector3d(1, 2, 3.20)));
  EXPECT_TRUE(g.waypoints[1].isApprox(Vector3d(1, 2, 3.08)));
  EXPECT_TRUE(g.waypoints[2].isApprox(Vector3d(1, 2, 3.04)));
  EXPECT_TRUE(g.waypoints[3].isApprox(Vector3d(1, 2, 3)));
  EXPECT_NEAR(g.rescored, 0.7 - 0.6088068, 1e-6);
}

// Two parallel square patches 6 cm apart facing away from each other along x.
void twoPlates(double gap, std::vector<Vector3d>& points, std::vector<Vector3d>& normals) {
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 10; ++j) {
      const double y = -0.02 + 0.004 * i, z = 0.5 + 0.004 * j;
      points.push_back({0.0, y, z});
      normals.push_back({-1, 0, 0});
      points.push_back({gap, y, z});
      normals.push_back({1, 0, 0});
    }
  }
}

TEST(Antipodal, OpposingPlatesGiveTheirGap) {
  std::vector<Vector3d> p, n;
  twoPlates(0.06, p, n);
  const auto pairs = findAntipodalPairs(p, n);
  ASSERT_FALSE(pairs.empty());
  for (const auto& pair : pairs) {
    EXPECT_NEAR(pair.width, 0.06, 0.012);  // straight across or slightly slanted within the cone
    EXPECT_GT(std::abs(pair.closing.x()), std::cos(0.45));
    EXPECT_GE(pair.antipodality, std::cos(0.45));
  }
  EXPECT_NEAR(pairs.front().antipodality, 1.0, 1e-9);
  EXPECT_NEAR(pairs.front().width, 0.06, 1e-9);
}

TEST(Antipodal, TooWideOrParallelNormalsGiveNothing) {
  std::vector<Vector3d> p, n;
  twoPlates(0.20, p, n);  // wider than the jaws
  EXPECT_TRUE(findAntipodalPairs(p, n).empty());
  // One plate only: every pair lies in the plane, normals perpendicular to the line.
  std::vector<Vector3d> q, m;
  for (std::size_t i = 0; i < p.size(); i += 2) {
    q.push_back(p[i]);
    m.push_back(n[i]);
  }
  EXPECT_TRUE(findAntipodalPairs(q, m).empty());
  EXPECT_NEAR(antipodality({0, 0, 0}, {1, 0, 0}, {0.05, 0, 0}, {0, 0, 1}), 0.0, 1e-12);
  EXPECT_NEAR(antipodality({0, 0, 0}, {-1, 0, 0}, {0.05, 0, 0}, {1, 0, 0}), 1.0, 1e-12);
}

TEST(Normals, PlaneNormalsFaceTheViewpoint) {
  std::vector<Vector3d> p;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) p.push_back({0.005 * i, 0.005 * j, 0.3});
  const auto above = estimateNormals(p, {0.05, 0.05, 1.0}, 12);
  const auto below = estimateNormals(p, {0.05, 0.05, -1.0}, 12);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_NEAR(above[i].z(), 1.0, 1e-6);
    EXPECT_NEAR(below[i].z(), -1.0, 1e-6);
  }
}

TEST(GripperModel, ClearanceSeesPointsInsideAndNear) {
  GripperModel model;
  Grasp g;
  g.center = {0, 0, 0};
  g.approach = {1, 0, 0};
  g.closing = {0, 1, 0};
  g.width = 0.05;
  const double half_gap = openingFor(model, 0.05) / 2;  // 0.04
  EXPECT_NEAR(half_gap, 0.04, 1e-12);
  // A point inside the left finger, one between the fingers 1 cm from its inner face, one far away.
  EXPECT_EQ(gripperClearance(model, g, {{-0.05, half_gap + 0.01, 0}}), 0.0);
  EXPECT_NEAR(gripperClearance(model, g, {{-0.05, half_gap - 0.01, 0}}), 0.01, 1e-9);
  EXPECT_NEAR(gripperClearance(model, g, {{1.0, 0, 0}}), 0.05, 1e-12);
  // Beyond the fingertips along the approach: 2 cm past the tip.
  EXPECT_NEAR(gripperClearance(model, g, {{model.finger_tip + 0.02, half_gap + 0.005, 0}}), 0.02, 1e-9);
  // The swept palm: 25 cm behind the centre on the axis is inside the sweep.
  EXPECT_EQ(gripperClearance(model, g, {{-0.30, 0, 0}}), 0.0);
  EXPECT_EQ(openingFor(model, 0.5), model.max_opening);
}

// A camera at the origin looking along +x (world z up) with a tiny image, for the mask projection.
RgbdImage tinyCamera() {
  RgbdImage image;
  image.intrinsics = {100, 100, 31.5, 23.5, 64, 48};
  image.depth.assign(64 * 48, 0.0f);
  Eigen::Matrix3d R;
  R.col(0) = Vector3d(0, -1, 0);
  R.col(1) = Vector3d(0, 0, -1);
  R.col(2) = Vector3d(1, 0, 0);
  image.T_world_camera.linear() = R;
  return image;
}

// A box 4 cm (y) x 4 cm (x) x 8 cm (z) at x = 0.7 seen from the origin: its visible faces as points
// with analytic normals, including the two side faces (as if seen slightly from both sides).
GraspCloud boxCloud() {
  GraspCloud cloud;
  auto add = [&](Vector3d p, Vector3d n) {
    cloud.object_points.push_back(p);
    cloud.object_normals.push_back(n);
    cloud.scene_points.push_back(p);
  };
  for (int i = 0; i <= 8; ++i) {
    for (int k = 0; k <= 16; ++k) {
      const double a = -0.02 + 0.005 * i, z = -0.04 + 0.005 * k;
      add({0.68, a, z}, {-1, 0, 0});     // front
      add({0.7 + a, -0.02, z}, {0, -1, 0});  // right side
      add({0.7 + a, 0.02, z}, {0, 1, 0});    // left side
    }
    for (int j = 0; j <= 8; ++j) add({0.68 + 0.005 * i, -0.02 + 0.005 * j, 0.04}, {0, 0, 1});  // top
  }
  return cloud;
}

std::vector<std::uint8_t> fullMask() { return std::vector<std::uint8_t>(64 * 48, 1); }

TEST(ProposeGrasp, BoxPrefersLevelGraspAndRescoresByTheta) {
  const RgbdImage image = tinyCamera();
  const GraspResult r = proposeGrasp(boxCloud(), image, fullMask());
  ASSERT_TRUE(r.found) << r.message;
  EXPECT_EQ(r.reason, GraspFailure::none);
  EXPECT_EQ(r.best.source, GraspSource::antipodal);
  EXPECT_NEAR(r.best.width, 0.04, 0.005);
  EXPECT_NEAR(r.best.theta, 0.0, 0.05);  // level approach wins over top-down
  // Deep into the box (its far face is at 0.72), not a pinch of the front edge at 0.68.
  EXPECT_GE(r.best.center.x(), 0.695);
  EXPECT_LE(r.best.center.x(), 0.7201);
  EXPECT_NEAR(r.best.center.y(), 0.0, 0.005);
  for (std::size_t i = 0; i < r.ranked.size(); ++i) {
    EXPECT_NEAR(r.ranked[i].rescored, r.ranked[i].score - std::pow(r.ranked[i].theta, 4) / 10, 1e-12);
    if (i > 0) EXPECT_GE(r.ranked[i - 1].rescored, r.ranked[i].rescored);
  }
}

// A remote-like slab, 5 cm x `length` x 2.2 cm on a table top at z = 0.52, its long side along
// `along` (a horizontal unit vector), centred at (0.8, 0).
std::vector<Eigen::Vector3d> slab(double length, const Eigen::Vector3d& along) {
  const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(along);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 10; ++j) {
      const Eigen::Vector3d base = Eigen::Vector3d(0.8, 0, 0) + (i / 20.0 - 0.5) * length * along + (j / 10.0 - 0.5) * 0.05 * across;
      points.push_back(base + Eigen::Vector3d(0, 0, 0.542));  // top
      points.push_back(base + Eigen::Vector3d(0, 0, 0.53));   // a side's middle (width over the upper half)
    }
  return points;
}

TEST(TopDown, ALongObjectAlongTheViewIsAlsoGraspedNearerTheCamera) {
  const Eigen::Vector3d view = Eigen::Vector3d::UnitX();  // camera -> object
  const std::vector<double> down = {std::numbers::pi / 2};
  auto centresClosingAcross = [&](const std::vector<Grasp>& grasps, const Eigen::Vector3d& across) {
    std::vector<Eigen::Vector3d> out;
    for (const auto& g : grasps)
      if (std::abs(g.closing.dot(across)) > 0.99) out.push_back(g.center);
    return out;
  };
  // 17 cm along the view: the middle (0.8), 4.25 cm nearer the camera (a quarter of the length)
  // and 6 cm nearer (2.5 cm in from the near end).
  auto c = centresClosingAcross(topDownCandidates(slab(0.17, view), 0.02, 0.04, 0.1, 0.005, view, down),
                                Eigen::Vector3d::UnitY());
  ASSERT_EQ(c.size(), 3u);
  EXPECT_NEAR(c[0].x(), 0.8, 1e-6);
  EXPECT_NEAR(c[1].x(), 0.8 - 0.25 * 0.17, 1e-6);
  EXPECT_NEAR(c[1].y(), 0.0, 1e-6);
  EXPECT_NEAR(c[2].x(), 0.8 - 0.06, 1e-6);
  EXPECT_NEAR(c[2].y(), 0.0, 1e-6);
  // Seen from the other side, the extra grasps are on the other half: still the camera's.
  c = centresClosingAcross(topDownCandidates(slab(0.17, view), 0.02, 0.04, 0.1, 0.005, -view, down),
                           Eigen::Vector3d::UnitY());
  ASSERT_EQ(c.size(), 3u);
  EXPECT_NEAR(c[1].x(), 0.8 + 0.25 * 0.17, 1e-6);
  EXPECT_NEAR(c[2].x(), 0.8 + 0.06, 1e-6);
  // 13 cm: the quarter (3.25 cm) and 4 cm in from the end are within a centimetre: no third.
  c = centresClosingAcross(topDownCandidates(slab(0.13, view), 0.02, 0.04, 0.1, 0.005, view, down),
                           Eigen::Vector3d::UnitY());
  EXPECT_EQ(c.size(), 2u);
  // Lying across the view, or short: only the middle.
  c = centresClosingAcross(topDownCandidates(slab(0.17, Eigen::Vector3d::UnitY()), 0.02, 0.04, 0.1, 0.005, view, down),
                           Eigen::Vector3d::UnitX());
  EXPECT_EQ(c.size(), 1u);
  c = centresClosingAcross(topDownCandidates(slab(0.09, view), 0.02, 0.04, 0.1, 0.005, view, down),
                           Eigen::Vector3d::UnitY());
  EXPECT_EQ(c.size(), 1u);
}

TEST(ProposeGrasp, FailureReasons) {
  const RgbdImage image = tinyCamera();
  // no_points
  EXPECT_EQ(proposeGrasp(GraspCloud{}, image, fullMask()).reason, GraspFailure::no_points);
  // none_in_mask: the mask is empty.
  EXPECT_EQ(proposeGrasp(boxCloud(), image, std::vector<std::uint8_t>(64 * 48, 0)).reason,
            GraspFailure::none_in_mask);
  // all_colliding: a dense wall of scene points all around the box.
  GraspCloud walled = boxCloud();
  for (double a = -0.3; a <= 0.3; a += 0.004) {
    for (double b = -0.3; b <= 0.3; b += 0.004) {
      walled.scene_points.push_back({0.7 + a, 0.035, b});
      walled.scene_points.push_back({0.7 + a, -0.035, b});
      walled.scene_points.push_back({0.7 + a, b, 0.06});
    }
  }
  const GraspResult colliding = proposeGrasp(walled, image, fullMask());
  EXPECT_EQ(colliding.reason, GraspFailure::all_colliding) << colliding.message;
  // unreachable
  GraspOptions options;
  options.reach = [](const Grasp&) { return false; };
  const GraspResult unreachable = proposeGrasp(boxCloud(), image, fullMask(), options);
  EXPECT_EQ(unreachable.reason, GraspFailure::unreachable);
  EXPECT_FALSE(unreachable.found);
  EXPECT_STREQ(graspFailureName(unreachable.reason), "unreachable");
}

TEST(ProposeGrasp, ConservativeReach) {
  const ReachCheck reach = conservativeReach({0, 0, 1.2});
  Grasp g;
  g.approach = {1, 0, 0};
  g.center = {0.7, 0, 0.8};
  EXPECT_TRUE(reach(g));
  g.center = {0.7, 0, 1.5};  // above the lift
  EXPECT_FALSE(reach(g));
  g.center = {1.5, 0, 0.8};  // too far
  EXPECT_FALSE(reach(g));
  g.center = {0.7, 0, 0.8};
  g.approach = {0, 0, 1};  // from below
  EXPECT_FALSE(reach(g));
}

}  // namespace
}  // namespace okrobot::manipulation
