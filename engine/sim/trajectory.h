#pragma once
/// A hand-held phone-scan walk through a synthetic home: loops around every room at 1.0-1.6 m,
/// looking at furniture, floor and objects, smooth with small hand jitter and walking bob.

#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "engine/sim/scene.h"

namespace okrobot::sim {

/// Options of planScanTrajectory.
struct TrajectoryOptions {
  std::uint64_t seed = 1;
  int frames = 1800;          ///< number of poses
  int fps = 30;               ///< poses per second (the scan lasts frames / fps seconds)
  double min_height = 1.0;    ///< camera height band over the floor
  double max_height = 1.6;
  double clearance = 0.3;     ///< the walker keeps this far from obstacles (0.02..2.0 m high)
  double jitter = 1.0;        ///< scale of the hand jitter (0 = perfectly smooth)
  /// Turn the phone to things the walk would otherwise barely see (an object on a counter behind
  /// the walker, a box by the wall, the floor of a doorway), as a person scanning for the robot
  /// does: each is looked at, for `look_hold_s`, from the place on the walk that sees most of it.
  bool look_at_missed = true;
  int look_min_views = 8;        ///< an object is seen enough in this many of every 5th frame ...
  int look_min_pixels = 6;       ///< ... with this many good pixels at the view camera's size
  double look_max_depth_m = 2.5; ///< good pixels: closer than this (the LiDAR's high confidence) ...
  double look_min_cos = 0.45;    ///< ... and not at a grazing angle
  double look_hold_s = 1.0;      ///< how long a look stays on its object
  double look_turn_rate = 1.5;   ///< rad/s: the phone turns no faster than this during a look
  /// The phone's camera at a small size (the view planner renders with it): width, height, focal.
  int view_width = 96, view_height = 128;
  double view_focal_px = 700.0 * 96.0 / 720.0;
};

/// looked_at's ids for the floor round scene.doors[0] (door d: kDoorLookId + d) and for the first
/// floor cell (kFloorLookId + c).
inline constexpr std::uint16_t kDoorLookId = 60000;
inline constexpr std::uint16_t kFloorLookId = 61000;

/// Camera poses of the walk in the scene world frame (z up), OpenCV camera axes (x right, y down,
/// z forward), one per frame, plus their timestamps (seconds from the first frame).
struct Trajectory {
  std::vector<Eigen::Isometry3d> T_world_camera;
  std::vector<double> timestamps;
  double path_length_m = 0.0;  ///< length of the walked floor path
  /// What the walk turned to (look_at_missed), in order: object ids, kDoorLookId + d for the floor
  /// round door d (which a walk looking into the room it enters leaves unseen), kFloorLookId + c
  /// for the c-th 0.5 m floor cell a robot could stand in (row by row over the home's bounds).
  std::vector<std::uint16_t> looked_at;
};

/// Plan the walk. Deterministic per options. Throws Error(invalid_argument) for frames < 1, fps
/// outside 1..240 or a bad height band, and Error(conflict) when the scene has no free floor.
/// Thread-safe.
Trajectory planScanTrajectory(const Scene& scene, const TrajectoryOptions& options);

/// Rotation of a camera (OpenCV axes) looking along yaw (about world z, 0 = +x) and pitch (up
/// positive), rolled by roll about its optical axis.
Eigen::Matrix3d cameraRotation(double yaw, double pitch, double roll);

}  // namespace okrobot::sim
