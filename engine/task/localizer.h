#pragma once
/// Refines the map-to-odom alignment by registering head-camera depth against the map's cloud
/// (ICP, planar: x, y, yaw; PCL inside localizer.cpp only). Recovers a user's imprecise clicks
/// (tens of centimetres, several degrees) when the camera sees enough structure.

#include <vector>

#include <Eigen/Core>

#include "engine/task/pick_drop.h"

namespace okrobot::mapping {
struct VoxelMap;
}

namespace okrobot::task {

/// Knobs of refineAlignment.
struct LocalizerOptions {
  /// Correspondence distances of the coarse-to-fine ICP passes, metres.
  std::vector<double> max_correspondence_m = {0.6, 0.3, 0.15, 0.08};
  int iterations_per_pass = 30;
  double max_range_m = 4.0;      ///< map points farther than this from the robot are left out
  double inlier_m = 0.05;        ///< a source point within this of the map counts as an inlier
  double min_inlier_fraction = 0.5;  ///< below: not accepted
  double max_fitness_m = 0.06;   ///< mean inlier distance above this: not accepted
  double max_correction_m = 0.6; ///< a larger correction is not believed
  double max_correction_rad = 0.35;
  int min_points = 200;          ///< fewer usable camera points: not accepted
  /// ICP from one start falls into local minima along walls (a 6 cm residual from a 0.2 m /
  /// 7 deg click was measured): also start it this far (metres) off in x and y and each way
  /// diagonally, and `multi_start_rad` off in yaw, and keep the result with the most inliers
  /// (then the lowest fitness; compared on at most 3000 of the points, the best refined with
  /// all). 0: the given alignment only (after a leg, when only drift is expected).
  double multi_start_m = 0.0;
  double multi_start_rad = 0.0;
  /// A correction that raises the share of camera points within inlier_m of the map by less than
  /// this is not applied (the given alignment stands, accepted when it passes the same tests).
  /// Facing one wall or a shelf's front, ICP slides freely along it: such a slide of 0.21 m
  /// after a leg put seed 1's base 0.26 m from where it thought, and its turn into the shelf.
  double min_gain = 0.02;
};

/// The result of one refinement.
struct LocalizationResult {
  bool accepted = false;
  Transform2D map_from_odom;      ///< refined (equal to the input when not accepted)
  double dx = 0, dy = 0, dyaw = 0;///< correction applied in the map frame
  double fitness_m = 0;           ///< mean distance of inliers after ICP
  bool kept = false;              ///< ICP's correction gained less than min_gain: not applied
  double inlier_fraction = 0;
  int points = 0;                 ///< camera points used
  std::string message;            ///< why not accepted, with numbers
};

/// Registers `points_odom` (head-camera points in the odom frame, z up from the floor) against
/// the voxel positions of `map` (map frame), starting from `map_from_odom`, with the robot near
/// `robot_map_xy`. Thread-safe; pure.
LocalizationResult refineAlignment(const mapping::VoxelMap& map, const std::vector<Eigen::Vector3d>& points_odom,
                                   const Transform2D& map_from_odom, const Eigen::Vector2d& robot_map_xy,
                                   const LocalizerOptions& options = {});

}  // namespace okrobot::task
