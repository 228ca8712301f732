#pragma once
/// Map files under <data>/maps/<id>/: one versioned binary file `map.okm` (magic, version, then
/// sections each with a CRC-32) written atomically (temp file, fsync, rename). The format is
/// documented in the README ("Map files").

#include <filesystem>
#include <string>

#include "engine/mapping/map_builder.h"

namespace okrobot::mapping {

/// Current format version written; readers accept exactly the versions they know.
inline constexpr std::uint32_t kMapFileVersion = 1;
/// The file name inside a map's folder.
inline constexpr const char* kMapFileName = "map.okm";

/// Write `map` to `dir`/map.okm atomically (creating `dir`). Throws Error(Code::io_error).
void writeMapFile(const std::filesystem::path& dir, const MapResult& map);

/// Read `dir`/map.okm. Throws Error(Code::not_found) when absent, Error(Code::corrupt_input)
/// naming the section for a bad magic, an unknown version, a checksum or size mismatch.
MapResult readMapFile(const std::filesystem::path& dir);

/// The map's summary as a JSON object text (state-free): backend, voxels, memory, bounds, floor
/// fit, T_scan_map (4x4 row-major), grid size, timings, options, frames. What GET /maps/{id}
/// shows under "result".
std::string mapSummaryJson(const MapResult& map);

}  // namespace okrobot::mapping
