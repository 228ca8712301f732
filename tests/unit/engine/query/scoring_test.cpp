// How runQuery scores candidates: detection support, the encoder's found threshold, room words,
// fragments, size-aware joining and relations by geometry. Maps are built by hand, voxel by voxel,
// with the real lexical encoder's label embeddings where the encoder's numbers matter.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "engine/core/error.h"
#include "engine/perception/lexical_encoder.h"
#include "engine/query/query.h"

namespace okrobot::query {
namespace {

/// Builds a map of labelled boxes of voxels (embedding = the lexical encoding of the label).
class MapBuilder {
 public:
  MapBuilder() { map_.embedding_dim = perception::LexicalEncoder::kDim; }
  /// nx x ny x nz voxels from `corner` (metres), each observed `points` times, `weight` of them
  /// inside a detection of `label`.
  MapBuilder& box(const std::string& label, const Eigen::Vector3f& corner, int nx, int ny, int nz = 1,
                  std::uint32_t points = 40, float weight = 30) {
    const std::vector<float> e = encoder_.encode(label);
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x) {
          mapping::Voxel v;
          v.position = corner + 0.05f * Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y),
                                                        static_cast<float>(z));
          v.rgb = {128, 128, 128};
          v.points = points;
          v.weight = weight;
          v.embedding_row = static_cast<std::int32_t>(map_.embeddings_f16.size() / e.size());
          for (float c : e) map_.embeddings_f16.push_back(mapping::floatToHalf(c));
          map_.voxels.push_back(v);
        }
    return *this;
  }
  /// Voxels [first, first + count) get `amount` of `label` mixed into their embedding.
  MapBuilder& blend(std::size_t first, std::size_t count, const std::string& label, float amount) {
    const std::vector<float> add = encoder_.encode(label);
    const std::size_t dim = add.size();
    for (std::size_t v = first; v < first + count; ++v) {
      const auto row = static_cast<std::size_t>(map_.voxels[v].embedding_row);
      std::vector<float> e(dim);
      float norm = 0;
      for (std::size_t k = 0; k < dim; ++k) {
        e[k] = mapping::halfToFloat(map_.embeddings_f16[row * dim + k]) + amount * add[k];
        norm += e[k] * e[k];
      }
      for (std::size_t k = 0; k < dim; ++k)
        map_.embeddings_f16[row * dim + k] = mapping::floatToHalf(e[k] / std::sqrt(norm));
    }
    return *this;
  }
  const mapping::VoxelMap& map() const { return map_; }
  const perception::LexicalEncoder& encoder() const { return encoder_; }

 private:
  mapping::VoxelMap map_;
  perception::LexicalEncoder encoder_;
};

TEST(QueryScoring, APatchTheDetectorRarelyCoveredIsNoObject) {
  // A table the detector covered in 3 of 4 observations, and a wall patch as big that dilated
  // "table" masks reached in 1 of 100 (its embedding is pure "table" all the same).
  MapBuilder b;
  b.box("table", {0, 0, 0.7f}, 4, 4).box("table", {3, 0, 1.2f}, 4, 4, 1, 4000, 40);
  const QueryResult r = runQuery(b.map(), b.encoder(), "table");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  ASSERT_EQ(r.candidates.size(), 1u);
  EXPECT_LT(r.candidates.front().center.x(), 0.5f);
  EXPECT_GT(r.candidates.front().support, 1.0f)
      << "the table is covered more often than the map's typical voxel";
  // With the support check off, the patch is a rival again.
  QueryOptions off;
  off.min_relative_support = 0;
  EXPECT_EQ(runQuery(b.map(), b.encoder(), "table", off).status, QueryStatus::ambiguous);
  off.min_relative_support = 1.5f;
  EXPECT_THROW(runQuery(b.map(), b.encoder(), "table", off), Error);
}

TEST(QueryScoring, ATextSharingOneWordWithALabelIsNotFound) {
  MapBuilder b;
  b.box("trash can", {0, 0, 0}, 4, 4, 4).box("box", {2, 0, 0}, 4, 4, 2).box("sink", {4, 0, 0.8f}, 6, 4);
  const auto& m = b.map();
  EXPECT_GT(defaultFoundSimilarity(b.encoder().info()), defaultMinSimilarity(b.encoder().info()));
  for (const char* absent : {"can", "small box"}) {
    const QueryResult r = runQuery(m, b.encoder(), absent);
    EXPECT_EQ(r.status, QueryStatus::not_found) << absent << ": " << r.reason;
    EXPECT_GT(r.best_similarity, defaultMinSimilarity(b.encoder().info())) << absent << " does share a word";
  }
  for (const char* present : {"trash can", "the box", "sink"})
    EXPECT_EQ(runQuery(m, b.encoder(), present).status, QueryStatus::found) << present;
}

TEST(QueryScoring, ALeadingRoomWordIsAPlace) {
  MapBuilder b;
  b.box("sink", {0, 0, 0.8f}, 6, 4).box("kitchen counter", {2, 0, 0.9f}, 10, 4);
  QueryResult r = runQuery(b.map(), b.encoder(), "the kitchen sink");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  EXPECT_EQ(r.parsed.object, "sink");
  EXPECT_EQ(r.parsed.room, "kitchen");
  EXPECT_LT(r.candidates.front().center.x(), 0.5f);
  EXPECT_NE(r.reason.find("kitchen"), std::string::npos) << "the answer says the room was not used";
  // A label that starts with a room word matches as a whole, room and all.
  r = runQuery(b.map(), b.encoder(), "kitchen counter");
  ASSERT_EQ(r.status, QueryStatus::found);
  EXPECT_TRUE(r.parsed.room.empty());
  EXPECT_GT(r.candidates.front().center.x(), 2.0f);
  // A room as the anchor narrows nothing (maps know no rooms): the object alone is answered.
  const ParsedQuery q = parseQuery("the sink in the kitchen");
  EXPECT_EQ(q.object, "sink");
  EXPECT_EQ(q.relation, Relation::none);
  EXPECT_EQ(q.room, "kitchen");
  EXPECT_EQ(runQuery(b.map(), b.encoder(), "the sink in the kitchen").status, QueryStatus::found);
}

TEST(QueryScoring, AColourWordAloneIsTheThing) {
  const ParsedQuery q = parseQuery("the orange");
  EXPECT_EQ(q.object, "orange");
  EXPECT_TRUE(q.color.empty());
  const ParsedQuery r = parseQuery("the orange orange on the table");
  EXPECT_EQ(r.object, "orange");
  EXPECT_EQ(r.color, "orange");
  EXPECT_EQ(r.anchor, "table");
}

TEST(QueryScoring, AFragmentDoesNotLeadAndIsNoRival) {
  // A counter whose voxels mix in a little of the things on it (similarity ~0.95), and 4 pure
  // "kitchen counter" voxels on the wall behind it (similarity 1): the counter leads, alone.
  MapBuilder b;
  b.box("kitchen counter", {0, 0, 0.9f}, 10, 6);
  b.box("kitchen counter", {0, 2, 1.5f}, 2, 2);
  b.blend(0, 60, "mug", 0.3f);
  const QueryResult r = runQuery(b.map(), b.encoder(), "kitchen counter");
  ASSERT_EQ(r.status, QueryStatus::found) << r.reason;
  ASSERT_EQ(r.candidates.size(), 2u);
  EXPECT_EQ(r.candidates.front().voxels, 60);
  EXPECT_LT(r.candidates.front().similarity, r.candidates.back().similarity);
}

TEST(QueryScoring, TwoSmallThingsAVoxelApartStayTwo) {
  // Two apples (2x2x2 voxels) with one empty voxel between them: two candidates, ambiguous.
  MapBuilder b;
  b.box("apple", {0, 0, 0.9f}, 2, 2, 2).box("apple", {0.15f, 0, 0.9f}, 2, 2, 2);
  QueryResult r = runQuery(b.map(), b.encoder(), "apple");
  EXPECT_EQ(r.status, QueryStatus::ambiguous) << r.reason;
  EXPECT_EQ(r.candidates.size(), 2u);
  // A counter with a one-voxel strip missing (a chair in front) is still one counter.
  MapBuilder c;
  c.box("kitchen counter", {0, 0, 0.9f}, 8, 6).box("kitchen counter", {0.45f, 0, 0.9f}, 8, 6);
  r = runQuery(c.map(), c.encoder(), "kitchen counter");
  EXPECT_EQ(r.status, QueryStatus::found);
  EXPECT_EQ(r.candidates.size(), 1u);
}

TEST(QueryScoring, InMeansOverTheAnchorsFootprint) {
  // A bowl (20 x 20 cm, 10 cm high) with an apple inside, and another apple touching its side.
  MapBuilder b;
  b.box("bowl", {0, 0, 0.9f}, 5, 5, 1)
      .box("bowl", {0, 0, 0.95f}, 1, 5, 1)
      .box("bowl", {0.2f, 0, 0.95f}, 1, 5, 1);
  b.box("apple", {0.075f, 0.075f, 0.95f}, 2, 2, 2);  // inside
  b.box("apple", {0.25f, 0.075f, 0.9f}, 2, 2, 2);    // outside, against the wall
  QueryResult r = runQuery(b.map(), b.encoder(), "the apple in the bowl");
  ASSERT_NE(r.status, QueryStatus::not_found) << r.reason;
  ASSERT_GE(r.candidates.size(), 2u);
  EXPECT_EQ(r.status, QueryStatus::found) << r.reason;
  EXPECT_LT(r.candidates.front().center.x(), 0.15f) << "the apple inside the bowl";
  EXPECT_FLOAT_EQ(r.candidates.front().anchor_distance, 0.0f);
  EXPECT_GT(r.candidates[1].anchor_distance, 0.03f);
  ASSERT_TRUE(r.anchor.has_value());
  // "near" is about the gap between the boxes: both apples touch the bowl's box, a tie.
  r = runQuery(b.map(), b.encoder(), "the apple near the bowl");
  EXPECT_EQ(r.status, QueryStatus::ambiguous) << r.reason;
}

}  // namespace
}  // namespace okrobot::query
