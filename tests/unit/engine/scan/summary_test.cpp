// summarizeScan and parallel frame decoding.
#include <thread>

#include "engine/core/thread_pool.h"
#include "engine/scan/scan_summary.h"
#include "scan_test_helpers.h"

namespace okrobot::scan {
namespace {

using namespace okrobot::scan::testing;

TEST(ScanSummary, SyntheticLidarScan) {
  TempDir dir;
  SynthScanSpec spec;
  spec.frames = 5;
  spec.options.encoding = LzfseEncoding::stored;
  const auto written = writeSynthScan(dir / "s.r3d", spec);
  const auto scan = openScan(dir / "s.r3d");
  ThreadPool pool(2);
  const ScanSummary s = summarizeScan(*scan, {.max_sampled_frames = 3, .pool = &pool});
  EXPECT_EQ(s.frames, 5u);
  EXPECT_EQ(s.fps, 60.0);
  EXPECT_EQ(s.rgb_width, 96);
  EXPECT_EQ(s.depth_height, 64);
  EXPECT_EQ(s.camera_type, CameraType::lidar);
  EXPECT_TRUE(s.has_confidence);
  EXPECT_EQ(s.sampled_frames, 3u);  // frames 0, 2, 4
  EXPECT_EQ(s.valid_depth_pixels, 3u * 48u * 64u);
  EXPECT_FLOAT_EQ(s.depth_min_m, 0.5f);
  EXPECT_FLOAT_EQ(s.depth_max_m, written[4].depth.back());
  EXPECT_GT(s.depth_median_m, s.depth_min_m);
  EXPECT_LT(s.depth_median_m, s.depth_max_m);
  EXPECT_EQ(s.confidence_histogram[0] + s.confidence_histogram[1] + s.confidence_histogram[2],
            3u * 48u * 64u);
  const double step = std::sqrt(0.1 * 0.1 + 0.02 * 0.02 + 0.03 * 0.03);
  EXPECT_NEAR(s.trajectory_m, 4 * step, 1e-6);

  const ScanSummary sequential = summarizeScan(*scan, {.max_sampled_frames = 3});
  EXPECT_EQ(sequential.depth_median_m, s.depth_median_m);
  EXPECT_EQ(sequential.confidence_histogram, s.confidence_histogram);
}

TEST(ScanSummary, FaceIdHasNoConfidence) {
  TempDir dir;
  SynthScanSpec spec;
  spec.options.encoding = LzfseEncoding::stored;
  spec.options.faceid = true;
  writeSynthScan(dir / "f.r3d", spec);
  const ScanSummary s = summarizeScan(*openScan(dir / "f.r3d"));
  EXPECT_EQ(s.camera_type, CameraType::faceid);
  EXPECT_FALSE(s.has_confidence);
  EXPECT_EQ(s.confidence_histogram[2], 0u);
  EXPECT_EQ(s.sampled_frames, 3u);
}

TEST(ParallelDecode, MatchesSequentialAndIsThreadSafe) {
  TempDir dir;
  SynthScanSpec spec;
  spec.frames = 12;
  spec.options.encoding = LzfseEncoding::stored;
  writeSynthScan(dir / "p.r3d", spec);
  const auto scan = openScan(dir / "p.r3d");
  ThreadPool pool(3);
  const std::vector<Frame> frames = decodeFrames(*scan, 2, 9, pool);
  ASSERT_EQ(frames.size(), 9u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame one = scan->frame(2 + i);
    EXPECT_EQ(frames[i].index, 2 + i);
    EXPECT_EQ(frames[i].depth, one.depth);
    EXPECT_EQ(frames[i].rgb, one.rgb);
    EXPECT_EQ(frames[i].confidence, one.confidence);
  }
  // Raw threads hammering one Scan.
  std::vector<std::thread> threads;
  std::atomic<int> mismatches{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int k = 0; k < 20; ++k) {
        const std::size_t n = static_cast<std::size_t>((t * 7 + k) % 12);
        if (scan->frame(n).depth != frames[0].depth && n == 2) ++mismatches;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(mismatches.load(), 0);
  EXPECT_THROW(decodeFrames(*scan, 10, 3, pool), Error);
}

}  // namespace
}  // namespace okrobot::scan
