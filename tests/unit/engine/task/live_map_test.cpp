// The live grid: new obstacles appear, obstacles seen through disappear, the rest stays.
#include <gtest/gtest.h>

#include "engine/task/live_map.h"

namespace okrobot::task {
namespace {

mapping::ObstacleGrid emptyGrid(mapping::CellState fill = mapping::CellState::free) {
  mapping::ObstacleGrid g;
  g.resolution = 0.1;
  g.width = 60;
  g.height = 60;
  g.origin = Eigen::Vector2d(0, 0);
  g.cells.assign(60 * 60, fill);
  g.inflated = g.cells;
  g.inflation_radius = 0.2;
  return g;
}

/// Points of a vertical box face (an obstacle) and the floor behind it, seen from `camera`.
std::vector<Eigen::Vector3d> boxAt(const Eigen::Vector2d& xy, double half, double height) {
  std::vector<Eigen::Vector3d> points;
  for (double x = xy.x() - half; x <= xy.x() + half; x += 0.02)
    for (double y = xy.y() - half; y <= xy.y() + half; y += 0.02)
      for (double z = 0.15; z <= height; z += 0.05) points.emplace_back(x, y, z);
  return points;
}

TEST(LiveGrid, APointCloudInTheBandBecomesAnInflatedObstacle) {
  const auto map = emptyGrid();
  LiveGrid live(map);
  const Eigen::Vector3d camera(1.0, 3.0, 1.3);
  const auto change = live.update(boxAt({3.05, 3.05}, 0.04, 0.6), camera);
  EXPECT_GE(change.added, 1);
  EXPECT_EQ(live.grid().at(30, 30), mapping::CellState::obstacle);
  EXPECT_EQ(live.grid().inflatedAt(32, 30), mapping::CellState::obstacle) << "inflation by 0.2 m reaches 2 cells";
  EXPECT_EQ(live.grid().inflatedAt(34, 30), mapping::CellState::free);
  EXPECT_EQ(live.version(), 1u);
  // The map's own grid is not touched.
  EXPECT_EQ(map.at(30, 30), mapping::CellState::free);
}

TEST(LiveGrid, FloorAloneSeenBelowAnOldObstacleDoesNotClearIt) {
  auto map = emptyGrid();
  map.cells[map.index(30, 30)] = mapping::CellState::obstacle;
  LiveGrid live(map);
  // Only floor points under the cell: the band above it was not seen through (a table top).
  std::vector<Eigen::Vector3d> floor;
  for (double x = 3.0; x < 3.1; x += 0.01)
    for (double y = 3.0; y < 3.1; y += 0.01) floor.emplace_back(x, y, 0.0);
  live.update(floor, Eigen::Vector3d(2.9, 3.05, 1.3));
  EXPECT_EQ(live.grid().at(30, 30), mapping::CellState::obstacle);
}

TEST(LiveGrid, AnObstacleSeenThroughAtEveryHeightIsCleared) {
  auto map = emptyGrid();
  map.cells[map.index(30, 30)] = mapping::CellState::obstacle;
  LiveGrid live(map);
  // A wall far behind the cell at every height, and the floor: rays cross the whole column.
  std::vector<Eigen::Vector3d> points;
  for (double z = 0.0; z <= 1.6; z += 0.02)
    for (double y = 2.9; y <= 3.2; y += 0.02) points.emplace_back(4.2, y, z);
  for (double x = 3.2; x <= 4.2; x += 0.02)
    for (double y = 2.9; y <= 3.2; y += 0.02) points.emplace_back(x, y, 0.0);
  const auto change = live.update(points, Eigen::Vector3d(1.5, 3.05, 1.3));
  EXPECT_EQ(live.grid().at(30, 30), mapping::CellState::free);
  EXPECT_GE(change.cleared, 1);
  EXPECT_EQ(live.grid().at(42, 30), mapping::CellState::obstacle) << "the wall itself";
}

TEST(LiveGrid, AnObstacleBesideTheRobotWhosePointsWereLeftOutIsNotCleared) {
  // As above, but the robot stands 0.3 m from the cell and its own disc (0.45 m, where the caller
  // drops the points: itself and what it carries) covers the cell: the rays cross it, its own
  // points are missing, so nothing says it is empty.
  auto map = emptyGrid();
  map.cells[map.index(30, 30)] = mapping::CellState::obstacle;
  std::vector<Eigen::Vector3d> points;
  for (double z = 0.0; z <= 1.6; z += 0.02)
    for (double y = 2.9; y <= 3.2; y += 0.02) points.emplace_back(4.2, y, z);
  for (double x = 3.2; x <= 4.2; x += 0.02)
    for (double y = 2.9; y <= 3.2; y += 0.02) points.emplace_back(x, y, 0.0);
  const Eigen::Vector3d camera(1.5, 3.05, 1.3);
  LiveGrid beside(map);
  const auto change = beside.update(points, camera, {Eigen::Vector2d(2.75, 3.05), 0.45});
  EXPECT_EQ(beside.grid().at(30, 30), mapping::CellState::obstacle);
  EXPECT_EQ(change.cleared, 0);
  // The same disc 1 m away leaves the cell to the rays.
  LiveGrid away(map);
  away.update(points, camera, {Eigen::Vector2d(1.75, 3.05), 0.45});
  EXPECT_EQ(away.grid().at(30, 30), mapping::CellState::free);
}

TEST(LiveGrid, UnexploredFloorSeenBecomesFree) {
  LiveGrid live(emptyGrid(mapping::CellState::unexplored));
  std::vector<Eigen::Vector3d> floor;
  for (double x = 2.0; x < 2.1; x += 0.01)
    for (double y = 2.0; y < 2.1; y += 0.01) floor.emplace_back(x, y, 0.0);
  const auto change = live.update(floor, Eigen::Vector3d(1.0, 2.05, 1.3));
  EXPECT_EQ(live.grid().at(20, 20), mapping::CellState::free);
  EXPECT_EQ(change.explored, 1);
}

}  // namespace
}  // namespace okrobot::task
