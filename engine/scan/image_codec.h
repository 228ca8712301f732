#pragma once
/// The few image codecs okrobot needs, behind one small header so that no caller links a
/// general-purpose image library (OpenCV's imgcodecs pulls in GDAL and ~100 shared libraries,
/// which made every `okrobot` command start slowly): PNG writing through libpng and OpenEXR
/// reading through the OpenEXR library, and the Turbo colour map for depth previews. JPEG stays
/// with libjpeg-turbo where it is used.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace okrobot::scan {

/// Pixel layout of the rows handed to encodePng.
enum class PngPixels {
  gray,  ///< 1 byte per pixel
  rgb,   ///< 3 bytes per pixel, R first
};

/// Encodes an 8-bit image as a PNG file in memory. `pixels` holds `height` rows of
/// `width * channels` bytes, top row first, rows `stride` bytes apart (0: tightly packed).
/// Throws Error(Code::invalid_argument) for an empty or too-small buffer, Error(Code::internal)
/// if libpng fails. Thread-safe.
std::vector<std::uint8_t> encodePng(std::span<const std::uint8_t> pixels, int width, int height,
                                    PngPixels layout, std::size_t stride = 0);

/// The Turbo colour map (Google's improved rainbow map) at `level` / 255, as R, G, B. Computed
/// from Google's published degree-5 polynomial fit of the map (within a few levels of the
/// original table in the middle, up to ~30 at the dark ends), so no image library is needed.
/// Thread-safe.
std::array<std::uint8_t, 3> turboRgb(std::uint8_t level);

/// One channel of an OpenEXR image as 32-bit floats, row-major, top row first.
struct ExrChannel {
  int width = 0;              ///< pixels
  int height = 0;             ///< pixels
  std::vector<float> values;  ///< width * height values (HALF and UINT channels converted)
};

/// Decodes the channel named `channel` of an in-memory single-part scan-line or tiled OpenEXR
/// file. `entry` names the file in error messages. Throws Error(Code::corrupt_input) if the file
/// is damaged, has no such channel, or is larger than `max_pixels`. Thread-safe.
ExrChannel decodeExrChannel(std::span<const std::uint8_t> bytes, const std::string& channel,
                            const std::string& entry, std::size_t max_pixels);

}  // namespace okrobot::scan
