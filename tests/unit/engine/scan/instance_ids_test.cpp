// Ground-truth instance ids of synthetic scans come through the reader (FrameParts::instance_ids).
#include "scan_test_helpers.h"

namespace okrobot::scan {
namespace {

using namespace okrobot::scan::testing;

std::vector<std::uint8_t> encodeIds(const std::vector<std::uint16_t>& ids) {
  std::vector<std::uint8_t> bytes(ids.size() * 2);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    bytes[2 * k] = static_cast<std::uint8_t>(ids[k] & 0xff);
    bytes[2 * k + 1] = static_cast<std::uint8_t>(ids[k] >> 8);
  }
  return lzfseEncode(bytes);
}

TEST(InstanceIds, DecodedOnRequestAndCarriedIntoRgbdImage) {
  TempDir dir;
  const auto path = dir / "ids.r3d";
  const int w = 48, h = 64;
  std::vector<std::uint16_t> ids(static_cast<std::size_t>(w) * h);
  for (std::size_t k = 0; k < ids.size(); ++k) ids[k] = static_cast<std::uint16_t>(k * 37 % 1000 + 300);
  {
    R3dWriter writer(path);
    writer.addFrame(makeFrame(0, 96, 128, w, h, true));
    writer.addFrame(makeFrame(1, 96, 128, w, h, true));
    writer.addEntry(instanceIdsEntry(1), encodeIds(ids));
    writer.close();
  }
  EXPECT_EQ(instanceIdsEntry(1), "okrobot/instances/1.ids");
  const auto scan = openScan(path);
  EXPECT_TRUE(scan->frame(1).instance_ids.empty()) << "not requested";
  FrameParts parts;
  parts.instance_ids = true;
  EXPECT_TRUE(scan->frame(0, parts).instance_ids.empty()) << "frame 0 has no ids entry";
  const Frame f = scan->frame(1, parts);
  EXPECT_EQ(f.instance_ids, ids);
  const RgbdImage image = toRgbdImage(f);
  EXPECT_TRUE(image.consistent());
  EXPECT_EQ(image.instance_ids, ids);
  EXPECT_EQ(image.depth, f.depth);
  EXPECT_EQ(image.confidence, f.confidence);
  EXPECT_EQ(image.intrinsics.width, w);
  EXPECT_DOUBLE_EQ(image.intrinsics.cx, f.K(0, 2));
  EXPECT_DOUBLE_EQ(image.timestamp_s, f.timestamp);
  Frame moved = f;
  const RgbdImage from_rvalue = toRgbdImage(std::move(moved));
  EXPECT_EQ(from_rvalue.instance_ids, ids);
}

TEST(InstanceIds, WrongSizeIsCorruptInput) {
  TempDir dir;
  const auto path = dir / "bad_ids.r3d";
  {
    R3dWriter writer(path);
    writer.addFrame(makeFrame(0, 96, 128, 48, 64, true));
    writer.addEntry(instanceIdsEntry(0), encodeIds(std::vector<std::uint16_t>(100, 1)));
    writer.close();
  }
  const auto scan = openScan(path);
  FrameParts parts;
  parts.instance_ids = true;
  try {
    scan->frame(0, parts);
    FAIL() << "expected corrupt_input";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_EQ(e.field(), "okrobot/instances/0.ids");
  }
}

}  // namespace
}  // namespace okrobot::scan
