// The real Record3D files kept in ../shared/testdata/record3d.
#include <gmock/gmock.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "scan_test_helpers.h"

namespace okrobot::scan {
namespace {

using namespace okrobot::scan::testing;
using ::testing::HasSubstr;

void expectExrExport(const Scan& scan) {
  const ScanInfo& info = scan.info();
  EXPECT_EQ(info.format, ScanFormat::exr_jpg);
  EXPECT_EQ(info.frame_count, 3u);
  EXPECT_EQ(info.fps, 60.0);
  EXPECT_EQ(info.rgb_width, 1440);
  EXPECT_EQ(info.rgb_height, 1920);
  EXPECT_EQ(info.depth_width, 192);
  EXPECT_EQ(info.depth_height, 256);
  EXPECT_EQ(info.camera_type, CameraType::lidar);
  EXPECT_FALSE(info.has_confidence);
  EXPECT_TRUE(info.per_frame_intrinsics);
  EXPECT_NEAR(info.timestamps[2], 0.03334491600000433, 1e-12);
  // perFrameIntrinsicCoeffs[0] = fx 1453.77, cx 723.91, cy 959.97 at 1440x1920, scaled by 192/1440.
  EXPECT_NEAR(info.K[0](0, 0), 1453.7725830078125 * 192.0 / 1440.0, 1e-9);
  EXPECT_NEAR(info.K[0](1, 1), 1453.7725830078125 * 256.0 / 1920.0, 1e-9);
  EXPECT_NEAR(info.K[0](0, 2), 723.9093627929688 * 192.0 / 1440.0, 1e-9);
  EXPECT_NEAR(info.K[0](1, 2), 959.9718627929688 * 256.0 / 1920.0, 1e-9);
  EXPECT_NEAR(info.K[1](0, 0), 1453.79931640625 * 192.0 / 1440.0, 1e-9);
  EXPECT_TRUE(info.T_world_camera[0].translation().isApprox(
      Eigen::Vector3d(0.3703787922859192, -0.02933553047478199, 0.07640768587589264)));

  float lo = 1e9f, hi = -1e9f;
  for (std::size_t i = 0; i < 3; ++i) {
    const Frame f = scan.frame(i);
    ASSERT_EQ(f.rgb.size(), 1440u * 1920u * 3u);
    ASSERT_EQ(f.depth.size(), 192u * 256u);
    EXPECT_TRUE(f.confidence.empty());
    for (const float d : f.depth) {
      ASSERT_TRUE(std::isfinite(d));
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  EXPECT_NEAR(lo, 0.228, 0.01);
  EXPECT_NEAR(hi, 2.03, 0.03);  // frame 0 peaks at 2.021 m, frame 2 at 2.049 m
}

TEST(RealFiles, ExrExportZip) {
  const auto path = record3dDir() / "real_exr_export_3frames.zip";
  OKROBOT_REQUIRE_SHARED(path);
  const auto scan = openScan(path);
  expectExrExport(*scan);
  EXPECT_FALSE(scan->iconJpeg().empty());
}

TEST(RealFiles, ExrExportFolder) {
  const auto zip_path = record3dDir() / "real_exr_export_3frames.zip";
  OKROBOT_REQUIRE_SHARED(zip_path);
  TempDir dir;
  const auto root = dir / "export";
  for (const auto& [name, bytes] : readZip(zip_path).bytes) {
    const auto file = root / name;
    std::filesystem::create_directories(file.parent_path());
    std::ofstream(file, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  expectExrExport(*openScan(root));

  // The same folder zipped with its top folder ("export/metadata.json") is found too.
  std::vector<std::pair<std::string, std::vector<std::uint8_t>>> nested;
  for (const auto& [name, bytes] : readZip(zip_path).bytes) nested.emplace_back("export/" + name, bytes);
  writeZip(dir / "nested.zip", nested, false);
  expectExrExport(*openScan(dir / "nested.zip"));

  // A frame file missing in the middle of the export.
  std::filesystem::remove(root / "depth" / "1.exr");
  try {
    openScan(root);
    FAIL() << "an export without depth/1.exr must be refused";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_THAT(e.what(), HasSubstr("frame 1 of 3: 'depth/1.exr' is missing"));
  }
}

TEST(RealFiles, MetadataOnly2022IsRefused) {
  const auto path = record3dDir() / "real_metadata_only_2022.r3d";
  OKROBOT_REQUIRE_SHARED(path);
  const auto e = scanError(path);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->code(), Code::corrupt_input);
  EXPECT_THAT(e->what(), HasSubstr("no frames"));
}

TEST(RealFiles, StoredBlocks3Frames) {
  const auto path = record3dDir() / "stored_blocks_3frames.r3d";
  const auto expected_path = record3dDir() / "stored_blocks_3frames.expected.json";
  OKROBOT_REQUIRE_SHARED(path);
  OKROBOT_REQUIRE_SHARED(expected_path);
  std::ifstream in(expected_path);
  const nlohmann::json expected = nlohmann::json::parse(in);
  const auto scan = openScan(path);
  EXPECT_EQ(scan->info().format, ScanFormat::r3d);
  EXPECT_EQ(scan->info().frame_count, 3u);
  EXPECT_FALSE(scan->info().has_confidence);

  const auto exr_path = record3dDir() / "real_exr_export_3frames.zip";
  const auto exr = std::filesystem::exists(exr_path) ? openScan(exr_path) : nullptr;
  for (std::size_t i = 0; i < 3; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const nlohmann::json& e = expected.at(std::to_string(i));
    const Frame f = scan->frame(i);
    const int W = e.at("W"), H = e.at("H");
    ASSERT_EQ(f.depth_width, W);
    ASSERT_EQ(f.depth_height, H);
    EXPECT_EQ(f.depth[0], e.at("first").get<float>());
    EXPECT_EQ(f.depth[static_cast<std::size_t>(H / 2) * W + W / 2], e.at("center").get<float>());
    if (exr) {
      EXPECT_EQ(f.depth, exr->frame(i, {.rgb = false}).depth) << "same data as the EXR export";
    }
  }
}

}  // namespace
}  // namespace okrobot::scan
