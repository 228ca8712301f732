#include "engine/planning/path_follower.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"

namespace okrobot::planning {

namespace {

void requirePositive(double value, const char* field) {
  if (!(value > 0) || !std::isfinite(value))
    throw Error(Code::invalid_argument,
                std::string("path follower: ") + field + " must be finite and > 0, got " + std::to_string(value),
                field);
}

}  // namespace

PathFollower::PathFollower(std::vector<Pose2D> waypoints, const PathFollowerOptions& options)
    : waypoints_(std::move(waypoints)), options_(options) {
  requirePositive(options.controller.max_linear_mps, "controller.max_linear_mps");
  requirePositive(options.controller.max_angular_radps, "controller.max_angular_radps");
  requirePositive(options.controller.position_tolerance_m, "controller.position_tolerance_m");
  requirePositive(options.waypoint_tolerance_m, "waypoint_tolerance_m");
  tail_m_.assign(waypoints_.size(), 0.0);
  for (std::size_t k = waypoints_.size(); k-- > 1;)
    tail_m_[k - 1] = tail_m_[k] + distance(waypoints_[k - 1], waypoints_[k]);
  // The first waypoint is where the path starts: skip it when it is the robot's own cell, which
  // the planner puts first. A one-waypoint path is driven to directly.
  if (waypoints_.empty()) {
    done_ = true;
  } else {
    current_ = waypoints_.size() > 1 ? 1 : 0;
    controller_.emplace(controllerFor(current_));
  }
}

BaseController PathFollower::controllerFor(std::size_t index) const {
  BaseControllerOptions o = options_.controller;
  if (index + 1 < waypoints_.size()) {
    o.final_yaw = false;
    o.position_tolerance_m = std::max(options_.waypoint_tolerance_m, o.position_tolerance_m);
  }
  return BaseController(waypoints_[index], o);
}

FollowCommand PathFollower::step(const Pose2D& pose) {
  FollowCommand cmd;
  while (!done_) {
    BaseCommand c = controller_->step(pose);
    cmd.waypoint = current_;
    cmd.remaining_m = c.distance_m + tail_m_[current_];
    if (!c.done) {
      const double vmax = options_.controller.max_linear_mps, wmax = options_.controller.max_angular_radps;
      cmd.linear_mps = std::clamp(c.linear_mps, -vmax, vmax);
      cmd.angular_radps = std::clamp(c.angular_radps, -wmax, wmax);
      return cmd;
    }
    if (current_ + 1 >= waypoints_.size()) {
      done_ = true;
      break;
    }
    controller_.emplace(controllerFor(++current_));  // passed: on to the next one this same step
  }
  cmd.waypoint = waypoints_.empty() ? 0 : waypoints_.size() - 1;
  cmd.linear_mps = cmd.angular_radps = 0;
  cmd.remaining_m = 0;
  cmd.done = true;
  return cmd;
}

}  // namespace okrobot::planning
