#pragma once
/// Numbers that describe a scan at a glance (`okrobot scan inspect`, and the server when it
/// indexes an upload).

#include <array>
#include <cstddef>
#include <cstdint>

#include "engine/scan/scan.h"

namespace okrobot {
class ThreadPool;
}

namespace okrobot::scan {

/// How much work summarizeScan may do.
struct ScanSummaryOptions {
  /// Frames decoded for depth and confidence statistics, spread evenly over the scan (all frames
  /// when the scan has fewer).
  std::size_t max_sampled_frames = 32;
  /// Decode the sampled frames on this pool (nullptr: on the calling thread). Not owned.
  ThreadPool* pool = nullptr;
};

/// Result of summarizeScan. Plain data.
struct ScanSummary {
  std::size_t frames = 0;
  double fps = 0.0;
  double duration_s = 0.0;
  int rgb_width = 0, rgb_height = 0;
  int depth_width = 0, depth_height = 0;
  CameraType camera_type = CameraType::lidar;
  bool has_confidence = false;

  std::size_t sampled_frames = 0;        ///< frames decoded for the statistics below
  std::uint64_t valid_depth_pixels = 0;  ///< finite, > 0 depth readings in the sampled frames
  /// Depth statistics over valid readings of the sampled frames, metres (0 when there are none).
  /// The median is taken over an even subsample of at most ~64k readings per frame.
  double depth_min_m = 0.0, depth_median_m = 0.0, depth_max_m = 0.0;
  /// Confidence counts over the sampled frames: [low, medium, high] (all 0 without confidence).
  std::array<std::uint64_t, 3> confidence_histogram{};
  /// Length of the camera path: sum of distances between consecutive frame positions, metres.
  double trajectory_m = 0.0;
};

/// Summarize `scan`: metadata from info(), statistics from sampled frames (depth and confidence
/// only; RGB is not decoded). Throws what Scan::frame throws for a damaged sampled frame.
/// Thread-safe (Scan is).
ScanSummary summarizeScan(const Scan& scan, const ScanSummaryOptions& options = {});

}  // namespace okrobot::scan
