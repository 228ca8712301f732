// PIL-exact resizing and HF-style normalisation, checked against values worked out by hand.
#include <gtest/gtest.h>

#include "engine/perception/image_preprocess.h"

namespace okrobot::perception {
namespace {

std::vector<std::uint8_t> grey(const std::vector<int>& values) {
  std::vector<std::uint8_t> rgb;
  for (int v : values)
    for (int c = 0; c < 3; ++c) rgb.push_back(static_cast<std::uint8_t>(v));
  return rgb;
}

std::vector<int> channel0(const std::vector<std::uint8_t>& rgb) {
  std::vector<int> v;
  for (std::size_t i = 0; i < rgb.size(); i += 3) v.push_back(rgb[i]);
  return v;
}

// Bicubic (a = -0.5), 4 -> 2: scale 2 widens the kernel to support 4. Output 0 has its centre at
// input 1.0 and taps x = 0..3 at distances (x + 0.5 - 1) / 2 = -0.25, 0.25, 0.75, 1.25 with cubic
// weights 0.8671875, 0.8671875, 0.2265625, -0.0703125 (sum 1.890625). On [0, 100, 200, 255]:
// (100 * 0.8671875 + 200 * 0.2265625 - 255 * 0.0703125) / 1.890625 = 60.35 -> 60; output 1
// mirrors the weights: (100 * 0.2265625 + (200 + 255) * 0.8671875) / 1.890625 = 220.68 -> 221.
TEST(ResizeRgb8, BicubicDownscaleByHand) {
  const auto in = grey({0, 100, 200, 255});
  EXPECT_EQ(channel0(resizeRgb8(in.data(), 4, 1, 2, 1, ResampleFilter::bicubic)), (std::vector<int>{60, 221}));
  EXPECT_EQ(channel0(resizeRgb8(in.data(), 1, 4, 1, 2, ResampleFilter::bicubic)), (std::vector<int>{60, 221}))
      << "the vertical pass is the same filter";
}

// Bilinear 2 -> 4 (upscaling: support 1): centres at 0.25, 0.75, 1.25, 1.75. Output 0 sees only
// input 0 (weight 1); output 1: 0.75 * a + 0.25 * b; output 2: 0.25 * a + 0.75 * b; output 3: b.
TEST(ResizeRgb8, BilinearUpscaleByHand) {
  const auto in = grey({0, 200});
  EXPECT_EQ(channel0(resizeRgb8(in.data(), 2, 1, 4, 1, ResampleFilter::bilinear)), (std::vector<int>{0, 50, 150, 200}));
}

TEST(ResizeRgb8, ConstantStaysConstantAndOvershootIsClipped) {
  const auto flat = grey(std::vector<int>(35, 77));
  for (int v : channel0(resizeRgb8(flat.data(), 7, 5, 3, 11, ResampleFilter::bicubic))) EXPECT_EQ(v, 77);
  // A step 0 -> 255 upscaled with bicubic overshoots below 0 and above 255: clipped, not wrapped.
  const auto step = grey({0, 0, 255, 255});
  const auto out = channel0(resizeRgb8(step.data(), 4, 1, 16, 1, ResampleFilter::bicubic));
  EXPECT_EQ(out.front(), 0);
  EXPECT_EQ(out.back(), 255);
  for (std::size_t i = 1; i < out.size(); ++i) EXPECT_GE(out[i], out[i - 1] - 20) << "no wrap-around at " << i;
}

// rescale then normalise, channels first: (v / 255 - mean) / std.
TEST(PreprocessImage, NormalisesChannelsFirstAndPads) {
  std::vector<std::uint8_t> rgb = {255, 0, 51, 0, 255, 102};  // 2 x 1 pixels
  ImagePreprocessing p;
  p.rescale_factor = 1.0 / 255;
  p.mean = {0.5, 0.5, 0.5};
  p.std = {0.5, 0.25, 0.1};
  p.pad_width = 3;
  p.pad_height = 2;
  const PixelValues v = preprocessImage(rgb.data(), 2, 1, p);
  ASSERT_EQ(v.width, 3);
  ASSERT_EQ(v.height, 2);
  EXPECT_EQ(v.content_width, 2);
  ASSERT_EQ(v.chw.size(), 18u);
  // Channel 0 row 0: 255 -> 1.0, 0 -> -1.0, pad 0. Channel 1: 0 -> -2, 255 -> 2. Channel 2:
  // 51 -> (0.2 - 0.5) / 0.1 = -3, 102 -> (0.4 - 0.5) / 0.1 = -1.
  EXPECT_FLOAT_EQ(v.chw[0], 1.0f);
  EXPECT_FLOAT_EQ(v.chw[1], -1.0f);
  EXPECT_FLOAT_EQ(v.chw[2], 0.0f);
  EXPECT_FLOAT_EQ(v.chw[3], 0.0f) << "padding row";
  EXPECT_FLOAT_EQ(v.chw[6], -2.0f);
  EXPECT_FLOAT_EQ(v.chw[7], 2.0f);
  EXPECT_NEAR(v.chw[12], -3.0f, 1e-5);
  EXPECT_NEAR(v.chw[13], -1.0f, 1e-5);
}

TEST(PreprocessImage, LongestEdgeKeepsAspectAndCropIsCentred) {
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(100) * 50 * 3, 10);
  ImagePreprocessing sam;
  sam.longest_edge = 32;
  sam.filter = ResampleFilter::bilinear;
  const PixelValues a = preprocessImage(rgb.data(), 100, 50, sam);
  EXPECT_EQ(a.content_width, 32);
  EXPECT_EQ(a.content_height, 16);
  EXPECT_DOUBLE_EQ(a.scale_x, 0.32);
  // Centre crop 4 of a 7-pixel row starts at (7 - 4) / 2 = 1.
  std::vector<std::uint8_t> row;
  for (int x = 0; x < 7; ++x) row.insert(row.end(), {static_cast<std::uint8_t>(x), 0, 0});
  ImagePreprocessing crop;
  crop.resize_width = 7;
  crop.resize_height = 1;
  crop.crop_width = 4;
  crop.crop_height = 1;
  const PixelValues c = preprocessImage(row.data(), 7, 1, crop);
  ASSERT_EQ(c.width, 4);
  EXPECT_EQ(std::vector<float>(c.chw.begin(), c.chw.begin() + 4), (std::vector<float>{1, 2, 3, 4}));
}

}  // namespace
}  // namespace okrobot::perception
