#pragma once
/// Internal: parse and validate Record3D metadata JSON (`metadata` of a .r3d, `metadata.json` of an
/// export). Only this file's .cpp sees nlohmann::json.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace okrobot::scan {

/// The metadata keys, checked for type and finiteness. Counts are not yet compared with frames.
struct Record3dMetadata {
  int w = 0, h = 0;                     ///< RGB size
  std::optional<int> dw, dh;            ///< depth size (newer files only)
  std::array<double, 9> K{};            ///< column-major, RGB resolution
  std::vector<std::array<double, 4>> per_frame_intrinsics;  ///< [fx,fy,cx,cy]; empty if absent
  bool has_per_frame_intrinsics = false;
  std::vector<std::array<double, 7>> poses;  ///< [qx,qy,qz,qw,tx,ty,tz]
  std::vector<double> timestamps;            ///< empty if absent
  bool has_timestamps = false;
  double fps = 0.0;
  int camera_type = 1;  ///< 1 LiDAR, 0 FaceID (1 when absent, as in 2022 files)
};

/// Parse `bytes` (the entry called `entry_name`). Throws Error(Code::corrupt_input) with `field` =
/// the offending key (or `entry_name` for bad JSON) and a message saying what was expected.
Record3dMetadata parseRecord3dMetadata(std::span<const std::uint8_t> bytes,
                                       const std::string& entry_name, int max_image_side);

}  // namespace okrobot::scan
