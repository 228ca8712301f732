#pragma once
/// Where the base should stand to reach a target (REFERENCE step 6), in metric form.
///
/// The public OK-Robot code scores every reachable free cell x, in units of 10 cm cells, as
///   s1 = |x - t|,  s2 = 8 (4 - min(|x - t|, 4)),  s3 = max over non-free cells o with
///   |o - x| <= 1 cell per axis of 8 / max(|x - o|, 1)
/// and stands on the cell with the smallest s1 + s2 + s3. Multiplying every term by 0.1 m/cell
/// gives the same ranking in metres (d = |x - t| and r = |x - o| in metres):
///   distance  = d
///   standoff  = 8 (0.4 - min(d, 0.4))                  (standoff_weight 8, standoff_m 0.4)
///   clearance = max 0.08 / max(r, 0.1) over non-free cells within 0.1 m per axis
///                                                     (clearance_weight_m2 0.08, min 0.1 m)
///   total     = distance + standoff + clearance  ( = 0.1 m * the public score )
/// so the best cells lie about standoff_m from the target, away from obstacles. The window
/// "within 1 cell" becomes "within clearance_window_m (0.1 m) per axis", i.e. the 3 x 3 block at
/// 10 cm cells. Only free cells of the inflated grid that are 8-connected (no corner cutting)
/// to the start cell are candidates. The target is compared in x, y only.
///
/// The base faces so that its arm (the Stretch's -y side) points at the target: yaw = bearing to
/// the target + pi/2 (wrapped into [-pi, pi]; the public code's wrap test `theta < pi` instead of
/// `< -pi` is a bug this avoids), corrected for the arm's x offset in base_link when given.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/core/pose2d.h"
#include "engine/model/stretch_ik.h"
#include "engine/planning/grid_view.h"

namespace okrobot::planning {

/// Score weights (metric, see above) and search limits.
struct BasePlacementOptions {
  double standoff_m = 0.4;            ///< s2's knee: 4 cells
  double standoff_weight = 8.0;       ///< s2's factor (dimensionless)
  double clearance_weight_m2 = 0.08;  ///< s3's numerator: 8 cells * 0.1 m/cell * 0.1 m
  double clearance_min_distance_m = 0.1;
  double clearance_window_m = 0.1;    ///< obstacles within this per axis count (1 cell)
  /// Candidates farther than this from the target are not considered: the arm (0.52 m) plus
  /// the base's half width cannot reach beyond it. None left -> no_free_cell_near_target.
  double max_distance_m = 1.0;
  /// Snap radius for the start cell (metres), as in A*.
  double start_snap_radius_m = 0.5;
  /// x (base_link, metres) of the arm's line of extension: the target is put on that line.
  /// 0 puts it straight along -y from the base origin.
  double arm_x_offset_m = 0.0;
  /// When set (width * height states of the searched grid, which must outlive the search): a
  /// stand must be free here too. A plan through a grid inflated less than the map's (a narrow
  /// passage) still stands where the map's own inflation allows.
  const mapping::CellState* stand_states = nullptr;
};

/// The score of one candidate, metres (see the header comment).
struct PlacementScore {
  double distance_m = 0;
  double standoff = 0;
  double clearance = 0;
  double total = 0;
};

/// The chosen base pose. `pose`, `cell` and `score` are meaningful only when reason == ok.
struct BasePlacement {
  PlanReason reason = PlanReason::ok;
  Pose2D pose;                 ///< map frame: cell centre, yaw with the arm towards the target
  GridCell cell;
  PlacementScore score;
  std::size_t candidates = 0;  ///< reachable free cells within max_distance_m
  bool ok() const noexcept { return reason == PlanReason::ok; }
};

/// The score of standing at `cell` for `target_xy` (map frame), whatever the cell's state.
PlacementScore placementScore(const GridView& grid, const GridCell& cell, const Eigen::Vector2d& target_xy,
                              const BasePlacementOptions& options = {});

/// The best reachable placement for `target_xy`, starting from `start` (its yaw is ignored).
/// Reasons: start_outside_grid, start_blocked, no_free_cell_near_target. Ties (scores equal to
/// the nanometre) go to the lowest (j, i). Throws Error(Code::invalid_argument) only for invalid options.
BasePlacement placeBase(const GridView& grid, const Eigen::Vector2d& target_xy, const Pose2D& start,
                        const BasePlacementOptions& options = {});

/// Every candidate of placeBase, best first, at most `limit` (each with reason ok). Empty with
/// the same reasons as placeBase in `reason_out` when there are none.
std::vector<BasePlacement> rankPlacements(const GridView& grid, const Eigen::Vector2d& target_xy, const Pose2D& start,
                                          const BasePlacementOptions& options, std::size_t limit,
                                          PlanReason* reason_out = nullptr);

/// A placement from which the arm reaches the target.
struct ReachablePlacement {
  BasePlacement placement;   ///< reason: ok, the placeBase reasons, or target_out_of_reach
  model::IkSolution ik;      ///< the solution at that placement (or, on target_out_of_reach, the
                             ///< best candidate's report: too_high, too_far, ...)
  std::size_t tried = 0;     ///< candidates checked with IK
  bool ok() const noexcept { return placement.ok(); }
};

/// The best-scoring placement (in placeBase's order, up to `max_candidates`) from which IK
/// reaches `target_map` (map frame, z up from the floor; base_link sits on the floor) with the
/// grasp centre, position only. target_out_of_reach when none does.
ReachablePlacement placeBaseWithinReach(const GridView& grid, const Eigen::Vector3d& target_map, const Pose2D& start,
                                        const model::StretchIk& ik, const BasePlacementOptions& options = {},
                                        std::size_t max_candidates = 20);

/// Base yaw at `base_xy` that points the arm (-y of base_link, along the line x = arm_x_offset_m)
/// at `target_xy`, in [-pi, pi]. When the target is closer than |arm_x_offset_m| the offset is
/// ignored.
double armFacingYaw(const Eigen::Vector2d& base_xy, const Eigen::Vector2d& target_xy, double arm_x_offset_m = 0.0);

/// Cells 8-connected (no corner cutting) to `start` through passable cells: a width * height
/// mask (1 = reachable). All zero when `start` is not passable.
std::vector<std::uint8_t> reachableFrom(const GridView& grid, const GridCell& start);

}  // namespace okrobot::planning
