#include "engine/task/arm_motion.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <optional>

namespace okrobot::task {

model::JointValues applyTargets(model::JointValues base, const std::vector<std::pair<std::string, double>>& targets) {
  for (const auto& [name, value] : targets) base[name] = value;
  return base;
}

ArmMotionCheck::ArmMotionCheck(const model::StretchModel& model, std::vector<Eigen::Vector3d> points_base,
                               const model::JointValues& start, const ArmMotionOptions& options)
    : model_(&model), options_(options), start_(start) {
  // The robot itself first: points the camera saw on the arm and gripper where they are now,
  // the fingers closed (as the camera may have seen them) or at the start's aperture.
  planning::ArmCollisionOptions self;
  self.margin_m = options.self_margin_m;
  const planning::ArmCollisionChecker self_check(model, points_base, self);
  std::vector<std::size_t> own = self_check.pointsInside(start);
  if (start.count("gripper_aperture")) {
    model::JointValues closed = start;
    closed.erase("gripper_aperture");
    const std::vector<std::size_t> more = self_check.pointsInside(closed);
    std::vector<std::size_t> both;
    std::set_union(own.begin(), own.end(), more.begin(), more.end(), std::back_inserter(both));
    own = std::move(both);
  }
  kept_.reserve(points_base.size() - own.size());
  std::size_t next = 0;
  for (std::size_t k = 0; k < points_base.size(); ++k) {
    if (next < own.size() && own[next] == k) {
      ++next;
      continue;
    }
    kept_.push_back(points_base[k]);
  }
  buildCheckers();
}

ArmMotionCheck::ArmMotionCheck(const model::StretchModel& model, std::vector<Eigen::Vector3d> kept,
                               const model::JointValues& start, const ArmMotionOptions& options, bool)
    : model_(&model), options_(options), start_(start), kept_(std::move(kept)) {
  buildCheckers();
}

void ArmMotionCheck::buildCheckers() {
  // The fingers stay at the start's aperture along moves (and OMPL's states) that do not set one.
  std::optional<double> aperture;
  if (const auto it = start_.find("gripper_aperture"); it != start_.end()) aperture = it->second;
  planning::ArmCollisionOptions wide;
  wide.margin_m = options_.margin_m;
  wide.gripper_aperture = aperture;
  // Along the approach only the gripper comes close (round the object, over its support); the
  // wrist and the arm keep the full margin.
  planning::ArmCollisionOptions near;
  near.margin_m = options_.margin_m;
  for (const char* link : {"link_gripper_s3_body", "link_gripper_finger_left", "link_gripper_finger_right"})
    near.link_margin_m[link] = options_.near_margin_m;
  near.gripper_aperture = aperture;
  near_ = std::make_unique<planning::ArmCollisionChecker>(*model_, kept_, near);
  wide_ = std::make_unique<planning::ArmCollisionChecker>(*model_, kept_, wide);
}

ArmMotionCheck ArmMotionCheck::movedBase(const Eigen::Vector3d& offset) const {
  std::vector<Eigen::Vector3d> moved = kept_;
  for (auto& p : moved) p -= offset;
  return ArmMotionCheck(*model_, std::move(moved), start_, options_, true);
}

ArmMotionCheck ArmMotionCheck::withMargin(double margin_m) const {
  ArmMotionOptions options = options_;
  options.margin_m = margin_m;
  return ArmMotionCheck(*model_, kept_, start_, options, true);
}

std::string ArmMotionCheck::checkSegment(const model::JointValues& from, const model::JointValues& to,
                                         bool near_object) const {
  const planning::ArmCollisionChecker& checker = near_object ? *near_ : *wide_;
  double length = 0;
  for (const auto& [name, value] : to) {
    const auto it = from.find(name);
    const double d = value - (it == from.end() ? 0.0 : it->second);
    length += d * d;
  }
  length = std::sqrt(length);
  const int steps = std::max(1, static_cast<int>(std::ceil(length / options_.step)));
  for (int k = 1; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    model::JointValues q = from;
    for (const auto& [name, value] : to) {
      const auto it = from.find(name);
      const double a = it == from.end() ? 0.0 : it->second;
      q[name] = a + t * (value - a);
    }
    // Limits are the IK's and the driver's business; only contacts matter here.
    if (std::string why = checker.contact(q); !why.empty()) return why;
  }
  return {};
}

ArmMotionResult ArmMotionCheck::check(const std::vector<ArmMove>& moves) const {
  ArmMotionResult result;
  model::JointValues q = start_;
  for (std::size_t k = 0; k < moves.size(); ++k) {
    const model::JointValues next = applyTargets(q, moves[k].targets);
    const std::string why = checkSegment(q, next, moves[k].near_object);
    if (!why.empty()) {
      result.clear = false;
      result.move = k;
      result.why = moves[k].what + ": " + why;
      return result;
    }
    q = next;
  }
  return result;
}

double fingerGap(const model::StretchModel& model, double aperture) {
  const model::JointValues q = model::withFingersAtAperture({{"gripper_aperture", aperture}});
  Eigen::Vector3d tip[2];
  double thickness = 0;
  int found = 0;
  for (const auto& shape : model.collisionShapes()) {
    const int side = shape.link == "link_gripper_finger_left" ? 0 : shape.link == "link_gripper_finger_right" ? 1 : -1;
    if (side < 0 || shape.type != model::CollisionShape::Type::box) continue;
    // The finger box runs along its link's x from the joint; the tip is its far end.
    const double along = shape.T_link_shape.translation().x() >= 0 ? 1.0 : -1.0;
    const Eigen::Vector3d tip_link = shape.T_link_shape * Eigen::Vector3d(along * shape.size.x() / 2, 0, 0);
    tip[side] = model.relativePose("link_gripper_s3_body", shape.link, q) * tip_link;
    thickness = std::max(thickness, shape.size.y());
    ++found;
  }
  if (found < 2) return 0;
  return std::max(0.0, (tip[0] - tip[1]).norm() - thickness);
}

double apertureForWidth(const model::StretchModel& model, double width, double widest) {
  if (fingerGap(model, widest) <= width) return widest;
  double lo = 0, hi = widest;
  for (int k = 0; k < 30; ++k) {
    const double mid = 0.5 * (lo + hi);
    (fingerGap(model, mid) >= width ? hi : lo) = mid;
  }
  return hi;
}

}  // namespace okrobot::task
