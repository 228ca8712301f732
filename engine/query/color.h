#pragma once
/// Colour words matched against measured voxel colours, in CIE L*a*b* (D65): "the red mug" is
/// scored by how red the candidate's voxels look in the scan's RGB, never by a label, so it works
/// with every perception backend.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/core/rgbd_image.h"

namespace okrobot::query {

/// CIE L*a*b* of an 8-bit sRGB colour (D65 white).
std::array<double, 3> srgbToLab(std::uint8_t r, std::uint8_t g, std::uint8_t b);

/// The colour words understood ("red", "grey", "gray", "silver", ...), lower case.
const std::vector<std::string>& colorWords();

/// How well `lab` fits colour word `word` (0..1). Hue decides for chromatic words (with enough
/// chroma); lightness and low chroma for white, grey, silver and black, so shading (a lit surface
/// is darker than its paint) moves the score little. nullopt for an unknown word.
std::optional<double> colorMatch(std::string_view word, const std::array<double, 3>& lab);

/// Mean 8-bit sRGB of an instance in one frame: the RGB pixels under the depth pixels set in
/// `mask` (one byte per depth pixel; RGB sampled where each depth pixel lies in the RGB image).
/// nullopt when the image has no RGB or the mask no pixel.
std::optional<std::array<std::uint8_t, 3>> maskMeanRgb(const RgbdImage& image, const std::vector<std::uint8_t>& mask);

}  // namespace okrobot::query
