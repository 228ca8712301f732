// A* on hand-built grids (corridor, wall with a door, blocked start, enclosed goal) with costs
// worked out by hand, and against a brute-force Dijkstra on small random grids.
#include "engine/planning/astar.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "engine/planning/proximity_cost.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

using test::gridFromText;

const CellCost kNoPenalty = [](int, int) { return 0.0; };

// Every step is 8-connected, enters a passable cell and never cuts a corner.
void expectValidPath(const GridView& v, const std::vector<GridCell>& cells) {
  for (const auto& c : cells) EXPECT_TRUE(v.passable(c)) << c.i << "," << c.j;
  for (std::size_t k = 1; k < cells.size(); ++k) {
    const int di = cells[k].i - cells[k - 1].i, dj = cells[k].j - cells[k - 1].j;
    ASSERT_LE(std::abs(di), 1);
    ASSERT_LE(std::abs(dj), 1);
    ASSERT_FALSE(di == 0 && dj == 0);
    if (di != 0 && dj != 0) {
      EXPECT_TRUE(v.passable(cells[k - 1].i + di, cells[k - 1].j)) << "corner cut at step " << k;
      EXPECT_TRUE(v.passable(cells[k - 1].i, cells[k - 1].j + dj)) << "corner cut at step " << k;
    }
  }
}

TEST(AStar, CorridorIsStraightAndCostsLengthTimesPenalty) {
  const auto g = gridFromText({
      "####################",
      "#..................#",
      "####################",
  });
  const GridView v = GridView::inflatedOf(g);
  const ProximityCost prox(v);
  const GridPath p = searchAStar(v, {1, 1}, {18, 1}, prox.function());
  ASSERT_TRUE(p.ok()) << toString(p.reason);
  ASSERT_EQ(p.cells.size(), 18u);
  for (int k = 0; k < 18; ++k) EXPECT_EQ(p.cells[k], (GridCell{k + 1, 1}));
  EXPECT_NEAR(p.length_m, 1.7, 1e-9);
  // Every corridor cell is 0.1 m from a wall: penalty 1.2 / 0.1 = 12 per metre -> 17 steps of
  // 0.1 m * (1 + 12) = 22.1.
  EXPECT_NEAR(p.cost, 22.1, 1e-5);
}

TEST(AStar, OpenGridDiagonalCostsOctileLength) {
  const auto g = test::openGrid(10, 10);
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {0, 0}, {9, 4}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  // 4 diagonal + 5 straight steps.
  EXPECT_NEAR(p.cost, 0.1 * (4 * std::sqrt(2.0) + 5), 1e-9);
  EXPECT_EQ(p.cells.size(), 10u);
}

TEST(AStar, WallWithADoorGoesThroughTheDoor) {
  const auto g = gridFromText({
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      ".....#.....",
      "...........",  // the door: (5, 8)
      ".....#.....",
      ".....#.....",
  });
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {1, 1}, {9, 1}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  expectValidPath(v, p.cells);
  EXPECT_NE(std::find(p.cells.begin(), p.cells.end(), GridCell{5, 8}), p.cells.end());
  // Hand-worked optimum: the door (5, 8) can only be entered straight from (4, 8) and left
  // straight to (6, 8) (a diagonal would cut the wall's corner). (1,1) -> (4,8): 3 diagonal +
  // 4 straight; through the door: 2 straight; (6,8) -> (9,1): 3 diagonal + 4 straight.
  EXPECT_NEAR(p.cost, 0.1 * (6 * std::sqrt(2.0) + 10), 1e-9);
}

TEST(AStar, NoCornerCuttingBetweenDiagonalObstacles) {
  const auto g = gridFromText({
      ".#",
      "#.",
  });
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {0, 0}, {1, 1}, kNoPenalty, {.snap_radius_m = 0});
  EXPECT_EQ(p.reason, PlanReason::goal_unreachable);
  EXPECT_TRUE(p.cells.empty());
}

TEST(AStar, BlockedStartSnapsToTheNearestFreeCellOrFails) {
  auto g = gridFromText({
      "..........",
      "..........",
      "..####....",
      "..####....",
      "..####....",
      "..........",
  });
  GridView v = GridView::inflatedOf(g);
  // (3, 2) is on the block's top edge: the free cell (3, 1) is 0.1 m away.
  GridPath p = searchAStar(v, {3, 2}, {9, 5}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.start, (GridCell{3, 1}));
  EXPECT_EQ(p.cells.front(), (GridCell{3, 1}));
  // With a snap radius below one cell nothing is near.
  p = searchAStar(v, {3, 2}, {9, 5}, kNoPenalty, {.snap_radius_m = 0.05});
  EXPECT_EQ(p.reason, PlanReason::start_blocked);
  // A start deep inside a big block: nothing free within 0.5 m.
  auto big = gridFromText(std::vector<std::string>(15, "###############"));
  big.cells[big.index(14, 14)] = big.inflated[big.index(14, 14)] = mapping::CellState::free;
  v = GridView::inflatedOf(big);
  p = searchAStar(v, {3, 3}, {14, 14}, kNoPenalty);
  EXPECT_EQ(p.reason, PlanReason::start_blocked);
  EXPECT_EQ(toString(p.reason), "start_blocked");
  // The goal in the block snaps the same way, or reports goal_blocked.
  p = searchAStar(v, {14, 14}, {3, 3}, kNoPenalty);
  EXPECT_EQ(p.reason, PlanReason::goal_blocked);
}

TEST(AStar, EnclosedGoalIsUnreachableNotACrash) {
  const auto g = gridFromText({
      "........",
      "..####..",
      "..#..#..",
      "..#..#..",
      "..####..",
      "........",
  });
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {0, 0}, {3, 2}, kNoPenalty);
  EXPECT_EQ(p.reason, PlanReason::goal_unreachable);
  EXPECT_TRUE(p.cells.empty());
  EXPECT_GT(p.expanded, 0u);
}

TEST(AStar, OutsideTheGridAndUnexploredAreRefused) {
  const auto g = gridFromText({
      "....?????",
      "....?????",
      "....?????",
  });
  const GridView v = GridView::inflatedOf(g);
  EXPECT_EQ(searchAStar(v, {-1, 0}, {1, 1}, kNoPenalty).reason, PlanReason::start_outside_grid);
  EXPECT_EQ(searchAStar(v, {0, 0}, {9, 1}, kNoPenalty).reason, PlanReason::goal_outside_grid);
  // Unexplored is not navigable: the far unexplored cell (8, 1) is 0.5 m from the nearest free one.
  EXPECT_EQ(searchAStar(v, {0, 0}, {8, 1}, kNoPenalty, {.snap_radius_m = 0.45}).reason, PlanReason::goal_blocked);
  EXPECT_EQ(searchAStar(v, {0, 0}, {8, 1}, kNoPenalty, {.snap_radius_m = 0.5}).goal, (GridCell{3, 1}));
  // Nearer to the free part it snaps onto the free edge.
  const GridPath p = searchAStar(v, {0, 0}, {5, 1}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.goal, (GridCell{3, 1}));
}

TEST(AStar, StartEqualsGoalIsOneCell) {
  const auto g = test::openGrid(3, 3);
  const GridPath p = searchAStar(GridView::inflatedOf(g), {1, 1}, {1, 1}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  ASSERT_EQ(p.cells.size(), 1u);
  EXPECT_EQ(p.cost, 0.0);
}

TEST(AStar, StopTokenEndsTheSearchWithAReason) {
  const auto g = test::openGrid(50, 50);
  const GridView v = GridView::inflatedOf(g);
  StopToken stop;
  stop.requestStop();
  EXPECT_EQ(searchAStar(v, {0, 0}, {49, 49}, kNoPenalty, {.stop_check_interval = 1}, &stop).reason,
            PlanReason::canceled);
  const StopToken expired = StopToken::withDeadline(0.0);
  EXPECT_EQ(searchAStar(v, {0, 0}, {49, 49}, kNoPenalty, {.stop_check_interval = 1}, &expired).reason,
            PlanReason::timed_out);
  const StopToken fresh;
  EXPECT_TRUE(searchAStar(v, {0, 0}, {49, 49}, kNoPenalty, {.stop_check_interval = 1}, &fresh).ok());
}

// Brute-force Dijkstra written independently: O(V^2) node selection, no heap, no heuristic.
double bruteForceCost(const mapping::ObstacleGrid& g, GridCell s, GridCell t, const CellCost& penalty) {
  const int n = g.width * g.height;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<bool> done(n, false);
  auto free = [&](int i, int j) {
    return i >= 0 && j >= 0 && i < g.width && j < g.height && g.inflated[j * g.width + i] == mapping::CellState::free;
  };
  dist[s.j * g.width + s.i] = 0;
  for (;;) {
    int u = -1;
    for (int k = 0; k < n; ++k)
      if (!done[k] && (u < 0 || dist[k] < dist[u])) u = k;
    if (u < 0 || !std::isfinite(dist[u])) break;
    done[u] = true;
    const int ui = u % g.width, uj = u / g.width;
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        if ((di == 0 && dj == 0) || !free(ui + di, uj + dj)) continue;
        if (di != 0 && dj != 0 && (!free(ui + di, uj) || !free(ui, uj + dj))) continue;
        const double len = g.resolution * std::sqrt(double(di * di + dj * dj));
        const int v = (uj + dj) * g.width + ui + di;
        dist[v] = std::min(dist[v], dist[u] + len * (1 + penalty(ui + di, uj + dj)));
      }
  }
  return dist[t.j * g.width + t.i];
}

TEST(AStar, MatchesBruteForceDijkstraOnRandomGrids) {
  std::mt19937 rng(12);
  int reachable = 0, unreachable = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int w = 6 + trial % 9, h = 5 + (trial / 3) % 8;
    auto g = test::randomGrid(rng, w, h, 0.3);
    std::uniform_int_distribution<int> ui(0, w - 1), uj(0, h - 1);
    GridCell s{ui(rng), uj(rng)}, t{ui(rng), uj(rng)};
    g.inflated[g.index(s.i, s.j)] = g.inflated[g.index(t.i, t.j)] = mapping::CellState::free;
    const GridView v = GridView::inflatedOf(g);
    // Alternate between the proximity penalty and an arbitrary random one.
    const ProximityCost prox(v);
    std::vector<double> random_penalty(w * h);
    std::uniform_real_distribution<double> pen(0.0, 5.0);
    for (auto& p : random_penalty) p = pen(rng);
    const CellCost cost = trial % 2 ? prox.function() : CellCost([&](int i, int j) { return random_penalty[j * w + i]; });
    const double expected = bruteForceCost(g, s, t, cost);
    const GridPath p = searchAStar(v, s, t, cost, {.snap_radius_m = 0});
    if (!std::isfinite(expected)) {
      EXPECT_EQ(p.reason, PlanReason::goal_unreachable) << "trial " << trial;
      ++unreachable;
      continue;
    }
    ++reachable;
    ASSERT_TRUE(p.ok()) << "trial " << trial << " " << toString(p.reason);
    EXPECT_NEAR(p.cost, expected, 1e-9) << "trial " << trial;
    expectValidPath(v, p.cells);
    EXPECT_EQ(p.cells.front(), s);
    EXPECT_EQ(p.cells.back(), t);
    // The reported cost is the path's own cost.
    double recomputed = 0;
    for (std::size_t k = 1; k < p.cells.size(); ++k)
      recomputed += stepLength(v, p.cells[k - 1], p.cells[k]) * (1 + cost(p.cells[k].i, p.cells[k].j));
    EXPECT_NEAR(recomputed, p.cost, 1e-9);
  }
  // Both outcomes were exercised.
  EXPECT_GT(reachable, 100);
  EXPECT_GT(unreachable, 10);
}

}  // namespace
}  // namespace okrobot::planning
