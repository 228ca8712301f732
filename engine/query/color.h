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

namespace okrobot::query {

/// CIE L*a*b* of an 8-bit sRGB colour (D65 white).
std::array<double, 3> srgbToLab(std::uint8_t r, std::uint8_t g, std::uint8_t b);

/// The colour words understood ("red", "grey", "gray", "silver", ...), lower case.
const std::vector<std::string>& colorWords();

/// How well `lab` fits colour word `word` (0..1). Hue decides for chromatic words (with enough
/// chroma); lightness and low chroma for white, grey, silver and black, so shading (a lit surface
/// is darker than its paint) moves the score little. nullopt for an unknown word.
std::optional<double> colorMatch(std::string_view word, const std::array<double, 3>& lab);

}  // namespace okrobot::query
