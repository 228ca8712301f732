#include "engine/mapping/occupancy_image.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "engine/core/error.h"
#include "engine/scan/image_codec.h"

namespace okrobot::mapping {

namespace {

using Rgb = std::array<std::uint8_t, 3>;

// 3x5 glyphs, one row per byte, bit 2 = left column.
struct Glyph {
  char c;
  std::uint8_t rows[5];
};
constexpr Glyph kFont[] = {
    {'0', {7, 5, 5, 5, 7}}, {'1', {2, 6, 2, 2, 7}}, {'2', {7, 1, 7, 4, 7}}, {'3', {7, 1, 7, 1, 7}},
    {'4', {5, 5, 7, 1, 1}}, {'5', {7, 4, 7, 1, 7}}, {'6', {7, 4, 7, 5, 7}}, {'7', {7, 1, 1, 2, 2}},
    {'8', {7, 5, 7, 5, 7}}, {'9', {7, 5, 7, 1, 7}}, {'.', {0, 0, 0, 0, 2}}, {'m', {0, 6, 7, 5, 5}},
    {'c', {0, 7, 4, 4, 7}}, {'N', {5, 7, 7, 5, 5}},
};

const Glyph* glyphOf(char c) {
  for (const auto& g : kFont)
    if (g.c == c) return &g;
  return nullptr;
}

/// A set of pixels painted as one shape: first a one-pixel halo around all of them, then the ink,
/// so a shape that overlaps itself never hides its own ink under its halo.
class Stamp {
 public:
  void add(int x, int y) { pixels_.emplace_back(x, y); }
  void rect(int x0, int y0, int w, int h) {
    for (int y = y0; y < y0 + h; ++y)
      for (int x = x0; x < x0 + w; ++x) add(x, y);
  }
  void paint(RgbImage& image, const Rgb& ink, const Rgb& halo) const {
    for (const auto& [x, y] : pixels_)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) image.set(x + dx, y + dy, halo);
    paintInk(image, ink);
  }
  void paintInk(RgbImage& image, const Rgb& ink) const {
    for (const auto& [x, y] : pixels_) image.set(x, y, ink);
  }

 private:
  std::vector<std::pair<int, int>> pixels_;
};

void textStamp(Stamp& stamp, int x, int y, const std::string& text, int scale) {
  for (std::size_t k = 0; k < text.size(); ++k) {
    const Glyph* g = glyphOf(text[k]);
    if (!g) continue;
    const int gx = x + static_cast<int>(k) * 4 * scale;
    for (int row = 0; row < 5; ++row)
      for (int col = 0; col < 3; ++col)
        if (g->rows[row] & (4 >> col)) stamp.rect(gx + col * scale, y + row * scale, scale, scale);
  }
}

int textWidth(const std::string& text, int scale) {
  return text.empty() ? 0 : (static_cast<int>(text.size()) * 4 - 1) * scale;
}

/// The scale bar's length: the largest of 1-2-5 steps (10 cm .. 1 km) not longer than `target_m`.
double niceLength(double target_m) {
  double best = 0.1;
  for (double decade = 0.1; decade <= 1000; decade *= 10)
    for (double step : {1.0, 2.0, 5.0})
      if (step * decade <= target_m * (1 + 1e-9)) best = step * decade;
  return best;
}

std::string lengthLabel(double metres) {
  if (metres < 1) return std::to_string(static_cast<int>(std::lround(metres * 100))) + " cm";
  return std::to_string(static_cast<int>(std::lround(metres))) + " m";
}

void drawGridLines(RgbImage& image, const ObstacleGrid& grid, const ImageFrame& frame, double spacing,
                   const Rgb& colour) {
  if (spacing <= 0 || spacing * frame.pixels_per_metre < 3) return;  // lines closer than 3 px would hide the map
  const double x_end = grid.origin.x() + grid.width * grid.resolution;
  const double y_end = grid.origin.y() + grid.height * grid.resolution;
  for (double k = std::ceil(grid.origin.x() / spacing); k * spacing <= x_end + 1e-9; k += 1) {
    const int column = std::clamp(static_cast<int>(std::lround(frame.toPixel({k * spacing, 0}).x())), 0, image.width - 1);
    for (int y = 0; y < image.height; ++y) image.blend(column, y, colour, 0.6);
  }
  for (double k = std::ceil(grid.origin.y() / spacing); k * spacing <= y_end + 1e-9; k += 1) {
    const int row = std::clamp(static_cast<int>(std::lround(frame.toPixel({0, k * spacing}).y())), 0, image.height - 1);
    for (int x = 0; x < image.width; ++x) image.blend(x, row, colour, 0.6);
  }
}

void drawScaleBar(RgbImage& image, const ImageFrame& frame, const OccupancyPalette& palette) {
  const int margin = std::max(3, std::min(image.width, image.height) / 40);
  const int text_scale = image.width >= 200 ? 2 : 1;
  const double metres = niceLength(std::max(0.1, image.width / 5.0 / frame.pixels_per_metre));
  const int length = std::max(1, static_cast<int>(std::lround(metres * frame.pixels_per_metre)));
  const int bar_y = image.height - margin - 3;
  Stamp stamp;
  stamp.rect(margin, bar_y, length, 3);            // the bar
  stamp.rect(margin, bar_y - 4, 1, 4);             // end ticks
  stamp.rect(margin + length - 1, bar_y - 4, 1, 4);
  textStamp(stamp, margin + 3, bar_y - 6 - 5 * text_scale, lengthLabel(metres), text_scale);
  stamp.paint(image, palette.ink, palette.halo);
}

void drawNorthArrow(RgbImage& image, const OccupancyPalette& palette) {
  const int margin = std::max(3, std::min(image.width, image.height) / 40);
  const int text_scale = image.width >= 200 ? 2 : 1;
  const int arrow = std::clamp(std::min(image.width, image.height) / 8, 10, 48);
  const int head = std::max(3, arrow / 3);
  const int cx = image.width - margin - head;
  const int top = margin + 5 * text_scale + 3;
  Stamp stamp;
  textStamp(stamp, cx - 1 * text_scale, margin, "N", text_scale);
  for (int r = 0; r < head; ++r) stamp.rect(cx - r, top + r, 2 * r + 1, 1);  // the head, pointing up
  stamp.rect(cx - 1, top + head, 3, arrow - head);                           // the shaft
  stamp.paint(image, palette.ink, palette.halo);
}

}  // namespace

std::array<std::uint8_t, 3> RgbImage::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  return {pixels[i], pixels[i + 1], pixels[i + 2]};
}

void RgbImage::set(int x, int y, const std::array<std::uint8_t, 3>& rgb) {
  if (!inside(x, y)) return;
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  pixels[i] = rgb[0];
  pixels[i + 1] = rgb[1];
  pixels[i + 2] = rgb[2];
}

void RgbImage::blend(int x, int y, const std::array<std::uint8_t, 3>& rgb, double alpha) {
  if (!inside(x, y)) return;
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  const double a = std::clamp(alpha, 0.0, 1.0);
  for (int c = 0; c < 3; ++c)
    pixels[i + c] = static_cast<std::uint8_t>(std::lround(pixels[i + c] * (1 - a) + rgb[c] * a));
}

ImageFrame occupancyImageFrame(const ObstacleGrid& grid, int pixels_per_cell) {
  ImageFrame frame;
  frame.origin = grid.origin;
  frame.pixels_per_metre = pixels_per_cell / grid.resolution;
  frame.height = grid.height * pixels_per_cell;
  return frame;
}

RgbImage renderOccupancy(const ObstacleGrid& grid, const OccupancyImageOptions& options,
                         const std::vector<OccupancyOverlay>& overlays) {
  const int s = options.pixels_per_cell;
  if (s < 1 || s > 32)
    throw Error(Code::invalid_argument, "pixels_per_cell must be 1..32, got " + std::to_string(s), "pixels_per_cell");
  if (!std::isfinite(options.grid_spacing_m) || options.grid_spacing_m < 0)
    throw Error(Code::invalid_argument, "grid_spacing_m must be >= 0", "grid_spacing_m");
  if (grid.width <= 0 || grid.height <= 0 || !(grid.resolution > 0))
    throw Error(Code::invalid_argument, "the obstacle grid is empty", "grid");
  const std::size_t cell_count = static_cast<std::size_t>(grid.width) * grid.height;
  if (grid.cells.size() != cell_count)
    throw Error(Code::invalid_argument, "the obstacle grid has " + std::to_string(grid.cells.size()) +
                                            " cells, its size says " + std::to_string(cell_count), "grid");
  if (options.inflated && grid.inflated.size() != cell_count)
    throw Error(Code::invalid_argument, "the obstacle grid has no inflated cells", "grid");
  if (static_cast<long long>(grid.width) * s > kMaxOccupancyImageSide ||
      static_cast<long long>(grid.height) * s > kMaxOccupancyImageSide)
    throw Error(Code::invalid_argument,
                "the image would be " + std::to_string(static_cast<long long>(grid.width) * s) + " x " +
                    std::to_string(static_cast<long long>(grid.height) * s) + " pixels (at most " +
                    std::to_string(kMaxOccupancyImageSide) + " a side); use fewer pixels per cell",
                "pixels_per_cell");

  RgbImage image;
  image.width = grid.width * s;
  image.height = grid.height * s;
  image.pixels.resize(static_cast<std::size_t>(image.width) * image.height * 3);
  const OccupancyPalette& p = options.palette;
  for (int j = 0; j < grid.height; ++j) {
    const int row0 = (grid.height - 1 - j) * s;  // north (+y) up
    for (int i = 0; i < grid.width; ++i) {
      const CellState state = grid.at(i, j);
      const Rgb* colour = state == CellState::obstacle ? &p.obstacle : state == CellState::free ? &p.free : &p.unexplored;
      if (options.inflated && state == CellState::free && grid.inflatedAt(i, j) == CellState::obstacle) colour = &p.inflated;
      for (int y = row0; y < row0 + s; ++y) {
        std::uint8_t* out = &image.pixels[(static_cast<std::size_t>(y) * image.width + i * s) * 3];
        for (int x = 0; x < s; ++x, out += 3) std::copy(colour->begin(), colour->end(), out);
      }
    }
  }
  const ImageFrame frame = occupancyImageFrame(grid, s);
  drawGridLines(image, grid, frame, options.grid_spacing_m, p.grid_line);
  for (const auto& overlay : overlays)
    if (overlay) overlay(image, frame);
  if (options.scale_bar) drawScaleBar(image, frame, p);
  if (options.north_arrow) drawNorthArrow(image, p);
  return image;
}

std::vector<std::uint8_t> encodePng(const RgbImage& image) {
  return scan::encodePng(image.pixels, image.width, image.height, scan::PngPixels::rgb);
}

int drawText(RgbImage& image, int x, int y, const std::string& text, const std::array<std::uint8_t, 3>& rgb,
             int scale) {
  scale = std::max(1, scale);
  Stamp stamp;
  textStamp(stamp, x, y, text, scale);
  stamp.paintInk(image, rgb);
  return textWidth(text, scale);
}

namespace {

// Every pixel whose centre lies within `half_width` of the segment a-b.
void paintSegment(RgbImage& image, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double half_width,
                  const std::array<std::uint8_t, 3>& rgb) {
  if (!a.allFinite() || !b.allFinite() || !(half_width > 0)) return;
  const double r = half_width;
  const int x0 = static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)), x1 = static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r));
  const int y0 = static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)), y1 = static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r));
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm();
  for (int y = std::max(y0, 0); y <= std::min(y1, image.height - 1); ++y)
    for (int x = std::max(x0, 0); x <= std::min(x1, image.width - 1); ++x) {
      const Eigen::Vector2d p(x + 0.5, y + 0.5);
      const double t = len2 > 0 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
      if ((a + t * d - p).squaredNorm() <= r * r) image.set(x, y, rgb);
    }
}

}  // namespace

void drawLine(RgbImage& image, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
              const std::array<std::uint8_t, 3>& rgb, double width) {
  paintSegment(image, a, b, std::max(0.5, width / 2), rgb);
}

void drawDisc(RgbImage& image, const Eigen::Vector2d& center, double radius, const std::array<std::uint8_t, 3>& rgb) {
  paintSegment(image, center, center, std::max(0.5, radius), rgb);
}

void drawRing(RgbImage& image, const Eigen::Vector2d& center, double radius, const std::array<std::uint8_t, 3>& rgb,
              double width) {
  if (!center.allFinite() || !(radius > 0)) return;
  const double outer = radius + width / 2, inner = std::max(0.0, radius - width / 2);
  const int x0 = static_cast<int>(std::floor(center.x() - outer)), x1 = static_cast<int>(std::ceil(center.x() + outer));
  const int y0 = static_cast<int>(std::floor(center.y() - outer)), y1 = static_cast<int>(std::ceil(center.y() + outer));
  for (int y = std::max(y0, 0); y <= std::min(y1, image.height - 1); ++y)
    for (int x = std::max(x0, 0); x <= std::min(x1, image.width - 1); ++x) {
      const double d = (Eigen::Vector2d(x + 0.5, y + 0.5) - center).norm();
      if (d <= outer && d >= inner) image.set(x, y, rgb);
    }
}

void drawArrow(RgbImage& image, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
               const std::array<std::uint8_t, 3>& rgb, double width) {
  const Eigen::Vector2d d = to - from;
  const double len = d.norm();
  if (!(len > 0) || !std::isfinite(len)) return;
  const Eigen::Vector2d u = d / len, n(-u.y(), u.x());
  const double head = std::min(len, std::max(4.0, 3 * width));
  drawLine(image, from, to - 0.5 * head * u, rgb, width);
  // The head: a filled triangle (tip at `to`, base `head` back, as wide as it is long).
  const Eigen::Vector2d base = to - head * u;
  const Eigen::Vector2d p1 = base + 0.5 * head * n, p2 = base - 0.5 * head * n;
  const int x0 = static_cast<int>(std::floor(std::min({to.x(), p1.x(), p2.x()})));
  const int x1 = static_cast<int>(std::ceil(std::max({to.x(), p1.x(), p2.x()})));
  const int y0 = static_cast<int>(std::floor(std::min({to.y(), p1.y(), p2.y()})));
  const int y1 = static_cast<int>(std::ceil(std::max({to.y(), p1.y(), p2.y()})));
  const auto side = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
    return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
  };
  for (int y = std::max(y0, 0); y <= std::min(y1, image.height - 1); ++y)
    for (int x = std::max(x0, 0); x <= std::min(x1, image.width - 1); ++x) {
      const Eigen::Vector2d p(x + 0.5, y + 0.5);
      const double s1 = side(to, p1, p), s2 = side(p1, p2, p), s3 = side(p2, to, p);
      if ((s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0)) image.set(x, y, rgb);
    }
}

void drawCross(RgbImage& image, const Eigen::Vector2d& center, double half_size, const std::array<std::uint8_t, 3>& rgb,
               double width) {
  const Eigen::Vector2d a(half_size, half_size), b(half_size, -half_size);
  drawLine(image, center - a, center + a, rgb, width);
  drawLine(image, center - b, center + b, rgb, width);
}

}  // namespace okrobot::mapping
