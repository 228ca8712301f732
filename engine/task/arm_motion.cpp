#include "engine/task/arm_motion.h"

#include <algorithm>
#include <cmath>

namespace okrobot::task {

model::JointValues applyTargets(model::JointValues base, const std::vector<std::pair<std::string, double>>& targets) {
  for (const auto& [name, value] : targets) base[name] = value;
  return base;
}

ArmMotionCheck::ArmMotionCheck(const model::StretchModel& model, std::vector<Eigen::Vector3d> points_base,
                               const model::JointValues& start, const ArmMotionOptions& options)
    : options_(options), start_(start) {
  // The robot itself first: points the camera saw on the arm and gripper where they are now.
  planning::ArmCollisionOptions self;
  self.margin_m = options.self_margin_m;
  const std::vector<std::size_t> own = planning::ArmCollisionChecker(model, points_base, self).pointsInside(start);
  std::vector<Eigen::Vector3d> kept;
  kept.reserve(points_base.size() - own.size());
  std::size_t next = 0;
  for (std::size_t k = 0; k < points_base.size(); ++k) {
    if (next < own.size() && own[next] == k) {
      ++next;
      continue;
    }
    kept.push_back(points_base[k]);
  }
  planning::ArmCollisionOptions wide;
  wide.margin_m = options.margin_m;
  planning::ArmCollisionOptions near;
  near.margin_m = options.near_margin_m;
  near_ = std::make_unique<planning::ArmCollisionChecker>(model, kept, near);
  wide_ = std::make_unique<planning::ArmCollisionChecker>(model, std::move(kept), wide);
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

}  // namespace okrobot::task
