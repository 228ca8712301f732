#include "engine/planning/footprint.h"

#include <cmath>

namespace okrobot::planning {

bool cellMeetsBox(const Eigen::Vector2d& cell_lo, double res, const Eigen::Vector2d& origin, double yaw,
                  const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  for (int a = 0; a <= 4; ++a)
    for (int b = 0; b <= 4; ++b) {
      const Eigen::Vector2d d = cell_lo + res * Eigen::Vector2d(a / 4.0, b / 4.0) - origin;
      const double bx = cy * d.x() + sy * d.y(), by = -sy * d.x() + cy * d.y();
      if (bx >= lo.x() && bx <= hi.x() && by >= lo.y() && by <= hi.y()) return true;
    }
  return false;
}

bool cellMeetsDisc(const Eigen::Vector2d& cell_lo, double res, const Eigen::Vector2d& centre, double radius) {
  const Eigen::Vector2d nearest = centre.cwiseMax(cell_lo).cwiseMin(cell_lo + Eigen::Vector2d::Constant(res));
  return (nearest - centre).squaredNorm() <= radius * radius;
}

}  // namespace okrobot::planning
