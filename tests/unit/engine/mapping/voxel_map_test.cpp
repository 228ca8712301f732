#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/mapping/voxel_accumulator.h"
#include "engine/mapping/voxel_map.h"

namespace okrobot::mapping {
namespace {

TEST(Half, KnownValues) {
  // Values from the IEEE 754 binary16 tables.
  EXPECT_EQ(floatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(floatToHalf(-2.0f), 0xc000);
  EXPECT_EQ(floatToHalf(65504.0f), 0x7bff);
  EXPECT_EQ(floatToHalf(65520.0f), 0x7c00);  // rounds to infinity
  EXPECT_EQ(floatToHalf(0.1f), 0x2e66);
  EXPECT_EQ(floatToHalf(5.9604645e-8f), 0x0001);  // smallest subnormal
  EXPECT_EQ(floatToHalf(1.0f + 1.0f / 2048), 0x3c00);  // halfway: ties to even
  EXPECT_EQ(floatToHalf(1.0f + 3.0f / 2048), 0x3c02);
  EXPECT_FLOAT_EQ(halfToFloat(0x3555), 0.33325195f);
  EXPECT_TRUE(std::isnan(halfToFloat(floatToHalf(std::nanf("")))));
}

TEST(Half, EveryHalfRoundTrips) {
  for (std::uint32_t h = 0; h < 0x10000; ++h) {
    const auto bits = static_cast<std::uint16_t>(h);
    const float f = halfToFloat(bits);
    if (std::isnan(f)) continue;
    ASSERT_EQ(floatToHalf(f), bits) << std::hex << h;
  }
}

TEST(ObstacleGrid, InflationIsASymmetricDisc) {
  ObstacleGrid g;
  g.width = g.height = 11;
  g.cells.assign(121, CellState::free);
  g.cells[g.index(5, 5)] = CellState::obstacle;
  g.cells[g.index(0, 0)] = CellState::unexplored;
  const auto inflated = inflateObstacles(g, 0.2);  // 2 cells
  int count = 0;
  for (int j = 0; j < 11; ++j)
    for (int i = 0; i < 11; ++i) {
      const bool ob = inflated[g.index(i, j)] == CellState::obstacle;
      count += ob;
      const int di = i - 5, dj = j - 5;
      EXPECT_EQ(ob, di * di + dj * dj <= 4) << i << "," << j;
      // mirror symmetry in both axes (the public code's i-2..i+1 fails this)
      EXPECT_EQ(ob, inflated[g.index(10 - i, j)] == CellState::obstacle);
      EXPECT_EQ(ob, inflated[g.index(i, 10 - j)] == CellState::obstacle);
    }
  EXPECT_EQ(count, 13);
  EXPECT_EQ(inflated[0], CellState::unexplored);
}

TEST(ObstacleGrid, LargestFreeRegion) {
  // Two rooms split by a wall with no door: 3x5 and 1x5 free cells.
  const int w = 5, h = 5;
  std::vector<CellState> s(25, CellState::free);
  for (int j = 0; j < h; ++j) s[j * w + 3] = CellState::obstacle;
  EXPECT_EQ(largestFreeRegion(s, w, h), 15);
  s[2 * w + 3] = CellState::free;  // a door
  EXPECT_EQ(largestFreeRegion(s, w, h), 21);
  std::vector<CellState> none(25, CellState::unexplored);
  EXPECT_EQ(largestFreeRegion(none, w, h), 0);
}

TEST(VoxelAccumulator, MergeOrderDoesNotChangeTheResult) {
  const int dim = 3;
  auto fill = [&](VoxelAccumulator& acc, int part) {
    for (int i = 0; i < 500; ++i) {
      if (i % 3 != part) continue;
      const Eigen::Vector3f p(0.013f * i, -0.007f * i, 0.002f * (i % 17));
      const std::uint32_t v = acc.voxel(packVoxelKey(i % 7, i % 5, 0));
      const std::uint8_t rgb[3] = {static_cast<std::uint8_t>(i), 10, 200};
      acc.addPoint(v, p, rgb);
      const std::int64_t e[3] = {i * 100, -i * 30, 65536};
      acc.addDetection(v, 1 + i % 4, 1000 + i, e, BestView{i, 0.5f + (i % 10) * 0.01f, {0, 0, 1, 1}});
    }
  };
  VoxelAccumulator a(dim), b(dim), c(dim);
  fill(a, 0);
  fill(b, 1);
  fill(c, 2);
  VoxelAccumulator x(dim), y(dim);
  x.merge(a);
  x.merge(b);
  x.merge(c);
  y.merge(c);
  y.merge(a);
  y.merge(b);
  const VoxelMap mx = x.finish(0.05, true), my = y.finish(0.05, true);
  ASSERT_EQ(mx.voxels.size(), 35u);
  ASSERT_EQ(mx.voxels.size(), my.voxels.size());
  for (std::size_t i = 0; i < mx.voxels.size(); ++i) {
    EXPECT_EQ(std::memcmp(&mx.voxels[i].position, &my.voxels[i].position, sizeof(Eigen::Vector3f)), 0);
    EXPECT_EQ(mx.voxels[i].points, my.voxels[i].points);
    EXPECT_EQ(mx.voxels[i].weight, my.voxels[i].weight);
    EXPECT_EQ(mx.voxels[i].best.frame, my.voxels[i].best.frame);
  }
  EXPECT_EQ(mx.embeddings_f16, my.embeddings_f16);
  // Sorted by (iz, iy, ix); embeddings normalised.
  for (std::size_t i = 0; i < mx.embeddingRows(); ++i) {
    const auto e = mx.embedding(i);
    EXPECT_NEAR(std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), 1.0, 2e-3);
  }
}

TEST(MapOptions, ParsesAndRefusesNamingTheField) {
  const MapOptions o = mapOptionsFromJson(R"({"voxel_size":0.1,"confidence":"medium","labels":["mug"],"stride":3})");
  EXPECT_DOUBLE_EQ(o.voxel_size, 0.1);
  EXPECT_EQ(o.confidence, ConfidenceFilter::medium);
  EXPECT_EQ(o.stride, 3);
  ASSERT_EQ(o.labels.size(), 1u);
  // Round trip through toJson gives the same options.
  const MapOptions back = mapOptionsFromJson(toJson(o));
  EXPECT_EQ(toJson(back), toJson(o));
  auto fieldOf = [](const std::string& text) {
    try {
      mapOptionsFromJson(text);
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::invalid_argument);
      return e.field();
    }
    return std::string("no error");
  };
  EXPECT_EQ(fieldOf(R"({"voxel_size":7})"), "options.voxel_size");
  EXPECT_EQ(fieldOf(R"({"voxel":0.05})"), "options.voxel");
  EXPECT_EQ(fieldOf(R"({"stride":1.5})"), "options.stride");
  EXPECT_EQ(fieldOf(R"({"confidence":"best"})"), "options.confidence");
  EXPECT_EQ(fieldOf(R"({"min_depth":2,"max_depth":1})"), "options.max_depth");
  EXPECT_EQ(fieldOf(R"({"floor_plane":[0,0,0,1]})"), "options.floor_plane");
  EXPECT_EQ(fieldOf(R"([1,2])"), "options");
}

}  // namespace
}  // namespace okrobot::mapping
