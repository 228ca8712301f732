// LatticePlanner: paths for the Stretch's box through bends the disc planner's path cannot turn
// in, checked pose by pose with an exact rectangle-against-square test written here (separating
// axes, not the planner's 5 x 5 point sampling).
#include "engine/planning/lattice_planner.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/planning/path_planner.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

// The Stretch's base_link collision box (config/stretch.urdf, grown 1 cm as the task grows it).
const Eigen::AlignedBox2d kBox(Eigen::Vector2d(-0.29, -0.175), Eigen::Vector2d(0.07, 0.175));

// Whether the box [lo, hi] at pose (p, yaw) overlaps the square cell [c, c + res]^2, exactly.
bool boxOverlapsCell(const Eigen::Vector2d& p, double yaw, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                     const Eigen::Vector2d& c, double res) {
  const Eigen::Vector2d ux(std::cos(yaw), std::sin(yaw)), uy(-std::sin(yaw), std::cos(yaw));
  std::vector<Eigen::Vector2d> box, cell;
  for (const double a : {lo.x(), hi.x()})
    for (const double b : {lo.y(), hi.y()}) box.push_back(p + a * ux + b * uy);
  for (const double a : {0.0, res})
    for (const double b : {0.0, res}) cell.push_back(c + Eigen::Vector2d(a, b));
  for (const Eigen::Vector2d& axis : {Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1), ux, uy}) {
    double b0 = 1e9, b1 = -1e9, c0 = 1e9, c1 = -1e9;
    for (const auto& q : box) b0 = std::min(b0, q.dot(axis)), b1 = std::max(b1, q.dot(axis));
    for (const auto& q : cell) c0 = std::min(c0, q.dot(axis)), c1 = std::max(c1, q.dot(axis));
    if (b1 < c0 || c1 < b0) return false;
  }
  return true;
}

// The first pose along the path (turns in place the short way, straight drives, 1 cm / 1 degree
// apart) at which the box grown by `margin` overlaps an obstacle cell; -1 when none does.
int firstOverlap(const mapping::ObstacleGrid& g, const std::vector<Pose2D>& w, double start_yaw, double margin) {
  const Eigen::Vector2d lo = kBox.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d hi = kBox.max() + Eigen::Vector2d::Constant(margin);
  int pose = 0;
  auto meets = [&](const Eigen::Vector2d& p, double yaw) {
    ++pose;
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i)
        if (g.at(i, j) == mapping::CellState::obstacle &&
            boxOverlapsCell(p, yaw, lo, hi, g.origin + g.resolution * Eigen::Vector2d(i, j), g.resolution))
          return true;
    return false;
  };
  auto turn = [&](const Eigen::Vector2d& p, double from, double to) {
    const double by = angleDiff(to, from);
    const int n = std::max(1, static_cast<int>(std::ceil(std::abs(by) / (M_PI / 180))));
    for (int s = 0; s <= n; ++s)
      if (meets(p, from + by * s / n)) return true;
    return false;
  };
  double yaw = start_yaw;
  for (std::size_t k = 0; k + 1 < w.size(); ++k) {
    const Eigen::Vector2d a(w[k].x, w[k].y), b(w[k + 1].x, w[k + 1].y);
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    if (turn(a, yaw, heading)) return pose;
    yaw = heading;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.01)));
    for (int s = 1; s <= n; ++s)
      if (meets(a + (b - a) * (static_cast<double>(s) / n), heading)) return pose;
  }
  if (turn({w.back().x, w.back().y}, yaw, w.back().yaw)) return pose;
  return -1;
}

// A 0.6 m corridor along x that jogs sideways past a bin into a 0.6 m gap, then a room, like
// seed 4's passage (rows are j = 0, 1, ... from the bottom). Inflated by 0.2 m, the jog is a
// staircase one cell wide.
mapping::ObstacleGrid chicane() {
  return test::gridFromText({
      "##############################",
      "#.................###........#",
      "#.................###........#",
      "#.................###........#",
      "#............................#",
      "#............................#",
      "#............................#",
      "#............................#",
      "###############..............#",
      "###############..............#",
      "###############..............#",
      "##############################",
  });
}

TEST(LatticePlanner, OpenFloorGivesAStraightPathWithNoTurnsBetween) {
  const auto g = test::openGrid(30, 20);
  const LatticePlanner planner(g, kBox);
  const BasePath p = planner.plan({0.55, 0.55, 0.0}, {2.45, 0.55, 0.0});
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_EQ(p.waypoints.size(), 2u);
  EXPECT_NEAR(p.length_m, 1.9, 1e-9);
  EXPECT_FALSE(planner.sweepHits(p.waypoints, 0.0));
  EXPECT_EQ(firstOverlap(g, p.waypoints, 0.0, 0.03), -1);
}

TEST(LatticePlanner, ThroughTheJogItFindsTurnsTheBoxClearsWhereTheDiscPathsTurnsHit) {
  auto g = chicane();
  g.inflated = mapping::inflateObstacles(g, 0.2);
  const Pose2D start{0.55, 0.45, 0.0}, goal{2.45, 0.65, 0.0};
  // The disc path turns where the box does not fit (the failure this planner is for).
  const PathPlanner disc(g);
  const BasePath dp = disc.plan(start, goal);
  ASSERT_TRUE(dp.ok()) << toString(dp.reason);
  const LatticePlanner planner(g, kBox);
  EXPECT_TRUE(planner.sweepHits(dp.waypoints, start.yaw));
  EXPECT_GE(firstOverlap(g, dp.waypoints, start.yaw, 0.03), 0);

  const BasePath p = planner.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_GE(p.waypoints.size(), 3u) << "the jog needs turns";
  EXPECT_NEAR(p.waypoints.back().x, goal.x, 1e-12);
  EXPECT_NEAR(p.waypoints.back().y, goal.y, 1e-12);
  EXPECT_NEAR(p.waypoints.back().yaw, goal.yaw, 1e-12);
  EXPECT_FALSE(planner.sweepHits(p.waypoints, start.yaw));
  // Exact overlap with 2 cm of the 3 cm margin left: the sampling may miss no more than that.
  EXPECT_EQ(firstOverlap(g, p.waypoints, start.yaw, 0.02), -1);
  for (std::size_t k = 0; k + 1 < p.waypoints.size(); ++k)
    EXPECT_NEAR(p.waypoints[k].yaw,
                std::atan2(p.waypoints[k + 1].y - p.waypoints[k].y, p.waypoints[k + 1].x - p.waypoints[k].x), 1e-12);
}

TEST(LatticePlanner, AGapNarrowerThanTheBoxIsUnreachableAndTheGoalMustBeFree) {
  const auto g = test::gridFromText({
      "###########",
      "#....#....#",
      "#....#....#",
      "#....#....#",
      "#.........#",  // a one-cell (10 cm) door
      "#....#....#",
      "#....#....#",
      "#....#....#",
      "###########",
  });
  const LatticePlanner planner(g, kBox);
  EXPECT_EQ(planner.plan({0.25, 0.45, 0.0}, {0.75, 0.45, 0.0}).reason, PlanReason::goal_unreachable);
  EXPECT_EQ(planner.plan({0.25, 0.45, 0.0}, {0.55, 0.25, 0.0}).reason, PlanReason::goal_blocked);
  EXPECT_EQ(planner.plan({-1.0, 0.45, 0.0}, {0.25, 0.45, 0.0}).reason, PlanReason::start_outside_grid);
}

TEST(LatticePlanner, ABaseParkedAgainstFurnitureLeavesAndTheSweepIgnoresOnlyItsOwnCells) {
  // The box's back edge lies 2 cm from a cabinet behind it: within the margin, so the start's own
  // cells may be met, yet the base can drive away forwards.
  auto g = test::openGrid(30, 12);
  for (int j = 0; j < 12; ++j) test::setBlocked(g, 0, j), test::setBlocked(g, 1, j);
  const Pose2D start{0.51, 0.55, 0.0}, goal{2.45, 0.55, 0.0};
  const LatticePlanner planner(g, kBox);
  const BasePath p = planner.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  EXPECT_FALSE(planner.sweepHits(p.waypoints, start.yaw));
  // A turn in place there swings the back corners into the cabinet, and that is found.
  const std::vector<Pose2D> turning = {start, {0.51, 0.55, M_PI / 2}};
  EXPECT_TRUE(planner.sweepHits(turning, start.yaw));
}

TEST(LatticePlanner, ATurnInPlaceChecksTheBoxNotTheDiscWhichDoesNotMove) {
  // A post (x 1.5-1.6, y 1.5-1.6) beside a base at (1.25, 1.5) facing +y, with a 0.25 m disc: grown
  // 1 cm, it reaches into the post. A wall at y 2.0 leaves no room to drive ahead and turn there.
  // Turning clockwise on the spot, the box's front corner comes no nearer the post than x 1.45 and
  // its back corners (0.35 m out) stay below the wall; the disc, centred on the axis of the turn,
  // does not move at all. So the base turns, then drives off downwards.
  auto g = test::openGrid(30, 30);
  test::setBlocked(g, 15, 15);
  for (int i = 0; i < 30; ++i) test::setBlocked(g, i, 20);
  LatticeOptions o;
  o.margin_m = 0.01;
  o.disc_radius_m = 0.25;
  const LatticePlanner planner(g, kBox, o);
  const Pose2D start{1.25, 1.50, M_PI / 2};
  ASSERT_TRUE(planner.footprintMeets(start));  // the disc meets the post where the base stands
  EXPECT_FALSE(planner.sweepHits({start, {1.25, 1.50, -M_PI / 2 + 0.01}}, start.yaw));
  const Pose2D goal{1.25, 0.50, -M_PI / 2};
  const BasePath p = planner.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason) << " after " << p.expanded << " states";
  EXPECT_FALSE(planner.sweepHits(p.waypoints, start.yaw, 0.15, p.backwards));
  EXPECT_EQ(firstOverlap(g, p.waypoints, start.yaw, 0.01), -1);
  EXPECT_LT(p.length_m, 1.2);  // straight down, not round by the far side of the room
}

// Whether the box grown by `margin`, turning in place at `p` from `from` by `by` radians (1 degree
// steps), overlaps an obstacle cell.
bool turnOverlaps(const mapping::ObstacleGrid& g, const Eigen::Vector2d& p, double from, double by, double margin) {
  const Eigen::Vector2d lo = kBox.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d hi = kBox.max() + Eigen::Vector2d::Constant(margin);
  const int n = std::max(1, static_cast<int>(std::ceil(std::abs(by) / (M_PI / 180))));
  for (int s = 0; s <= n; ++s)
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i)
        if (g.at(i, j) == mapping::CellState::obstacle &&
            boxOverlapsCell(p, from + by * s / n, lo, hi, g.origin + g.resolution * Eigen::Vector2d(i, j), g.resolution))
          return true;
  return false;
}

TEST(LatticePlanner, AHalfTurnInPlaceSaysWhichWayRoundTheSearchCheckedIt) {
  // A base at (1.5, 1.5) facing +x turns to face -x where it stands, a wall 0.3 m to one side. The
  // box's back corners (0.34 m out) swing through the side the base turns away from: turning
  // counter-clockwise they pass below it, so with the wall above only that way round is clear.
  // A half turn either way is the same angle to BaseController, so `turns` must say which.
  for (const int side : {1, -1}) {
    auto g = test::openGrid(30, 30);
    for (int i = 0; i < 30; ++i) test::setBlocked(g, i, side > 0 ? 18 : 11);  // y 1.8-1.9 or 1.1-1.2
    LatticeOptions o;
    o.margin_m = 0.02;
    const LatticePlanner planner(g, kBox, o);
    const Pose2D start{1.5, 1.5, 0.0};
    const BasePath p = planner.plan(start, {1.5, 1.5, M_PI});
    ASSERT_TRUE(p.ok()) << toString(p.reason) << " after " << p.expanded << " states";
    ASSERT_EQ(p.turns.size(), p.waypoints.size());
    double turned = 0;
    for (const double t : p.turns) turned += t;
    EXPECT_NEAR(turned, side * M_PI, 1e-6) << "side " << side;
    EXPECT_FALSE(turnOverlaps(g, {1.5, 1.5}, 0.0, side * M_PI, 0.02));
    EXPECT_TRUE(turnOverlaps(g, {1.5, 1.5}, 0.0, -side * M_PI, 0.02));  // the other way round meets the wall
  }
}

TEST(LatticePlanner, TurnsAreRecordedAtTheWaypointsWhereTheyAreMade) {
  // Round the jog: every corner of the path turns by the change of heading between its legs, and
  // the start and the goal by what their yaws ask.
  const auto g = chicane();
  const LatticePlanner planner(g, kBox, LatticeOptions{});
  const Pose2D start{0.55, 0.45, 0.0}, goal{2.45, 0.65, 0.0};
  const BasePath p = planner.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_EQ(p.turns.size(), p.waypoints.size());
  ASSERT_GE(p.waypoints.size(), 3u);
  for (std::size_t k = 1; k + 1 < p.waypoints.size(); ++k) {
    const auto& a = p.waypoints[k - 1];
    const auto& b = p.waypoints[k];
    const auto& c = p.waypoints[k + 1];
    const double in = std::atan2(b.y - a.y, b.x - a.x), out = std::atan2(c.y - b.y, c.x - b.x);
    // The lattice's headings are its steps' (18-27 degrees apart), the waypoints' legs the same.
    EXPECT_NEAR(p.turns[k], angleDiff(out, in), 1e-6) << "corner " << k;
  }
  const auto& w = p.waypoints;
  const std::size_t last = w.size() - 1;
  EXPECT_NEAR(p.turns[0], angleDiff(std::atan2(w[1].y - w[0].y, w[1].x - w[0].x), start.yaw), 1e-6);
  EXPECT_NEAR(p.turns[last], angleDiff(goal.yaw, std::atan2(w[last].y - w[last - 1].y, w[last].x - w[last - 1].x)), 1e-6);
}

TEST(LatticePlanner, AWedgedDiscLeavesOnTheBoxAloneNearTheStartAndCountsAgainBeyond) {
  // A wall (x 1.5-1.6, up to y 1.8) beside a base at (1.25, 1.5) facing +y; its 0.25 m disc,
  // grown 1 cm, reaches into the wall. With the disc, the base can neither drive along the wall
  // (the disc meets wall cells it did not meet where it stands) nor turn away (the box's back
  // corners swing into the wall). Within 0.4 m of the start the box alone blocks straight moves:
  // it drives up past the wall's end, where the disc is clear again.
  auto g = test::openGrid(30, 30);
  for (int j = 0; j < 18; ++j) test::setBlocked(g, 15, j);
  LatticeOptions o;
  o.margin_m = 0.01;
  o.disc_radius_m = 0.25;
  const Pose2D start{1.25, 1.50, M_PI / 2}, goal{2.20, 2.40, 0.0};
  EXPECT_EQ(LatticePlanner(g, kBox, o).plan(start, goal).reason, PlanReason::goal_unreachable);
  o.box_only_near_start_m = 0.4;
  const LatticePlanner planner(g, kBox, o);
  const BasePath p = planner.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason) << " after " << p.expanded << " states";
  EXPECT_EQ(firstOverlap(g, p.waypoints, start.yaw, 0.01), -1);  // the box: clear all the way
  // The disc, 1 cm apart along the path: clear wherever base_link is over 0.45 m from the start
  // (the last node within 0.4 m, plus its step).
  auto discMeets = [&](const Eigen::Vector2d& c) {
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i) {
        if (g.at(i, j) != mapping::CellState::obstacle) continue;
        const Eigen::Vector2d lo = g.origin + g.resolution * Eigen::Vector2d(i, j);
        if ((c.cwiseMax(lo).cwiseMin(lo + Eigen::Vector2d::Constant(g.resolution)) - c).norm() < 0.26) return true;
      }
    return false;
  };
  int beyond = 0, near_and_meeting = 0;
  for (std::size_t k = 0; k + 1 < p.waypoints.size(); ++k) {
    const Eigen::Vector2d a(p.waypoints[k].x, p.waypoints[k].y), b(p.waypoints[k + 1].x, p.waypoints[k + 1].y);
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.01)));
    for (int s = 0; s <= n; ++s) {
      const Eigen::Vector2d c = a + (b - a) * (static_cast<double>(s) / n);
      const bool far = (c - Eigen::Vector2d(start.x, start.y)).norm() > 0.45;
      if (far) {
        ++beyond;
        EXPECT_FALSE(discMeets(c)) << c.transpose();
      }
      if (!far && discMeets(c)) ++near_and_meeting;
    }
  }
  EXPECT_GT(beyond, 50);
  EXPECT_GT(near_and_meeting, 0);  // it did leave with the disc in the wall's blur
  // The option needs a disc, and must not be negative.
  o.box_only_near_start_m = -0.1;
  EXPECT_THROW(LatticePlanner(g, kBox, o), Error);
}

TEST(LatticePlanner, OutOfADeadEndTheBoxBacksOutOnlyWhenReversingIsAllowed) {
  // A dead end one box wide (0.5 m), the base in it facing its end; the goal lies behind it.
  const auto g = test::gridFromText({
      "###################",
      "#######...........#",
      "#######...........#",
      "#.................#",
      "#.................#",
      "#.................#",
      "#.................#",
      "#.................#",
      "#######...........#",
      "#######...........#",
      "###################",
  });
  const Pose2D start{0.35, 0.55, M_PI}, goal{1.45, 0.45, 0.0};
  const LatticePlanner forwards(g, kBox);
  EXPECT_EQ(forwards.plan(start, goal).reason, PlanReason::goal_unreachable);
  LatticeOptions o;
  o.reverse_cost_factor = 2.0;
  const LatticePlanner reversing(g, kBox, o);
  const BasePath p = reversing.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_EQ(p.backwards.size(), p.waypoints.size());
  EXPECT_EQ(p.backwards[1], 1) << "the first move backs out";
  // Backing out, the base keeps facing the dead end's end.
  EXPECT_NEAR(std::abs(angleDiff(p.waypoints[0].yaw, M_PI)), 0.0, 0.3);
  EXPECT_FALSE(reversing.sweepHits(p.waypoints, start.yaw, 0.15, p.backwards));
  // Read forwards, the same path drives the box into the dead end's end.
  EXPECT_TRUE(reversing.sweepHits(p.waypoints, start.yaw));
}

TEST(LatticePlanner, ReachableCellsAreThoseTheBoxGetsToNotTheDiscs) {
  // Two rooms joined by a 0.5 m door, which the 0.35 m box passes; closed down to 0.3 m, it does not.
  const auto g = test::gridFromText({
      "#####################",
      "#........#..........#",
      "#........#..........#",
      "#...................#",
      "#...................#",
      "#...................#",
      "#...................#",
      "#...................#",
      "#........#..........#",
      "#........#..........#",
      "#####################",
  });
  LatticeOptions exact;
  exact.margin_m = 0.0;
  exact.reverse_cost_factor = 2.0;
  const LatticePlanner planner(g, kBox, exact);
  const auto reach = planner.reachableCells({0.45, 0.55, 0.0});
  ASSERT_EQ(reach.size(), g.cells.size());
  EXPECT_TRUE(reach[g.index(4, 5)]);
  EXPECT_TRUE(reach[g.index(15, 5)]) << "through the door";
  EXPECT_FALSE(reach[g.index(9, 1)]) << "an obstacle cell";
  auto narrow = g;
  for (const int j : {3, 7}) test::setBlocked(narrow, 9, j);  // the door: 0.3 m
  const LatticePlanner blocked(narrow, kBox, exact);
  const auto cut = blocked.reachableCells({0.45, 0.55, 0.0});
  EXPECT_TRUE(cut[g.index(4, 5)]);
  EXPECT_FALSE(cut[g.index(15, 5)]);
}

TEST(LatticePlanner, WithTheVoxelsSubcellsAWallBlocksOnlyTheHalfOfItsCellsItStandsIn) {
  // A corridor of four free cells (0.4 m) between walls of obstacle cells: the 0.41 m box (grown by
  // its 3 cm margin) cannot pass on whole cells. The walls' points lie in the outer halves of those
  // cells, so the corridor is 0.5 m wide, and with the subcells it passes.
  auto g = test::gridFromText({
      "#################",
      "#...............#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#....#######....#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#....#######....#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#...............#",
      "#################",
  });
  mapping::VoxelMap voxels;
  for (int i = 10; i < 24; ++i) {  // 5 cm columns over x 0.5-1.2
    mapping::Voxel v;
    v.points = 10;
    const float x = 0.05f * i + 0.025f;
    v.position = Eigen::Vector3f(x, 0.62f, 0.5f);  // the lower wall's lower half
    voxels.voxels.push_back(v);
    v.position = Eigen::Vector3f(x, 1.18f, 0.5f);  // the upper wall's upper half
    voxels.voxels.push_back(v);
    v.position = Eigen::Vector3f(x, 1.12f, 2.5f);  // over the obstacle band: not counted
    voxels.voxels.push_back(v);
  }
  const auto sub = obstacleSubcells(g, voxels, 2, 0.1, 1.5);
  ASSERT_EQ(sub.size(), static_cast<std::size_t>(g.width * 2 * g.height * 2));
  EXPECT_EQ(std::count(sub.begin(), sub.end(), 1), 28);
  EXPECT_EQ(sub[12 * g.width * 2 + 10], 1) << "x 0.5-0.55, y 0.6-0.65";
  EXPECT_EQ(sub[13 * g.width * 2 + 10], 0) << "x 0.5-0.55, y 0.65-0.7";

  const Pose2D start{0.45, 0.9, 0.0}, goal{1.4, 0.9, 0.0};
  EXPECT_EQ(LatticePlanner(g, kBox).plan(start, goal).reason, PlanReason::goal_unreachable);
  const LatticePlanner fine(g, kBox, {}, sub);
  const BasePath p = fine.plan(start, goal);
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  EXPECT_FALSE(fine.sweepHits(p.waypoints, start.yaw));
  // Checked exactly against where the walls' points are (0.6-0.65 and 1.15-1.2 over x 0.5-1.2).
  mapping::ObstacleGrid walls = test::openGrid(34, 34, 0.05);
  for (int i = 10; i < 24; ++i) test::setBlocked(walls, i, 12), test::setBlocked(walls, i, 23);
  EXPECT_EQ(firstOverlap(walls, p.waypoints, start.yaw, 0.02), -1);
  EXPECT_THROW(LatticePlanner(g, kBox, {}, std::vector<std::uint8_t>(3, 0)), Error);
}

TEST(LatticePlanner, AStandsFootprintMeetsTheFurnitureExactlyWhereTheBoxOrTheDiscOverlapsIt) {
  // A counter (obstacle cells x 1.0-1.3) the base parks beside, sideways to it (the arm reaches
  // out along -y). Stands from 0.45 m to 0.85 m: the box (0.07 m ahead of base_link, 0.29 m
  // behind) and a 0.22 m disc about base_link.
  auto g = test::openGrid(20, 12);
  for (int j = 3; j < 9; ++j)
    for (int i = 10; i < 13; ++i) test::setBlocked(g, i, j);
  LatticeOptions exact;
  exact.margin_m = 0.0;
  const LatticePlanner box(g, kBox, exact);
  exact.disc_radius_m = 0.22;
  const LatticePlanner with_disc(g, kBox, exact);
  auto discMeets = [&](const Eigen::Vector2d& p) {
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i) {
        if (g.at(i, j) != mapping::CellState::obstacle) continue;
        const Eigen::Vector2d lo = g.origin + g.resolution * Eigen::Vector2d(i, j);
        const Eigen::Vector2d nearest = p.cwiseMax(lo).cwiseMin(lo + Eigen::Vector2d::Constant(g.resolution));
        if ((nearest - p).norm() < 0.22) return true;
      }
    return false;
  };
  auto boxMeets = [&](const Pose2D& p) {
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i)
        if (g.at(i, j) == mapping::CellState::obstacle &&
            boxOverlapsCell({p.x, p.y}, p.yaw, kBox.min(), kBox.max(), g.origin + g.resolution * Eigen::Vector2d(i, j),
                            g.resolution))
          return true;
    return false;
  };
  int box_hits = 0, disc_only = 0;
  for (double x = 0.45; x <= 0.85 + 1e-9; x += 0.01)
    for (const double yaw : {M_PI / 2, -M_PI / 2, 0.0}) {
      const Pose2D stand{x, 0.6, yaw};
      const bool b = boxMeets(stand), d = discMeets({x, 0.6});
      EXPECT_EQ(box.footprintMeets(stand), b) << x << " " << yaw;
      EXPECT_EQ(with_disc.footprintMeets(stand), b || d) << x << " " << yaw;
      box_hits += b;
      disc_only += d && !b;
    }
  EXPECT_GT(box_hits, 0);   // facing the counter, the box's front reaches it first
  EXPECT_GT(disc_only, 0);  // sideways, the disc reaches it before the box does
}

}  // namespace
}  // namespace okrobot::planning
