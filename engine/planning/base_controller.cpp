#include "engine/planning/base_controller.h"

#include <algorithm>
#include <cmath>

namespace okrobot::planning {

BaseController::BaseController(const Pose2D& goal, const BaseControllerOptions& options)
    : goal_(goal), options_(options) {}

BaseCommand BaseController::step(const Pose2D& pose) {
  const BaseControllerGains& g = options_.gains;
  const double dx = goal_.x - pose.x;
  const double dy = goal_.y - pose.y;
  const double dist = std::hypot(dx, dy);
  const BasePhase after_position = options_.final_yaw ? BasePhase::final_yaw : BasePhase::done;
  BaseCommand cmd;
  cmd.distance_m = dist;
  if (phase_ == BasePhase::position) {
    // Error along the current heading: positive when the goal is ahead.
    const double along = dx * std::cos(pose.yaw) + dy * std::sin(pose.yaw);
    // Error across the heading: what driving straight cannot remove.
    const double lateral = -dx * std::sin(pose.yaw) + dy * std::cos(pose.yaw);
    const bool on_heading_line = std::abs(lateral) <= options_.position_tolerance_m * g.fine_lateral_fraction;
    if (dist <= options_.position_tolerance_m) {
      phase_ = after_position;
    } else if (dist < g.fine_radius_m && on_heading_line) {
      cmd.linear_mps = std::clamp(g.fine_kp * along, -g.fine_max_mps, g.fine_max_mps);
      if (std::abs(cmd.linear_mps) < g.fine_min_mps) cmd.linear_mps = along > 0 ? g.fine_min_mps : -g.fine_min_mps;
      if (std::abs(along) <= options_.position_tolerance_m * g.fine_done_fraction) phase_ = after_position;
    } else {
      const double heading_err = angleDiff(std::atan2(dy, dx), pose.yaw);
      cmd.angular_radps = std::clamp(g.heading_kp * heading_err, -options_.max_angular_radps, options_.max_angular_radps);
      if (std::abs(heading_err) < g.drive_heading_window_rad)
        cmd.linear_mps = std::min({options_.max_linear_mps, g.distance_kp * dist, std::sqrt(2 * g.decel_mps2 * dist)});
    }
    // Leaving the position phase this step: its command is replaced by the next phase's.
    if (phase_ != BasePhase::position) cmd.linear_mps = cmd.angular_radps = 0;
  }
  if (phase_ == BasePhase::final_yaw) {
    const double err = angleDiff(goal_.yaw, pose.yaw);
    cmd.yaw_error_rad = err;
    if (std::abs(err) <= options_.yaw_tolerance_rad) {
      phase_ = BasePhase::done;
    } else {
      cmd.angular_radps = std::clamp(g.yaw_kp * err, -options_.max_angular_radps, options_.max_angular_radps);
      if (std::abs(cmd.angular_radps) < g.yaw_min_radps) cmd.angular_radps = err > 0 ? g.yaw_min_radps : -g.yaw_min_radps;
    }
  }
  if (phase_ == BasePhase::done) {
    cmd.linear_mps = cmd.angular_radps = 0;
    cmd.done = true;
  }
  cmd.phase = phase_;
  return cmd;
}

std::string toString(BasePhase phase) {
  switch (phase) {
    case BasePhase::position: return "position";
    case BasePhase::final_yaw: return "final_yaw";
    case BasePhase::done: return "done";
  }
  return "unknown";
}

}  // namespace okrobot::planning
