// PathFollower: a simulated unicycle driven by its commands follows a planned path through a
// door, within the limits, close to the polyline, ending at the goal pose.
#include "engine/planning/path_follower.h"

#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "engine/planning/path_planner.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

// Distance from p to the polyline through `w`.
double distanceToPolyline(const std::vector<Pose2D>& w, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k < w.size(); ++k) {
    const Eigen::Vector2d a(w[k - 1].x, w[k - 1].y), b(w[k].x, w[k].y);
    const double t = std::clamp((p - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-12), 0.0, 1.0);
    best = std::min(best, (a + t * (b - a) - p).norm());
  }
  return best;
}

struct DriveRun {
  Pose2D pose;
  bool done = false;
  int steps = 0;
  double max_v = 0, max_w = 0, max_off_path = 0;
  bool waypoint_went_back = false;
  double first_remaining = 0;
};

DriveRun drive(const std::vector<Pose2D>& waypoints, Pose2D pose, const PathFollowerOptions& o, int max_steps = 20000) {
  PathFollower f(waypoints, o);
  DriveRun r;
  std::size_t last_wp = 0;
  const double dt = 0.02;
  for (; r.steps < max_steps; ++r.steps) {
    const FollowCommand c = f.step(pose);
    if (r.steps == 0) r.first_remaining = c.remaining_m;
    if (c.waypoint < last_wp) r.waypoint_went_back = true;
    last_wp = c.waypoint;
    if (c.done) {
      r.done = true;
      EXPECT_EQ(c.linear_mps, 0.0);
      EXPECT_EQ(c.angular_radps, 0.0);
      break;
    }
    r.max_v = std::max(r.max_v, std::abs(c.linear_mps));
    r.max_w = std::max(r.max_w, std::abs(c.angular_radps));
    const double mid = pose.yaw + 0.5 * c.angular_radps * dt;
    pose.x += c.linear_mps * std::cos(mid) * dt;
    pose.y += c.linear_mps * std::sin(mid) * dt;
    pose.yaw = wrapAngle(pose.yaw + c.angular_radps * dt);
    if (waypoints.size() > 1) r.max_off_path = std::max(r.max_off_path, distanceToPolyline(waypoints, {pose.x, pose.y}));
  }
  r.pose = pose;
  return r;
}

TEST(PathFollower, FollowsAPlannedPathThroughADoor) {
  const auto g = test::gridFromText({
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      "...........",
      ".....#.....",
      ".....#.....",
  });
  const BasePath path = PathPlanner(g).plan({0.15, 0.15, 0}, {0.95, 0.15, -M_PI / 2});
  ASSERT_TRUE(path.ok());
  PathFollowerOptions o;
  o.controller.max_linear_mps = 0.25;
  o.controller.max_angular_radps = 0.5;
  const DriveRun r = drive(path.waypoints, {0.15, 0.15, 0.0}, o);
  ASSERT_TRUE(r.done) << "after " << r.steps << " steps";
  EXPECT_LT(std::hypot(r.pose.x - 0.95, r.pose.y - 0.15), o.controller.position_tolerance_m + 1e-9);
  EXPECT_LT(std::abs(angleDiff(r.pose.yaw, -M_PI / 2)), o.controller.yaw_tolerance_rad + 1e-9);
  EXPECT_LE(r.max_v, 0.25 + 1e-12);
  EXPECT_LE(r.max_w, 0.5 + 1e-12);
  EXPECT_FALSE(r.waypoint_went_back);
  // It turns in place before driving, so it never strays far from the polyline (well inside the
  // door's half width, 5 cm, plus the 20 cm of inflation the grid would have).
  EXPECT_LT(r.max_off_path, 0.05);
  // The first command reports the whole path (start is the first waypoint, 0 away).
  EXPECT_NEAR(r.first_remaining, path.length_m, 1e-9);
}

TEST(PathFollower, OneWaypointIsDrivenToDirectlyAndEmptyIsDone) {
  PathFollowerOptions o;
  const DriveRun r = drive(std::vector<Pose2D>{{1.0, 0.5, 1.0}}, {0, 0, 0}, o);
  ASSERT_TRUE(r.done);
  EXPECT_LT(std::hypot(r.pose.x - 1.0, r.pose.y - 0.5), o.controller.position_tolerance_m + 1e-9);
  EXPECT_LT(std::abs(angleDiff(r.pose.yaw, 1.0)), o.controller.yaw_tolerance_rad + 1e-9);
  PathFollower empty({}, o);
  EXPECT_TRUE(empty.step({0, 0, 0}).done);
}

TEST(PathFollower, BadLimitsAreRefused) {
  PathFollowerOptions o;
  o.controller.max_linear_mps = 0;
  EXPECT_THROW(PathFollower({{1, 0, 0}}, o), Error);
  o = {};
  o.waypoint_tolerance_m = -1;
  EXPECT_THROW(PathFollower({{1, 0, 0}}, o), Error);
}

}  // namespace
}  // namespace okrobot::planning
