#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "engine/sim/ground_truth.h"
#include "engine/sim/scene_generator.h"

namespace okrobot::sim {
namespace {

Scene oneBox(double z0, double height) {
  Scene s;
  Room r;
  r.name = "room";
  r.min = {0, 0};
  r.max = {2, 2};
  s.rooms.push_back(r);
  Object o;
  o.id = 5;
  o.label = "box";
  o.T_world_object = yawPose({1.0, 1.0, z0}, 0);
  Part p;
  p.center = {0, 0, height / 2};
  p.size = {0.34, 0.14, height};  // x 0.83..1.17, y 0.93..1.07: 4 x 2 cells
  o.parts.push_back(p);
  s.objects.push_back(o);
  return s;
}

TEST(GroundTruthGrid, BoxCoversExactlyItsCells) {
  const OccupancyGrid g = groundTruthGrid(oneBox(0.0, 0.5));
  EXPECT_DOUBLE_EQ(g.resolution, 0.1);
  int occupied = 0;
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const Eigen::Vector2d c = g.center(i, j);
      const bool in_box = c.x() > 0.83 && c.x() < 1.17 && c.y() > 0.93 && c.y() < 1.07;
      if (in_box) {
        EXPECT_EQ(g.at(i, j), Cell::occupied) << c.transpose();
      }
      if (g.at(i, j) == Cell::occupied) ++occupied;
    }
  EXPECT_EQ(occupied, 4 * 2);
}

TEST(GroundTruthGrid, HeightBandIsHonoured) {
  auto count = [](const OccupancyGrid& g) {
    int n = 0;
    for (auto c : g.cells) n += c == Cell::occupied;
    return n;
  };
  EXPECT_EQ(count(groundTruthGrid(oneBox(0.0, 0.05))), 0) << "a rug below 0.1 m is no obstacle";
  EXPECT_EQ(count(groundTruthGrid(oneBox(1.7, 0.3))), 0) << "a shelf above 1.5 m is none either";
  EXPECT_GT(count(groundTruthGrid(oneBox(1.4, 0.3))), 0);
}

TEST(GroundTruthGrid, HomeHasWallsFreeFloorAndOutputs) {
  SceneOptions so;
  const Scene s = generateScene(so);
  const OccupancyGrid g = groundTruthGrid(s);
  int free = 0, occupied = 0;
  for (auto c : g.cells) {
    free += c == Cell::free;
    occupied += c == Cell::occupied;
  }
  EXPECT_GT(free, 500);
  EXPECT_GT(occupied, 300);
  // Every door is passable: its centre cell is free.
  for (const auto& d : s.doors) {
    const Eigen::Vector2i c = g.cellOf(d.center);
    EXPECT_EQ(g.at(c.x(), c.y()), Cell::free);
  }
  const auto png = gridToPng(g);
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');
  const auto j = nlohmann::json::parse(gridToJson(g));
  EXPECT_EQ(j["width"], g.width);
  EXPECT_EQ(j["rows"].size(), static_cast<std::size_t>(g.height));
}

}  // namespace
}  // namespace okrobot::sim
