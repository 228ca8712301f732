#pragma once
/// Floor and gravity. Record3D's world is the first camera's frame, not level, so the map frame
/// is found from the data: the floor is the lowest large horizontal plane (RANSAC over points
/// whose surface normals agree with "up"), and the map frame puts z along its normal with the
/// floor at z = 0. Never assumes the first pose is level.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/mapping/map_builder.h"

namespace okrobot::mapping {

/// Points with camera-facing surface normals, in the scan's frame, for the floor fit.
struct FloorSamples {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;  ///< unit, oriented toward the camera that saw the point
  /// A rough up direction (the mean of the cameras' up axes: phones are held about upright).
  Eigen::Vector3d up_guess = Eigen::Vector3d::UnitZ();
};

/// Fit the floor plane. Refines `up_guess` from the normals of horizontal surfaces (floor and
/// table tops share it), takes the lowest height band holding a sizeable share of horizontal
/// points, fits a plane perpendicular to "up" there with RANSAC (PCL), and refines it by least
/// squares over the inliers. Throws Error(Code::corrupt_input) "no floor found" when too few
/// horizontal points exist. Deterministic (fixed RANSAC seed).
FloorFit fitFloor(const FloorSamples& samples);

/// The map frame in the scan's frame for a floor plane: z = the plane normal, origin = the first
/// camera's position dropped onto the floor, x = the first camera's viewing direction projected
/// onto the floor (so the map's x points where the scan started looking).
Eigen::Isometry3d mapFrameFromFloor(const Eigen::Vector4d& plane_scan, const Eigen::Isometry3d& T_scan_camera0);

/// The turn (radians, in [-pi/4, pi/4)) about the map's z axis that brings the dominant wall
/// directions onto the map's x and y axes: wall points (normals within 6 degrees of horizontal)
/// vote with their normal's angle modulo 90 degrees. Returns 0 when fewer than 300 wall points
/// exist or no direction stands out (a round room, a scan of one table).
double dominantWallYaw(const FloorSamples& samples, const Eigen::Isometry3d& T_map_scan);

}  // namespace okrobot::mapping
