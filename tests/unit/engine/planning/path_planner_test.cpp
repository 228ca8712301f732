// PathPlanner: waypoints with headings on hand-built grids, reasons passed through, goal yaw
// wrapped.
#include "engine/planning/path_planner.h"

#include <gtest/gtest.h>

#include <cmath>

#include "engine/planning/line_of_sight.h"
#include "engine/planning/proximity_cost.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

mapping::ObstacleGrid doorGrid() {
  return test::gridFromText({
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
}

TEST(PathPlanner, WaypointsHeadTowardsTheNextAndEndWithTheGoalYaw) {
  const auto g = doorGrid();
  const PathPlanner planner(g);
  const BasePath p = planner.plan({0.15, 0.15, 2.0}, {0.95, 0.15, 3 * M_PI});
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_GE(p.waypoints.size(), 3u);
  EXPECT_NEAR(p.waypoints.front().x, 0.15, 1e-12);
  EXPECT_NEAR(p.waypoints.back().x, 0.95, 1e-12);
  EXPECT_NEAR(p.waypoints.back().y, 0.15, 1e-12);
  EXPECT_NEAR(std::abs(p.waypoints.back().yaw), M_PI, 1e-9);  // 3 pi wrapped
  for (std::size_t k = 0; k + 1 < p.waypoints.size(); ++k) {
    const auto& a = p.waypoints[k];
    const auto& b = p.waypoints[k + 1];
    EXPECT_NEAR(a.yaw, std::atan2(b.y - a.y, b.x - a.x), 1e-12);
    EXPECT_TRUE(lineOfSight(planner.view(), p.smoothed[k], p.smoothed[k + 1]));
  }
  // Smoothing shortened the A* path and kept the door.
  EXPECT_LT(p.smoothed.size(), p.cells.size());
  double polyline = 0;
  for (std::size_t k = 1; k < p.waypoints.size(); ++k) polyline += distance(p.waypoints[k - 1], p.waypoints[k]);
  EXPECT_NEAR(p.length_m, polyline, 1e-12);
  // Through the door: the straight-line distance is 0.8 m, the way round is longer than
  // 2 * hypot(0.4, 0.7).
  EXPECT_GT(p.length_m, 2 * std::hypot(0.4, 0.7) - 1e-9);
}

TEST(PathPlanner, ReasonsComeBackAsValues) {
  auto g = doorGrid();
  g.inflated[g.index(5, 8)] = mapping::CellState::obstacle;  // close the door
  const PathPlanner planner(g);
  const BasePath p = planner.plan({0.15, 0.15, 0}, {0.95, 0.15, 0});
  EXPECT_EQ(p.reason, PlanReason::goal_unreachable);
  EXPECT_TRUE(p.waypoints.empty());
  EXPECT_EQ(planner.plan({-1, 0, 0}, {0.95, 0.15, 0}).reason, PlanReason::start_outside_grid);
  EXPECT_EQ(planner.plan({0.15, 0.15, 0}, {0.15, 9.0, 0}).reason, PlanReason::goal_outside_grid);
  EXPECT_EQ(planner.plan({0.15, 0.15, 0}, {std::nan(""), 0, 0}).reason, PlanReason::goal_outside_grid);
}

TEST(PathPlanner, SameCellIsOneWaypointWithTheGoalYaw) {
  const auto g = test::openGrid(5, 5);
  const PathPlanner planner(g);
  const BasePath p = planner.plan({0.22, 0.22, 0}, {0.28, 0.21, 1.0});
  ASSERT_TRUE(p.ok());
  ASSERT_EQ(p.waypoints.size(), 1u);
  EXPECT_NEAR(p.waypoints[0].yaw, 1.0, 1e-12);
  EXPECT_EQ(p.length_m, 0.0);
}

TEST(PathPlanner, ShortcutsKeepTheClearanceOfThePathThroughADoorway) {
  // A wall with a 0.9 m door (already the inflated grid); from low on the left to low on the
  // right the A* path crosses the door away from its jambs (the proximity cost), and a plain
  // line-of-sight shortcut would cut across beside the lower jamb (the base then turns there).
  std::vector<std::string> rows(16, std::string(24, '.'));
  for (int j = 0; j < 16; ++j)
    if (j < 5 || j > 13) rows[static_cast<std::size_t>(j)][12] = '#';
  const auto g = test::gridFromText(rows);
  const PathPlanner planner(g);
  const BasePath p = planner.plan({0.25, 0.15, 0}, {2.15, 0.25, 0});
  ASSERT_TRUE(p.ok());
  const GridView v = GridView::inflatedOf(g);
  const ProximityCost field(v);
  const double range = field.options().range_m;
  const auto clear = [&](const GridCell& c) { return std::min(field.distance(c.i, c.j), range); };
  // The nearest any cell of a polyline's segments comes to the wall, its two ends aside.
  const auto nearest = [&](const std::vector<GridCell>& cells) {
    double out = range;
    for (std::size_t k = 1; k < cells.size(); ++k)
      for (const GridCell& c : supercoverLine(cells[k - 1], cells[k]))
        if (c != cells.front() && c != cells.back()) out = std::min(out, clear(c));
    return out;
  };
  const double astar = nearest(p.cells);
  EXPECT_GE(nearest(p.smoothed), astar - 1e-6);
  EXPECT_LT(p.smoothed.size(), p.cells.size()) << "still shortcut where that costs no clearance";
  EXPECT_LT(nearest(smoothPath(v, p.cells)), astar - 1e-6)
      << "a plain shortcut keeps the clearance here too: the test shows nothing";
}

}  // namespace
}  // namespace okrobot::planning
