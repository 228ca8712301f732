// Write-then-read round trips of .r3d files: LiDAR / FaceID, new / old metadata, stored / lzvn blocks.
#include <cmath>
#include <tuple>

#include "scan_test_helpers.h"

namespace okrobot::scan {
namespace {

using namespace okrobot::scan::testing;

double meanAbsDiff(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += std::abs(int(a[i]) - int(b[i]));
  return a.empty() ? 0.0 : sum / static_cast<double>(a.size());
}

// (encoding, faceid, old_style_metadata)
class RoundTrip : public ::testing::TestWithParam<std::tuple<LzfseEncoding, bool, bool>> {};

TEST_P(RoundTrip, FramesComeBackAsWritten) {
  const auto [encoding, faceid, old_style] = GetParam();
  if (!encodingAvailable(encoding))
    GTEST_SKIP() << "lzfseEncode does not implement " << encodingName(encoding) << " yet";
  TempDir dir;
  SynthScanSpec spec;
  spec.frames = 4;
  spec.options.encoding = encoding;
  spec.options.faceid = faceid;
  spec.options.old_style_metadata = old_style;
  spec.options.fps = 30;
  if (faceid) {  // FaceID depth is 640x480-class, landscape like its RGB here
    spec.rgb_w = 128, spec.rgb_h = 96, spec.depth_w = 64, spec.depth_h = 48;
  }
  const auto path = dir / "scan.r3d";
  const std::vector<Frame> written = writeSynthScan(path, spec);
  ASSERT_TRUE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(dir / "scan.r3d.tmp"));
  EXPECT_FALSE(std::filesystem::exists(dir / "scan.r3d.tmp.spool"));

  const auto scan = openScan(path);
  const ScanInfo& info = scan->info();
  EXPECT_EQ(info.format, ScanFormat::r3d);
  EXPECT_EQ(info.frame_count, spec.frames);
  EXPECT_EQ(info.fps, 30.0);
  EXPECT_EQ(info.rgb_width, spec.rgb_w);
  EXPECT_EQ(info.rgb_height, spec.rgb_h);
  EXPECT_EQ(info.depth_width, spec.depth_w);
  EXPECT_EQ(info.depth_height, spec.depth_h);
  EXPECT_EQ(info.camera_type, faceid ? CameraType::faceid : CameraType::lidar);
  EXPECT_EQ(info.has_confidence, !faceid);
  EXPECT_EQ(info.depth_size_inferred, old_style);
  EXPECT_EQ(info.per_frame_intrinsics, !old_style);
  // last timestamp + one frame period; old metadata has no timestamps (frame / fps is used)
  EXPECT_NEAR(info.duration_s, old_style ? 4.0 / 30.0 : 3.0 / 60.0 + 1.0 / 30.0, 1e-9);
  EXPECT_FALSE(scan->iconJpeg().empty());
  EXPECT_TRUE(scan->extraEntries().empty());

  for (std::size_t i = 0; i < spec.frames; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const Frame f = scan->frame(i);
    const Frame& w = written[i];
    EXPECT_EQ(f.index, i);
    ASSERT_EQ(f.rgb.size(), w.rgb.size());
    EXPECT_LT(meanAbsDiff(f.rgb, w.rgb), 3.0);  // JPEG is lossy
    EXPECT_EQ(f.depth, w.depth);                // LZFSE is not
    EXPECT_EQ(f.confidence, w.confidence);
    EXPECT_TRUE(f.K.isApprox(w.K, 1e-9)) << f.K << "\nvs\n" << w.K;
    EXPECT_TRUE(f.T_world_camera.isApprox(w.T_world_camera, 1e-6));
    EXPECT_NEAR(f.timestamp, old_style ? i / 30.0 : w.timestamp, 1e-9);
    EXPECT_FALSE(scan->rgbJpeg(i).empty());
  }
  EXPECT_THROW(scan->frame(spec.frames), Error);

  const Frame partial = scan->frame(1, FrameParts{.rgb = false, .depth = true, .confidence = false});
  EXPECT_TRUE(partial.rgb.empty());
  EXPECT_TRUE(partial.confidence.empty());
  EXPECT_EQ(partial.depth, written[1].depth);
}

INSTANTIATE_TEST_SUITE_P(
    Scan, RoundTrip,
    ::testing::Combine(::testing::Values(LzfseEncoding::stored, LzfseEncoding::lzvn, LzfseEncoding::lzfse),
                       ::testing::Bool(), ::testing::Bool()),
    [](const auto& info) {
      return std::string(encodingName(std::get<0>(info.param))) +
             (std::get<1>(info.param) ? "_faceid" : "_lidar") +
             (std::get<2>(info.param) ? "_old" : "_new");
    });

// FrameParts::rgb_scale: libjpeg's DCT-scaled decode, checked against the full-size decode of the
// same JPEG averaged over each block of scale x scale pixels.
TEST(R3dReader, RgbDecodesAtAReducedScale) {
  TempDir dir;
  SynthScanSpec spec;
  spec.frames = 2;
  const auto path = dir / "scan.r3d";
  writeSynthScan(path, spec);
  const auto scan = openScan(path);
  const Frame full = scan->frame(1);
  for (const int scale : {2, 4, 8}) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    FrameParts parts;
    parts.rgb_scale = scale;
    const Frame f = scan->frame(1, parts);
    ASSERT_EQ(f.rgb_width, (spec.rgb_w + scale - 1) / scale);  // rounded up, as libjpeg does
    ASSERT_EQ(f.rgb_height, (spec.rgb_h + scale - 1) / scale);
    ASSERT_EQ(f.rgb.size(), static_cast<std::size_t>(f.rgb_width) * f.rgb_height * 3);
    EXPECT_EQ(f.depth, full.depth);
    EXPECT_TRUE(f.K.isApprox(full.K)) << "K stays at depth resolution";
    std::vector<std::uint8_t> averaged(f.rgb.size());
    for (int y = 0; y < f.rgb_height; ++y)
      for (int x = 0; x < f.rgb_width; ++x)
        for (int c = 0; c < 3; ++c) {
          int sum = 0, n = 0;
          for (int yy = y * scale; yy < std::min(full.rgb_height, (y + 1) * scale); ++yy)
            for (int xx = x * scale; xx < std::min(full.rgb_width, (x + 1) * scale); ++xx, ++n)
              sum += full.rgb[(static_cast<std::size_t>(yy) * full.rgb_width + xx) * 3 + c];
          averaged[(static_cast<std::size_t>(y) * f.rgb_width + x) * 3 + c] = static_cast<std::uint8_t>((sum + n / 2) / n);
        }
    EXPECT_LT(meanAbsDiff(f.rgb, averaged), 4.0);
  }
  FrameParts bad;
  bad.rgb_scale = 3;
  try {
    scan->frame(0, bad);
    FAIL() << "rgb_scale 3 accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_argument);
    EXPECT_EQ(e.field(), "rgb_scale");
  }
}

// Old exports have no dw/dh: the 256x192 LiDAR buffer must be read in the RGB image's orientation.
TEST(R3dOldMetadata, InfersDepthSizeInBothOrientations) {
  TempDir dir;
  for (const bool portrait : {true, false}) {
    SCOPED_TRACE(portrait ? "portrait" : "landscape");
    SynthScanSpec spec;
    spec.frames = 2;
    spec.options.encoding = LzfseEncoding::stored;
    spec.options.old_style_metadata = true;
    spec.rgb_w = portrait ? 720 : 960;
    spec.rgb_h = portrait ? 960 : 720;
    spec.depth_w = portrait ? 192 : 256;
    spec.depth_h = portrait ? 256 : 192;
    const auto path = dir / (portrait ? "p.r3d" : "l.r3d");
    const auto written = writeSynthScan(path, spec);
    const auto scan = openScan(path);
    EXPECT_TRUE(scan->info().depth_size_inferred);
    EXPECT_EQ(scan->info().depth_width, spec.depth_w);
    EXPECT_EQ(scan->info().depth_height, spec.depth_h);
    EXPECT_EQ(scan->frame(1).depth, written[1].depth);
    // K comes from the metadata's `K` (RGB resolution), scaled to depth resolution.
    EXPECT_TRUE(scan->info().K[1].isApprox(written[0].K, 1e-9));
  }
}

TEST(R3dWriter, ExtraEntriesAreListedAndReadable) {
  TempDir dir;
  const auto path = dir / "scan.r3d";
  {
    R3dWriter writer(path, {.encoding = LzfseEncoding::stored});
    writer.addFrame(makeFrame(0, 32, 32, 16, 16, true));
    writer.addEntry("okrobot/ground_truth.json", bytesOf(R"({"objects":[]})"));
    writer.addEntry("okrobot/tasks/list.txt", bytesOf("pick mug"));
    writer.addEntry("okrobot/empty", {});
    EXPECT_THROW(writer.addEntry("okrobot/empty", bytesOf("again")), Error);
    EXPECT_EQ(writer.frameCount(), 1u);
    writer.close();
  }
  const auto scan = openScan(path);
  EXPECT_EQ(scan->extraEntries(),
            (std::vector<std::string>{"okrobot/empty", "okrobot/ground_truth.json",
                                      "okrobot/tasks/list.txt"}));
  EXPECT_TRUE(scan->readExtraEntry("okrobot/empty").empty());
  EXPECT_EQ(textOf(scan->readExtraEntry("okrobot/tasks/list.txt")), "pick mug");
  try {
    scan->readExtraEntry("metadata");
    FAIL() << "metadata is not an extra entry";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::not_found);
  }
}

TEST(R3dWriter, RefusesBadInput) {
  TempDir dir;
  R3dWriter writer(dir / "scan.r3d", {.encoding = LzfseEncoding::stored});
  for (const std::string bad : {"/abs", "../up", "a/../b", "rgbd/9.jpg", "metadata", "icon", ""}) {
    SCOPED_TRACE(bad);
    EXPECT_THROW(writer.addEntry(bad, bytesOf("x")), Error);
  }
  Frame f = makeFrame(0, 32, 32, 16, 16, true);
  f.depth.pop_back();
  EXPECT_THROW(writer.addFrame(f), Error);
  writer.addFrame(makeFrame(0, 32, 32, 16, 16, true));
  EXPECT_THROW(writer.addFrame(makeFrame(1, 64, 32, 16, 16, true)), Error);  // size change
  EXPECT_THROW(writer.addFrame(makeFrame(1, 32, 32, 16, 16, false)), Error);  // conf dropped
  Frame nan = makeFrame(1, 32, 32, 16, 16, true);
  nan.K(0, 0) = std::nan("");
  EXPECT_THROW(writer.addFrame(nan), Error);
  EXPECT_THROW(R3dWriter(dir / "scan2.r3d", {.jpeg_quality = 0}), Error);
}

TEST(R3dWriter, NothingAppearsUntilClose) {
  TempDir dir;
  const auto path = dir / "scan.r3d";
  {
    R3dWriter writer(path, {.encoding = LzfseEncoding::stored});
    writer.addFrame(makeFrame(0, 32, 32, 16, 16, true));
    EXPECT_FALSE(std::filesystem::exists(path));
  }  // destroyed without close: nothing left behind
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(dir / "scan.r3d.tmp"));
  EXPECT_FALSE(std::filesystem::exists(dir / "scan.r3d.tmp.spool"));
  R3dWriter empty(path);
  EXPECT_THROW(empty.close(), Error);  // no frames
}

}  // namespace
}  // namespace okrobot::scan
