#include "engine/query/color.h"

#include <algorithm>
#include <cmath>

namespace okrobot::query {

namespace {

constexpr double kPi = 3.14159265358979323846;

double linear(std::uint8_t c) {
  const double v = c / 255.0;
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

double labF(double t) { return t > 216.0 / 24389.0 ? std::cbrt(t) : (24389.0 / 27.0 * t + 16.0) / 116.0; }

/// A word's prototype: a typical sRGB paint colour, and whether hue (chromatic) or lightness
/// (achromatic) identifies it.
struct Prototype {
  const char* word;
  std::uint8_t r, g, b;
  bool chromatic;
};

constexpr Prototype kPrototypes[] = {
    {"red", 210, 30, 30, true},      {"orange", 240, 130, 20, true}, {"yellow", 235, 210, 40, true},
    {"green", 40, 160, 60, true},    {"blue", 30, 80, 200, true},    {"purple", 130, 50, 160, true},
    {"pink", 240, 130, 170, true},   {"brown", 130, 80, 40, true},   {"white", 245, 245, 245, false},
    {"black", 20, 20, 20, false},    {"grey", 128, 128, 128, false}, {"gray", 128, 128, 128, false},
    {"silver", 190, 190, 195, false},
};

}  // namespace

std::array<double, 3> srgbToLab(std::uint8_t r8, std::uint8_t g8, std::uint8_t b8) {
  const double r = linear(r8), g = linear(g8), b = linear(b8);
  const double x = (0.4124564 * r + 0.3575761 * g + 0.1804375 * b) / 0.95047;
  const double y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double z = (0.0193339 * r + 0.1191920 * g + 0.9503041 * b) / 1.08883;
  const double fx = labF(x), fy = labF(y), fz = labF(z);
  return {116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)};
}

const std::vector<std::string>& colorWords() {
  static const std::vector<std::string> words = [] {
    std::vector<std::string> w;
    for (const auto& p : kPrototypes) w.emplace_back(p.word);
    return w;
  }();
  return words;
}

std::optional<double> colorMatch(std::string_view word, const std::array<double, 3>& lab) {
  for (const auto& p : kPrototypes) {
    if (word != p.word) continue;
    const auto ref = srgbToLab(p.r, p.g, p.b);
    const double chroma = std::hypot(lab[1], lab[2]);
    if (p.chromatic) {
      const double ref_hue = std::atan2(ref[2], ref[1]);
      const double hue = std::atan2(lab[2], lab[1]);
      const double dh = std::remainder(hue - ref_hue, 2 * kPi);
      // Hue within ~35 degrees scores high; greys (little chroma) score low whatever their hue.
      double score = std::exp(-(dh * dh) / (2 * 0.35 * 0.35)) * std::min(1.0, chroma / 18.0);
      // Brown and orange share a hue: lightness tells them apart; so do pink and red (lightness).
      const double dl = (lab[0] - ref[0]) / 40.0;
      if (word == "brown" || word == "orange" || word == "pink") score *= std::exp(-dl * dl);
      return score;
    }
    const double grey = std::max(0.0, 1.0 - chroma / 22.0);
    const double dl = (lab[0] - ref[0]) / 25.0;
    return grey * std::exp(-dl * dl);
  }
  return std::nullopt;
}

std::optional<std::array<std::uint8_t, 3>> maskMeanRgb(const RgbdImage& image, const std::vector<std::uint8_t>& mask) {
  const int w = image.depthWidth(), h = image.depthHeight();
  if (image.rgb.empty() || w <= 0 || h <= 0 || image.rgb_width <= 0 || image.rgb_height <= 0) return std::nullopt;
  std::array<double, 3> sum{0, 0, 0};
  std::size_t n = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      if (k >= mask.size() || !mask[k]) continue;
      // The RGB pixel under the depth pixel's centre.
      const int x = std::min(image.rgb_width - 1, static_cast<int>((u + 0.5) * image.rgb_width / w));
      const int y = std::min(image.rgb_height - 1, static_cast<int>((v + 0.5) * image.rgb_height / h));
      const std::size_t p = (static_cast<std::size_t>(y) * image.rgb_width + x) * 3;
      for (int c = 0; c < 3; ++c) sum[c] += image.rgb[p + c];
      ++n;
    }
  if (n == 0) return std::nullopt;
  std::array<std::uint8_t, 3> mean{};
  for (int c = 0; c < 3; ++c) mean[c] = static_cast<std::uint8_t>(std::lround(sum[c] / static_cast<double>(n)));
  return mean;
}

}  // namespace okrobot::query
