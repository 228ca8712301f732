#pragma once
/// The base's footprint box against grid cells: the one test the turn, drive and lattice sweeps
/// share. A grid cell only says an obstacle lies somewhere inside it, so a cell counts as met when
/// any of 5 x 5 points spread over it (2.5 cm apart at 10 cm cells, corners included) lies in the box.

#include <Eigen/Core>

namespace okrobot::planning {

/// Whether the cell whose lower corner is `cell_lo` (side `res`) has one of its 5 x 5 points in
/// the box [lo, hi] of the frame at `origin` turned by `yaw` (box corners in that frame).
bool cellMeetsBox(const Eigen::Vector2d& cell_lo, double res, const Eigen::Vector2d& origin, double yaw,
                  const Eigen::Vector2d& lo, const Eigen::Vector2d& hi);

/// Whether the cell whose lower corner is `cell_lo` (side `res`) comes within `radius` of `centre`
/// (exact: its nearest point).
bool cellMeetsDisc(const Eigen::Vector2d& cell_lo, double res, const Eigen::Vector2d& centre, double radius);

}  // namespace okrobot::planning
