#include "engine/planning/grid_view.h"

#include <cmath>

#include "engine/core/error.h"

namespace okrobot::planning {

std::string toString(PlanReason reason) {
  switch (reason) {
    case PlanReason::ok: return "ok";
    case PlanReason::start_outside_grid: return "start_outside_grid";
    case PlanReason::start_blocked: return "start_blocked";
    case PlanReason::goal_outside_grid: return "goal_outside_grid";
    case PlanReason::goal_blocked: return "goal_blocked";
    case PlanReason::goal_unreachable: return "goal_unreachable";
    case PlanReason::no_free_cell_near_target: return "no_free_cell_near_target";
    case PlanReason::target_out_of_reach: return "target_out_of_reach";
    case PlanReason::canceled: return "canceled";
    case PlanReason::timed_out: return "timed_out";
  }
  return "unknown";
}

namespace {

// A view of `states` (one of the grid's cell vectors, named `field`) with the grid's geometry.
GridView viewOver(const mapping::ObstacleGrid& grid, const std::vector<mapping::CellState>& states,
                  const std::string& field) {
  if (grid.width < 0 || grid.height < 0 ||
      states.size() != static_cast<std::size_t>(grid.width) * static_cast<std::size_t>(grid.height))
    throw Error(Code::invalid_argument,
                "obstacle grid: " + field + " has " + std::to_string(states.size()) + " cells, expected " +
                    std::to_string(grid.width) + " x " + std::to_string(grid.height),
                "grid." + field);
  if (!(grid.resolution > 0) || !std::isfinite(grid.resolution))
    throw Error(Code::invalid_argument, "obstacle grid: resolution must be > 0, got " + std::to_string(grid.resolution),
                "grid.resolution");
  GridView view;
  view.width = grid.width;
  view.height = grid.height;
  view.resolution = grid.resolution;
  view.origin = grid.origin;
  view.states = states.data();
  return view;
}

}  // namespace

GridView GridView::inflatedOf(const mapping::ObstacleGrid& grid) { return viewOver(grid, grid.inflated, "inflated"); }

GridView GridView::cellsOf(const mapping::ObstacleGrid& grid) { return viewOver(grid, grid.cells, "cells"); }

GridCell GridView::cellOf(const Eigen::Vector2d& xy) const {
  const Eigen::Vector2d q = (xy - origin) / resolution;
  // Clamp before the cast: a far-away (or non-finite) point must not overflow int.
  auto toIndex = [](double v) {
    if (!(v > -1e9)) return -1000000000;
    if (!(v < 1e9)) return 1000000000;
    return static_cast<int>(std::floor(v));
  };
  return {toIndex(q.x()), toIndex(q.y())};
}

}  // namespace okrobot::planning
