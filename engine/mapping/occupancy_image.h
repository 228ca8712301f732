#pragma once
/// The obstacle grid as a picture for people: one colour per cell state, light lines every metre
/// of the map frame, a scale bar and a north arrow (+y of the map frame points up in the image).
/// Later layers (paths, base goals, query hits) draw themselves through OccupancyOverlay, so this
/// file never learns about planning. Pure functions over plain values; thread-safe.

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/mapping/obstacle_grid.h"

namespace okrobot::mapping {

/// An 8-bit RGB image, row-major, top row first, 3 bytes per pixel (R first).
struct RgbImage {
  int width = 0;                     ///< pixels
  int height = 0;                    ///< pixels
  std::vector<std::uint8_t> pixels;  ///< width * height * 3

  /// Colour of pixel (x, y); x, y must be inside.
  std::array<std::uint8_t, 3> at(int x, int y) const;
  /// Paint pixel (x, y) with `rgb`; pixels outside the image are ignored (layers may draw across
  /// the border without clipping themselves).
  void set(int x, int y, const std::array<std::uint8_t, 3>& rgb);
  /// Mix `rgb` into pixel (x, y) with weight `alpha` in 0..1; outside pixels are ignored.
  void blend(int x, int y, const std::array<std::uint8_t, 3>& rgb, double alpha);
  bool inside(int x, int y) const noexcept { return x >= 0 && y >= 0 && x < width && y < height; }
};

/// Where map points land in an image made by renderOccupancy (what overlays need).
struct ImageFrame {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< map x, y of the image's bottom-left corner
  double pixels_per_metre = 40;                      ///< image pixels per map metre
  int height = 0;                                    ///< image rows (y is flipped: north up)

  /// Pixel (column, row) containing map point (x, y), as real coordinates (floor() for the pixel).
  Eigen::Vector2d toPixel(const Eigen::Vector2d& xy_map) const {
    return {(xy_map.x() - origin.x()) * pixels_per_metre, height - (xy_map.y() - origin.y()) * pixels_per_metre};
  }
};

/// A later layer (a planned path, base goals, query candidates): draws onto the finished map
/// image. Called after the cells and grid lines, before the scale bar and north arrow (which stay
/// readable on top).
using OccupancyOverlay = std::function<void(RgbImage& image, const ImageFrame& frame)>;

/// Fixed colours of the picture (sRGB).
struct OccupancyPalette {
  std::array<std::uint8_t, 3> free{250, 250, 250};
  std::array<std::uint8_t, 3> obstacle{40, 40, 48};
  std::array<std::uint8_t, 3> unexplored{176, 180, 190};
  /// Free cells that inflation turns into obstacle (drawn when OccupancyImageOptions::inflated).
  std::array<std::uint8_t, 3> inflated{245, 190, 140};
  std::array<std::uint8_t, 3> grid_line{110, 150, 215};
  std::array<std::uint8_t, 3> ink{20, 20, 20};     ///< scale bar, north arrow, labels
  std::array<std::uint8_t, 3> halo{255, 255, 255}; ///< outline that keeps the ink readable on dark cells
};

/// How to draw.
struct OccupancyImageOptions {
  /// Image pixels per grid cell, 1..32 (the image is width * this by height * this pixels).
  int pixels_per_cell = 4;
  /// Also show the inflation margin (cells free in `cells` but obstacle in `inflated`).
  bool inflated = false;
  /// Grid line spacing in metres along map x and y (lines at whole multiples); 0 = no lines.
  double grid_spacing_m = 1.0;
  bool scale_bar = true;
  bool north_arrow = true;
  OccupancyPalette palette;
};

/// Largest image renderOccupancy accepts, in pixels along either side.
inline constexpr int kMaxOccupancyImageSide = 16384;

/// Draw `grid` (cell (i, j) becomes the pixel block at column i * s, row (height - 1 - j) * s with
/// s = pixels_per_cell), then the grid lines, the `overlays` in order, the scale bar (bottom left,
/// a round length near a fifth of the image width, labelled in metres or centimetres) and the
/// north arrow (top right). Throws Error(Code::invalid_argument) for pixels_per_cell outside
/// 1..32, a negative or non-finite grid spacing, an empty grid, a `cells` vector of the wrong
/// size, or an image larger than kMaxOccupancyImageSide (field "pixels_per_cell" or "grid").
RgbImage renderOccupancy(const ObstacleGrid& grid, const OccupancyImageOptions& options = {},
                         const std::vector<OccupancyOverlay>& overlays = {});

/// The ImageFrame renderOccupancy uses for `grid` at `pixels_per_cell`.
ImageFrame occupancyImageFrame(const ObstacleGrid& grid, int pixels_per_cell);

/// `image` as PNG file bytes (through scan::encodePng).
std::vector<std::uint8_t> encodePng(const RgbImage& image);

/// Draw `text` with the built-in 3x5 pixel font, each font pixel `scale` x `scale` image pixels,
/// top-left corner at (x, y). Knows digits, '.', ' ', 'm', 'c' and 'N'; other characters are
/// drawn as blanks. Returns the width drawn in pixels. (For labels of layers too.)
int drawText(RgbImage& image, int x, int y, const std::string& text, const std::array<std::uint8_t, 3>& rgb,
             int scale = 1);

/// Layer drawing primitives, in image pixels (real coordinates: ImageFrame::toPixel's output).
/// Pixels outside the image are skipped, so shapes may cross the border.

/// A line from `a` to `b`, `width` pixels wide (round caps), painted with `rgb`.
void drawLine(RgbImage& image, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
              const std::array<std::uint8_t, 3>& rgb, double width = 2.0);
/// A filled disc of `radius` pixels centred at `center`.
void drawDisc(RgbImage& image, const Eigen::Vector2d& center, double radius, const std::array<std::uint8_t, 3>& rgb);
/// A circle outline of `radius` pixels, `width` pixels thick.
void drawRing(RgbImage& image, const Eigen::Vector2d& center, double radius, const std::array<std::uint8_t, 3>& rgb,
              double width = 1.5);
/// An arrow from `from` to `to` (a shaft `width` wide and a filled head about 3 widths long at `to`).
void drawArrow(RgbImage& image, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
               const std::array<std::uint8_t, 3>& rgb, double width = 2.0);
/// An X cross centred at `center`, `half_size` pixels from the centre to each arm's end.
void drawCross(RgbImage& image, const Eigen::Vector2d& center, double half_size, const std::array<std::uint8_t, 3>& rgb,
               double width = 2.0);

}  // namespace okrobot::mapping
