// The labels backend's text encoder: deterministic, normalised, lexically sensible.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/perception/lexical_encoder.h"

namespace okrobot::perception {
namespace {

double norm(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += static_cast<double>(x) * x;
  return std::sqrt(s);
}

TEST(LexicalEncoder, DeterministicAndNormalised) {
  const LexicalEncoder a, b;
  for (const char* text : {"mug", "blue mug", "kitchen counter", "a photo of a trash can", "x"}) {
    const auto e = a.encode(text);
    ASSERT_EQ(e.size(), 256u);
    EXPECT_NEAR(norm(e), 1.0, 1e-6) << text;
    EXPECT_EQ(e, b.encode(text)) << "same text, same embedding, from any instance";
  }
  // A fixed value guards against an accidental change of the hashing (maps store these vectors):
  // the word "mug" alone has 1 word feature (weight 1) and 3 trigrams (^mu, mug, ug$, 1/6 each),
  // so, without collisions, the largest |component| is 1 / sqrt(1 + 3/36).
  const auto mug = a.encode("mug");
  float largest = 0;
  for (float x : mug) largest = std::max(largest, std::abs(x));
  EXPECT_NEAR(largest, 1.0 / std::sqrt(1.0 + 3.0 / 36.0), 1e-6);
}

TEST(LexicalEncoder, CaseAndPunctuationDoNotMatter) {
  const LexicalEncoder e;
  EXPECT_EQ(e.encode("Blue Mug"), e.encode("blue mug"));
  EXPECT_EQ(e.encode("  blue,  mug! "), e.encode("blue mug"));
}

TEST(LexicalEncoder, SharedWordsAreCloserThanUnrelatedOnes) {
  const LexicalEncoder e;
  const auto s = [&](const char* a, const char* b) { return similarity(e.encode(a), e.encode(b)); };
  EXPECT_GT(s("blue mug", "mug"), s("blue mug", "sofa"));
  EXPECT_GT(s("blue mug", "mug"), 0.5f);
  EXPECT_LT(std::abs(s("blue mug", "sofa")), 0.2f);
  EXPECT_GT(s("trash can", "can"), s("trash can", "bed"));
  EXPECT_GT(s("mugs", "mug"), s("mugs", "bowl")) << "character trigrams relate inflections";
  EXPECT_GT(s("kitchen counter", "counter"), s("kitchen counter", "chair"));
  EXPECT_FLOAT_EQ(s("mug", "mug"), 1.0f);
}

TEST(LexicalEncoder, NoWordsIsAllZeros) {
  const LexicalEncoder e;
  const auto v = e.encode(" ,.; ");
  ASSERT_EQ(v.size(), 256u);
  EXPECT_EQ(norm(v), 0.0);
}

}  // namespace
}  // namespace okrobot::perception
