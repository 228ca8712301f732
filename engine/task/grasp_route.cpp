#include "engine/task/grasp_route.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "engine/planning/arm_planner.h"
#include "engine/task/clearance.h"

namespace okrobot::task {

namespace {

std::string fmt(double value) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << value;
  return s.str();
}

/// How many of the ranked side grasps are tried again tilted down when none is clear level.
constexpr std::size_t kTiltedDownGrasps = 3;
/// How many of the ranked grasps choose() tries first for a direct route (no OMPL plan).
constexpr std::size_t kDirectFirst = 8;
/// How route() says the approach is blocked, and blocked by a finger.
constexpr char kApproachBlocked[] = "approach the object: ";
constexpr char kFingerOnApproach[] = "approach the object: link_gripper_finger";

std::string fmtPoint(const Eigen::Vector3d& p) { return "(" + fmt(p.x()) + ", " + fmt(p.y()) + ", " + fmt(p.z()) + ")"; }

model::IkOptions slidingBase() {
  model::IkOptions o;
  o.max_base_translation_m = 0.3;
  o.max_base_rotation_rad = 1e-4;
  return o;
}

model::IkOptions lockedBase() {
  model::IkOptions o;
  o.max_base_translation_m = 1e-4;
  o.max_base_rotation_rad = 1e-4;
  return o;
}

}  // namespace

Eigen::Isometry3d planarPose(const Pose2D& pose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(pose.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose.x, pose.y, 0);
  return T;
}

std::vector<std::pair<std::string, double>> jointTargets(const model::JointValues& joints) {
  std::vector<std::pair<std::string, double>> out;
  for (const char* name : {"joint_lift", "joint_arm", "joint_wrist_yaw", "joint_wrist_pitch", "joint_wrist_roll"})
    if (const auto it = joints.find(name); it != joints.end()) out.emplace_back(name, it->second);
  return out;
}

GraspRouter::GraspRouter(const model::StretchModel& model, GraspRouteOptions options)
    : model_(model),
      options_(std::move(options)),
      ik_(model),
      locked_ik_(model, lockedBase()),
      sliding_ik_(model, slidingBase()) {
  // The grasp centre is fixed to the gripper's body: any posture gives the same rotation.
  body_to_grasp_center_ = model.relativePose("link_gripper_s3_body", "link_grasp_center", model::JointValues{}).linear();
  base_box_ = model.linkBox("base_link");
  if (!base_box_.isEmpty()) {
    base_box_.min() -= Eigen::Vector3d::Constant(0.01);
    base_box_.max() += Eigen::Vector3d::Constant(0.01);
  }
}

namespace {
/// Leans of an out-of-reach top-down grasp towards the robot, radians from vertical.
constexpr double kLeans[] = {0.3, 0.5, 0.7, 0.9};
/// The most lastIkBeyond() searches: a base that far nearer is another stand altogether.
constexpr double kFarthestShortfall = 0.4;
/// Tips of an out-of-reach top-down grasp straight outward, radians from vertical, while the jaw
/// axis, which tips with the gripper, stays within kMaxJawTilt of level.
constexpr double kTips[] = {0.1, 0.175, 0.25, 0.35, 0.5};
/// Where the pre-grasp stands back along the approach: 0.20 m as the method does, nearer where IK
/// cannot reach that (a top-down grasp on a high counter puts it above the lift's top).
constexpr double kStandoffs[] = {0.20, 0.16, 0.12};
/// Nearer still where the pre-grasp itself meets something (the board over a shelf's object, a
/// TV screen over the stand's): still behind the approach's 0.08 m waypoint.
constexpr double kNearStandoffs[] = {0.12, 0.10};
/// At 0.25 rad (14 degrees) the pads closed on a 5 cm wide remote stand 1.2 cm apart in height,
/// within its 2.2 cm sides, and well inside a rubber pad's friction cone.
constexpr double kMaxJawTilt = 0.25;
}  // namespace

std::optional<SolvedGrasp> GraspRouter::solve(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world) const {
  if (auto plan = solveLevel(g, T_base_world)) return SolvedGrasp{g, std::move(*plan)};
  if (g.approach.z() < -0.8) {
    if (auto leant = solveLeaning(g, T_base_world, 0.0)) return leant;
    return solveTipped(g, T_base_world);
  }
  if (std::abs(g.approach.z()) > 0.5 || g.center.z() < 0.9) return std::nullopt;
  // Tilted up about the jaw axis (the wrist pitched up, coming from a little below: the pitch's
  // 0.23 m lever gains up to ~10 cm).
  for (const double tilt : {0.15, 0.3, 0.45}) {
    manipulation::Grasp t = g;
    const Eigen::AngleAxisd up(tilt, g.closing.normalized()), down(-tilt, g.closing.normalized());
    t.approach = (up * g.approach).z() > (down * g.approach).z() ? up * g.approach : down * g.approach;
    manipulation::finishGrasp(t);
    if (auto plan = solveLevel(t, T_base_world)) return SolvedGrasp{t, std::move(*plan)};
  }
  return std::nullopt;
}

std::optional<SolvedGrasp> GraspRouter::solveLeaning(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world,
                                                     double more_than) const {
  // Pointing down, the wrist's end is 0.64 m from base_link at full extension and the grasp
  // centre at most 0.96 m high: a flat object far across a bed, or on a counter with no room
  // above it for the pre-grasp. Leaning the gripper towards the robot about its jaw axis gains
  // both (level it reaches 0.2 m farther and 0.25 m higher); the least lean that reaches. Only
  // where the lean points from the robot to the object: a jaw axis along the arm would lean it
  // sideways, which gains nothing.
  const Eigen::Vector3d base_world = T_base_world.inverse().translation();
  Eigen::Vector2d out = (g.center - base_world).head<2>();
  if (out.norm() < 1e-6) return std::nullopt;
  out.normalize();
  const IkFailure first_failure = last_failure_;
  for (const double lean : kLeans) {
    if (lean <= more_than + 1e-9) continue;
    manipulation::Grasp t = g;
    const Eigen::AngleAxisd plus(lean, g.closing.normalized()), minus(-lean, g.closing.normalized());
    const Eigen::Vector3d a_plus = plus * g.approach, a_minus = minus * g.approach;
    t.approach = a_plus.head<2>().dot(out) > a_minus.head<2>().dot(out) ? a_plus : a_minus;
    if (t.approach.head<2>().dot(out) < 0.7 * t.approach.head<2>().norm()) break;
    manipulation::finishGrasp(t);
    if (auto plan = solveLevel(t, T_base_world)) return SolvedGrasp{t, std::move(*plan)};
  }
  last_failure_ = first_failure;  // the grasp as proposed: what a person reading it expects
  return std::nullopt;
}

std::optional<SolvedGrasp> GraspRouter::solveTipped(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world) const {
  // A flat object lying across the arm's line, or at a slant to it (a remote along the bed's
  // edge), is closed on along that line, so leaning about the jaw axis swings the gripper
  // sideways. Tipped outward about the line across instead, the wrist comes back towards the
  // robot by the 0.23 m lever's sine and the pre-grasp with it: at 0.25 rad the grasp as a whole
  // reaches 0.72 m out, against 0.69 m pointing down. The jaw axis tips with the gripper, by as
  // much as it lies along the arm's line.
  const Eigen::Vector3d base_world = T_base_world.inverse().translation();
  Eigen::Vector3d out(g.center.x() - base_world.x(), g.center.y() - base_world.y(), 0);
  if (out.norm() < 1e-6) return std::nullopt;
  out.normalize();
  const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(out);
  const double along = std::abs(g.closing.normalized().dot(out));
  const IkFailure first_failure = last_failure_;
  IkFailure farthest;  // the most tipped pre-grasp found too far: the least the base must come nearer
  for (const double tip : kTips) {
    if (std::asin(std::min(1.0, std::sin(tip) * along)) > kMaxJawTilt + 1e-9) break;
    const Eigen::AngleAxisd plus(tip, across), minus(-tip, across);
    const Eigen::AngleAxisd& turn = (plus * g.approach).dot(out) > (minus * g.approach).dot(out) ? plus : minus;
    manipulation::Grasp t = g;
    t.approach = turn * g.approach;
    t.closing = turn * g.closing;
    manipulation::finishGrasp(t);
    if (auto plan = solveLevel(t, T_base_world)) return SolvedGrasp{t, std::move(*plan)};
    if (last_failure_.far) {
      farthest = last_failure_;
      farthest.far_note = "tipped " + fmt(tip) + " rad";
    }
  }
  last_failure_ = farthest.far ? farthest : first_failure;
  far_shortfall_.reset();
  return std::nullopt;
}

double GraspRouter::lastIkBeyond() const {
  if (!last_failure_.far) return last_failure_.beyond_m;
  if (far_shortfall_) return *far_shortfall_;
  // Bisection, to 5 mm, on how far the grasp must come towards the base along the floor.
  const IkFailure failure = last_failure_;
  const manipulation::Grasp& g = failure.far->first;  // (not a structured binding: clang's lambdas cannot capture one)
  const Eigen::Isometry3d& T_base_world = failure.far->second;
  const Eigen::Vector3d base_world = T_base_world.inverse().translation();
  Eigen::Vector3d in(base_world.x() - g.center.x(), base_world.y() - g.center.y(), 0);
  double shortfall = failure.beyond_m;
  if (in.norm() > 1e-6) {
    in.normalize();
    const auto reaches = [&](double nearer) {
      manipulation::Grasp t = g;
      t.center += nearer * in;
      manipulation::finishGrasp(t);
      return solveLevel(t, T_base_world).has_value();
    };
    double lo = 0;
    shortfall = kFarthestShortfall;
    if (reaches(shortfall))
      while (shortfall - lo > 0.005) {
        const double mid = 0.5 * (lo + shortfall);
        (reaches(mid) ? shortfall : lo) = mid;
      }
  }
  last_failure_ = failure;  // the search's own solves leave their failures
  far_shortfall_ = shortfall;
  return shortfall;
}

std::string GraspRouter::lastIkFailure() const {
  if (!last_failure_.far) return last_failure_.message;
  const double beyond = lastIkBeyond();
  return last_failure_.where + ": " + (beyond >= kFarthestShortfall ? "over " : "") + fmt(beyond) +
         " m beyond the fully extended arm" + (last_failure_.far_note.empty() ? "" : ", " + last_failure_.far_note);
}

std::optional<GraspPlan> GraspRouter::solveLevel(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world) const {
  return solveLevel(g, T_base_world, kStandoffs);
}

std::optional<GraspPlan> GraspRouter::solveLevel(const manipulation::Grasp& g, const Eigen::Isometry3d& T_base_world,
                                                 std::span<const double> standoffs) const {
  const Eigen::Vector3d a = (T_base_world.linear() * g.approach).normalized();
  Eigen::Vector3d c = T_base_world.linear() * g.closing;
  c = (c - c.dot(a) * a).normalized();
  Eigen::Matrix3d R_base_body;
  R_base_body.col(0) = c;
  R_base_body.col(1) = a.cross(c);
  R_base_body.col(2) = a;
  const Eigen::Matrix3d R_base_gc = R_base_body * body_to_grasp_center_;
  GraspPlan plan;
  plan.aperture = apertureForWidth(model_, g.width + 2 * options_.finger_clearance_m, kGripperOpen);
  // The pre-grasp the first of `standoffs` back along the approach that IK reaches (the
  // gripper's swept volume was checked over 0.20 m).
  model::IkRequest first;
  first.orientation = R_base_gc;
  model::IkSolution pre;
  for (const double standoff : standoffs) {
    first.position = T_base_world * (g.waypoints.back() - standoff * g.approach.normalized());
    pre = ik_.solve(first);
    plan.standoff = standoff;
    if (pre.ok()) break;
    if (standoff == standoffs.front()) {
      last_failure_ = {"pre-grasp: " + pre.message, pre.beyond_m, std::nullopt, "pre-grasp", ""};
      if (pre.status == model::IkStatus::too_far) last_failure_.far = std::pair(g, T_base_world);
      far_shortfall_.reset();
    }
  }
  if (!pre.ok()) return std::nullopt;
  plan.base_translation = pre.base_translation_m;
  plan.base_rotation = pre.base_rotation_rad;
  plan.waypoints.push_back(pre.joints);
  // The remaining waypoints from the moved base.
  const Eigen::Isometry3d T_moved_base = planarPose({pre.base_translation_m, 0, pre.base_rotation_rad});
  const Eigen::Isometry3d T_new_base_world = T_moved_base.inverse() * T_base_world;
  const Eigen::Matrix3d R_new = T_moved_base.linear().transpose() * R_base_gc;
  // The approach with the base held still; when that cannot follow it (an approach with a
  // component along the base's x, which neither arm nor lift moves along), with the base sliding
  // along its x, one short base move per waypoint.
  for (const bool sliding : {false, true}) {
    std::vector<model::JointValues> approach;
    std::vector<double> slide;
    for (std::size_t k = 1; k < g.waypoints.size(); ++k) {
      model::IkRequest request;
      request.position = T_new_base_world * g.waypoints[k];
      request.orientation = R_new;
      const model::JointValues& before = approach.empty() ? pre.joints : approach.back();
      request.wrist_seed = {before.at("joint_wrist_yaw"), before.at("joint_wrist_pitch"), before.at("joint_wrist_roll")};
      const model::IkSolution s = (sliding ? sliding_ik_ : locked_ik_).solve(request);
      if (!s.ok()) {
        last_failure_ = {};
        far_shortfall_.reset();
        last_failure_.message = "approach waypoint " + std::to_string(k) + " (approach " + fmt(a.x()) + ", " + fmt(a.y()) +
                           ", " + fmt(a.z()) + " in the base frame; base moved " + fmt(pre.base_translation_m) +
                           " m, " + fmt(pre.base_rotation_rad) + " rad" + (sliding ? ", sliding" : "") +
                           "): " + s.message;
        last_failure_.beyond_m = s.beyond_m;
        if (s.status == model::IkStatus::too_far) {
          last_failure_.far = std::pair(g, T_base_world);
          last_failure_.where = "approach waypoint " + std::to_string(k);
        }
        break;
      }
      approach.push_back(s.joints);
      slide.push_back(s.base_translation_m);
    }
    if (approach.size() + 1 != g.waypoints.size()) continue;
    plan.waypoints.insert(plan.waypoints.end(), approach.begin(), approach.end());
    if (sliding) plan.slide = slide;
    return plan;
  }
  return std::nullopt;
}

std::optional<Eigen::Vector3d> GraspRouter::baseSweepHits(const std::vector<Eigen::Vector3d>& obstacles_world,
                                                          const Eigen::Isometry3d& T_base_world, double lo,
                                                          double hi) const {
  if (base_box_.isEmpty()) return std::nullopt;
  const Eigen::AlignedBox3d& box = base_box_;
  const double r = options_.footprint_radius_m + 0.01;
  // The side that leads keeps sweep_margin_m more: seed 8's base backed into a table leg whose
  // voxels lay 4 mm beyond the sweep.
  if (lo < 0) lo -= options_.sweep_margin_m;
  if (hi > 0) hi += options_.sweep_margin_m;
  for (const auto& p : obstacles_world) {
    const Eigen::Vector3d q = T_base_world * p;
    if (q.z() < 0.02) continue;
    // The base's box...
    if (q.z() <= box.max().z() && q.y() >= box.min().y() && q.y() <= box.max().y() &&
        !(q.x() >= box.min().x() && q.x() <= box.max().x()) &&  // (under the box now: noise, the robot)
        q.x() >= box.min().x() + lo && q.x() <= box.max().x() + hi)
      return p;
    // ...and the footprint disc up to the head (the mast, the head and the base's round front:
    // what navigation keeps clear, and what a table top or a counter's overhang meets).
    if (q.z() > options_.footprint_top_m || std::abs(q.y()) > r) continue;
    const double half = std::sqrt(r * r - q.y() * q.y());
    if (std::abs(q.x()) <= half) continue;  // inside the disc now: the robot itself
    if (q.x() + half >= lo && q.x() - half <= hi) return p;
  }
  return std::nullopt;
}

std::string GraspRouter::route(GraspPlan& plan, const std::vector<Eigen::Vector3d>& obstacles_world,
                               const Eigen::Isometry3d& T_base_world, const model::JointValues& current,
                               const StopToken& stop, bool plan_round) const {
  const model::JointValues& pre = plan.waypoints.front();
  const std::vector<std::pair<std::string, double>> lift = {{"joint_lift", pre.at("joint_lift")}};
  const std::vector<std::pair<std::string, double>> wrist = {{"joint_wrist_yaw", pre.at("joint_wrist_yaw")},
                                                             {"joint_wrist_pitch", pre.at("joint_wrist_pitch")},
                                                             {"joint_wrist_roll", pre.at("joint_wrist_roll")}};
  const std::vector<std::vector<ArmMove>> orders = {
      {{lift, "raise the lift"}, {wrist, "unfold the wrist"}, {jointTargets(pre), "move to the pre-grasp"}},
      {{wrist, "unfold the wrist"}, {lift, "raise the lift"}, {jointTargets(pre), "move to the pre-grasp"}},
  };
  plan.to_pre = orders.front();
  plan.pre_grasp_blocked = false;
  if (obstacles_world.empty()) return {};
  // The arm in and the gripper open, as the base's moves and then the arm's start; the obstacles
  // seen from a base at T_base_world.
  model::JointValues start = current;
  start["joint_arm"] = 0.0;
  start["gripper_aperture"] = plan.aperture;
  const auto checkFrom = [&](const Eigen::Isometry3d& T_base_world_now) {
    std::vector<Eigen::Vector3d> points;
    points.reserve(obstacles_world.size());
    for (const auto& p : obstacles_world) points.push_back(T_base_world_now * p);
    return ArmMotionCheck(model_, std::move(points), start);
  };
  if (std::abs(plan.base_translation) > 1e-3) {
    if (const auto hit = baseSweepHits(obstacles_world, T_base_world, std::min(0.0, plan.base_translation),
                                       std::max(0.0, plan.base_translation)))
      return "line up the base: the base would hit a point at " + fmtPoint(*hit);
    // ...and the arm as the line-up carries it (at the lift's height: over the furniture it
    // reaches onto, where a finger met a TV stand's edge on seed 5), 1 cm apart.
    const ArmMotionCheck before = checkFrom(T_base_world);
    const int steps = static_cast<int>(std::ceil(std::abs(plan.base_translation) / 0.01));
    for (int k = 1; k <= steps; ++k)
      if (std::string hit = before.movedBase({plan.base_translation * k / steps, 0, 0}).checkSegment(start, start, true);
          !hit.empty())
        return "line up the base: " + hit;
  }
  // The arm moves from the base pose after the line-up.
  const Eigen::Isometry3d T_new_base_world = planarPose({plan.base_translation, 0, plan.base_rotation}).inverse() * T_base_world;
  const ArmMotionCheck check = checkFrom(T_new_base_world);
  std::string why;
  bool routed = false;
  for (const auto& order : orders) {
    const ArmMotionResult r = check.check(order);
    if (r.clear) {
      plan.to_pre = order;
      routed = true;
      break;
    }
    if (why.empty()) why = r.why;
  }
  if (!routed && !plan_round) return why;
  if (!routed) {
    // Round an obstacle with room to spare where the way allows it, else with the usual margin.
    // A way round passes close to what the camera saw only in part (seed 2's TV screen, shiny,
    // its depth 30 % missing, 6 cm over a cup: the wrist met it).
    const ArmMotionCheck roomy = check.withMargin(options_.route_margin_m);
    planning::ArmPlanRequest request;
    request.start = start;
    request.goal = applyTargets(start, jointTargets(pre));
    request.time_budget_s = options_.arm_plan_budget_s;
    planning::ArmPlan path;
    for (const ArmMotionCheck* with : {&roomy, &check}) {
      path = planning::armPlannerRegistry().create(options_.arm_planner, model_, with->checker())->plan(request, stop);
      if (path.ok() || stop.stopRequested()) break;
    }
    if (!path.ok()) {
      plan.pre_grasp_blocked = path.status == planning::ArmPlanStatus::goal_invalid;
      return why + " (and no planned way round: " + planning::toString(path.status) + ")";
    }
    plan.planned = path.waypoints;
  }
  model::JointValues q = applyTargets(start, jointTargets(pre));
  if (plan.slide.empty()) {
    for (std::size_t k = 1; k < plan.waypoints.size(); ++k) {
      const model::JointValues next = applyTargets(q, jointTargets(plan.waypoints[k]));
      if (std::string hit = check.checkSegment(q, next, true); !hit.empty()) return std::string(kApproachBlocked) + hit;
      q = next;
    }
    return {};
  }
  // The base slides along the approach: its box must pass clear (the arm's check is in the
  // unmoved frame, not this one)...
  double lo = 0, hi = 0;
  for (const double x : plan.slide) lo = std::min(lo, x), hi = std::max(hi, x);
  if (const auto hit = baseSweepHits(obstacles_world, T_new_base_world, lo, hi))
    return "slide the base along the approach: the base would hit a point at " + fmtPoint(*hit);
  // ...and so must the arm, carried by each slide, then moving to the next waypoint from there
  // (as the task makes them: slide, then arm, in turns).
  double slid = 0;
  for (std::size_t k = 1; k < plan.waypoints.size(); ++k) {
    const double to = plan.slide[k - 1];
    const int steps = static_cast<int>(std::ceil(std::abs(to - slid) / 0.01));
    for (int s = 1; s <= steps; ++s) {
      const ArmMotionCheck moved = check.movedBase({slid + (to - slid) * s / steps, 0, 0});
      if (std::string hit = moved.checkSegment(q, q, true); !hit.empty()) return "slide along the approach: " + hit;
    }
    slid = to;
    const model::JointValues next = applyTargets(q, jointTargets(plan.waypoints[k]));
    if (std::string hit = check.movedBase({slid, 0, 0}).checkSegment(q, next, true); !hit.empty())
      return std::string(kApproachBlocked) + hit;
    q = next;
  }
  return {};
}

ChosenGrasp GraspRouter::choose(const std::vector<manipulation::Grasp>& ranked, std::size_t first,
                                const std::vector<Eigen::Vector3d>& obstacles_world,
                                const Eigen::Isometry3d& T_base_world, const model::JointValues& current,
                                const StopToken& stop) const {
  ChosenGrasp out;
  if (ranked.empty()) return out;
  bool plan_round = true;  // false in the first pass: direct routes only
  const auto tryGrasp = [&](std::optional<SolvedGrasp> solved) {
    if (!solved) return false;
    std::string why = route(solved->plan, obstacles_world, T_base_world, current, stop, plan_round);
    // A finger meeting something beside the object on the approach (an apple in a bowl, the
    // bowl's rim): the jaws opened only just wider than the object.
    if (why.starts_with(kFingerOnApproach) && options_.narrow_clearance_m < options_.finger_clearance_m) {
      SolvedGrasp narrow = *solved;
      narrow.plan.aperture =
          apertureForWidth(model_, narrow.grasp.width + 2 * options_.narrow_clearance_m, kGripperOpen);
      if (route(narrow.plan, obstacles_world, T_base_world, current, stop, plan_round).empty()) {
        solved = std::move(narrow);
        why.clear();
      }
    }
    // The pre-grasp itself meets something: nearer along the approach (the same grasp).
    for (const double standoff : kNearStandoffs) {
      if (why.empty() || !solved->plan.pre_grasp_blocked || standoff >= solved->plan.standoff - 1e-9) continue;
      const IkFailure failure = last_failure_;
      std::optional<GraspPlan> nearer = solveLevel(solved->grasp, T_base_world, std::span(&standoff, 1));
      last_failure_ = failure;
      if (!nearer) continue;
      nearer->aperture = solved->plan.aperture;
      if (route(*nearer, obstacles_world, T_base_world, current, stop, plan_round).empty()) {
        solved->plan = std::move(*nearer);
        why.clear();
      }
    }
    if (why.empty()) {
      out.chosen = std::move(solved);
      return true;
    }
    if (out.blocked.empty())
      out.blocked = why + "; the grasp centre at " + fmtPoint(T_base_world * solved->grasp.center) + ", approach " +
                    fmtPoint(T_base_world.linear() * solved->grasp.approach) + " (base frame before the line-up)";
    return false;
  };
  const std::size_t start = std::min(first, ranked.size() - 1);
  // The best few whose moves reach the pre-grasp directly before any whose way there must be
  // planned round an obstacle: a planned way slips past what the camera saw close by (the wrist
  // met seed 2's TV screen, 6 cm over a cup, where a level grasp from the side went straight in).
  // Their IK is kept for the second pass (solve() is deterministic).
  plan_round = false;
  std::vector<std::optional<SolvedGrasp>> solved_first;
  for (std::size_t k = start; k < std::min(ranked.size(), start + kDirectFirst); ++k) {
    solved_first.push_back(solve(ranked[k], T_base_world));
    if (tryGrasp(solved_first.back())) return out;
  }
  out.blocked.clear();
  plan_round = true;
  for (std::size_t k = start; k < ranked.size(); ++k) {
    std::optional<SolvedGrasp> solved =
        k - start < solved_first.size() ? solved_first[k - start] : solve(ranked[k], T_base_world);
    const bool leaning = solved && ranked[k].approach.z() < -0.8 && solved->grasp.approach.z() > -0.8;
    if (tryGrasp(solved)) return out;
    // A top-down grasp leant to reach whose route was blocked (the lower fingertip in the board
    // under a flat object): leaning further brings the fingertips up.
    if (leaning) {
      double lean = std::acos(std::clamp(solved->grasp.approach.dot(ranked[k].approach), -1.0, 1.0));
      while (auto further = solveLeaning(ranked[k], T_base_world, lean)) {
        lean = std::acos(std::clamp(further->grasp.approach.dot(ranked[k].approach), -1.0, 1.0));
        if (tryGrasp(std::move(further))) return out;
      }
    }
  }
  // None clear: the best few side grasps again, tilted down about their jaw axis (coming from a
  // little above): a level approach over the board an object stands on brings the wrist, which
  // hangs below the grasp centre, down to the board; pitched down it passes over.
  for (std::size_t k = start; k < std::min(ranked.size(), start + kTiltedDownGrasps); ++k) {
    const manipulation::Grasp& g = ranked[k];
    if (std::abs(g.approach.z()) > 0.5) continue;
    for (const double tilt : {0.3, 0.5}) {
      manipulation::Grasp t = g;
      const Eigen::AngleAxisd a(tilt, g.closing.normalized()), b(-tilt, g.closing.normalized());
      t.approach = (a * g.approach).z() < (b * g.approach).z() ? a * g.approach : b * g.approach;
      manipulation::finishGrasp(t);
      std::optional<SolvedGrasp> solved;
      if (auto plan = solveLevel(t, T_base_world)) solved = SolvedGrasp{t, std::move(*plan)};
      if (tryGrasp(std::move(solved))) return out;
    }
  }
  return out;
}

namespace {
/// How far beyond a map voxel the camera's depth must read for the voxel to count as seen
/// through: a 5 cm voxel's half-diagonal and the head camera's noise at arm's length.
constexpr double kSeenThroughMargin = 0.08;
/// How much farther round the object's box its map voxels are left out than the camera's points.
constexpr double kVoxelSlack = 0.03;
/// A voxel over one with this many times its points holds the depth noise of that surface.
constexpr std::uint32_t kNoiseTailRatio = 20;
}  // namespace

std::vector<Eigen::Vector3d> graspObstacles(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                                            const mapping::VoxelMap& voxels, const Eigen::Isometry3d& T_world_map,
                                            const Eigen::Vector2d& base_xy) {
  std::vector<Eigen::Vector3d> out;
  const int w = image.depthWidth(), h = image.depthHeight();
  // The object's pixels, grown 2 px (mask edges), and its box (grown 3 cm) from the mask shrunk
  // 2 px: a mask's edge pixels may see past the object (a detector's masks run over by a pixel or
  // two), and one that reads the inside of the bowl an apple lies in would put the box over the
  // bowl's rim and leave the rim out of the obstacles (seed 2's fingers met it).
  std::vector<std::uint8_t> object(mask.size(), 0);
  const auto inMask = [&](int u, int v) {
    const std::size_t k = static_cast<std::size_t>(v) * w + u;
    return u >= 0 && v >= 0 && u < w && v < h && k < mask.size() && mask[k];
  };
  const auto core = [&](int u, int v) {
    for (int dv = -2; dv <= 2; ++dv)
      for (int du = -2; du <= 2; ++du)
        if (!inMask(u + du, v + dv)) return false;
    return true;
  };
  Eigen::AlignedBox3d box, core_box;
  std::vector<double> object_z;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      if (!inMask(u, v)) continue;
      for (int dv = -2; dv <= 2; ++dv)
        for (int du = -2; du <= 2; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu >= 0 && vv >= 0 && uu < w && vv < h) object[static_cast<std::size_t>(vv) * w + uu] = 1;
        }
      const float z = image.depth[static_cast<std::size_t>(v) * w + u];
      if (z > 0.1f && z < 4.0f) {
        const Eigen::Vector3d p = image.T_world_camera * image.intrinsics.unproject(u, v, z);
        box.extend(p);
        if (core(u, v)) core_box.extend(p);
        object_z.push_back(p.z());
      }
    }
  // A mask too thin to have a core (a pen seen end on, a far object) keeps its own box.
  const Eigen::AlignedBox3d whole = box;
  if (!core_box.isEmpty() && (core_box.max() - core_box.min()).head<2>().minCoeff() > 0.01) box = core_box;
  if (std::getenv("OKROBOT_TASK_DEBUG") && !box.isEmpty())  // developers: what is left out as the object
    std::fprintf(stderr, "[task] the object's box %.3f x %.3f x %.3f m (the whole mask's %.3f x %.3f x %.3f)\n",
                 box.sizes().x(), box.sizes().y(), box.sizes().z(), whole.sizes().x(), whole.sizes().y(),
                 whole.sizes().z());
  if (!box.isEmpty()) {
    // Grown sideways and up, not down: what the object stands on (a shelf board, a nightstand
    // top) stays an obstacle for the fingers. Its lowest pixels may be the support's own edge
    // (the mask's dilation): the box starts a centimetre above them.
    box.min() -= Eigen::Vector3d(0.03, 0.03, -0.01);
    box.max() += Eigen::Vector3d::Constant(0.03);
  }
  const auto keep = [&](const Eigen::Vector3d& p) { return p.z() > 0.03 && (box.isEmpty() || !box.contains(p)); };
  // The map's voxels come through the localisation, a few centimetres off where the camera puts
  // things: the object's own voxels are left out over 3 cm more (the camera's points of what is
  // round it stand for what is there).
  Eigen::AlignedBox3d voxel_box = box;
  if (!box.isEmpty()) {
    voxel_box.min().head<2>() -= Eigen::Vector2d::Constant(kVoxelSlack);
    voxel_box.max() += Eigen::Vector3d::Constant(kVoxelSlack);
  }
  const auto keepVoxel = [&](const Eigen::Vector3d& p) {
    return p.z() > 0.03 && (voxel_box.isEmpty() || !voxel_box.contains(p));
  };
  for (int v = 0; v < h; v += 2)
    for (int u = 0; u < w; u += 2) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      if (k < object.size() && object[k]) continue;
      const float z = image.depth[k];
      if (!(z > 0.1f) || z > 3.0f) continue;
      const Eigen::Vector3d p = image.T_world_camera * image.intrinsics.unproject(u, v, z);
      if (keep(p)) out.push_back(p);
    }
  // What the object stands on, under it and round it: the camera does not see the support's top
  // behind and under the object, and the map's 5 cm voxels there are too sparse to stop a
  // fingertip. A sheet of points just under the object's lowest points (their 2nd percentile),
  // over its footprint grown 6 cm, every 1 cm.
  if (!box.isEmpty() && object_z.size() >= 10) {
    const auto low = object_z.begin() + static_cast<std::ptrdiff_t>(object_z.size() / 50);
    std::nth_element(object_z.begin(), low, object_z.end());
    const double support_z = *low - 0.005;
    if (support_z > 0.03)
      for (double x = box.min().x() - 0.03; x <= box.max().x() + 0.03; x += 0.01)
        for (double y = box.min().y() - 0.03; y <= box.max().y() + 0.03; y += 0.01) out.emplace_back(x, y, support_z);
  }
  // A voxel the camera looks through: every depth reading round its pixel lies beyond it by more
  // than a voxel and the depth noise. Where the camera has no reading, or the voxel is out of
  // view, the map stands.
  const Eigen::Isometry3d T_camera_world = image.T_world_camera.inverse();
  const auto seenThrough = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = T_camera_world * p;
    if (q.z() < 0.1) return false;
    const PinholeIntrinsics& K = image.intrinsics;
    const int u = static_cast<int>(std::lround(K.fx * q.x() / q.z() + K.cx));
    const int v = static_cast<int>(std::lround(K.fy * q.y() / q.z() + K.cy));
    if (u < 1 || v < 1 || u >= w - 1 || v >= h - 1) return false;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const float z = image.depth[static_cast<std::size_t>(v + dv) * w + (u + du)];
        if (!(z > 0.1f) || z < q.z() + kSeenThroughMargin) return false;
      }
    return true;
  };
  // A voxel of a few stray points right over a surface's voxel with twenty times more is that
  // surface's depth noise, not something on it (seed 3: two points 5 cm over the kitchen floor,
  // a thousand in the floor's voxel under them, stopped the base's line-up by a fridge; in the task
  // one over 97).
  const double size = voxels.voxel_size > 0 ? voxels.voxel_size : 0.05;
  std::unordered_map<std::int64_t, std::uint32_t> points_near;
  std::vector<std::pair<const mapping::Voxel*, Eigen::Vector3d>> near;  // within 1.5 m, world frame
  for (const auto& voxel : voxels.voxels) {
    const Eigen::Vector3d p = T_world_map * voxel.position.cast<double>();
    const double d = (p.head<2>() - base_xy).norm();
    if (d < 1.5 + size) points_near.emplace(voxelKey(voxel.position.cast<double>(), size), voxel.points);
    if (d < 1.5 && voxel.points > 0) near.emplace_back(&voxel, p);
  }
  const auto noiseOverSurface = [&](const mapping::Voxel& voxel) {
    const auto below = points_near.find(voxelKey(voxel.position.cast<double>() - Eigen::Vector3d(0, 0, size), size));
    return below != points_near.end() && below->second >= kNoiseTailRatio * voxel.points;
  };
  for (const auto& [voxel, p] : near)
    if (keepVoxel(p) && !seenThrough(p) && !noiseOverSurface(*voxel)) out.push_back(p);
  return out;
}

std::vector<model::IkSolution> dropSolutions(const model::StretchModel& model, const model::StretchIk& ik,
                                             const Eigen::Vector3d& point_base,
                                             const std::optional<HeldObject>& held,
                                             const model::JointValues& current) {
  std::vector<model::IkSolution> ways;
  const auto keep = [&](model::IkSolution s) {
    if (s.ok()) ways.push_back(std::move(s));
  };
  if (held) {
    // Aim, see where the object's centre hangs in the solution (the base's line-up included), aim
    // again by what is left; the hang changes little with the aim, so two or three passes settle.
    const auto aimed = [&](model::IkRequest request) {
      Eigen::Vector3d aim = point_base;
      model::IkSolution s;
      for (int pass = 0; pass < 4; ++pass) {
        request.position = aim;
        s = ik.solve(request);
        if (!s.ok()) return s;
        model::JointValues q = current;
        for (const auto& [name, value] : s.joints) q[name] = value;
        const Eigen::Isometry3d T_base_grip =
            planarPose({s.base_translation_m, 0, s.base_rotation_rad}) * model.linkPose("link_grasp_center", q);
        const Eigen::Vector3d hang = T_base_grip.linear() * held->center_in_grip;
        const Eigen::Vector3d next = point_base - Eigen::Vector3d(hang.x(), hang.y(), 0);
        if ((next - aim).norm() < 1e-3) break;
        aim = next;
      }
      return s;
    };
    const auto [yaw, pitch, roll] = held->wrist;
    for (const double wrist_yaw : {yaw, 0.0}) {
      model::JointValues q = current;
      q["joint_wrist_yaw"] = wrist_yaw;
      q["joint_wrist_pitch"] = pitch;
      q["joint_wrist_roll"] = roll;
      model::IkRequest request;
      request.orientation = model.linkPose("link_grasp_center", q).linear();
      request.wrist_seed = std::array<double, 3>{wrist_yaw, pitch, roll};
      keep(aimed(request));
    }
    keep(aimed(model::IkRequest{}));
  }
  keep(ik.solve({point_base, std::nullopt}));
  return ways;
}

}  // namespace okrobot::task
