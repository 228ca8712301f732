#include "engine/task/clearance.h"

#include <algorithm>
#include <cmath>

#include "engine/planning/footprint.h"

namespace okrobot::task {

namespace {

constexpr std::int64_t kKeyBits = 21;  // +-1M voxels per axis: +-52 km at 5 cm
constexpr std::int64_t kKeyBias = std::int64_t{1} << (kKeyBits - 1);

std::int64_t pack(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
  const std::int64_t mask = (std::int64_t{1} << kKeyBits) - 1;
  return (((ix + kKeyBias) & mask) << (2 * kKeyBits)) | (((iy + kKeyBias) & mask) << kKeyBits) |
         ((iz + kKeyBias) & mask);
}

}  // namespace

VoxelOccupancy::VoxelOccupancy(const mapping::VoxelMap& map) : size_(map.voxel_size > 0 ? map.voxel_size : 0.05) {
  keys_.reserve(map.voxels.size());
  for (const auto& v : map.voxels)
    if (v.points > 0) keys_.insert(keyOf(v.position.cast<double>()));
}

std::int64_t voxelKey(const Eigen::Vector3d& p, double size) {
  return pack(static_cast<std::int64_t>(std::floor(p.x() / size)), static_cast<std::int64_t>(std::floor(p.y() / size)),
              static_cast<std::int64_t>(std::floor(p.z() / size)));
}

bool VoxelOccupancy::occupied(const Eigen::Vector3d& p) const { return keys_.count(keyOf(p)) > 0; }

int VoxelOccupancy::blockedAlong(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                 const Eigen::AlignedBox3d& ignore) const {
  const double length = (b - a).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(length / (0.5 * size_))));
  std::unordered_set<std::int64_t> met;
  for (int k = 0; k <= steps; ++k) {
    const Eigen::Vector3d p = a + (b - a) * (static_cast<double>(k) / steps);
    const std::int64_t key = keyOf(p);
    if (!keys_.count(key)) continue;
    const Eigen::Vector3d centre = (p / size_).array().floor().matrix() * size_ + Eigen::Vector3d::Constant(0.5 * size_);
    if (ignore.contains(centre)) continue;
    met.insert(key);
  }
  return static_cast<int>(met.size());
}

ReachView reachView(const VoxelOccupancy& occupancy, const Pose2D& base_map, const Eigen::AlignedBox3d& object,
                    const ReachGeometry& geometry) {
  const double c = std::cos(base_map.yaw), s = std::sin(base_map.yaw);
  const auto toMap = [&](double x, double y, double z) {
    return Eigen::Vector3d(base_map.x + c * x - s * y, base_map.y + s * x + c * y, z);
  };
  // The object's own voxels (and a voxel's slack around them) are what the lines aim at.
  Eigen::AlignedBox3d ignore = object;
  ignore.min() -= Eigen::Vector3d::Constant(0.04);
  ignore.max() += Eigen::Vector3d::Constant(0.04);
  const Eigen::Vector3d centre = object.center();

  ReachView view;
  // The arm: from the end of the retracted arm to the object, at the object's centre height (a
  // side grasp) or just over its top (a top-down grasp); the better of the two counts.
  int best = 1 << 30;
  for (const double z : {centre.z(), object.max().z() + 0.08}) {
    const Eigen::Vector3d from = toMap(geometry.arm_x_m, geometry.arm_start_y_m, z);
    const Eigen::Vector3d to(centre.x(), centre.y(), z);
    best = std::min(best, occupancy.blockedAlong(from, to, ignore));
  }
  view.arm_blocked = best;
  const Eigen::Vector3d camera = toMap(geometry.camera_base.x(), geometry.camera_base.y(), geometry.camera_base.z());
  view.camera_blocked = occupancy.blockedAlong(camera, centre, ignore);
  return view;
}

using planning::cellMeetsBox;

std::optional<Eigen::Vector2d> turnSweepHits(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& pivot,
                                             double yaw_from, double yaw_to, const Eigen::AlignedBox2d& footprint,
                                             double margin) {
  return turnSweepHitsBy(grid, pivot, yaw_from, angleDiff(yaw_to, yaw_from), footprint, margin);
}

std::optional<Eigen::Vector2d> baseMovesHit(const mapping::ObstacleGrid& grid, const Pose2D& at, double translation,
                                            double turn_rad, const Eigen::AlignedBox2d& footprint, double margin) {
  const Eigen::Vector2d here(at.x, at.y), ahead(std::cos(at.yaw), std::sin(at.yaw));
  if (turnSweepHitsBy(grid, here, at.yaw, 0.0, footprint, margin)) return std::nullopt;
  const int steps = static_cast<int>(std::ceil(std::abs(translation) / 0.02));
  for (int k = 1; k <= steps; ++k)
    if (auto hit = turnSweepHitsBy(grid, here + ahead * (translation * k / steps), at.yaw, 0.0, footprint, margin))
      return hit;
  if (std::abs(turn_rad) < 1e-3) return std::nullopt;
  return turnSweepHitsBy(grid, here + ahead * translation, at.yaw, turn_rad, footprint, margin);
}

std::optional<Eigen::Vector2d> turnSweepHitsBy(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& pivot,
                                               double yaw_from, double turn, const Eigen::AlignedBox2d& footprint,
                                               double margin) {
  if (footprint.isEmpty() || grid.cells.empty()) return std::nullopt;
  const Eigen::Vector2d lo = footprint.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d hi = footprint.max() + Eigen::Vector2d::Constant(margin);
  const double reach = lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).norm();
  turn = std::clamp(turn, -2 * M_PI, 2 * M_PI);
  const int steps = std::max(1, static_cast<int>(std::ceil(std::abs(turn) / 0.05)));
  const double res = grid.resolution;
  const int r = static_cast<int>(std::ceil(reach / res)) + 1;
  const Eigen::Vector2i c = grid.cellOf(pivot);
  for (int dj = -r; dj <= r; ++dj) {
    for (int di = -r; di <= r; ++di) {
      const int i = c.x() + di, j = c.y() + dj;
      if (!grid.inside(i, j) || grid.at(i, j) != mapping::CellState::obstacle) continue;
      const Eigen::Vector2d cell_lo = grid.origin + res * Eigen::Vector2d(i, j);
      // The cell's nearest point to the pivot farther than the box reaches: never met.
      const Eigen::Vector2d nearest = pivot.cwiseMax(cell_lo).cwiseMin(cell_lo + Eigen::Vector2d::Constant(res));
      if ((nearest - pivot).norm() > reach) continue;
      // Each tested in the box along the turn.
      for (int s = 0; s <= steps; ++s) {
        const double yaw = yaw_from + turn * s / steps;
        if (cellMeetsBox(cell_lo, res, pivot, yaw, lo, hi)) return cell_lo + Eigen::Vector2d::Constant(res / 2);
      }
    }
  }
  return std::nullopt;
}

std::optional<Eigen::Vector2d> driveSweepHits(const mapping::ObstacleGrid& grid, const Eigen::Vector2d& from,
                                              const Eigen::Vector2d& to, const Eigen::AlignedBox2d& footprint,
                                              double margin) {
  if (footprint.isEmpty() || grid.cells.empty()) return std::nullopt;
  const Eigen::Vector2d lo = footprint.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d hi = footprint.max() + Eigen::Vector2d::Constant(margin);
  const double length = (to - from).norm();
  const double yaw = length > 1e-9 ? std::atan2(to.y() - from.y(), to.x() - from.x()) : 0.0;
  // The swept box, in the frame of the base at `from`: x from lo.x to length + hi.x.
  const Eigen::Vector2d swept_hi(length + hi.x(), hi.y());
  const double reach = lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).norm();
  const double res = grid.resolution;
  const Eigen::Vector2d bb_lo = from.cwiseMin(to) - Eigen::Vector2d::Constant(reach);
  const Eigen::Vector2d bb_hi = from.cwiseMax(to) + Eigen::Vector2d::Constant(reach);
  const Eigen::Vector2i c0 = grid.cellOf(bb_lo), c1 = grid.cellOf(bb_hi);
  for (int j = c0.y(); j <= c1.y(); ++j) {
    for (int i = c0.x(); i <= c1.x(); ++i) {
      if (!grid.inside(i, j) || grid.at(i, j) != mapping::CellState::obstacle) continue;
      const Eigen::Vector2d cell_lo = grid.origin + res * Eigen::Vector2d(i, j);
      if (cellMeetsBox(cell_lo, res, from, yaw, lo, swept_hi)) return cell_lo + Eigen::Vector2d::Constant(res / 2);
    }
  }
  return std::nullopt;
}

std::optional<BackOut> backOutForTurn(const mapping::ObstacleGrid& grid, const Pose2D& pose,
                                      const Eigen::Vector2d& toward, const Eigen::AlignedBox2d& footprint,
                                      double margin, double min_turn_rad, double max_back_m) {
  if (footprint.isEmpty()) return std::nullopt;
  const Eigen::Vector2d here(pose.x, pose.y);
  auto turnClear = [&](const Eigen::Vector2d& pivot, double yaw) {
    const double turn = angleDiff(std::atan2(toward.y() - pivot.y(), toward.x() - pivot.x()), yaw);
    if (std::abs(turn) < min_turn_rad) return true;
    const double other = turn > 0 ? turn - 2 * M_PI : turn + 2 * M_PI;
    return !turnSweepHitsBy(grid, pivot, yaw, turn, footprint, margin) ||
           !turnSweepHitsBy(grid, pivot, yaw, other, footprint, margin);
  };
  if (turnClear(here, pose.yaw)) return std::nullopt;
  const double half_cell = 0.5 * grid.resolution;
  std::vector<double> turns = {0.0};
  for (int k = 1; k <= 8; ++k) turns.insert(turns.end(), {k * M_PI / 8, -k * M_PI / 8});
  for (const double turn : turns) {
    if (turn != 0.0 && turnSweepHitsBy(grid, here, pose.yaw, turn, footprint, 0.0)) continue;
    const double yaw = pose.yaw + turn;
    const Eigen::Vector2d ahead(std::cos(yaw), std::sin(yaw));
    for (int step = 1; 0.1 * step <= max_back_m + 1e-9; ++step) {
      const double back = 0.1 * step;
      const Eigen::AlignedBox2d behind(Eigen::Vector2d(footprint.min().x() - back, footprint.min().y() + half_cell),
                                       Eigen::Vector2d(footprint.min().x(), footprint.max().y() - half_cell));
      if (turnSweepHitsBy(grid, here, yaw, 0.0, behind, 0.0)) break;  // something behind: farther is no better
      if (turnClear(here - back * ahead, yaw)) return BackOut{turn, back};
    }
  }
  return std::nullopt;
}

std::vector<BaseMove> retraceMoves(const std::vector<Pose2D>& poses, double yaw_now, double max_back_m) {
  std::vector<BaseMove> moves;
  if (poses.size() < 2) return moves;
  double yaw = yaw_now, backed = 0;
  Eigen::Vector2d at(poses.back().x, poses.back().y);
  for (std::size_t k = poses.size() - 1; k-- > 0 && backed < max_back_m - 1e-6;) {
    const Eigen::Vector2d to(poses[k].x, poses[k].y);
    const Eigen::Vector2d v = to - at;
    // A turn in place turned back; or it drove here from `to` facing along -v: face that way.
    const bool in_place = v.norm() < 0.02;
    const double heading = in_place ? poses[k].yaw : std::atan2(-v.y(), -v.x());
    if (const double turn = angleDiff(heading, yaw); std::abs(turn) > 0.02) moves.push_back({true, turn});
    yaw = heading;
    if (in_place) continue;
    if (!moves.empty() && !moves.back().turn)
      moves.back().value -= v.norm();
    else
      moves.push_back({false, -v.norm()});
    at = to;
    backed += v.norm();
  }
  return moves;
}

double turnTheWayRound(double yaw_now, double yaw_to, double planned) {
  const double turn = angleDiff(yaw_to, yaw_now);
  if (turn * planned >= 0) return turn;
  return turn + (planned > 0 ? 2 * M_PI : -2 * M_PI);
}

}  // namespace okrobot::task
