// Interim planLeg until the plan branch's plan_preview.cpp lands (deleted at that merge).
#include "engine/model/stretch_ik.h"
#include "engine/task/plan_preview.h"

namespace okrobot::task {

PlanLeg planLeg(const mapping::MapResult&, const planning::PathPlanner& planner, const model::StretchIk& ik,
                const Eigen::Vector3d& target_map, const Pose2D& start, const PlanPreviewOptions& options,
                const StopToken* stop) {
  PlanLeg leg;
  leg.target = target_map;
  leg.placement = planning::placeBaseWithinReach(planner.view(), target_map, start, ik, options.placement,
                                                 options.max_placement_candidates);
  if (!leg.placement.ok()) {
    leg.reason = planning::toString(leg.placement.placement.reason);
    return leg;
  }
  leg.path = planner.plan(start, leg.placement.placement.pose, stop);
  leg.reason = leg.path.ok() ? "ok" : planning::toString(leg.path.reason);
  return leg;
}

}  // namespace okrobot::task
