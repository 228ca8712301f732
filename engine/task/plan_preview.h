#pragma once
/// The plan of a pick-and-drop job on a map, without a robot: both targets (queries), both base
/// goals (placement within the arm's reach), both paths (A*). What `POST /api/v1/maps/{id}/plan`
/// answers, what `okrobot bench plan` measures, and the first plan runPickDrop drives.
/// Pure function of its inputs; thread-safe.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/core/pose2d.h"
#include "engine/core/stop_token.h"
#include "engine/planning/base_placement.h"
#include "engine/planning/path_planner.h"
#include "engine/query/query.h"
#include "engine/task/clearance.h"

namespace okrobot::mapping {
struct MapResult;
struct ObstacleGrid;
}
namespace okrobot::perception {
class TextEncoder;
}
namespace okrobot::model {
class StretchIk;
}

namespace okrobot::task {

/// Knobs of a preview.
struct PlanPreviewOptions {
  query::QueryOptions query;
  planning::BasePlacementOptions placement;
  planning::PathPlannerOptions path;
  std::size_t max_placement_candidates = 20;  ///< placeBaseWithinReach's IK budget, 1..10000
  /// The place leg's target: this far (metres, 0..1) above the top of the receptacle's voxels,
  /// where the drop happens (REFERENCE step 9: 0.2 m over the highest point).
  double drop_clearance_m = 0.2;
};

/// One leg of the plan: the target, where to stand, how to get there.
struct PlanLeg {
  std::string text;                        ///< the query
  query::QueryResult query;                ///< its answer (candidates best first)
  std::optional<Eigen::Vector3d> target;   ///< map frame: the chosen candidate's centre
  planning::ReachablePlacement placement;  ///< base goal (map frame) and the IK at it
  planning::BasePath path;                 ///< from the previous pose to the base goal (map frame)
  /// From the base goal (when found): the arm's and the head camera's straight lines to the
  /// target's box through the map's voxels (reachView). Not clear: the target is behind an
  /// obstacle from there (a shelf's side panel, a cupboard's front), which IK alone cannot see.
  std::optional<ReachView> reach;
  bool behindObstacle() const noexcept { return reach && !reach->clear(); }
  /// "ok", or why this leg cannot be done: a query status (not_found, ambiguous) or a planning
  /// reason (start_blocked, goal_unreachable, no_free_cell_near_target, target_out_of_reach, ...).
  std::string reason = "ok";
  bool ok() const noexcept { return reason == "ok"; }
};

/// The whole preview. `pick.path` starts at `start`; `place.path` starts at the pick base goal
/// (at `start` when the pick leg found no base goal, so that a preview still shows the place leg).
struct PlanPreview {
  PlanLeg pick;
  PlanLeg place;
  bool ok() const noexcept { return pick.ok() && place.ok(); }
};

/// Where `target_map` can be reached from, and the path there from `start` (map frame). Fills
/// placement, path and reason of a leg whose target is known (runPickDrop's re-plans use it).
PlanLeg planLeg(const mapping::MapResult& map, const planning::PathPlanner& planner, const model::StretchIk& ik,
                const Eigen::Vector3d& target_map, const Pose2D& start, const PlanPreviewOptions& options,
                const StopToken* stop = nullptr);

/// The narrow passage's inflation (metres): the map's 0.2 m disc less the cells exactly 0.2 m
/// away along a row or column. A gap of four free 10 cm cells (0.4-0.6 m between the true
/// surfaces: a chair and a fridge, a table and a wall) keeps its middle two, which 0.2 m closes;
/// the Stretch's base is 0.33 m wide. Used only where the map's own inflation finds no way (or
/// no stand) and never for the stand itself.
inline constexpr double kNarrowInflation = 0.19;

/// `grid` with its obstacles inflated by kNarrowInflation (the same grid when the map's own
/// inflation is no wider).
mapping::ObstacleGrid narrowGrid(const mapping::ObstacleGrid& grid);

/// Whether a leg's reason says there is no stand within the arm's reach (target_out_of_reach,
/// no_free_cell_near_target).
bool nowhereToStand(const std::string& reason);

/// Whether a leg's reason says the map gave it no way or no stand (a narrower passage may).
bool noWayOrStand(const std::string& reason);

/// A relation's later candidates: at most this much farther (metres) from the anchor than the first.
inline constexpr float kRelationSlack = 0.25f;

/// Whether candidate `k` of a found answer answers it as well as the first: for a relation ("the
/// toy near the remote"), one that scores above the threshold and stands to the anchor within
/// kRelationSlack of the first (the words fit both; the method's nearest pair only ranks them);
/// without a relation only the first (the rest look less like the words). Where the first has
/// nowhere to stand within the arm's reach, the preview and the job turn to the next of these.
bool answersAlike(const query::QueryResult& answer, std::size_t k);

/// A drop over a high receptacle is made at least this far (metres) over its top: a held object
/// hangs up to ~8 cm under the grasp centre.
inline constexpr double kMinDropClearance = 0.1;

/// The height (z, the frame of `top_z`, floor at 0) to drop at over a receptacle whose top is at
/// `top_z`: `clearance_m` over it, or, where the gripper cannot get that high (a receptacle on a
/// high shelf; `ik`'s position-only solve 0.35 m out on the arm's side), the highest it reaches in
/// 2 cm steps down to kMinDropClearance over the top (below that, `clearance_m` stands and IK says
/// why it is out of reach).
double dropHeight(double top_z, double clearance_m, const model::StretchIk& ik);

/// The place leg's IK target over a receptacle candidate (map frame): its centre in x, y and
/// dropHeight(candidate.max.z, clearance_m, ik) in z.
Eigen::Vector3d dropTarget(const query::Candidate& receptacle, double clearance_m, const model::StretchIk& ik);

/// Query `pick` and `place` over `map` with `encoder`, then plan both legs from `start` (map
/// frame). Ambiguous or not-found answers end the leg with that reason (no target). The pick
/// target is the best candidate's centre, the place target dropTarget(best candidate). Throws only
/// for invalid options or text (Error(Code::invalid_argument)) or a map without embeddings
/// (Error(Code::conflict)).
PlanPreview previewPickDrop(const mapping::MapResult& map, const perception::TextEncoder& encoder,
                            const model::StretchIk& ik, const std::string& pick, const std::string& place,
                            const Pose2D& start, const PlanPreviewOptions& options = {},
                            const StopToken* stop = nullptr);

}  // namespace okrobot::task
