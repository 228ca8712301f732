#include "engine/sim/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/scan/image_codec.h"

namespace okrobot::sim {

namespace {

bool isRound(Shape s) { return s == Shape::cylinder || s == Shape::sphere || s == Shape::tube; }

// Does the part's footprint (part frame centred at c2 in world, rotated by yaw) overlap the square
// [lo, hi]? Separating-axis test for rectangles, closest-point test for discs.
bool footprintOverlapsSquare(const Part& part, const Eigen::Vector2d& c, double yaw, const Eigen::Vector2d& lo,
                             const Eigen::Vector2d& hi) {
  if (isRound(part.shape)) {
    const double r = 0.5 * std::max(part.size.x(), part.size.y());
    const Eigen::Vector2d q = c.cwiseMax(lo).cwiseMin(hi);
    return (q - c).squaredNorm() < r * r;
  }
  const Eigen::Vector2d ax(std::cos(yaw), std::sin(yaw)), ay(-std::sin(yaw), std::cos(yaw));
  const double hx = 0.5 * part.size.x(), hy = 0.5 * part.size.y();
  const Eigen::Vector2d sc = 0.5 * (lo + hi), sh = 0.5 * (hi - lo);
  const Eigen::Vector2d d = sc - c;
  // Axes of the square (world x, y).
  const double ex = hx * std::abs(ax.x()) + hy * std::abs(ay.x());
  const double ey = hx * std::abs(ax.y()) + hy * std::abs(ay.y());
  if (std::abs(d.x()) >= ex + sh.x() || std::abs(d.y()) >= ey + sh.y()) return false;
  // Axes of the rectangle.
  const double sx = sh.x() * std::abs(ax.x()) + sh.y() * std::abs(ax.y());
  const double sy = sh.x() * std::abs(ay.x()) + sh.y() * std::abs(ay.y());
  if (std::abs(d.dot(ax)) >= hx + sx || std::abs(d.dot(ay)) >= hy + sy) return false;
  return true;
}

}  // namespace

OccupancyGrid groundTruthGrid(const Scene& scene, const GridOptions& options) {
  if (!(options.resolution >= 0.01 && options.resolution <= 1.0))
    throw Error(Code::invalid_argument, "grid resolution must be 0.01..1 m", "resolution");
  if (!(options.z_max > options.z_min))
    throw Error(Code::invalid_argument, "grid band needs z_max > z_min", "z_max");
  const Aabb b = scene.bounds();
  OccupancyGrid g;
  g.resolution = options.resolution;
  g.origin = (b.min.head<2>() / options.resolution).array().floor().matrix() * options.resolution;
  g.width = static_cast<int>(std::ceil((b.max.x() - g.origin.x()) / options.resolution));
  g.height = static_cast<int>(std::ceil((b.max.y() - g.origin.y()) / options.resolution));
  g.cells.assign(static_cast<std::size_t>(g.width) * g.height, Cell::outside);
  const double grow = 0.5 * scene.wall_thickness;
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const Eigen::Vector2d c = g.center(i, j);
      for (const auto& r : scene.rooms)
        if (c.x() >= r.min.x() - grow && c.x() <= r.max.x() + grow && c.y() >= r.min.y() - grow &&
            c.y() <= r.max.y() + grow)
          g.cells[static_cast<std::size_t>(j) * g.width + i] = Cell::free;
    }
  for (const auto& o : scene.objects) {
    if (o.id == options.ignore_id || o.label == "floor" || o.label == "ceiling") continue;
    for (const auto& p : o.parts) {
      const Aabb pb = partBounds(o, p);
      if (pb.max.z() < options.z_min || pb.min.z() > options.z_max) continue;
      const Eigen::Isometry3d T = o.T_world_object * yawPose(p.center, p.yaw);
      const bool upright = T.linear()(2, 2) > 0.999;
      const double yaw = std::atan2(T.linear()(1, 0), T.linear()(0, 0));
      const Eigen::Vector2d c = T.translation().head<2>();
      const Eigen::Vector2i lo = g.cellOf(pb.min.head<2>()), hi = g.cellOf(pb.max.head<2>());
      for (int j = std::max(0, lo.y()); j <= std::min(g.height - 1, hi.y()); ++j)
        for (int i = std::max(0, lo.x()); i <= std::min(g.width - 1, hi.x()); ++i) {
          const Eigen::Vector2d cell_lo = g.origin + g.resolution * Eigen::Vector2d(i, j);
          const Eigen::Vector2d cell_hi = cell_lo + Eigen::Vector2d::Constant(g.resolution);
          if (upright ? footprintOverlapsSquare(p, c, yaw, cell_lo, cell_hi) : true)
            g.cells[static_cast<std::size_t>(j) * g.width + i] = Cell::occupied;
        }
    }
  }
  return g;
}

std::vector<std::uint8_t> gridToPng(const OccupancyGrid& grid) {
  std::vector<std::uint8_t> img(static_cast<std::size_t>(grid.width) * grid.height);
  for (int j = 0; j < grid.height; ++j)
    for (int i = 0; i < grid.width; ++i) {
      const Cell c = grid.at(i, j);
      img[static_cast<std::size_t>(grid.height - 1 - j) * grid.width + i] =
          c == Cell::free ? 255 : (c == Cell::occupied ? 0 : 128);
    }
  return scan::encodePng(img, grid.width, grid.height, scan::PngPixels::gray);
}

std::string gridToJson(const OccupancyGrid& grid) {
  nlohmann::json rows = nlohmann::json::array();
  for (int j = 0; j < grid.height; ++j) {
    std::string row(static_cast<std::size_t>(grid.width), ' ');
    for (int i = 0; i < grid.width; ++i) {
      const Cell c = grid.at(i, j);
      row[static_cast<std::size_t>(i)] = c == Cell::free ? '.' : (c == Cell::occupied ? '#' : ' ');
    }
    rows.push_back(row);
  }
  const nlohmann::json j = {{"format", "okrobot-gt-grid/1"},
                            {"frame", "scene world: z up, floor at z=0; cell (i,j) spans origin + res*[i,i+1) x [j,j+1)"},
                            {"resolution", grid.resolution},
                            {"origin", {grid.origin.x(), grid.origin.y()}},
                            {"width", grid.width},
                            {"height", grid.height},
                            {"legend", {{".", "free"}, {"#", "occupied"}, {" ", "outside"}}},
                            {"rows", rows}};
  return j.dump(1);
}

}  // namespace okrobot::sim
