#pragma once
/// `okrobot synth`: generate a synthetic home and write it as a real Record3D .r3d scan (through
/// engine/scan's R3dWriter) with its ground truth in extra entries under `okrobot/`:
///   okrobot/scene.json        objects, labels, colours, poses, boxes, parts (scene_json format)
///   okrobot/tasks.json        feasible pick/place tasks with their queries
///   okrobot/gt_grid.json      10 cm ground-truth occupancy (0.1-1.5 m band)
///   okrobot/true_poses.json   undrifted camera poses, Record3D layout and frame
///   okrobot/instances/N.ids   per-frame instance ids: LZFSE-encoded uint16, depth resolution
///   okrobot/README            what the entries are

#include <cstdint>
#include <filesystem>
#include <string>

#include "engine/core/thread_pool.h"
#include "engine/scan/lzfse.h"
#include "engine/sim/scene.h"
#include "engine/sim/sensor_model.h"
#include "engine/sim/trajectory.h"

namespace okrobot::sim {

/// Options of a synthetic scan.
struct SynthOptions {
  std::uint64_t seed = 1;
  int rooms = 3;               ///< 1..6
  int frames = 1800;           ///< 60 s at 30 fps
  int fps = 30;                ///< 30 or 60 (what the app records)
  SensorOptions sensor;        ///< realism knobs
  int rgb_width = 720, rgb_height = 960;     ///< Record3D's portrait RGB
  int depth_width = 192, depth_height = 256; ///< LiDAR depth
  double fx_rgb = 700.0;       ///< focal length at RGB resolution (pixels)
  int jpeg_quality = 85;
  scan::LzfseEncoding encoding = scan::LzfseEncoding::lzfse;  ///< depth/conf blocks: bvx2, as Record3D writes
  bool instance_ids = true;    ///< write okrobot/instances/N.ids
  std::size_t threads = 0;     ///< render threads (0 = one per core)
};

/// What was written.
struct SynthResult {
  std::filesystem::path path;
  int frames = 0;
  int tasks = 0;
  int objects = 0;
  double duration_s = 0.0;     ///< scan length (frames / fps)
  double path_length_m = 0.0;
  double seconds = 0.0;        ///< wall time of the generation
  std::uintmax_t bytes = 0;    ///< file size
};

/// The intrinsics and the camera used for frame rendering (exposed for tests and the simulator).
Camera phoneCamera(const SynthOptions& options, const Eigen::Isometry3d& T_world_camera);

/// The scan's file frame: T_world_file = first camera pose in OpenGL axes (what Record3D calls the
/// world). Maps file-frame points into the scene world.
Eigen::Isometry3d fileFrame(const Trajectory& trajectory);

/// The walk a scan made with `options` takes: its seed, length and rate, and the view planner's
/// camera and good-pixel test from the phone camera and the LiDAR's high-confidence limits.
TrajectoryOptions walkOptions(const SynthOptions& options);

/// Generate and write the scan to `out` (atomically: `out`.tmp, then rename). Reports progress
/// (0..1) and honours progress.stop. Throws Error(invalid_argument) for bad options, Error(io_error)
/// when the file cannot be written, Error(canceled) when stopped.
SynthResult synthesizeScan(const SynthOptions& options, const std::filesystem::path& out,
                           const Progress& progress = {});

}  // namespace okrobot::sim
