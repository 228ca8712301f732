#pragma once
/// Synthetic homes for the benchmarks: the scan file (synthesized once into a cache folder), the
/// scene and true walk it came from, and its map (built once per backend and cached as map.okm).

#include <cstdint>
#include <filesystem>
#include <memory>

#include "engine/core/pose2d.h"
#include "engine/manipulation/grasp.h"
#include "engine/manipulation/grasp_proposer.h"
#include "engine/mapping/map_builder.h"
#include "engine/model/stretch_ik.h"
#include "engine/perception/perception.h"
#include "engine/scan/scan.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/scene.h"
#include "engine/sim/synth.h"
#include "engine/sim/trajectory.h"

namespace okrobot::cli {

/// A synthetic home as the benchmarks need it.
struct BenchHome {
  std::filesystem::path scan_path;
  sim::Scene scene;
  sim::Trajectory trajectory;  ///< true poses, scene world
  Eigen::Isometry3d T_world_file = Eigen::Isometry3d::Identity();
  sim::SynthOptions synth;
};

/// The home of `seed` with `frames` frames; synthesizes `cache`/home-S-F.r3d when missing.
BenchHome prepareHome(std::uint64_t seed, int frames, const std::filesystem::path& cache, bool quiet);

/// The detector context of a bench home's scan: the server's (scene.json, default prompts) with
/// the realism seed set to the home's seed.
perception::DetectorContext benchDetectorContext(const scan::Scan& scan, std::uint64_t seed);

/// The map of `home` built with `backend` and default options; read from the cache when an
/// earlier run built it (folder home-S-F.<backend>.map), else built on `pool` and cached.
mapping::MapResult cachedMap(const BenchHome& home, const perception::Backend& backend, ThreadPool& pool,
                             const std::filesystem::path& cache);

/// What the scan could see: true obstacle cells hit by ground-truth depth (rendered along the
/// true poses, every 5th frame, within the map's depth range) in the obstacle band, and the
/// objects seen.
struct ScanVisibility {
  std::vector<std::uint8_t> obstacle_seen;  ///< per truth cell
  std::vector<std::uint16_t> objects_seen;  ///< ids with >= 30 pixels the LiDAR sees with high confidence
};

/// Renders the home's true depth and instance ids along its walk; obstacle cells of `truth`
/// (skipped when null) and objects (sorted ids) the scan saw.
ScanVisibility scanVisibility(const BenchHome& home, const sim::OccupancyGrid* truth, const mapping::MapOptions& options,
                              ThreadPool& pool);

/// base_link -> world for a base standing at `base` (world x, y, yaw; base_link on the floor, z = 0).
Eigen::Isometry3d baseToWorld(const Pose2D& base);

/// The planar pose `pose_map` (map frame) in the world frame of `T_world_map` (z up in both).
Pose2D mapPoseToWorld(const Eigen::Isometry3d& T_world_map, const Pose2D& pose_map);

/// The grasp reach check of the benchmarks, wired to the Stretch IK: a grasp is reachable from a
/// base at `base_world` when `ik` solves (position only) both its pre-grasp p - 0.20a and its
/// centre p in that base's frame. `ik` must outlive the returned check.
manipulation::ReachCheck stretchReach(const model::StretchIk& ik, const Pose2D& base_world);

/// The Stretch's stowed arm: lift 0.2 m, arm retracted, wrist yawed back over the base (3.0 rad).
model::JointValues stowedPosture();

}  // namespace okrobot::cli
