// The metric proximity penalty: hand-worked values around one obstacle, the public code's cell
// numbers times 0.1 m, and the border-stamped distance field against a brute-force one.
#include "engine/planning/proximity_cost.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "engine/core/error.h"
#include "grid_fixtures.h"

namespace okrobot::planning {
namespace {

TEST(ProximityCost, HandWorkedValuesAroundOneObstacle) {
  auto g = test::openGrid(11, 11);
  test::setBlocked(g, 5, 5);
  const ProximityCost p(GridView::inflatedOf(g));
  EXPECT_EQ(p.distance(5, 5), 0.0f);
  EXPECT_EQ(p.penalty(5, 5), 0.0f);
  EXPECT_NEAR(p.distance(6, 5), 0.1, 1e-6);
  EXPECT_NEAR(p.penalty(6, 5), 12.0, 1e-5);  // 1.2 / 0.1
  EXPECT_NEAR(p.penalty(5, 7), 6.0, 1e-5);   // 1.2 / 0.2
  EXPECT_NEAR(p.penalty(8, 5), 4.0, 1e-5);   // 1.2 / 0.3: still within 3 cells
  EXPECT_NEAR(p.penalty(7, 7), 1.2 / std::sqrt(0.08), 1e-4);
  EXPECT_EQ(p.penalty(9, 5), 0.0f);          // 4 cells away
  EXPECT_EQ(p.penalty(8, 6), 0.0f);          // sqrt(10) cells > 3
  EXPECT_TRUE(std::isinf(p.distance(8, 6)));
  // Public code, in cells: a straight step costs 1 + 12 / max(d, 1). Ours, in metres, is 0.1 times it.
  for (int i = 6; i <= 8; ++i) {
    const double d_cells = i - 5;
    EXPECT_NEAR(0.1 * (1 + p.penalty(i, 5)), 0.1 * (1 + 12 / std::max(d_cells, 1.0)), 1e-6);
  }
}

TEST(ProximityCost, UnexploredCountsAsNotFree) {
  auto g = test::gridFromText({"?...."});
  const ProximityCost p(GridView::inflatedOf(g));
  EXPECT_NEAR(p.penalty(1, 0), 12.0, 1e-5);
  EXPECT_EQ(p.penalty(4, 0), 0.0f);
}

TEST(ProximityCost, FieldMatchesBruteForceOnRandomGrids) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const auto g = test::randomGrid(rng, 23, 17, 0.05 + 0.02 * trial);
    const GridView v = GridView::inflatedOf(g);
    const ProximityCost p(v);
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i) {
        if (!v.passable(i, j)) continue;
        double best = std::numeric_limits<double>::infinity();
        for (int b = 0; b < g.height; ++b)
          for (int a = 0; a < g.width; ++a)
            if (!v.passable(a, b)) best = std::min(best, 0.1 * std::hypot(a - i, b - j));
        if (best > 0.3 + 1e-9) {
          EXPECT_TRUE(std::isinf(p.distance(i, j))) << i << "," << j;
        } else {
          EXPECT_NEAR(p.distance(i, j), best, 1e-6) << i << "," << j;
          EXPECT_NEAR(p.penalty(i, j), 1.2 / std::max(best, 0.1), 1e-4);
        }
      }
  }
}

TEST(ProximityCost, BadOptionsAreRefused) {
  const auto g = test::openGrid(3, 3);
  EXPECT_THROW(ProximityCost(GridView::inflatedOf(g), {.weight_m = -1}), Error);
  EXPECT_THROW(ProximityCost(GridView::inflatedOf(g), {.range_m = std::nan("")}), Error);
  mapping::ObstacleGrid broken = g;
  broken.inflated.pop_back();
  EXPECT_THROW(GridView::inflatedOf(broken), Error);
}

}  // namespace
}  // namespace okrobot::planning
