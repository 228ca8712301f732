// The plan preview: two queries, two base placements within the arm's reach, two A* paths. Every
// expected failure ends its leg with a reason string; only bad options and maps without
// embeddings throw (from the query and planner constructors), as the header says.
#include "engine/task/plan_preview.h"

#include <optional>

#include "engine/core/error.h"
#include "engine/mapping/map_builder.h"
#include "engine/model/stretch_ik.h"
#include "engine/perception/perception.h"

namespace okrobot::task {

namespace {

/// The reason a stop token gives, or "" when it has not stopped.
std::string stopReason(const StopToken* stop) {
  if (!stop) return {};
  switch (stop->reason()) {
    case StopReason::none: return {};
    case StopReason::requested: return planning::toString(planning::PlanReason::canceled);
    case StopReason::deadline: return planning::toString(planning::PlanReason::timed_out);
  }
  return {};
}

/// Query `text`; fills leg.text, leg.query and (when found) returns the chosen candidate.
const query::Candidate* queryLeg(PlanLeg& leg, const mapping::MapResult& map, const perception::TextEncoder& encoder,
                                 const std::string& text, const query::QueryOptions& options) {
  leg.text = text;
  leg.query = query::runQuery(map.voxels, encoder, text, options);
  if (leg.query.status != query::QueryStatus::found || leg.query.candidates.empty()) {
    // ambiguous or not_found: the person (or script) has to say which one, or nothing is there.
    leg.reason = leg.query.status == query::QueryStatus::found ? "not_found" : query::statusName(leg.query.status);
    return nullptr;
  }
  return &leg.query.candidates.front();
}

void checkOptions(const PlanPreviewOptions& options) {
  if (options.max_placement_candidates < 1 || options.max_placement_candidates > 10000)
    throw Error(Code::invalid_argument,
                "max_placement_candidates must be within 1..10000, got " + std::to_string(options.max_placement_candidates),
                "max_placement_candidates");
  if (!(options.drop_clearance_m >= 0 && options.drop_clearance_m <= 1.0))
    throw Error(Code::invalid_argument,
                "drop_clearance_m must be within 0..1 m, got " + std::to_string(options.drop_clearance_m), "drop_clearance_m");
}

}  // namespace

PlanLeg planLeg(const mapping::MapResult& map, const planning::PathPlanner& planner, const model::StretchIk& ik,
                const Eigen::Vector3d& target_map, const Pose2D& start, const PlanPreviewOptions& options,
                const StopToken* stop) {
  (void)map;  // the planner holds the view of map.grid; kept in the signature for callers' symmetry
  checkOptions(options);
  PlanLeg leg;
  leg.target = target_map;
  if (const std::string why = stopReason(stop); !why.empty()) {
    leg.reason = why;
    return leg;
  }
  if (!target_map.allFinite() || !std::isfinite(start.x) || !std::isfinite(start.y) || !std::isfinite(start.yaw))
    throw Error(Code::invalid_argument, "target and start must be finite", "start");
  leg.placement = planning::placeBaseWithinReach(planner.view(), target_map, start, ik, options.placement,
                                                 options.max_placement_candidates);
  if (!leg.placement.ok()) {
    leg.reason = planning::toString(leg.placement.placement.reason);
    return leg;
  }
  if (const std::string why = stopReason(stop); !why.empty()) {
    leg.reason = why;
    return leg;
  }
  leg.path = planner.plan(start, leg.placement.placement.pose, stop);
  if (!leg.path.ok()) leg.reason = planning::toString(leg.path.reason);
  return leg;
}

mapping::ObstacleGrid narrowGrid(const mapping::ObstacleGrid& grid) {
  mapping::ObstacleGrid out = grid;
  if (grid.inflation_radius > kNarrowInflation) {
    out.inflated = mapping::inflateObstacles(grid, kNarrowInflation);
    out.inflation_radius = kNarrowInflation;
    out.largest_free_region_cells = mapping::largestFreeRegion(out.inflated, out.width, out.height);
  }
  return out;
}

bool nowhereToStand(const std::string& reason) {
  return reason == planning::toString(planning::PlanReason::target_out_of_reach) ||
         reason == planning::toString(planning::PlanReason::no_free_cell_near_target);
}

bool noWayOrStand(const std::string& reason) {
  return nowhereToStand(reason) || reason == planning::toString(planning::PlanReason::goal_unreachable);
}

bool answersAlike(const query::QueryResult& answer, std::size_t k) {
  if (k >= answer.candidates.size()) return false;
  if (k == 0) return true;
  if (answer.status != query::QueryStatus::found || answer.parsed.relation == query::Relation::none) return false;
  const query::Candidate& first = answer.candidates.front();
  const query::Candidate& c = answer.candidates[k];
  return c.score >= answer.threshold && first.anchor_distance >= 0 && c.anchor_distance >= 0 &&
         c.anchor_distance <= first.anchor_distance + kRelationSlack;
}

namespace {

/// The map's planner, and the one through narrow passages (built when first needed).
struct Planners {
  const mapping::MapResult& map;
  const planning::PathPlanner& own;
  const PlanPreviewOptions& options;
  std::optional<mapping::MapResult> narrow_map;
  std::optional<planning::PathPlanner> narrow;
  std::optional<VoxelOccupancy> occupied;

  const VoxelOccupancy& occupancy() {
    if (!occupied) occupied.emplace(map.voxels);
    return *occupied;
  }

  /// The leg to `target` with the map's inflation; where that finds no way or no stand, through
  /// narrow passages to a stand the map's inflation allows.
  PlanLeg leg(const model::StretchIk& ik, const Eigen::Vector3d& target, const Pose2D& start, const StopToken* stop) {
    PlanLeg out = planLeg(map, own, ik, target, start, options, stop);
    if (!noWayOrStand(out.reason) || map.grid.inflation_radius <= kNarrowInflation) return out;
    if (!narrow) {
      narrow_map.emplace();
      narrow_map->grid = narrowGrid(map.grid);
      narrow.emplace(narrow_map->grid, options.path);
    }
    PlanPreviewOptions o = options;
    o.placement.stand_states = map.grid.inflated.data();
    PlanLeg through = planLeg(*narrow_map, *narrow, ik, target, start, o, stop);
    return through.ok() ? through : out;
  }
};

/// The leg to the first candidate whose placement is found, among those that answer the query
/// alike (answersAlike), from the first: "the toy near the remote" is either toy near it, and
/// the nearer one may lie mid-bed. `target` gives a candidate's target point.
/// Its `reach` from the base goal to that candidate's box.
template <typename TargetOf>
PlanLeg planAlike(PlanLeg queried, Planners& planners, const model::StretchIk& ik, const Pose2D& start,
                  const StopToken* stop, TargetOf target) {
  PlanLeg first;
  std::size_t chosen = 0;
  for (std::size_t k = 0; answersAlike(queried.query, k); ++k) {
    PlanLeg leg = planners.leg(ik, target(queried.query.candidates[k]), start, stop);
    if (k == 0) first = leg;
    if (!nowhereToStand(leg.reason)) {
      if (k > 0 && !leg.ok()) break;  // the first's reason says more than a later one's
      first = std::move(leg);
      chosen = k;
      break;
    }
  }
  if (first.placement.ok()) {
    const query::Candidate& c = queried.query.candidates[chosen];
    ReachGeometry geometry;
    geometry.arm_x_m = planners.options.placement.arm_x_offset_m;
    first.reach = reachView(planners.occupancy(), first.placement.placement.pose,
                            Eigen::AlignedBox3d(c.min.cast<double>(), c.max.cast<double>()), geometry);
  }
  first.text = std::move(queried.text);
  first.query = std::move(queried.query);
  return first;
}

}  // namespace

double dropHeight(double top_z, double clearance_m, const model::StretchIk& ik) {
  const double wanted = top_z + clearance_m;
  const auto reaches = [&](double z) { return ik.solve({Eigen::Vector3d(0, -0.35, z), std::nullopt}).ok(); };
  if (reaches(wanted)) return wanted;
  for (double z = wanted - 0.02; z >= top_z + kMinDropClearance - 1e-9; z -= 0.02)
    if (reaches(z)) return z;
  return wanted;
}

Eigen::Vector3d dropTarget(const query::Candidate& receptacle, double clearance_m, const model::StretchIk& ik) {
  return {receptacle.center.x(), receptacle.center.y(), dropHeight(receptacle.max.z(), clearance_m, ik)};
}

PlanPreview previewPickDrop(const mapping::MapResult& map, const perception::TextEncoder& encoder,
                            const model::StretchIk& ik, const std::string& pick, const std::string& place,
                            const Pose2D& start, const PlanPreviewOptions& options, const StopToken* stop) {
  checkOptions(options);
  if (map.voxels.embedding_dim <= 0)
    throw Error(Code::conflict,
                "the map has no embeddings (built with perception backend '" + map.perception.backend +
                    "'): rebuild it with a semantic backend to plan by text",
                "map");
  // Throws invalid_argument for an inconsistent grid or bad path options.
  const planning::PathPlanner planner(map.grid, options.path);
  Planners planners{map, planner, options, std::nullopt, std::nullopt, std::nullopt};
  PlanPreview out;

  // Pick: the best candidate's centre is where the grasp centre goes.
  if (queryLeg(out.pick, map, encoder, pick, options.query))
    out.pick = planAlike(std::move(out.pick), planners, ik, start, stop,
                         [](const query::Candidate& c) { return c.center.cast<double>(); });

  // Place: the drop point over the receptacle's top (its centre in x, y; top + clearance in z),
  // from the pick base goal (or from `start` when the pick leg has none).
  // (A leg without a target has a default, meaningless placement: check the target first.)
  const Pose2D place_start = out.pick.target && out.pick.placement.ok() ? out.pick.placement.placement.pose : start;
  if (queryLeg(out.place, map, encoder, place, options.query))
    out.place = planAlike(std::move(out.place), planners, ik, place_start, stop,
                          [&](const query::Candidate& c) { return dropTarget(c, options.drop_clearance_m, ik); });
  return out;
}

}  // namespace okrobot::task
