#include "engine/planning/arm_collision.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <Eigen/Geometry>

#include "engine/core/error.h"

namespace okrobot::planning {

namespace {

std::int64_t bucketIndex(double v, double size) { return static_cast<std::int64_t>(std::floor(v / size)); }

std::uint64_t bucketKey(std::int64_t x, std::int64_t y, std::int64_t z) {
  // 21 bits per axis (+-1e6 buckets of 5 cm: +-50 km), enough for any home.
  const auto enc = [](std::int64_t v) { return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFF; };
  return (enc(x) << 42) | (enc(y) << 21) | enc(z);
}

// Half extents of the shape's bounding box in its own frame (before the margin).
Eigen::Vector3d halfExtents(const model::CollisionShape& s) {
  switch (s.type) {
    case model::CollisionShape::Type::box: return s.size / 2;
    case model::CollisionShape::Type::cylinder: return {s.size.x(), s.size.x(), s.size.z() / 2};
    case model::CollisionShape::Type::sphere: return Eigen::Vector3d::Constant(s.size.x());
  }
  return Eigen::Vector3d::Zero();
}

// `p` in the shape's frame: inside the shape grown by `m`? (Boxes and cylinders grow by m along
// every axis; the box's grown corners are square, a slight over-approximation.)
bool inside(const model::CollisionShape& s, const Eigen::Vector3d& p, double m) {
  switch (s.type) {
    case model::CollisionShape::Type::box:
      return (p.cwiseAbs() - (s.size / 2 + Eigen::Vector3d::Constant(m))).maxCoeff() <= 0;
    case model::CollisionShape::Type::cylinder:
      return std::hypot(p.x(), p.y()) <= s.size.x() + m && std::abs(p.z()) <= s.size.z() / 2 + m;
    case model::CollisionShape::Type::sphere:
      return p.norm() <= s.size.x() + m;
  }
  return false;
}

}  // namespace

ArmCollisionChecker::ArmCollisionChecker(const model::StretchModel& model, std::vector<Eigen::Vector3d> points_base,
                                         const ArmCollisionOptions& options)
    : model_(model), options_(options), points_(std::move(points_base)) {
  if (!(options.margin_m >= 0) || !std::isfinite(options.margin_m))
    throw Error(Code::invalid_argument, "arm collision: margin_m must be >= 0", "margin_m");
  const std::vector<std::string> moving = model.linksBelow(options.first_moving_joint);
  if (moving.empty())
    throw Error(Code::invalid_argument, "arm collision: the model has no joint " + options.first_moving_joint,
                "first_moving_joint");
  const std::set<std::string> moving_set(moving.begin(), moving.end());
  for (const auto& [link, margin] : options.link_margin_m)
    if (!(margin >= 0) || !std::isfinite(margin))
      throw Error(Code::invalid_argument, "arm collision: the margin of " + link + " must be >= 0", "link_margin_m");
  for (const auto& s : model.collisionShapes()) {
    if (!moving_set.count(s.link)) continue;
    shapes_.push_back(s);
    const auto own = options.link_margin_m.find(s.link);
    shape_margin_.push_back(own == options.link_margin_m.end() ? options.margin_m : own->second);
  }
  for (const auto& s : shapes_) {
    auto it = std::find(shape_links_.begin(), shape_links_.end(), s.link);
    if (it == shape_links_.end()) it = shape_links_.insert(shape_links_.end(), s.link);
    shape_link_index_.push_back(static_cast<int>(it - shape_links_.begin()));
  }
  for (std::size_t k = 0; k < points_.size(); ++k) {
    const Eigen::Vector3d& p = points_[k];
    if (!p.allFinite()) throw Error(Code::invalid_argument, "arm collision: point " + std::to_string(k) + " is not finite", "points");
    buckets_[bucketKey(bucketIndex(p.x(), bucket_m_), bucketIndex(p.y(), bucket_m_), bucketIndex(p.z(), bucket_m_))]
        .push_back(static_cast<std::uint32_t>(k));
  }
}

template <typename Visit>
void ArmCollisionChecker::forEachHit(const model::JointValues& q, Visit&& visit) const {
  if (points_.empty()) return;
  // The fingers where the gripper's aperture puts them.
  model::JointValues posed;
  const model::JointValues* at = &q;
  if (q.count("gripper_aperture") || options_.gripper_aperture) {
    posed = q;
    if (!posed.count("gripper_aperture")) posed["gripper_aperture"] = *options_.gripper_aperture;
    posed = model::withFingersAtAperture(std::move(posed));
    at = &posed;
  }
  // One FK pass for all links.
  const std::vector<Eigen::Isometry3d> link_pose = model_.linkPoses(shape_links_, *at);
  for (int si = 0; si < static_cast<int>(shapes_.size()); ++si) {
    const model::CollisionShape& s = shapes_[si];
    const Eigen::Isometry3d T_base_shape = link_pose[shape_link_index_[si]] * s.T_link_shape;
    const Eigen::Isometry3d T_shape_base = T_base_shape.inverse();
    // The shape's axis-aligned bounds in base_link, grown by the margin, select the buckets.
    const double margin = shape_margin_[si];
    const Eigen::Vector3d h = halfExtents(s) + Eigen::Vector3d::Constant(margin);
    const Eigen::Vector3d extent = T_base_shape.linear().cwiseAbs() * h;
    const Eigen::Vector3d lo = T_base_shape.translation() - extent, hi = T_base_shape.translation() + extent;
    for (std::int64_t bx = bucketIndex(lo.x(), bucket_m_); bx <= bucketIndex(hi.x(), bucket_m_); ++bx)
      for (std::int64_t by = bucketIndex(lo.y(), bucket_m_); by <= bucketIndex(hi.y(), bucket_m_); ++by)
        for (std::int64_t bz = bucketIndex(lo.z(), bucket_m_); bz <= bucketIndex(hi.z(), bucket_m_); ++bz) {
          const auto b = buckets_.find(bucketKey(bx, by, bz));
          if (b == buckets_.end()) continue;
          for (const std::uint32_t pi : b->second)
            if (inside(s, T_shape_base * points_[pi], margin) && !visit(si, pi)) return;
        }
  }
}

std::pair<int, std::int64_t> ArmCollisionChecker::firstHit(const model::JointValues& q) const {
  std::pair<int, std::int64_t> hit{-1, -1};
  forEachHit(q, [&](int si, std::uint32_t pi) {
    hit = {si, pi};
    return false;
  });
  return hit;
}

std::vector<std::size_t> ArmCollisionChecker::pointsInside(const model::JointValues& q) const {
  std::vector<std::size_t> out;
  forEachHit(q, [&](int, std::uint32_t pi) {
    out.push_back(pi);
    return true;
  });
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

bool ArmCollisionChecker::valid(const model::JointValues& q) const {
  if (model_.checkLimits(q)) return false;
  return firstHit(q).first < 0;
}

std::string ArmCollisionChecker::whyInvalid(const model::JointValues& q) const {
  if (auto limit = model_.checkLimits(q)) return *limit;
  return contact(q);
}

std::string ArmCollisionChecker::contact(const model::JointValues& q) const {
  const auto [si, pi] = firstHit(q);
  if (si < 0) return {};
  std::ostringstream msg;
  msg.precision(3);
  const Eigen::Vector3d& p = points_[pi];
  msg << shapes_[si].link << " hits a point at (" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return msg.str();
}

}  // namespace okrobot::planning
