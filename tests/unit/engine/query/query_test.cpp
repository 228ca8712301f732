#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "engine/core/error.h"
#include "engine/query/color.h"
#include "engine/query/query.h"
#include "engine/query/similarity.h"

namespace okrobot::query {
namespace {

TEST(ParseQuery, SplitsObjectColourRelationAnchor) {
  ParsedQuery q = parseQuery("Pick up the RED mug on top of the kitchen table");
  EXPECT_EQ(q.object, "mug");
  EXPECT_EQ(q.color, "red");
  EXPECT_EQ(q.relation, Relation::on);
  EXPECT_EQ(q.anchor, "kitchen table");
  q = parseQuery("the apple next to the blue bowl");
  EXPECT_EQ(q.object, "apple");
  EXPECT_EQ(q.relation, Relation::next_to);
  EXPECT_EQ(q.anchor, "bowl");
  EXPECT_EQ(q.anchor_color, "blue");
  q = parseQuery("kitchen sink");
  EXPECT_EQ(q.object, "kitchen sink");
  EXPECT_EQ(q.relation, Relation::none);
  q = parseQuery("the book from the shelf");
  EXPECT_EQ(q.relation, Relation::from);
  EXPECT_EQ(q.anchor, "shelf");
  q = parseQuery("mug on");  // a dangling relation word is part of nothing
  EXPECT_EQ(q.relation, Relation::none);
  EXPECT_TRUE(parseQuery("the a please").object.empty());
}

TEST(Color, LabOfKnownColours) {
  // Reference values of sRGB -> CIELAB (D65): white (100, 0, 0), pure red (53.24, 80.09, 67.20).
  const auto white = srgbToLab(255, 255, 255);
  EXPECT_NEAR(white[0], 100.0, 0.05);
  EXPECT_NEAR(white[1], 0.0, 0.05);
  const auto red = srgbToLab(255, 0, 0);
  EXPECT_NEAR(red[0], 53.24, 0.05);
  EXPECT_NEAR(red[1], 80.09, 0.1);
  EXPECT_NEAR(red[2], 67.20, 0.1);
}

TEST(Color, AMasksMeanColourReadsTheRgbUnderItsDepthPixels) {
  // Depth 4 x 2, RGB twice as large (8 x 4): each depth pixel covers a 2 x 2 RGB block. The left
  // half of the RGB image is yellow, the right half green; the mask takes the left depth column
  // and one right-half pixel.
  RgbdImage image;
  image.intrinsics.width = 4;
  image.intrinsics.height = 2;
  image.depth.assign(8, 1.0f);
  image.rgb_width = 8;
  image.rgb_height = 4;
  image.rgb.resize(8 * 4 * 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      const std::uint8_t yellow[3] = {230, 200, 20}, green[3] = {30, 120, 50};
      const std::uint8_t* c = x < 4 ? yellow : green;
      std::copy(c, c + 3, image.rgb.begin() + (y * 8 + x) * 3);
    }
  std::vector<std::uint8_t> mask(8, 0);
  mask[0] = mask[4] = 1;  // (0, 0) and (0, 1): yellow
  auto rgb = maskMeanRgb(image, mask);
  ASSERT_TRUE(rgb);
  EXPECT_EQ((*rgb)[0], 230);
  EXPECT_EQ((*rgb)[1], 200);
  EXPECT_EQ((*rgb)[2], 20);
  mask[3] = 1;  // (3, 0): green, a third of the pixels
  rgb = maskMeanRgb(image, mask);
  ASSERT_TRUE(rgb);
  EXPECT_EQ((*rgb)[0], 163);  // (230 + 230 + 30) / 3
  EXPECT_EQ((*rgb)[1], 173);  // (200 + 200 + 120) / 3
  EXPECT_EQ((*rgb)[2], 30);   // (20 + 20 + 50) / 3
  EXPECT_GT(*colorMatch("yellow", srgbToLab(230, 200, 20)), 0.7);
  EXPECT_FALSE(maskMeanRgb(image, std::vector<std::uint8_t>(8, 0))) << "no pixel";
  image.rgb.clear();
  EXPECT_FALSE(maskMeanRgb(image, mask)) << "no RGB";
}

TEST(Color, WordsMatchShadedColours) {
  // A red mug under a lamp reads darker than its paint; it must still be red, not blue.
  const auto shaded_red = srgbToLab(140, 30, 28);
  EXPECT_GT(*colorMatch("red", shaded_red), 0.7);
  EXPECT_LT(*colorMatch("blue", shaded_red), 0.05);
  const auto shaded_blue = srgbToLab(25, 50, 130);
  EXPECT_GT(*colorMatch("blue", shaded_blue), *colorMatch("purple", shaded_blue));
  EXPECT_GT(*colorMatch("white", srgbToLab(225, 225, 222)), *colorMatch("black", srgbToLab(225, 225, 222)));
  EXPECT_GT(*colorMatch("black", srgbToLab(25, 25, 28)), 0.7);
  EXPECT_FALSE(colorMatch("plaid", shaded_red).has_value());
}

mapping::VoxelMap randomMap(int rows, int dim, bool half, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0, 1);
  mapping::VoxelMap m;
  m.embedding_dim = dim;
  m.float16 = half;
  for (int r = 0; r < rows; ++r) {
    std::vector<float> e(dim);
    float norm = 0;
    for (auto& x : e) {
      x = n(rng);
      norm += x * x;
    }
    for (auto& x : e) {
      x /= std::sqrt(norm);
      if (half) m.embeddings_f16.push_back(mapping::floatToHalf(x));
      else m.embeddings_f32.push_back(x);
    }
  }
  return m;
}

TEST(Similarity, FastPathAgreesWithNaiveLoop) {
  for (bool half : {true, false})
    for (int dim : {512, 37, 8}) {
      const mapping::VoxelMap m = randomMap(300, dim, half, 7);
      std::vector<float> q(static_cast<std::size_t>(dim));
      for (int k = 0; k < dim; ++k) q[k] = std::sin(0.3f * k) / std::sqrt(dim / 2.0f);
      const auto fast = rowSimilarities(m, q), slow = rowSimilaritiesNaive(m, q);
      ASSERT_EQ(fast.size(), 300u);
      for (std::size_t r = 0; r < fast.size(); ++r) ASSERT_NEAR(fast[r], slow[r], 1e-5) << dim << " " << r;
    }
  EXPECT_THROW(rowSimilarities(randomMap(3, 8, true, 1), std::vector<float>(7)), Error);
}

// Rows of `m` pulled towards `q` by steps, so their similarities spread from ~0 to ~1.
void plantNear(mapping::VoxelMap& m, const std::vector<float>& q, int first, int count) {
  const int dim = m.embedding_dim;
  for (int i = 0; i < count; ++i) {
    const float t = static_cast<float>(i + 1) / static_cast<float>(count);
    std::vector<float> e = m.embedding(static_cast<std::size_t>(first + i));
    float norm = 0;
    for (int k = 0; k < dim; ++k) {
      e[k] = (1 - t) * e[k] + t * q[k];
      norm += e[k] * e[k];
    }
    for (int k = 0; k < dim; ++k) {
      const float x = e[k] / std::sqrt(norm);
      if (m.float16) m.embeddings_f16[static_cast<std::size_t>(first + i) * dim + k] = mapping::floatToHalf(x);
      else m.embeddings_f32[static_cast<std::size_t>(first + i) * dim + k] = x;
    }
  }
}

TEST(Similarity, CoarsePassIsExactWhereItMattersAndReadsFewRows) {
  for (bool half : {true, false}) {
    mapping::VoxelMap m = randomMap(4000, 512, half, 11);
    std::vector<float> q = randomMap(1, 512, false, 12).embeddings_f32;
    plantNear(m, q, 100, 40);
    const std::vector<float> full = rowSimilarities(m, q);
    // Without coarse rows: every row exact.
    std::size_t exact = 0;
    EXPECT_EQ(rowSimilarities(m, q, 0.5f, &exact), full);
    EXPECT_EQ(exact, 4000u);
    mapping::addCoarseRows(m);
    ASSERT_EQ(m.coarse_rows.size(), 4000u * 512u);
    for (float floor : {0.3f, 0.5f, 0.9f, 2.0f}) {
      const std::vector<float> fast = rowSimilarities(m, q, floor, &exact);
      ASSERT_EQ(fast.size(), full.size());
      int above = 0;
      for (std::size_t r = 0; r < full.size(); ++r) {
        if (full[r] >= floor) {
          ++above;
          ASSERT_EQ(fast[r], full[r]) << "row " << r << " floor " << floor;  // bit-identical
        } else {
          ASSERT_LE(fast[r], full[r] + 1e-6f) << "row " << r;
          ASSERT_LT(fast[r], floor) << "row " << r;
        }
      }
      EXPECT_EQ(*std::max_element(fast.begin(), fast.end()), *std::max_element(full.begin(), full.end())) << floor;
      if (floor < 1) EXPECT_GT(above, 5) << floor;  // the planted rows reach it
      if (!simdSimilarityAvailable()) continue;
      // Random rows score ~N(0, 0.044): only the planted ones need reading exactly.
      EXPECT_LT(exact, 60u) << "floor " << floor << (half ? " half" : " float");
    }
  }
}

TEST(Similarity, CoarsePassReadsRowsWithNonFiniteValuesExactly) {
  mapping::VoxelMap m = randomMap(50, 16, true, 3);
  m.embeddings_f16[7 * 16 + 2] = 0x7e00;  // NaN
  m.embeddings_f16[9 * 16 + 5] = 0x7c00;  // +inf
  mapping::addCoarseRows(m);
  EXPECT_EQ(m.coarse_scale[7], -1.0f);
  EXPECT_EQ(m.coarse_scale[9], -1.0f);
  std::vector<float> q(16, 0.25f);
  const std::vector<float> fast = rowSimilarities(m, q, 0.5f), full = rowSimilarities(m, q);
  EXPECT_TRUE(std::isnan(fast[7]));
  EXPECT_EQ(fast[9], full[9]);
  EXPECT_TRUE(std::isinf(fast[9]));
}

/// A test-only encoder: one axis per known word (so similarities are exact and known).
class AxisEncoder : public perception::TextEncoder {
 public:
  std::vector<float> encode(std::string_view text) const override {
    std::vector<float> e(4, 0.0f);
    if (text == "mug") e[0] = 1;
    else if (text == "table") e[1] = 1;
    else if (text == "sink") e[2] = 1;
    else e[3] = 1;  // everything else: an axis no voxel has
    return e;
  }
  perception::BackendInfo info() const override { return {"test", "lexical-test", 4, true}; }
};

// A blob of voxels of one class around `c`, with colour `rgb`.
void blob(mapping::VoxelMap& m, const Eigen::Vector3f& c, int axis, std::array<std::uint8_t, 3> rgb, int n = 3) {
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      mapping::Voxel v;
      v.position = c + Eigen::Vector3f(0.05f * i, 0.05f * j, 0);
      v.rgb = rgb;
      v.points = 10;
      v.weight = 5;
      v.embedding_row = static_cast<std::int32_t>(m.embeddings_f16.size() / 4);
      v.best.frame = static_cast<std::int32_t>(m.voxels.size());
      v.best.score = 0.9f;
      for (int k = 0; k < 4; ++k) m.embeddings_f16.push_back(mapping::floatToHalf(k == axis ? 1.0f : 0.0f));
      m.voxels.push_back(v);
    }
}

mapping::VoxelMap kitchen() {
  mapping::VoxelMap m;
  m.embedding_dim = 4;
  blob(m, {0, 0, 0.8f}, 1, {120, 90, 60}, 6);   // table
  blob(m, {0.1f, 0.1f, 0.9f}, 0, {200, 30, 30});  // red mug on the table
  blob(m, {3, 0, 0.9f}, 0, {30, 60, 190});        // blue mug far away
  blob(m, {3.0f, 2.0f, 0.9f}, 2, {200, 200, 200}, 5);  // sink
  return m;
}

TEST(RunQuery, FoundAmbiguousNotFound) {
  const mapping::VoxelMap m = kitchen();
  const AxisEncoder enc;
  QueryResult r = runQuery(m, enc, "the red mug");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  EXPECT_NEAR(r.candidates.front().center.x(), 0.15, 0.01);
  EXPECT_GT(r.candidates.front().color_match, 0.7);
  r = runQuery(m, enc, "blue mug");
  ASSERT_EQ(r.status, QueryStatus::found);
  EXPECT_NEAR(r.candidates.front().center.x(), 3.05, 0.01);
  r = runQuery(m, enc, "mug");
  EXPECT_EQ(r.status, QueryStatus::ambiguous);
  EXPECT_EQ(r.candidates.size(), 2u);
  EXPECT_FALSE(r.reason.empty());
  r = runQuery(m, enc, "giraffe");
  EXPECT_EQ(r.status, QueryStatus::not_found);
  EXPECT_TRUE(r.candidates.empty());
  EXPECT_LT(r.best_similarity, r.threshold);
}

TEST(RunQuery, ACandidatesCentreWeighsItsVoxelsByDetectionRateNotByPixels) {
  // One mug of four voxels in a row: its front voxel seen face-on (800 points), the two behind
  // at a grazing angle (80 each), all fully inside the detections (rate 0.9), and a fourth voxel
  // that the detections covered a third of the time (rate 0.3).
  mapping::VoxelMap m;
  m.embedding_dim = 4;
  blob(m, {0, 0, 0.9f}, 0, {200, 30, 30}, 1);
  blob(m, {0.05f, 0, 0.9f}, 0, {200, 30, 30}, 1);
  blob(m, {0.10f, 0, 0.9f}, 0, {200, 30, 30}, 1);
  blob(m, {0.15f, 0, 0.9f}, 0, {200, 30, 30}, 1);
  const std::uint32_t points[4] = {800, 80, 80, 20};
  const float weight[4] = {720, 72, 72, 6};
  for (int k = 0; k < 4; ++k) m.voxels[k].points = points[k], m.voxels[k].weight = weight[k];
  const AxisEncoder enc;
  const QueryResult r = runQuery(m, enc, "mug");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  // (0.9 * (0 + 0.05 + 0.1) + 0.3 * 0.15) / (2.7 + 0.3) = 0.06; by weight it would be 0.0134.
  EXPECT_NEAR(r.candidates.front().center.x(), 0.06, 0.001);
}

TEST(RunQuery, RelationsPickTheObjectNearTheAnchor) {
  const mapping::VoxelMap m = kitchen();
  const AxisEncoder enc;
  QueryResult r = runQuery(m, enc, "the mug on the table");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  EXPECT_NEAR(r.candidates.front().center.x(), 0.15, 0.01);
  ASSERT_TRUE(r.anchor.has_value());
  EXPECT_NEAR(r.anchor->center.x(), 0.125, 0.02);
  // The blue mug is the nearer to the sink, but 1.8 m from it: not "near" it by default (1.5 m),
  // and no mug is "on" the sink; the reason says how far the nearest is, the candidates stay.
  r = runQuery(m, enc, "the mug near the sink");
  EXPECT_EQ(r.status, QueryStatus::not_found);
  EXPECT_NE(r.reason.find("is near 'sink': the nearest is 1.8"), std::string::npos) << r.reason;
  ASSERT_FALSE(r.candidates.empty());
  EXPECT_NEAR(r.candidates.front().center.x(), 3.05, 0.01);
  r = runQuery(m, enc, "the mug on the sink");
  EXPECT_EQ(r.status, QueryStatus::not_found);
  QueryOptions wide;
  wide.max_near_distance = 2.5f;
  r = runQuery(m, enc, "the mug near the sink", wide);
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  EXPECT_NEAR(r.candidates.front().center.x(), 3.05, 0.01);
  r = runQuery(m, enc, "the mug on the giraffe");
  EXPECT_EQ(r.status, QueryStatus::not_found);
}

TEST(RunQuery, RefusesGeometryOnlyMapsAndBadOptions) {
  mapping::VoxelMap empty;
  const AxisEncoder enc;
  EXPECT_THROW(runQuery(empty, enc, "mug"), Error);
  QueryOptions o;
  o.k = 0;
  EXPECT_THROW(runQuery(kitchen(), enc, "mug", o), Error);
  EXPECT_THROW(runQuery(kitchen(), enc, "the"), Error);
}

}  // namespace
}  // namespace okrobot::query
