#include "engine/planning/path_planner.h"

#include <algorithm>
#include <cmath>

#include "engine/planning/line_of_sight.h"

namespace okrobot::planning {

PathPlanner::PathPlanner(const mapping::ObstacleGrid& grid, const PathPlannerOptions& options)
    : view_(GridView::inflatedOf(grid)), options_(options), proximity_(view_, options.proximity) {}

BasePath PathPlanner::plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop) const {
  BasePath out;
  const GridPath found = searchAStar(view_, view_.cellOf({start.x, start.y}), view_.cellOf({goal.x, goal.y}),
                                     proximity_.function(), options_.search, stop);
  out.reason = found.reason;
  out.expanded = found.expanded;
  if (!found.ok()) return out;
  out.cells = found.cells;
  out.cost = found.cost;
  // Shortcuts keep the clearance the A* path has (the proximity field's distances, capped at
  // its range: beyond that every cell is as good as another).
  const double range = options_.proximity.range_m;
  const auto clearance = [&](const GridCell& c) {
    return view_.inside(c.i, c.j) ? std::min(proximity_.distance(c.i, c.j), range) : range;
  };
  out.smoothed = options_.smooth ? smoothPath(view_, found.cells, clearance) : found.cells;
  out.waypoints = waypointsWithHeadings(view_, out.smoothed, wrapAngle(goal.yaw));
  for (std::size_t k = 1; k < out.waypoints.size(); ++k) out.length_m += distance(out.waypoints[k - 1], out.waypoints[k]);
  return out;
}

std::vector<Pose2D> waypointsWithHeadings(const GridView& grid, const std::vector<GridCell>& cells, double final_yaw) {
  std::vector<Pose2D> out;
  out.reserve(cells.size());
  for (const GridCell& c : cells) {
    const Eigen::Vector2d p = grid.center(c);
    out.push_back({p.x(), p.y(), 0.0});
  }
  for (std::size_t k = 0; k + 1 < out.size(); ++k)
    out[k].yaw = std::atan2(out[k + 1].y - out[k].y, out[k + 1].x - out[k].x);
  if (!out.empty()) out.back().yaw = final_yaw;
  return out;
}

}  // namespace okrobot::planning
