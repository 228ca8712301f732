// Planar transforms, alignment and the names of phases and failure codes.
#include <cmath>

#include "engine/core/error.h"
#include "engine/task/pick_drop.h"

namespace okrobot::task {

Pose2D Transform2D::apply(const Pose2D& pose) const {
  const Eigen::Vector2d p = apply(Eigen::Vector2d(pose.x, pose.y));
  return {p.x(), p.y(), wrapAngle(pose.yaw + yaw)};
}

Eigen::Vector2d Transform2D::apply(const Eigen::Vector2d& point) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {x + c * point.x() - s * point.y(), y + s * point.x() + c * point.y()};
}

Transform2D Transform2D::inverse() const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {-(c * x + s * y), -(-s * x + c * y), wrapAngle(-yaw)};
}

Transform2D Transform2D::compose(const Transform2D& other) const {
  const Eigen::Vector2d t = apply(Eigen::Vector2d(other.x, other.y));
  return {t.x(), t.y(), wrapAngle(yaw + other.yaw)};
}

Transform2D Alignment::mapFromOdom() const {
  // T_map_base = T_map_odom * T_odom_base  =>  T_map_odom = T_map_base * T_odom_base^-1.
  const Transform2D map_base{robot_in_map.x, robot_in_map.y, robot_in_map.yaw};
  const Transform2D odom_base{robot_in_odom.x, robot_in_odom.y, robot_in_odom.yaw};
  return map_base.compose(odom_base.inverse());
}

Pose2D poseFromTwoPoints(const Eigen::Vector2d& stand, const Eigen::Vector2d& face) {
  const Eigen::Vector2d d = face - stand;
  if (!stand.allFinite() || !face.allFinite())
    throw Error(Code::invalid_argument, "alignment points must be finite numbers", "stand");
  if (d.norm() < 0.05)
    throw Error(Code::invalid_argument,
                "the point the robot faces must lie at least 5 cm from where it stands (got " +
                    std::to_string(d.norm()) + " m)",
                "face");
  return {stand.x(), stand.y(), std::atan2(d.y(), d.x())};
}

const char* phaseName(Phase phase) {
  switch (phase) {
    case Phase::localizing: return "localizing";
    case Phase::navigating_to_object: return "navigating_to_object";
    case Phase::perceiving_object: return "perceiving_object";
    case Phase::grasping: return "grasping";
    case Phase::lifting: return "lifting";
    case Phase::navigating_to_receptacle: return "navigating_to_receptacle";
    case Phase::perceiving_receptacle: return "perceiving_receptacle";
    case Phase::dropping: return "dropping";
    case Phase::done: return "done";
  }
  return "unknown";
}

const char* failCodeName(FailCode code) {
  switch (code) {
    case FailCode::none: return "";
    case FailCode::object_not_found: return "object_not_found";
    case FailCode::ambiguous_query: return "ambiguous_query";
    case FailCode::no_path: return "no_path";
    case FailCode::unreachable: return "unreachable";
    case FailCode::grasp_failed: return "grasp_failed";
    case FailCode::object_dropped: return "object_dropped";
    case FailCode::drop_failed: return "drop_failed";
    case FailCode::localization_failed: return "localization_failed";
    case FailCode::robot_link_lost: return "robot_link_lost";
    case FailCode::runstopped: return "runstopped";
    case FailCode::not_homed: return "not_homed";
    case FailCode::canceled: return "canceled";
    case FailCode::timeout: return "timeout";
    case FailCode::interrupted: return "interrupted";
    case FailCode::low_battery: return "low_battery";
  }
  return "unknown";
}

}  // namespace okrobot::task
