#pragma once
/// Scan -> map: frame selection, filters, floor and gravity, perception, VoxelMap fusion and the
/// obstacle grid (REFERENCE.md section 1 steps 2-5). Options struct in, result struct out.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/core/stop_token.h"
#include "engine/core/thread_pool.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/mapping/voxel_map.h"
#include "engine/perception/perception.h"
#include "engine/scan/frame.h"

namespace okrobot::scan {
class Scan;
struct ScanInfo;
}

namespace okrobot::mapping {

/// Which depth pixels count, by the scan's confidence map.
enum class ConfidenceFilter { high, medium, low };

/// Every option of a build. The JSON names are the field names (see mapOptionsFromJson).
struct MapOptions {
  // Frame selection.
  int stride = 1;                   ///< use every stride-th frame, 1..1000
  int max_frames = 0;               ///< at most this many frames (evenly spread); 0 = no limit
  double max_speed_mps = 1.5;       ///< skip frames whose camera moves faster (motion blur), m/s
  double max_turn_dps = 120;        ///< ... or turns faster, degrees/s
  // Pose refinement (see pose_refine.h).
  /// Register keyframes against the map so far, taking out pose drift (README, Maps step 4). Off:
  /// every frame at the pose the scan reports.
  bool refine_poses = true;
  double refine_interval_s = 0.33;  ///< scan time between keyframes, 0.05..10 s
  // Depth filters.
  ConfidenceFilter confidence = ConfidenceFilter::high;  ///< scans without confidence: depth-edge filter
  /// The confidence the obstacle grid accepts (it may take more than the VoxelMap: walls seen at
  /// a slant come back with medium confidence, and a robot must know about them; at <= max_depth
  /// their error stays well under a 10 cm cell).
  ConfidenceFilter grid_confidence = ConfidenceFilter::medium;
  double min_depth = 0.1;           ///< metres
  double max_depth = 3.0;           ///< metres
  double edge_threshold = 0.05;     ///< depth-edge filter: relative depth jump to a neighbour that drops a pixel
  // VoxelMap.
  double voxel_size = 0.05;         ///< metres, 0.01..0.5
  bool float16 = true;              ///< store embeddings as half floats
  // Obstacle grid.
  double cell_size = 0.1;           ///< metres, 0.02..1
  double obstacle_min_z = 0.1;      ///< obstacle band over the floor, metres
  double obstacle_max_z = 1.5;
  double inflation_radius = 0.2;    ///< metres, 0..2
  /// Minimum points for an obstacle cell, at the reference density; the builder scales it to the
  /// sampling density actually used (stride, frame count, depth resolution). 0 = automatic.
  int min_obstacle_points = 0;
  // Floor.
  /// The floor plane in the scan's frame (n.x, n.y, n.z, d with n.p + d = 0, n pointing up); when
  /// set, no fit is made. (A user who knows better: a scan that never saw enough floor.)
  std::optional<Eigen::Vector4d> floor_plane;
  /// Turn the map about z so the dominant wall directions run along x and y (homes are mostly
  /// rectangular: grid cells then line up with walls, and the occupancy image reads naturally).
  bool align_walls = true;
  // Perception.
  std::vector<std::string> labels;  ///< detector prompts; empty = the backend's default list
  std::uint64_t seed = 1;           ///< labels backend realism
};

/// Parse the request's "options" object (JSON text; "" or "{}" = defaults). Unknown keys or
/// out-of-range values throw Error(Code::invalid_argument) with field "options.<key>".
MapOptions mapOptionsFromJson(const std::string& json_text);
/// The options as a JSON object (every field, for GET /maps/{id} and the map file).
std::string toJson(const MapOptions& options);

/// How the floor was found.
struct FloorFit {
  Eigen::Vector4d plane_scan = Eigen::Vector4d(0, 0, 1, 0);  ///< floor plane in the scan's frame (n up)
  double residual_m = 0;        ///< RMS distance of the inlier points to the plane
  double tilt_deg = 0;          ///< angle between the scan's up guess and the floor normal
  std::int64_t inliers = 0;     ///< floor points that support the plane
  bool overridden = false;      ///< the plane came from MapOptions::floor_plane
  /// The turn about the floor normal applied by align_walls (0 when off or no clear walls).
  double wall_yaw_deg = 0;
};

/// What pose refinement did (pose_refine.h).
struct PoseRefinement {
  bool enabled = false;
  int keyframes = 0;              ///< keyframes registered
  int accepted = 0;               ///< whose registration moved the correction
  double max_correction_m = 0;    ///< the largest correction at any keyframe's camera
  double max_correction_deg = 0;  ///< ... and the largest turn about up
  double time_s = 0;
};

/// Wall time per phase (seconds, summed over threads for the per-frame phases' CPU share is not
/// reported: these are elapsed times of each phase).
struct MapTimings {
  double decode_s = 0;
  double floor_s = 0;
  double perception_s = 0;      ///< summed over frames (CPU time in detect)
  double fusion_s = 0;          ///< summed over frames (back-projection + accumulation)
  double grid_s = 0;
  double total_s = 0;           ///< wall time of the whole build
};

/// The map: everything GET /maps/{id}, the planners and the query stage need.
struct MapResult {
  VoxelMap voxels;
  ObstacleGrid grid;
  FloorFit floor;
  PoseRefinement pose_refinement;
  /// The camera poses the build used, per scan frame, in the scan's frame (refined when
  /// options.refine_poses). Held in memory only: not in the map file.
  std::vector<Eigen::Isometry3d> T_scan_camera;
  /// The map frame in the scan's own frame: p_scan = T_scan_map * p_map (z up, floor z = 0).
  Eigen::Isometry3d T_scan_map = Eigen::Isometry3d::Identity();
  perception::BackendInfo perception;
  MapOptions options;
  MapTimings timing;
  int frames_total = 0;         ///< frames in the scan
  int frames_used = 0;          ///< after stride, max_frames and the motion filter
  std::int64_t points_used = 0; ///< depth points that passed the filters
  int min_obstacle_points = 0;  ///< the threshold actually used
};

/// The frame parts buildMap decodes for `detector` (null: geometry only): depth, confidence,
/// instance ids when there is a detector, and the RGB at the smallest DCT scale that keeps at
/// least 0.9 of the depth resolution on each side (the fusion samples colour at depth pixels)
/// unless the detector reads RGB pixels, which then get the full size. A 720x960 RGB frame over
/// 192x256 depth decodes at 1/4.
scan::FrameParts mapFrameParts(const scan::ScanInfo& info, const perception::Detector* detector);

/// Build the map of `scan`. `detector` may be null (geometry only; backend.semantic == false).
/// Runs the per-frame work on `pool` (the caller helps); the result is bit-identical for any
/// thread count. Progress reports (fraction, phase) with phases "floor", "frames", "grid".
/// Throws Error: canceled (stop requested), invalid_argument (options), corrupt_input (frames
/// that cannot be decoded), unprocessable input as corrupt_input with a reason (no floor found,
/// no valid depth).
MapResult buildMap(const scan::Scan& scan, const MapOptions& options, const perception::BackendInfo& backend,
                   const perception::Detector* detector, ThreadPool& pool, const Progress& progress = {},
                   const StopToken& stop = {});

}  // namespace okrobot::mapping
