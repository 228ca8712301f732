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
      const std::uint8_t rgb[3] = {static_cast<std::uint8_t>(i), 10, 200};
      // ix 16 apart share a slot of the point cache: points evict each other's sums.
      const std::uint64_t key = packVoxelKey(i % 7 + 16 * (i % 2), i % 5, 0);
      const std::uint32_t v = acc.addPoint(key, p, rgb);
      EXPECT_EQ(v, acc.voxel(key));
      const std::int64_t e[3] = {i * 100, -i * 30, 65536};
      acc.addDetection(v, 1 + i % 4, 1000 + i, e, FlatIndex::kNone, BestView{i, 0.5f + (i % 10) * 0.01f, {0, 0, 1, 1}});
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
  ASSERT_EQ(mx.voxels.size(), 70u);
  ASSERT_EQ(mx.voxels.size(), my.voxels.size());
  std::uint32_t points = 0;
  for (const Voxel& v : mx.voxels) points += v.points;
  EXPECT_EQ(points, 500u) << "every point counted once, cached or evicted";
  // Voxel (ix 0, iy 0) holds the points i = 0 mod 70 (i % 7 == 0, i % 5 == 0, i even): its mean
  // position is theirs.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int n = 0;
  for (int i = 0; i < 500; i += 70, ++n) mean += Eigen::Vector3d(0.013 * i, -0.007 * i, 0.002 * (i % 17));
  mean /= n;
  EXPECT_NEAR((mx.voxels.front().position.cast<double>() - mean).norm(), 0.0, 1e-5);
  EXPECT_EQ(mx.voxels.front().points, static_cast<std::uint32_t>(n));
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

// Detections that share an embedding add to a voxel as one pending weight (embeddingId); the
// finished embeddings must be the very integers of adding every detection's products at once.
TEST(VoxelAccumulator, SharedEmbeddingIdsGiveTheSameSums) {
  const int dim = 4;
  const std::int64_t labels[3][4] = {{65536, 0, 0, 0}, {1000, -40000, 12345, 7}, {-3, 5, 60000, -60000}};
  auto fill = [&](VoxelAccumulator& acc, bool ids, int part) {
    for (int i = 0; i < 900; ++i) {
      if (i % 2 != part) continue;
      const std::uint32_t v = acc.addPoint(packVoxelKey(i % 11, i % 3, 0), Eigen::Vector3f(0.01f * (i % 11), 0.01f * (i % 3), 0), nullptr);
      // Mostly one label per voxel, now and then another; every 7th detection its own embedding.
      const std::int64_t* e = labels[(i % 11 == 4 && i % 5 == 0) ? 1 : (i % 11) % 3];
      std::int64_t own[4] = {i, -2 * i, 3, 65536 - i};
      if (i % 7 == 0) e = own;
      const std::uint32_t id = ids ? acc.embeddingId(e) : FlatIndex::kNone;
      acc.addDetection(v, 1 + i % 5, 2000 + i % 13, e, id, BestView{i, 0.5f, {0, 0, 1, 1}});
    }
  };
  VoxelAccumulator direct(dim), by_id(dim), merged(dim), half0(dim), half1(dim);
  fill(direct, false, 0);
  fill(direct, false, 1);
  fill(by_id, true, 0);
  fill(by_id, true, 1);
  fill(half0, true, 0);
  fill(half1, true, 1);
  merged.merge(half0);
  merged.merge(half1);
  const VoxelMap a = direct.finish(0.05, false), b = by_id.finish(0.05, false), c = merged.finish(0.05, false);
  ASSERT_EQ(a.embeddingRows(), 33u);
  EXPECT_EQ(a.embeddings_f32, b.embeddings_f32);
  EXPECT_EQ(a.embeddings_f32, c.embeddings_f32);
  // Ids: the same values, the same id; distinct values up to the cap, then none.
  VoxelAccumulator ids(dim);
  EXPECT_EQ(ids.embeddingId(labels[1]), ids.embeddingId(labels[1]));
  EXPECT_NE(ids.embeddingId(labels[0]), ids.embeddingId(labels[1]));
  std::uint32_t last = 0;
  for (std::int64_t i = 0; i < VoxelAccumulator::kMaxEmbeddingIds + 5; ++i) {
    const std::int64_t e[4] = {i, 1, 2, 3};
    last = ids.embeddingId(e);
  }
  EXPECT_EQ(last, FlatIndex::kNone);
  EXPECT_EQ(ids.embeddingId(labels[1]), ids.embeddingId(labels[1])) << "ids given before the cap stay";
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
