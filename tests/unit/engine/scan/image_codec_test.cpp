// engine/scan/image_codec.h: PNG files are well-formed (signature, IHDR, IEND) with the asked-for
// size and layout; bad sizes are refused; the Turbo colour map runs dark blue -> green -> dark red;
// a damaged EXR is corrupt_input.
#include "engine/scan/image_codec.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "engine/core/error.h"

namespace okrobot::scan {
namespace {

std::uint32_t be32(const std::vector<std::uint8_t>& b, std::size_t at) {
  return (std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) | (std::uint32_t{b[at + 2]} << 8) |
         b[at + 3];
}

TEST(ImageCodec, PngHasSignatureHeaderAndEnd) {
  std::vector<std::uint8_t> rgb(7 * 5 * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>(i * 37);
  const auto png = encodePng(rgb, 7, 5, PngPixels::rgb);
  ASSERT_GT(png.size(), 8u + 25u + 12u);
  EXPECT_EQ(std::memcmp(png.data(), "\x89PNG\r\n\x1a\n", 8), 0);
  EXPECT_EQ(std::string(png.begin() + 12, png.begin() + 16), "IHDR");
  EXPECT_EQ(be32(png, 16), 7u);  // width
  EXPECT_EQ(be32(png, 20), 5u);  // height
  EXPECT_EQ(png[24], 8);         // bit depth
  EXPECT_EQ(png[25], 2);         // colour type RGB
  EXPECT_EQ(std::string(png.end() - 8, png.end() - 4), "IEND");

  const std::vector<std::uint8_t> gray(3 * 2, 200);
  const auto g = encodePng(gray, 3, 2, PngPixels::gray);
  EXPECT_EQ(g[25], 0);  // colour type gray
}

TEST(ImageCodec, PngRefusesBadSizes) {
  const std::vector<std::uint8_t> small(10);
  EXPECT_THROW(encodePng(small, 0, 5, PngPixels::gray), Error);
  EXPECT_THROW(encodePng(small, 4, 4, PngPixels::gray), Error);
  EXPECT_THROW(encodePng(small, 2, 2, PngPixels::rgb), Error);
}

TEST(ImageCodec, TurboRunsBlueGreenRed) {
  const auto lo = turboRgb(20), mid = turboRgb(128), hi = turboRgb(255);
  EXPECT_GT(lo[2], 2 * lo[0]);  // near the dark end: blue
  EXPECT_GT(mid[1], 200);       // middle is bright green
  EXPECT_GT(hi[0], hi[2]);      // bright end is red
  EXPECT_LT(hi[1], 60);
}

TEST(ImageCodec, DamagedExrIsCorruptInput) {
  std::vector<std::uint8_t> bytes = {0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0, 'x', 0};
  try {
    decodeExrChannel(bytes, "Z", "depth/0.exr", 1 << 20);
    FAIL() << "a truncated EXR must be refused";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_NE(std::string(e.what()).find("depth/0.exr"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace okrobot::scan
