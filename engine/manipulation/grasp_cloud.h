#pragma once
/// The point cloud a grasp is planned on: one head-camera RgbdImage back-projected into the world,
/// split into the object (the mask) with PCL normals and its surroundings (for collisions).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/core/rgbd_image.h"

namespace okrobot::manipulation {

/// How the cloud is made.
struct GraspCloudOptions {
  double min_depth = 0.1;            ///< depth readings nearer than this are ignored, metres
  double max_depth = 3.0;            ///< ... and farther than this
  double surroundings_radius = 0.5;  ///< scene points kept within this distance of the object's centroid
  int normal_neighbours = 16;        ///< k of the PCL normal estimation
};

/// Object and surroundings, world frame. A plain value.
struct GraspCloud {
  std::vector<Eigen::Vector3d> object_points;   ///< masked pixels with valid depth and a normal
  std::vector<Eigen::Vector3d> object_normals;  ///< unit, turned toward the camera, one per object point
  std::vector<Eigen::Vector3d> scene_points;    ///< every valid point near the object, object included
  Eigen::Vector3d camera_position = Eigen::Vector3d::Zero();  ///< world
};

/// Back-projects `image` (depth resolution) and estimates the object's normals with PCL.
/// `mask` has one byte per depth pixel, nonzero on the object. Throws Error(invalid_argument) when
/// the mask or depth sizes do not match the intrinsics. An empty object_points is an expected
/// outcome (nothing of the object has depth), not an error.
GraspCloud buildGraspCloud(const RgbdImage& image, const std::vector<std::uint8_t>& mask,
                           const GraspCloudOptions& options = {});

/// Estimates unit normals of `points` with PCL (k nearest neighbours), each turned toward
/// `viewpoint`. Points whose normal cannot be estimated get a zero vector.
std::vector<Eigen::Vector3d> estimateNormals(const std::vector<Eigen::Vector3d>& points,
                                             const Eigen::Vector3d& viewpoint, int neighbours);

}  // namespace okrobot::manipulation
