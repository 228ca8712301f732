#pragma once
/// Arm motion plans in joint space (lift, arm extension, wrist yaw/pitch/roll) with OMPL, the
/// paper's open problem "grasp proposals, not grasp plans". Validity is ArmCollisionChecker
/// (joint limits + the moving links' shapes against a point set); the planner is chosen by name
/// from armPlannerRegistry() ("planning.arm": rrtconnect, prm); every plan has a time budget and
/// a StopToken. OMPL types stay inside arm_planner.cpp.

#include <memory>
#include <string>
#include <vector>

#include "engine/core/registry.h"
#include "engine/core/stop_token.h"
#include "engine/model/stretch_model.h"
#include "engine/planning/arm_collision.h"

namespace okrobot::planning {

/// The joints an arm plan moves, in state-vector order.
const std::vector<std::string>& armPlanJoints();

/// Outcome of an arm plan. Only `ok` carries a path.
enum class ArmPlanStatus {
  ok,
  start_invalid,  ///< the start configuration is outside the limits or in collision
  goal_invalid,   ///< the goal configuration is outside the limits or in collision
  no_plan,        ///< the budget ran out without an exact solution
  canceled,       ///< the stop token was asked to stop
};

/// Stable name ("ok", "start_invalid", ...).
std::string toString(ArmPlanStatus status);

/// What to plan. Joints absent from start/goal count as 0 (lift 0 m, arm retracted, wrist 0).
struct ArmPlanRequest {
  model::JointValues start;
  model::JointValues goal;
  double time_budget_s = 1.0;  ///< OMPL's solve time (seconds), also bounded by the stop token
  /// Collision checks along each motion at most this far apart in joint space (Euclidean over
  /// metres and radians). 5 mm moves no point of the arm more than ~5 mm (the wrist's lever is
  /// under 0.3 m), well inside the checker's 2 cm margin, so a motion checked this way is clear of
  /// the points everywhere in between with at least margin - 2.5 mm to spare.
  double check_step = 0.005;
  bool simplify = true;  ///< shortcut the path afterwards (within the remaining budget)
};

/// A joint-space path from start to goal (both included), every state valid and every motion
/// checked every check_step.
struct ArmPlan {
  ArmPlanStatus status = ArmPlanStatus::no_plan;
  std::vector<model::JointValues> waypoints;
  double planning_s = 0;  ///< wall time of the call
  std::string planner;    ///< registry name
  std::string message;    ///< for non-ok results: why (the checker's reason for invalid ends)
  bool ok() const noexcept { return status == ArmPlanStatus::ok; }
};

/// A joint-space arm planner. Implementations are stateless between calls; plan() may be called
/// from several threads on one instance.
class ArmPlanner {
 public:
  virtual ~ArmPlanner() = default;
  /// Plans; expected failures are statuses, never exceptions. Throws Error(Code::invalid_argument)
  /// for a non-positive budget or check step.
  virtual ArmPlan plan(const ArmPlanRequest& request, const StopToken& stop) const = 0;
  virtual std::string name() const = 0;
};

/// Name -> arm planner over a model and a checker (both must outlive the planner):
/// "rrtconnect" (OMPL RRTConnect, the default), "prm" (OMPL PRM, roadmap rebuilt per call).
const Registry<ArmPlanner, const model::StretchModel&, const ArmCollisionChecker&>& armPlannerRegistry();

}  // namespace okrobot::planning
