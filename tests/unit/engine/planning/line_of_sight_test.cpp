// Supercover lines and path shortcutting: hand-worked lines, diagonal gaps are closed, and on
// random grids a smoothed path never crosses a blocked cell (checked by dense sampling, not by
// the supercover code itself).
#include "engine/planning/line_of_sight.h"

#include <gtest/gtest.h>

#include <random>

#include "engine/planning/astar.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

const CellCost kNoPenalty = [](int, int) { return 0.0; };

TEST(LineOfSight, SupercoverThroughCornersTouchesBothSides) {
  const std::vector<GridCell> diag = supercoverLine({0, 0}, {2, 2});
  const std::vector<GridCell> expected{{0, 0}, {1, 0}, {0, 1}, {1, 1}, {2, 1}, {1, 2}, {2, 2}};
  EXPECT_EQ(diag, expected);
  // A shallow line: from the centre of (0,0) to that of (3,1) the segment passes exactly through
  // the corner shared by (1,0), (2,0), (1,1) and (2,1).
  const std::vector<GridCell> shallow = supercoverLine({0, 0}, {3, 1});
  const std::vector<GridCell> expected_shallow{{0, 0}, {1, 0}, {2, 0}, {1, 1}, {2, 1}, {3, 1}};
  EXPECT_EQ(shallow, expected_shallow);
  // Straight and reversed lines.
  EXPECT_EQ(supercoverLine({4, 2}, {1, 2}), (std::vector<GridCell>{{4, 2}, {3, 2}, {2, 2}, {1, 2}}));
  EXPECT_EQ(supercoverLine({5, 5}, {5, 5}), (std::vector<GridCell>{{5, 5}}));
}

TEST(LineOfSight, DiagonalGapBetweenObstaclesIsClosed) {
  const auto g = test::gridFromText({
      ".#..",
      "#...",
      "....",
  });
  const GridView v = GridView::inflatedOf(g);
  EXPECT_FALSE(lineOfSight(v, {0, 0}, {1, 1}));
  EXPECT_TRUE(lineOfSight(v, {1, 1}, {3, 2}));
  EXPECT_FALSE(lineOfSight(v, {0, 2}, {2, 0}));  // through the corner beside (0,1), which is blocked
}

TEST(LineOfSight, OpenGridPathSmoothsToOneSegment) {
  const auto g = test::openGrid(12, 8);
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {0, 0}, {11, 3}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  EXPECT_GT(p.cells.size(), 2u);
  EXPECT_EQ(smoothPath(v, p.cells), (std::vector<GridCell>{{0, 0}, {11, 3}}));
}

TEST(LineOfSight, LShapedCorridorKeepsTheCorner) {
  const auto g = test::gridFromText({
      "......",
      "#####.",
      "#####.",
      "#####.",
  });
  const GridView v = GridView::inflatedOf(g);
  const GridPath p = searchAStar(v, {0, 0}, {5, 3}, kNoPenalty);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(smoothPath(v, p.cells), (std::vector<GridCell>{{0, 0}, {5, 0}, {5, 3}}));
}

TEST(LineOfSight, SmoothedPathsNeverCrossObstaclesOnRandomGrids) {
  std::mt19937 rng(7);
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    auto g = test::randomGrid(rng, 30, 20, 0.25);
    const GridView v = GridView::inflatedOf(g);
    std::uniform_int_distribution<int> ui(0, 29), uj(0, 19);
    const GridCell s{ui(rng), uj(rng)}, t{ui(rng), uj(rng)};
    const GridPath p = searchAStar(v, s, t, kNoPenalty);
    if (!p.ok()) continue;
    ++checked;
    const std::vector<GridCell> sm = smoothPath(v, p.cells);
    ASSERT_FALSE(sm.empty());
    EXPECT_EQ(sm.front(), p.cells.front());
    EXPECT_EQ(sm.back(), p.cells.back());
    double len = 0;
    for (std::size_t k = 1; k < sm.size(); ++k) {
      const Eigen::Vector2d a = v.center(sm[k - 1]), b = v.center(sm[k]);
      len += (b - a).norm();
      // Dense samples along the segment, and sideways by +-0.2 mm (a line through a corner must
      // not touch a blocked cell on either side; lines between cell centres that miss a corner
      // miss it by more than 1 mm on these grids).
      for (int s_i = 0; s_i <= 400; ++s_i) {
        const Eigen::Vector2d q = a + (b - a) * (s_i / 400.0);
        for (const Eigen::Vector2d& off : {Eigen::Vector2d(0, 0), Eigen::Vector2d(2e-4, 2e-4), Eigen::Vector2d(-2e-4, 2e-4),
                                           Eigen::Vector2d(2e-4, -2e-4), Eigen::Vector2d(-2e-4, -2e-4)})
          ASSERT_TRUE(v.passable(v.cellOf(q + off))) << "trial " << trial << " segment " << k;
      }
    }
    EXPECT_LE(len, p.length_m + 1e-9);
  }
  EXPECT_GT(checked, 50);
}

}  // namespace
}  // namespace okrobot::planning
