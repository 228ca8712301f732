#pragma once
/// Which depth pixels of a frame a map build uses (range and confidence, or a depth-edge filter
/// for scans without confidence). Shared by the frame pass, the floor samples and pose refinement.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/mapping/map_builder.h"
#include "engine/scan/frame.h"

namespace okrobot::mapping {

/// ok[k] per depth pixel: 0 = dropped, 1 = obstacle grid only (passes grid_confidence, not
/// confidence), 2 = map and grid.
void depthMask(const scan::Frame& f, const MapOptions& o, std::vector<std::uint8_t>& ok);

/// A depth point with its surface normal (unit, facing the camera), in the camera frame.
struct SurfacePoint {
  Eigen::Vector3d p;
  Eigen::Vector3d n;
};

/// Points on a lattice of depth pixels (every `step` pixels), each with the normal from its
/// neighbours `r` pixels away on either side. A point is skipped unless it and its four
/// neighbours have ok == 2, when its normal meets the ray at a grazing angle (|cos| below
/// `min_cos`: depth discontinuities), or, when `max_step` > 0, when a neighbour pair lies farther
/// apart than max_step times the depth (a depth step, not one surface).
std::vector<SurfacePoint> surfacePoints(const scan::Frame& f, const std::vector<std::uint8_t>& ok, int step, int r,
                                        double min_cos, double max_step);

}  // namespace okrobot::mapping
