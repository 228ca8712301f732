// Base placement: the metric score is 0.1 m times the public code's cell score, the chosen cell
// is the hand-worked one, only reachable cells are used, and the arm (-y) faces the target
// with headings wrapped correctly.
#include "engine/planning/base_placement.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

// The public code's score of cell (i, j) for a target cell centre (ti, tj), in cells.
double publicCellScore(const GridView& v, int i, int j, double ti, double tj) {
  const double d = std::hypot(i - ti, j - tj);
  const double s1 = d, s2 = 8 * (4 - std::min(d, 4.0));
  double s3 = 0;
  for (int b = j - 1; b <= j + 1; ++b)
    for (int a = i - 1; a <= i + 1; ++a)
      if ((a != i || b != j) && v.inside(a, b) && !v.passable(a, b))
        s3 = std::max(s3, 8 / std::max(std::hypot(a - i, b - j), 1.0));
  return s1 + s2 + s3;
}

// The unit vector of base_link's -y axis in the map frame.
Eigen::Vector2d armDirection(double yaw) { return {std::sin(yaw), -std::cos(yaw)}; }

TEST(BasePlacement, HandWorkedScoreTerms) {
  auto g = test::openGrid(10, 10);
  test::setBlocked(g, 4, 4);
  const GridView v = GridView::inflatedOf(g);
  // Standing at (5, 5) for a target at the centre of (5, 8): d = 0.3 m, the obstacle at (4, 4) is
  // diagonal (0.1414 m).
  const PlacementScore s = placementScore(v, {5, 5}, v.center({5, 8}));
  EXPECT_NEAR(s.distance_m, 0.3, 1e-12);
  EXPECT_NEAR(s.standoff, 8 * (0.4 - 0.3), 1e-12);
  EXPECT_NEAR(s.clearance, 0.08 / std::sqrt(0.02), 1e-12);
  EXPECT_NEAR(s.total, 0.3 + 0.8 + 0.565685424949238, 1e-9);
  // The same number as the public code's cells: 3 + 8 + 8/sqrt(2), times 0.1.
  EXPECT_NEAR(s.total, 0.1 * (3 + 8 + 8 / std::sqrt(2.0)), 1e-9);
}

TEST(BasePlacement, MetricScoreIsTheCellScoreTimesTheCellSize) {
  std::mt19937 rng(5);
  const auto g = test::randomGrid(rng, 25, 25, 0.2);
  const GridView v = GridView::inflatedOf(g);
  const Eigen::Vector2d target = v.center({12, 12});
  for (int j = 0; j < 25; ++j)
    for (int i = 0; i < 25; ++i)
      EXPECT_NEAR(placementScore(v, {i, j}, target).total, 0.1 * publicCellScore(v, i, j, 12, 12), 1e-9);
}

TEST(BasePlacement, StandsAtTheStandoffFacingTheTargetWithTheArm) {
  auto g = test::openGrid(21, 21);
  for (int j = 9; j <= 11; ++j)
    for (int i = 9; i <= 11; ++i) test::setBlocked(g, i, j);  // a table around the target
  const GridView v = GridView::inflatedOf(g);
  const Eigen::Vector2d target = v.center({10, 10});  // (1.05, 1.05)
  const BasePlacement p = placeBase(v, target, {0.05, 0.05, 0});
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  // d + 8 (0.4 - min(d, 0.4)) is smallest (0.4) at d = 0.4, and cells 4 away along an axis are
  // clear of the table's 3x3 window: (10, 6), (6, 10), (14, 10), (10, 14) tie; lowest (j, i) wins.
  EXPECT_EQ(p.cell, (GridCell{10, 6}));
  EXPECT_NEAR(p.score.total, 0.4, 1e-12);
  EXPECT_NEAR(p.score.clearance, 0.0, 1e-12);
  EXPECT_NEAR(p.pose.x, 1.05, 1e-12);
  EXPECT_NEAR(p.pose.y, 0.65, 1e-12);
  // Target straight ahead in +y: the base faces -x (yaw pi) so its -y side points at +y.
  EXPECT_NEAR(std::abs(p.pose.yaw), M_PI, 1e-12);
  EXPECT_GT(armDirection(p.pose.yaw).dot((target - Eigen::Vector2d(p.pose.x, p.pose.y)).normalized()), 1 - 1e-12);
  EXPECT_GT(p.candidates, 100u);
}

TEST(BasePlacement, OnlyReachableCellsAreCandidates) {
  // The target sits against a wall; the good side (x < 5) cannot be reached from the start.
  auto g = test::gridFromText({
      ".....#.........",
      ".....#.........",
      ".....#.........",
      ".....#.........",
      ".....#.........",
      ".....#.........",
      ".....#.........",
  });
  const GridView v = GridView::inflatedOf(g);
  const Eigen::Vector2d target = v.center({3, 3});
  const BasePlacement p = placeBase(v, target, {1.25, 0.35, 0});  // start in cell (12, 3)
  ASSERT_TRUE(p.ok());
  EXPECT_GE(p.cell.i, 6);  // on the start's side of the wall
  const auto reach = reachableFrom(v, v.cellOf({1.25, 0.35}));
  EXPECT_TRUE(reach[v.index(p.cell.i, p.cell.j)]);
  EXPECT_FALSE(reach[v.index(3, 6)]);
  // Hand-worked: the best reachable cell is (7, 3): d = 0.4 exactly; (6, 3) is closer (0.3) but
  // scores 0.3 + 0.8 + 0.8 (wall beside it); (7, 3) has the wall 2 cells away: outside the window.
  EXPECT_EQ(p.cell, (GridCell{7, 3}));
  EXPECT_NEAR(p.score.total, 0.4, 1e-12);
  // Facing: the target lies at -x (bearing pi), so yaw = pi + pi/2, wrapped to -pi/2; -y of that
  // yaw is (sin(-pi/2), -cos(-pi/2)) = (-1, 0): towards the target.
  EXPECT_NEAR(p.pose.yaw, -M_PI / 2, 1e-12);
}

TEST(BasePlacement, ReasonsInsteadOfCrashes) {
  auto g = test::gridFromText({
      "..........#....",
      "..........#....",
      "..........#....",
  });
  const GridView v = GridView::inflatedOf(g);
  // Target on the other side of the wall: nothing reachable within 0.3 m of it.
  EXPECT_EQ(placeBase(v, v.center({14, 1}), {0.05, 0.05, 0}, {.max_distance_m = 0.3}).reason,
            PlanReason::no_free_cell_near_target);
  EXPECT_EQ(toString(PlanReason::no_free_cell_near_target), "no_free_cell_near_target");
  EXPECT_EQ(placeBase(v, v.center({5, 1}), {-3, 0, 0}).reason, PlanReason::start_outside_grid);
  auto blocked = test::gridFromText(std::vector<std::string>(12, "############"));
  EXPECT_EQ(placeBase(GridView::inflatedOf(blocked), {0.6, 0.6}, {0.6, 0.6, 0}).reason, PlanReason::start_blocked);
}

TEST(BasePlacement, ArmFacingYawWrapsCorrectly) {
  // The public code wraps with `theta < pi` where it means `< -pi`; bearings near +-pi are where
  // that goes wrong. Every result must be in [-pi, pi] and point -y at the target.
  for (int k = -720; k <= 720; ++k) {
    const double bearing = k * M_PI / 360;
    const Eigen::Vector2d target(2 * std::cos(bearing), 2 * std::sin(bearing));
    const double yaw = armFacingYaw({0, 0}, target);
    EXPECT_GE(yaw, -M_PI);
    EXPECT_LE(yaw, M_PI);
    EXPECT_GT(armDirection(yaw).dot(target.normalized()), 1 - 1e-12) << "bearing " << bearing;
  }
  // Hand-worked: bearing 3pi/4 + pi/2 = 5pi/4, wrapped to -3pi/4.
  EXPECT_NEAR(armFacingYaw({0, 0}, {-1, 1}), -3 * M_PI / 4, 1e-12);
  EXPECT_NEAR(armFacingYaw({1, 1}, {2, 1}), M_PI / 2, 1e-12);
  EXPECT_NEAR(armFacingYaw({0, 0}, {0, -1}), 0.0, 1e-12);
}

TEST(BasePlacement, ArmOffsetPutsTheTargetOnTheArmLine) {
  const Eigen::Vector2d base(0.3, -0.2), target(0.9, 0.4);
  const double offset = -0.1;
  const double yaw = armFacingYaw(base, target, offset);
  // The target in base_link: x = offset, y < 0.
  const Eigen::Vector2d d = target - base;
  const double xb = std::cos(yaw) * d.x() + std::sin(yaw) * d.y();
  const double yb = -std::sin(yaw) * d.x() + std::cos(yaw) * d.y();
  EXPECT_NEAR(xb, offset, 1e-12);
  EXPECT_LT(yb, 0);
}

TEST(BasePlacement, RankedCandidatesAreSortedAndStartWithPlaceBase) {
  auto g = test::openGrid(21, 21);
  test::setBlocked(g, 10, 10);
  const GridView v = GridView::inflatedOf(g);
  const Eigen::Vector2d target = v.center({10, 10});
  const auto ranked = rankPlacements(v, target, {0.05, 0.05, 0}, {}, 50);
  ASSERT_EQ(ranked.size(), 50u);
  for (std::size_t k = 1; k < ranked.size(); ++k) EXPECT_LE(ranked[k - 1].score.total, ranked[k].score.total + 1e-9);
  EXPECT_EQ(ranked.front().cell, placeBase(v, target, {0.05, 0.05, 0}).cell);
}

TEST(BasePlacement, StandStatesLeaveOutStandsTheyDoNotHoldFree) {
  auto g = test::openGrid(20, 20);
  const GridView v = GridView::inflatedOf(g);
  const Eigen::Vector2d target = v.center({10, 10});
  const auto all = rankPlacements(v, target, {0.15, 0.15, 0}, {}, 1000);
  ASSERT_FALSE(all.empty());
  // A second grid that holds the best stand (and only it) as an obstacle.
  std::vector<mapping::CellState> stands(g.inflated);
  stands[v.index(all.front().cell.i, all.front().cell.j)] = mapping::CellState::obstacle;
  BasePlacementOptions o;
  o.stand_states = stands.data();
  const auto some = rankPlacements(v, target, {0.15, 0.15, 0}, o, 1000);
  ASSERT_EQ(some.size() + 1, all.size());
  for (const auto& p : some) EXPECT_FALSE(p.cell == all.front().cell);
  EXPECT_TRUE(some.front().cell == all[1].cell);
}

TEST(BasePlacement, WithinReachChecksTheArmWithIk) {
  const auto m = model::StretchModel::load(std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf");
  const model::StretchIk ik(m);
  auto g = test::openGrid(31, 31);
  for (int j = 13; j <= 17; ++j)
    for (int i = 13; i <= 17; ++i) test::setBlocked(g, i, j);  // a 0.5 m table
  const GridView v = GridView::inflatedOf(g);
  // A mug on the table at 0.8 m: the best cell is reachable and IK agrees.
  const Eigen::Vector3d mug(1.55, 1.55, 0.8);
  const ReachablePlacement r = placeBaseWithinReach(v, mug, {0.05, 0.05, 0}, ik);
  ASSERT_TRUE(r.ok()) << toString(r.placement.reason) << " " << r.ik.message;
  EXPECT_TRUE(r.ik.ok());
  EXPECT_EQ(r.tried, 1u);
  EXPECT_EQ(r.placement.cell, placeBase(v, mug.head<2>(), {0.05, 0.05, 0}).cell);
  // The solution's grasp centre, put into the map with the base pose, is on the mug.
  const Eigen::Vector3d g_base = ik.graspPose(r.ik.base_translation_m, r.ik.base_rotation_rad, r.ik.joints).translation();
  const double c = std::cos(r.placement.pose.yaw), s = std::sin(r.placement.pose.yaw);
  const Eigen::Vector3d g_map(r.placement.pose.x + c * g_base.x() - s * g_base.y(),
                              r.placement.pose.y + s * g_base.x() + c * g_base.y(), g_base.z());
  EXPECT_LT((g_map - mug).norm(), 0.005 + 1e-9);
  // On top of a 2.5 m wardrobe: no candidate reaches it, and the report says why.
  const ReachablePlacement high = placeBaseWithinReach(v, {1.55, 1.55, 2.5}, {0.05, 0.05, 0}, ik, {}, 5);
  EXPECT_EQ(high.placement.reason, PlanReason::target_out_of_reach);
  EXPECT_EQ(high.ik.status, model::IkStatus::too_high);
  EXPECT_EQ(high.tried, 5u);
}

}  // namespace
}  // namespace okrobot::planning
