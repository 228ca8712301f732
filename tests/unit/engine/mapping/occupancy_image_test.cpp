#include "engine/mapping/occupancy_image.h"

#include <gtest/gtest.h>

#include "engine/core/error.h"

namespace okrobot::mapping {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

/// A 40 x 30 grid of 10 cm cells with its origin at (-1.05, -0.55): free, one obstacle block,
/// the top rows unexplored, and an inflation margin around the block.
ObstacleGrid sampleGrid() {
  ObstacleGrid grid;
  grid.resolution = 0.1;
  grid.origin = {-1.05, -0.55};
  grid.width = 40;
  grid.height = 30;
  grid.cells.assign(40 * 30, CellState::free);
  for (int j = 25; j < 30; ++j)
    for (int i = 0; i < 40; ++i) grid.cells[grid.index(i, j)] = CellState::unexplored;
  for (int j = 10; j < 14; ++j)
    for (int i = 20; i < 24; ++i) grid.cells[grid.index(i, j)] = CellState::obstacle;
  grid.inflated = grid.cells;
  for (int j = 8; j < 16; ++j)
    for (int i = 18; i < 26; ++i)
      if (grid.cells[grid.index(i, j)] == CellState::free) grid.inflated[grid.index(i, j)] = CellState::obstacle;
  return grid;
}

/// Centre pixel of cell (i, j) at `s` pixels per cell.
Rgb cellPixel(const RgbImage& image, const ObstacleGrid& grid, int i, int j, int s) {
  return image.at(i * s + s / 2, (grid.height - 1 - j) * s + s / 2);
}

OccupancyImageOptions plain() {
  OccupancyImageOptions options;
  options.grid_spacing_m = 0;
  options.scale_bar = false;
  options.north_arrow = false;
  return options;
}

TEST(OccupancyImage, SizeIsCellsTimesScaleAndNorthIsUp) {
  const auto grid = sampleGrid();
  for (int s : {1, 3, 8}) {
    auto options = plain();
    options.pixels_per_cell = s;
    const auto image = renderOccupancy(grid, options);
    EXPECT_EQ(image.width, 40 * s);
    EXPECT_EQ(image.height, 30 * s);
    ASSERT_EQ(image.pixels.size(), static_cast<std::size_t>(40 * s * 30 * s * 3));
    const OccupancyPalette palette;
    EXPECT_EQ(cellPixel(image, grid, 5, 5, s), palette.free);
    EXPECT_EQ(cellPixel(image, grid, 21, 11, s), palette.obstacle);
    EXPECT_EQ(cellPixel(image, grid, 5, 27, s), palette.unexplored);
    // Unexplored rows are the top of the grid (high y): they must be the top rows of the image.
    EXPECT_EQ(image.at(0, 0), palette.unexplored);
    EXPECT_EQ(image.at(0, image.height - 1), palette.free);
  }
}

TEST(OccupancyImage, InflationMarginOnlyWhenAsked) {
  const auto grid = sampleGrid();
  auto options = plain();
  const OccupancyPalette palette;
  EXPECT_EQ(cellPixel(renderOccupancy(grid, options), grid, 19, 9, 4), palette.free);
  options.inflated = true;
  const auto image = renderOccupancy(grid, options);
  EXPECT_EQ(cellPixel(image, grid, 19, 9, 4), palette.inflated);
  EXPECT_EQ(cellPixel(image, grid, 21, 11, 4), palette.obstacle);  // obstacles stay obstacles
  EXPECT_EQ(cellPixel(image, grid, 5, 5, 4), palette.free);
}

TEST(OccupancyImage, GridLinesFallOnWholeMetres) {
  const auto grid = sampleGrid();
  auto options = plain();
  options.grid_spacing_m = 1.0;
  const auto image = renderOccupancy(grid, options);
  const auto frame = occupancyImageFrame(grid, 4);
  const OccupancyPalette palette;
  // x = 0 m lies 1.05 m from the origin: column 42 at 40 px/m. x = 1 m: column 82.
  for (double x_m : {0.0, 1.0, 2.0}) {
    const int column = static_cast<int>(std::lround(frame.toPixel({x_m, 0}).x()));
    const int row = image.height - 8;  // a free row away from the horizontal lines
    EXPECT_NE(image.at(column, row), palette.free) << "no line at x = " << x_m;
    EXPECT_EQ(image.at(column + 2, row), palette.free) << "line too wide at x = " << x_m;
  }
  EXPECT_EQ(static_cast<int>(std::lround(frame.toPixel({0, 0}).x())), 42);
  // y = 0 m: 0.55 m above the bottom edge -> row 120 - 22 = 98.
  EXPECT_EQ(static_cast<int>(std::lround(frame.toPixel({0, 0}).y())), 98);
  EXPECT_NE(image.at(10, 98), palette.free);
  EXPECT_EQ(image.at(10, 96), palette.free);
  // No line where there is no whole metre: x = 0.5 m.
  const int half = static_cast<int>(std::lround(frame.toPixel({0.5, 0}).x()));
  EXPECT_EQ(image.at(half, image.height - 8), palette.free);
}

TEST(OccupancyImage, ScaleBarAndNorthArrowAreDrawnInTheirCorners) {
  ObstacleGrid grid = sampleGrid();
  std::fill(grid.cells.begin(), grid.cells.end(), CellState::free);
  auto options = plain();
  options.pixels_per_cell = 10;  // 400 x 300 px, 100 px per metre
  const auto empty = renderOccupancy(grid, options);
  options.scale_bar = true;
  options.north_arrow = true;
  const auto image = renderOccupancy(grid, options);
  const OccupancyPalette palette;
  const auto inkIn = [&](int x0, int y0, int x1, int y1) {
    int ink = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) ink += image.at(x, y) == palette.ink;
    return ink;
  };
  // Bottom-left: a bar. A fifth of 4 m is 0.8 m -> a 0.5 m bar = 50 px long.
  const int bar_row = image.height - 9;  // margin 300/40 = 7, bar rows 290..292
  int run = 0;
  for (int x = 0; x < image.width / 2; ++x) run += image.at(x, bar_row) == palette.ink;
  EXPECT_EQ(run, 50);
  EXPECT_GT(inkIn(0, image.height / 2, image.width / 2, image.height), 50);
  // Top-right: the arrow and its N.
  EXPECT_GT(inkIn(image.width * 3 / 4, 0, image.width, image.height / 4), 30);
  // Nothing drawn elsewhere.
  EXPECT_EQ(inkIn(image.width / 4, image.height / 4, image.width * 3 / 4, image.height * 3 / 4), 0);
  EXPECT_EQ(empty.at(image.width - 20, 20), palette.free);
}

TEST(OccupancyImage, OverlaysDrawInMapCoordinates) {
  const auto grid = sampleGrid();
  auto options = plain();
  const Rgb red{255, 0, 0};
  int calls = 0;
  const OccupancyOverlay mark_origin = [&](RgbImage& image, const ImageFrame& frame) {
    ++calls;
    const Eigen::Vector2d px = frame.toPixel({0.0, 0.0});
    image.set(static_cast<int>(std::floor(px.x())), static_cast<int>(std::floor(px.y())), red);
    image.set(-5, -5, red);  // outside: ignored, no crash
  };
  const auto image = renderOccupancy(grid, options, {mark_origin, nullptr});
  EXPECT_EQ(calls, 1);
  // Map (0, 0) is in cell (10, 5) (origin -1.05, -0.55): pixel column 42, row 98.
  EXPECT_EQ(image.at(42, 98), red);
  EXPECT_EQ(grid.cellOf({0.0, 0.0}), Eigen::Vector2i(10, 5));
  EXPECT_EQ(image.at(42 / 4 * 4 + 1, 98), OccupancyPalette{}.free);
}

TEST(OccupancyImage, RefusesBadInput) {
  auto grid = sampleGrid();
  auto options = plain();
  for (int s : {0, 33, -1}) {
    options.pixels_per_cell = s;
    try {
      renderOccupancy(grid, options);
      FAIL() << "accepted pixels_per_cell " << s;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::invalid_argument);
      EXPECT_EQ(e.field(), "pixels_per_cell");
    }
  }
  options.pixels_per_cell = 4;
  grid.cells.pop_back();
  EXPECT_THROW(renderOccupancy(grid, options), Error);
  ObstacleGrid empty;
  EXPECT_THROW(renderOccupancy(empty, options), Error);
  ObstacleGrid huge = sampleGrid();
  huge.width = 5000;
  huge.cells.assign(static_cast<std::size_t>(huge.width) * huge.height, CellState::free);
  options.pixels_per_cell = 4;  // 20 000 px wide
  EXPECT_THROW(renderOccupancy(huge, options), Error);
  grid = sampleGrid();
  grid.inflated.clear();
  options.inflated = true;
  EXPECT_THROW(renderOccupancy(grid, options), Error);
}

TEST(OccupancyImage, PngHasTheImageSize) {
  const auto image = renderOccupancy(sampleGrid());
  const auto png = encodePng(image);
  ASSERT_GT(png.size(), 33u);
  const std::uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_TRUE(std::equal(signature, signature + 8, png.begin()));
  const auto be32 = [&](std::size_t at) {
    return (png[at] << 24) | (png[at + 1] << 16) | (png[at + 2] << 8) | png[at + 3];
  };
  EXPECT_EQ(std::string(png.begin() + 12, png.begin() + 16), "IHDR");
  EXPECT_EQ(be32(16), 160);  // 40 cells x 4 px
  EXPECT_EQ(be32(20), 120);
  EXPECT_EQ(png[25], 2);  // colour type: RGB
}

TEST(OccupancyImage, TextUsesTheBuiltInFont) {
  RgbImage image;
  image.width = 40;
  image.height = 10;
  image.pixels.assign(40 * 10 * 3, 0);
  const Rgb white{255, 255, 255};
  EXPECT_EQ(drawText(image, 1, 1, "10 m", white), 15);
  // "1": 010 / 110 / 010 / 010 / 111 at (1, 1).
  EXPECT_EQ(image.at(2, 1), white);
  EXPECT_EQ(image.at(1, 1), (Rgb{0, 0, 0}));
  EXPECT_EQ(image.at(1, 5), white);
  // "0" starts 4 px later, "m" after a space.
  EXPECT_EQ(image.at(5, 1), white);
  EXPECT_EQ(image.at(13, 1), (Rgb{0, 0, 0}));  // m's top row is empty
  EXPECT_EQ(drawText(image, 0, 0, "", white), 0);
  EXPECT_EQ(drawText(image, 0, 0, "5", white, 2), 6);
}

}  // namespace
}  // namespace okrobot::mapping
