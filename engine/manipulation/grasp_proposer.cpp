#include "engine/manipulation/grasp_proposer.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Eigenvalues>

namespace okrobot::manipulation {

const char* graspFailureName(GraspFailure failure) {
  switch (failure) {
    case GraspFailure::none: return "none";
    case GraspFailure::no_points: return "no_points";
    case GraspFailure::no_candidates: return "no_candidates";
    case GraspFailure::none_in_mask: return "none_in_mask";
    case GraspFailure::all_colliding: return "all_colliding";
    case GraspFailure::unreachable: return "unreachable";
  }
  return "unknown";
}

ReachCheck conservativeReach(const Eigen::Vector3d& robot_position_world, const ReachLimits& limits) {
  return [robot_position_world, limits](const Grasp& g) {
    if (g.center.z() < limits.min_height || g.center.z() > limits.max_height) return false;
    if ((g.center - robot_position_world).head<2>().norm() > limits.max_horizontal) return false;
    return g.approach.normalized().z() <= limits.max_upward;
  };
}

namespace {

/// A top band longer than this (metres) along its major axis also gets top-down grasps nearer the
/// robot than its middle (topDownCandidates).
constexpr double kLongObject = 0.12;
/// ... the nearest of them this far in from the near end (the finger pads are 2 cm broad).
constexpr double kEndInset = 0.025;

/// Unit vector along v with its component along unit `axis` removed; zero when v is along axis.
Eigen::Vector3d orthogonalTo(const Eigen::Vector3d& v, const Eigen::Vector3d& axis) {
  const Eigen::Vector3d o = v - v.dot(axis) * axis;
  const double n = o.norm();
  return n < 1e-6 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(o / n);
}

bool centreInMask(const Eigen::Vector3d& center, const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                  int tolerance) {
  const Eigen::Vector3d c = image.T_world_camera.inverse() * center;
  if (c.z() <= 0) return false;
  const auto& K = image.intrinsics;
  const int u = int(std::lround(K.fx * c.x() / c.z() + K.cx));
  const int v = int(std::lround(K.fy * c.y() / c.z() + K.cy));
  for (int dv = -tolerance; dv <= tolerance; ++dv) {
    for (int du = -tolerance; du <= tolerance; ++du) {
      const int uu = u + du, vv = v + dv;
      if (uu < 0 || vv < 0 || uu >= K.width || vv >= K.height) continue;
      if (mask[std::size_t(vv) * K.width + uu]) return true;
    }
  }
  return false;
}

/// Approach directions for a jaw axis: horizontal (away from the camera), along the view, straight down.
std::vector<Eigen::Vector3d> approachesFor(const Eigen::Vector3d& closing, const Eigen::Vector3d& view) {
  std::vector<Eigen::Vector3d> out;
  // Level and perpendicular to the jaws; for a near-vertical jaw axis, the level view direction.
  const Eigen::Vector3d level = closing.cross(Eigen::Vector3d::UnitZ());
  if (level.norm() > 0.3) {
    out.push_back(level.normalized());
  } else {
    const Eigen::Vector3d h = orthogonalTo(Eigen::Vector3d(view.x(), view.y(), 0.0), closing);
    if (h.squaredNorm() > 0) out.push_back(h);
  }
  const Eigen::Vector3d along_view = orthogonalTo(view, closing);
  if (along_view.squaredNorm() > 0) out.push_back(along_view);
  const Eigen::Vector3d down = orthogonalTo(-Eigen::Vector3d::UnitZ(), closing);
  if (down.squaredNorm() > 0 && down.z() < -0.95) out.push_back(down);
  for (auto& a : out) {
    if (a.dot(view) < 0 && a.z() > -0.95) a = -a;  // move away from the robot, not toward it
  }
  return out;
}

/// Of the object points in the fingers' plane (within half a finger breadth of it), the fraction
/// between the fingers and behind their tips: 1 = the jaws close over the whole slice of the object,
/// small = they only pinch its near edge.
double enclosure(const Grasp& g, const GripperModel& gripper, const std::vector<Eigen::Vector3d>& object) {
  const Eigen::Vector3d a = g.approach.normalized(), c = g.closing.normalized(), b = a.cross(c);
  const double half_gap = openingFor(gripper, g.width) / 2.0;
  int slice = 0, inside = 0;
  for (const auto& p : object) {
    const Eigen::Vector3d d = p - g.center;
    if (std::abs(d.dot(b)) > gripper.finger_breadth / 2.0) continue;
    ++slice;
    if (d.dot(a) <= gripper.finger_tip && std::abs(d.dot(c)) < half_gap) ++inside;
  }
  return slice > 0 ? double(inside) / slice : 0.0;
}

}  // namespace

std::vector<Grasp> topDownCandidates(const std::vector<Eigen::Vector3d>& object, double top_band, double top_depth,
                                     double max_width, double min_tip_height, const Eigen::Vector3d& toward_object,
                                     const std::vector<double>& tilts) {
  std::vector<Grasp> out;
  if (object.size() < 3) return out;
  double z_top = -1e30, z_bottom = 1e30;
  for (const auto& p : object) {
    z_top = std::max(z_top, p.z());
    z_bottom = std::min(z_bottom, p.z());
  }
  std::vector<Eigen::Vector2d> top;
  for (const auto& p : object) {
    if (p.z() >= z_top - top_band) top.push_back(p.head<2>());
  }
  if (top.size() < 3) return out;
  // Horizontal principal axes of the top band (seen whole from a camera above it).
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : top) mean += p;
  mean /= double(top.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : top) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const double height = z_top - z_bottom;
  // Below the top by top_depth (at most half the height), but the fingertips stay clear of the support.
  const double z = std::max(z_top - std::min(top_depth, 0.5 * height), z_bottom + min_tip_height);
  for (int k = 0; k < 2; ++k) {  // eigenvalues ascending: minor axis first
    const Eigen::Vector2d axis = eig.eigenvectors().col(k).normalized();
    const Eigen::Vector2d other(-axis.y(), axis.x());
    // Extents of the top band along both axes give the centre; the jaw width is the object's
    // extent along the jaw axis over its upper half (what the fingers close on).
    double lo = 1e30, hi = -1e30, olo = 1e30, ohi = -1e30;
    for (const auto& p : top) {
      lo = std::min(lo, p.dot(axis));
      hi = std::max(hi, p.dot(axis));
      olo = std::min(olo, p.dot(other));
      ohi = std::max(ohi, p.dot(other));
    }
    double wlo = 1e30, whi = -1e30;
    for (const auto& p : object) {
      if (p.z() < z_top - 0.5 * height) continue;
      wlo = std::min(wlo, p.head<2>().dot(axis));
      whi = std::max(whi, p.head<2>().dot(axis));
    }
    double width = whi - wlo;
    if (width > max_width) continue;
    // Along the view the far side is hidden, so the visible extent can be short (a sphere shows its
    // front half): there the jaws open as wide as the object is across the view, when that fits.
    const Eigen::Vector2d view_h = toward_object.head<2>().normalized();
    if (std::abs(axis.dot(view_h)) > std::cos(std::numbers::pi / 4)) {
      double across_lo = 1e30, across_hi = -1e30;
      for (const auto& p : object) {
        if (p.z() < z_top - 0.5 * height) continue;
        across_lo = std::min(across_lo, p.head<2>().dot(other));
        across_hi = std::max(across_hi, p.head<2>().dot(other));
      }
      width = std::max(width, std::min(across_hi - across_lo, max_width));
    }
    const Eigen::Vector2d middle = 0.5 * (lo + hi) * axis + 0.5 * (olo + ohi) * other;
    // Closing across a long object (a remote lying along the arm), also a quarter of its length
    // nearer the robot than its middle: as firm a grasp of the same section, within a top-down
    // reach (0.67 m from the Stretch's base, against 0.94 m level) that the middle may lie beyond.
    std::vector<Eigen::Vector2d> centres = {middle};
    const double length = ohi - olo;
    if (k == 0 && length > kLongObject) {
      const double away = other.dot(view_h) >= 0 ? 1.0 : -1.0;  // +1: `other` points away from the robot
      if (std::abs(other.dot(view_h)) > 0.5) {
        centres.push_back(middle - away * 0.25 * length * other);
        // And nearer still, the pads' breadth in from the near end, when that is farther out than
        // the quarter: a remote 3 cm beyond the top-down reach at its quarter is within it there.
        const double near_end = 0.5 * length - kEndInset;
        if (near_end > 0.25 * length + 0.01) centres.push_back(middle - away * near_end * other);
      }
    }
    const Eigen::Vector3d closing(axis.x(), axis.y(), 0.0);
    // Straight down first (HomeRobot), then tilted toward the robot: under a shelf or cabinet the
    // wrist cannot rise above the object, a tilted or level approach from the robot's side can.
    Eigen::Vector3d level = Eigen::Vector3d::UnitZ().cross(closing);
    if (level.dot(toward_object) < 0) level = -level;
    for (const Eigen::Vector2d& c : centres) {
      for (double tilt : tilts) {
        Grasp g;
        g.center = {c.x(), c.y(), z};
        g.approach = (std::cos(tilt) * level - std::sin(tilt) * Eigen::Vector3d::UnitZ()).normalized();
        g.closing = closing;
        g.width = std::max(width, 0.0);
        g.source = tilt > 1.5 ? GraspSource::top_down : GraspSource::top_tilted;
        out.push_back(g);
      }
    }
  }
  return out;
}

GraspResult proposeGrasp(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                         const GraspOptions& options) {
  const GraspCloud cloud = buildGraspCloud(image, mask, options.cloud);
  return proposeGrasp(cloud, image, mask, options);
}

GraspResult proposeGrasp(const GraspCloud& cloud, const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                         const GraspOptions& options) {
  GraspResult result;
  result.object_points = int(cloud.object_points.size());
  if (cloud.object_points.size() < 10) {
    result.reason = GraspFailure::no_points;
    result.message = "the object mask holds " + std::to_string(cloud.object_points.size()) +
                     " points with depth and normals (need 10)";
    return result;
  }
  const GripperModel& gripper = options.gripper;
  const double max_width = std::min(options.antipodal.max_width, gripper.max_opening - 2 * gripper.open_margin);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.object_points) centroid += p;
  centroid /= double(cloud.object_points.size());
  const Eigen::Vector3d view = (centroid - cloud.camera_position).normalized();

  // 1. Candidates.
  std::vector<Grasp> candidates;
  AntipodalOptions antipodal = options.antipodal;
  antipodal.max_width = max_width;
  for (const auto& pair : findAntipodalPairs(cloud.object_points, cloud.object_normals, antipodal)) {
    for (const auto& a : approachesFor(pair.closing, view)) {
      Grasp g;
      g.center = pair.center;
      g.approach = a;
      g.closing = pair.closing;
      g.width = pair.width;
      g.score = pair.antipodality;  // refined below
      g.source = GraspSource::antipodal;
      candidates.push_back(g);
    }
  }
  if (options.top_down) {
    for (auto g : topDownCandidates(cloud.object_points, options.top_band, options.top_depth, max_width,
                                         gripper.finger_tip + 2 * options.min_clearance, view, options.top_tilts)) {
      g.score = 0.8;  // a top-down pinch is antipodal on a convex object; not measured from normals
      candidates.push_back(g);
    }
  }
  result.candidates = int(candidates.size());
  if (candidates.empty()) {
    result.reason = GraspFailure::no_candidates;
    result.message = "no antipodal pair or top-down grasp fits jaws opening to " + std::to_string(max_width) + " m";
    return result;
  }

  // 2. Mask, 3. collision (with the clearance feeding S), 4. rescoring, 5. reach.
  std::vector<Grasp> survivors;
  const ReachCheck reach = options.reach ? options.reach : conservativeReach(cloud.camera_position);
  const double clearance_scale = std::max(gripper.open_margin, 1e-3);
  for (auto& g : candidates) {
    if (!centreInMask(g.center, image, mask, options.mask_tolerance_px)) continue;
    ++result.in_mask;
    g.clearance = gripperClearance(gripper, g, cloud.scene_points, clearance_scale);
    if (g.clearance < options.min_clearance) continue;
    ++result.collision_free;
    const double clearance = std::min(1.0, g.clearance / clearance_scale);
    const double fit = std::clamp(1.0 - g.width / gripper.max_opening, 0.0, 1.0);
    g.score = options.weight_antipodal * g.score + options.weight_clearance * clearance + options.weight_fit * fit +
              options.weight_enclosure * enclosure(g, gripper, cloud.object_points);
    finishGrasp(g);
    if (!reach(g)) continue;
    ++result.reachable;
    survivors.push_back(g);
  }
  if (survivors.empty()) {
    if (result.in_mask == 0) {
      result.reason = GraspFailure::none_in_mask;
      result.message = "none of " + std::to_string(result.candidates) + " grasp centres projects into the mask";
    } else if (result.collision_free == 0) {
      result.reason = GraspFailure::all_colliding;
      result.message = "all " + std::to_string(result.in_mask) + " grasps in the mask collide with the cloud";
    } else {
      result.reason = GraspFailure::unreachable;
      result.message = "the reach check refuses all " + std::to_string(result.collision_free) + " collision-free grasps";
    }
    return result;
  }
  std::stable_sort(survivors.begin(), survivors.end(),
                   [](const Grasp& a, const Grasp& b) { return a.rescored > b.rescored; });
  if (int(survivors.size()) > options.keep) survivors.resize(std::max(1, options.keep));
  result.found = true;
  result.best = survivors.front();
  result.ranked = std::move(survivors);
  return result;
}

}  // namespace okrobot::manipulation
