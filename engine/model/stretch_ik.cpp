#include "engine/model/stretch_ik.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Dense>

#include "engine/core/error.h"

namespace okrobot::model {

namespace {

constexpr int kVars = 7;  // base translation, base rotation, lift, arm, wrist yaw, pitch, roll
using Vec = Eigen::Matrix<double, kVars, 1>;
const char* const kJointNames[5] = {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch",
                                    "joint_wrist_roll"};

struct Bounds {
  Vec lo, hi;
};

JointValues jointsOf(const Vec& v) {
  JointValues q;
  for (int k = 0; k < 5; ++k) q[kJointNames[k]] = v[2 + k];
  return q;
}

Vec clampTo(const Vec& v, const Bounds& b) { return v.cwiseMax(b.lo).cwiseMin(b.hi); }

// Rotation error as an axis-angle vector (base frame): rotates `current` onto `target`.
Eigen::Vector3d rotationError(const Eigen::Matrix3d& target, const Eigen::Matrix3d& current) {
  const Eigen::AngleAxisd aa(target * current.transpose());
  return aa.axis() * aa.angle();
}

}  // namespace

std::string toString(IkStatus status) {
  switch (status) {
    case IkStatus::ok: return "ok";
    case IkStatus::too_high: return "too_high";
    case IkStatus::too_low: return "too_low";
    case IkStatus::too_far: return "too_far";
    case IkStatus::too_close: return "too_close";
    case IkStatus::orientation_unreachable: return "orientation_unreachable";
    case IkStatus::no_solution: return "no_solution";
  }
  return "unknown";
}

StretchIk::StretchIk(const StretchModel& model, const IkOptions& options) : model_(model), options_(options) {
  for (const char* j : kJointNames)
    if (!model.limits(j))
      throw Error(Code::invalid_argument, std::string("IK: the model has no limited joint ") + j, j);
  if (!model.hasLink("link_grasp_center"))
    throw Error(Code::invalid_argument, "IK: the model has no link_grasp_center", "link_grasp_center");
  if (!(options.max_base_translation_m >= 0) || !(options.max_base_rotation_rad >= 0) ||
      !(options.position_tolerance_m > 0) || !(options.orientation_tolerance_rad > 0) || options.max_iterations <= 0)
    throw Error(Code::invalid_argument, "IK: limits must be >= 0 and tolerances and iterations > 0", "ik");
  const auto lift = *model.limits("joint_lift"), arm = *model.limits("joint_arm");
  reach_.wrist_z_min = model.linkPose("link_wrist_yaw", {{"joint_lift", lift.first}}).translation().z();
  reach_.wrist_z_max = model.linkPose("link_wrist_yaw", {{"joint_lift", lift.second}}).translation().z();
  for (double a : {arm.first, arm.second})
    reach_.wrist_radius_max = std::max(
        reach_.wrist_radius_max, model.linkPose("link_wrist_yaw", {{"joint_arm", a}}).translation().head<2>().norm());
  // The grasp centre's distance from the wrist origin over a grid of wrist angles, plus 1 cm for
  // what the grid misses.
  const auto yaw = *model.limits("joint_wrist_yaw"), pitch = *model.limits("joint_wrist_pitch"),
             roll = *model.limits("joint_wrist_roll");
  for (int a = 0; a <= 8; ++a)
    for (int b = 0; b <= 8; ++b)
      for (int c = 0; c <= 4; ++c) {
        const JointValues q{{"joint_wrist_yaw", yaw.first + (yaw.second - yaw.first) * a / 8},
                            {"joint_wrist_pitch", pitch.first + (pitch.second - pitch.first) * b / 8},
                            {"joint_wrist_roll", roll.first + (roll.second - roll.first) * c / 4}};
        reach_.gripper_reach = std::max(reach_.gripper_reach, model.relativePose("link_wrist_yaw", "link_grasp_center", q)
                                                                  .translation()
                                                                  .norm());
      }
  reach_.gripper_reach += 0.01;
}

Eigen::Isometry3d StretchIk::graspPose(double base_translation_m, double base_rotation_rad,
                                       const JointValues& joints) const {
  const Eigen::Isometry3d T_base_moved =
      Eigen::Translation3d(base_translation_m, 0, 0) * Eigen::AngleAxisd(base_rotation_rad, Eigen::Vector3d::UnitZ());
  return T_base_moved * model_.linkPose("link_grasp_center", joints);
}

IkSolution StretchIk::solve(const IkRequest& request) const {
  if (!request.position.allFinite() || (request.orientation && !request.orientation->allFinite()))
    throw Error(Code::invalid_argument, "IK: the target is not finite", "target");
  const IkOptions& o = options_;
  Bounds b;
  b.lo[0] = -o.max_base_translation_m, b.hi[0] = o.max_base_translation_m;
  b.lo[1] = -o.max_base_rotation_rad, b.hi[1] = o.max_base_rotation_rad;
  for (int k = 0; k < 5; ++k) {
    const auto lim = *model_.limits(kJointNames[k]);
    b.lo[2 + k] = lim.first, b.hi[2 + k] = lim.second;
  }
  const Eigen::Vector3d& target = request.position;
  const bool with_orientation = request.orientation.has_value();
  {
    // Outside the conservative bounds: no need to search.
    IkSolution quick;
    std::ostringstream msg;
    msg.precision(3);
    const double top = reach_.wrist_z_max + reach_.gripper_reach, bottom = reach_.wrist_z_min - reach_.gripper_reach;
    // Nearest the base origin can get to the target by translating along x.
    const double dx = std::max(std::abs(target.x()) - o.max_base_translation_m, 0.0);
    const double horizontal = std::hypot(dx, target.y());
    const double farthest = reach_.wrist_radius_max + reach_.gripper_reach;
    if (target.z() > top + o.position_tolerance_m) {
      quick.status = IkStatus::too_high;
      msg << "target is " << target.z() - top << " m above the highest grasp point (z " << top << " m)";
    } else if (target.z() < bottom - o.position_tolerance_m) {
      quick.status = IkStatus::too_low;
      msg << "target is " << bottom - target.z() << " m below the lowest grasp point (z " << bottom << " m)";
    } else if (horizontal > farthest + o.position_tolerance_m) {
      quick.status = IkStatus::too_far;
      quick.beyond_m = horizontal - farthest;
      msg << "target is " << horizontal - farthest << " m beyond the fully extended arm (reach " << farthest << " m)";
    }
    if (quick.status != IkStatus::no_solution) {
      quick.message = msg.str();
      quick.position_error_m = std::numeric_limits<double>::infinity();
      return quick;
    }
  }
  const int n_res = with_orientation ? 6 : 3;

  auto residual = [&](const Vec& v) {
    const Eigen::Isometry3d T = graspPose(v[0], v[1], jointsOf(v));
    Eigen::VectorXd r(n_res);
    r.head<3>() = T.translation() - target;
    if (with_orientation) r.tail<3>() = -o.orientation_weight_m_per_rad * rotationError(*request.orientation, T.linear());
    return r;
  };
  auto errors = [&](const Vec& v) {
    const Eigen::Isometry3d T = graspPose(v[0], v[1], jointsOf(v));
    const double pos = (T.translation() - target).norm();
    const double ori = with_orientation ? rotationError(*request.orientation, T.linear()).norm() : 0.0;
    return std::pair{pos, ori};
  };

  // Closed-form seed for (rotation, lift, arm) with the wrist held at `wrist`: at lift = arm = 0 the
  // grasp centre is p0; the lift adds z, the arm subtracts along y, the base rotation turns it all.
  auto seedFor = [&](const std::array<double, 3>& wrist) {
    Vec v = Vec::Zero();
    v.tail<3>() = Eigen::Vector3d(wrist[0], wrist[1], wrist[2]);
    const Eigen::Vector3d p0 = graspPose(0, 0, jointsOf(v)).translation();
    v[2] = target.z() - p0.z();
    const double r2 = target.head<2>().squaredNorm(), x0 = p0.x();
    double y_arm = p0.y();  // y of the grasp centre in the rotated base, at the chosen extension
    if (r2 > x0 * x0) y_arm = -std::sqrt(r2 - x0 * x0);
    v[3] = p0.y() - y_arm;
    v[1] = std::remainder(std::atan2(target.y(), target.x()) - std::atan2(y_arm, x0), 2 * M_PI);
    return clampTo(v, b);
  };

  std::vector<std::array<double, 3>> wrist_seeds{{0, 0, 0}, {0, -0.8, 0}, {1.5, 0, 0}, {-1.5, 0, 0},
                                                 {3.0, 0, 0}, {0, -1.5, 0}, {1.5, -0.8, 1.5}, {-1.5, -0.8, -1.5}};
  if (request.wrist_seed) {
    if (!std::all_of(request.wrist_seed->begin(), request.wrist_seed->end(), [](double x) { return std::isfinite(x); }))
      throw Error(Code::invalid_argument, "IK: the wrist seed is not finite", "wrist_seed");
    wrist_seeds.insert(wrist_seeds.begin(), *request.wrist_seed);
  }

  IkSolution best;
  double best_cost = std::numeric_limits<double>::infinity();
  Vec best_v = Vec::Zero();
  int total_iterations = 0;
  for (const auto& wrist : wrist_seeds) {
    Vec v = seedFor(wrist);
    Eigen::VectorXd r = residual(v);
    double cost = r.squaredNorm();
    double lambda = 1e-3;
    for (int it = 0; it < o.max_iterations; ++it) {
      ++total_iterations;
      const auto [pos_err, ori_err] = errors(v);
      if (pos_err <= o.position_tolerance_m && ori_err <= o.orientation_tolerance_rad) break;
      // Numeric Jacobian (central differences); a variable pinned at a bound by the step still
      // gets its column, the clamp below keeps the step feasible.
      Eigen::MatrixXd J(n_res, kVars);
      for (int k = 0; k < kVars; ++k) {
        const double h = 1e-6;
        Vec vp = v, vm = v;
        vp[k] += h;
        vm[k] -= h;
        J.col(k) = (residual(vp) - residual(vm)) / (2 * h);
      }
      const Eigen::MatrixXd JtJ = J.transpose() * J;
      const Eigen::VectorXd g = J.transpose() * r;
      bool improved = false;
      const double cost_before = cost;
      for (int tries = 0; tries < 10 && !improved; ++tries) {
        Eigen::MatrixXd A = JtJ;
        A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-9).matrix();
        const Vec step = A.ldlt().solve(-g);
        const Vec candidate = clampTo(v + step, b);
        const Eigen::VectorXd rc = residual(candidate);
        const double c = rc.squaredNorm();
        if (c < cost) {
          v = candidate, r = rc, cost = c;
          lambda = std::max(lambda / 3, 1e-9);
          improved = true;
        } else {
          lambda *= 4;
        }
      }
      if (!improved) break;  // a local minimum (or a bound) stops this seed
      if (cost_before - cost < 1e-12) break;  // stalled: progress below 1 um^2 per iteration
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_v = v;
    }
    const auto [pos_err, ori_err] = errors(v);
    if (pos_err <= o.position_tolerance_m && ori_err <= o.orientation_tolerance_rad) break;
  }

  best.iterations = total_iterations;
  best.base_translation_m = best_v[0];
  best.base_rotation_rad = best_v[1];
  best.joints = jointsOf(best_v);
  const auto [pos_err, ori_err] = errors(best_v);
  best.position_error_m = pos_err;
  best.orientation_error_rad = ori_err;
  if (pos_err <= o.position_tolerance_m && ori_err <= o.orientation_tolerance_rad) {
    best.status = IkStatus::ok;
    return best;
  }
  // Why not: the remaining error in the moved base's frame, against the limits that bind.
  const Eigen::Isometry3d T = graspPose(best_v[0], best_v[1], best.joints);
  const Eigen::Isometry3d T_base_moved =
      Eigen::Translation3d(best_v[0], 0, 0) * Eigen::AngleAxisd(best_v[1], Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d e = T_base_moved.linear().transpose() * (target - T.translation());
  const double tol = o.position_tolerance_m;
  const double at_bound = 1e-6;
  std::ostringstream msg;
  msg.precision(3);
  if (pos_err > tol) {
    if (best_v[2] >= b.hi[2] - at_bound && e.z() > tol) {
      best.status = IkStatus::too_high;
      msg << "target is " << e.z() << " m above the highest grasp point (lift at " << b.hi[2] << " m)";
    } else if (best_v[2] <= b.lo[2] + at_bound && e.z() < -tol) {
      best.status = IkStatus::too_low;
      msg << "target is " << -e.z() << " m below the lowest grasp point (lift at " << b.lo[2] << " m)";
    } else if (best_v[3] >= b.hi[3] - at_bound && e.y() < -tol) {
      best.status = IkStatus::too_far;
      best.beyond_m = -e.y();
      msg << "target is " << -e.y() << " m beyond the fully extended arm (" << b.hi[3] << " m)";
    } else if (best_v[3] <= b.lo[3] + at_bound && e.y() > tol) {
      best.status = IkStatus::too_close;
      msg << "target is " << e.y() << " m inside the retracted arm's reach";
    } else {
      best.status = IkStatus::no_solution;
      msg << "no joint values within limits reach the target (best error " << pos_err << " m)";
    }
  } else {
    best.status = IkStatus::orientation_unreachable;
    msg << "position reached, orientation off by " << ori_err << " rad";
  }
  best.message = msg.str();
  return best;
}

}  // namespace okrobot::model
