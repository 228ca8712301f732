#pragma once
/// The drop point over a receptacle (REFERENCE.md section 1 step 9): the receptacle's masked points
/// in a robot frame (x forward, y left, z up from the floor), medians x_m, y_m, and the height
/// z = clearance + max{z : 0 <= x <= x_m, |y - y_m| < strip}. Works for flat surfaces and for
/// concave receptacles (sink, bin, box, bowl): the near rim sets the height. Pure; thread-safe.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/rgbd_image.h"

namespace okrobot::manipulation {

/// Options of dropPoint.
struct DropOptions {
  /// Robot frame (x forward, y left, z up, origin on the floor) -> world. Without it the frame is
  /// made from the camera: origin on the floor (world z = floor_z) under the camera, x along the
  /// camera's view direction made level.
  std::optional<Eigen::Isometry3d> T_world_robot;
  double floor_z = 0.0;       ///< world height of the floor (used without T_world_robot), metres
  double clearance = 0.2;     ///< drop this far above the highest point of the strip, metres
  double strip_half_width = 0.1;  ///< |y - y_m| < this, metres
  double min_depth = 0.1;     ///< depth readings outside [min_depth, max_depth] are ignored, metres
  double max_depth = 3.0;
  int min_points = 10;        ///< fewer receptacle points with depth: no_points
};

/// Why no drop point came back.
enum class DropFailure : std::uint8_t {
  none,         ///< found
  no_points,    ///< too few receptacle pixels with valid depth
  empty_strip,  ///< no point with 0 <= x <= x_m and |y - y_m| < strip (receptacle behind the robot)
};

/// Stable name of a failure ("none", "no_points", "empty_strip").
const char* dropFailureName(DropFailure failure);

/// What dropPoint found.
struct DropResult {
  bool found = false;
  DropFailure reason = DropFailure::none;
  std::string message;                                   ///< a sentence for people when !found
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero(); ///< where the open gripper goes, world
  Eigen::Vector3d point_robot = Eigen::Vector3d::Zero(); ///< the same, robot frame (x_m, y_m, z)
  double strip_max_z = 0.0;   ///< highest strip point above the floor, metres
  int points = 0;             ///< receptacle points used
  int strip_points = 0;       ///< of those, in the strip
};

/// The drop point over the receptacle under `mask` (one byte per depth pixel, nonzero =
/// receptacle). Throws Error(invalid_argument) on mismatched sizes.
DropResult dropPoint(const RgbdImage& image, const std::vector<std::uint8_t>& mask, const DropOptions& options = {});

/// The same on receptacle points already in the robot frame (hand-built tests, other sources).
DropResult dropPointInRobotFrame(const std::vector<Eigen::Vector3d>& points_robot, const DropOptions& options = {});

}  // namespace okrobot::manipulation
