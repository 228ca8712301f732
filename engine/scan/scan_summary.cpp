#include "engine/scan/scan_summary.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/core/thread_pool.h"

namespace okrobot::scan {

namespace {

constexpr std::size_t kMedianSamplesPerFrame = 1 << 16;

struct FrameStats {
  std::uint64_t valid = 0;
  float min = 0.0f, max = 0.0f;
  std::vector<float> samples;
  std::array<std::uint64_t, 3> conf{};
};

FrameStats frameStats(const Frame& f) {
  FrameStats s;
  s.min = std::numeric_limits<float>::infinity();
  s.max = -std::numeric_limits<float>::infinity();
  const std::size_t stride = std::max<std::size_t>(1, f.depth.size() / kMedianSamplesPerFrame);
  for (std::size_t i = 0; i < f.depth.size(); ++i) {
    const float d = f.depth[i];
    if (!std::isfinite(d) || d <= 0.0f) continue;
    ++s.valid;
    s.min = std::min(s.min, d);
    s.max = std::max(s.max, d);
    if ((s.valid - 1) % stride == 0) s.samples.push_back(d);
  }
  for (const std::uint8_t c : f.confidence)
    if (c < 3) ++s.conf[c];
  return s;
}

}  // namespace

ScanSummary summarizeScan(const Scan& scan, const ScanSummaryOptions& options) {
  const ScanInfo& info = scan.info();
  ScanSummary out;
  out.frames = info.frame_count;
  out.fps = info.fps;
  out.duration_s = info.duration_s;
  out.rgb_width = info.rgb_width;
  out.rgb_height = info.rgb_height;
  out.depth_width = info.depth_width;
  out.depth_height = info.depth_height;
  out.camera_type = info.camera_type;
  out.has_confidence = info.has_confidence;
  for (std::size_t i = 1; i < info.T_world_camera.size(); ++i)
    out.trajectory_m +=
        (info.T_world_camera[i].translation() - info.T_world_camera[i - 1].translation()).norm();

  const std::size_t n = info.frame_count;
  const std::size_t k = std::min(n, std::max<std::size_t>(1, options.max_sampled_frames));
  std::vector<std::size_t> picks(k);
  for (std::size_t i = 0; i < k; ++i) picks[i] = k == 1 ? 0 : i * (n - 1) / (k - 1);
  picks.erase(std::unique(picks.begin(), picks.end()), picks.end());

  std::vector<FrameStats> stats(picks.size());
  const FrameParts parts{.rgb = false, .depth = true, .confidence = true};
  const auto one = [&](std::size_t i) { stats[i] = frameStats(scan.frame(picks[i], parts)); };
  if (options.pool) {
    options.pool->parallelFor(picks.size(), one);
  } else {
    for (std::size_t i = 0; i < picks.size(); ++i) one(i);
  }

  out.sampled_frames = picks.size();
  std::vector<float> samples;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (const FrameStats& s : stats) {
    out.valid_depth_pixels += s.valid;
    if (s.valid) {
      lo = std::min(lo, s.min);
      hi = std::max(hi, s.max);
    }
    samples.insert(samples.end(), s.samples.begin(), s.samples.end());
    for (int c = 0; c < 3; ++c) out.confidence_histogram[c] += s.conf[c];
  }
  if (out.valid_depth_pixels > 0) {
    out.depth_min_m = lo;
    out.depth_max_m = hi;
    const auto mid = samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2);
    std::nth_element(samples.begin(), mid, samples.end());
    out.depth_median_m = *mid;
  }
  return out;
}

}  // namespace okrobot::scan
