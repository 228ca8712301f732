#pragma once
/// Which depth pixels of a frame a map build uses (range and confidence, or a depth-edge filter
/// for scans without confidence). Shared by the frame pass, the floor samples and pose refinement.

#include <cstdint>
#include <vector>

#include "engine/mapping/map_builder.h"
#include "engine/scan/frame.h"

namespace okrobot::mapping {

/// ok[k] per depth pixel: 0 = dropped, 1 = obstacle grid only (passes grid_confidence, not
/// confidence), 2 = map and grid.
void depthMask(const scan::Frame& f, const MapOptions& o, std::vector<std::uint8_t>& ok);

}  // namespace okrobot::mapping
