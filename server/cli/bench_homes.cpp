#include "server/cli/bench_homes.h"

#include <cmath>
#include <cstdio>

#include "engine/core/error.h"
#include "engine/mapping/map_file.h"
#include "engine/sim/scene_generator.h"
#include "server/map_library.h"

namespace okrobot::cli {

namespace fs = std::filesystem;

BenchHome prepareHome(std::uint64_t seed, int frames, const fs::path& cache, bool quiet) {
  BenchHome h;
  h.synth.seed = seed;
  h.synth.frames = frames;
  sim::SceneOptions so;
  so.seed = seed;
  so.rooms = h.synth.rooms;
  h.scene = sim::generateScene(so);
  sim::TrajectoryOptions to;
  to.seed = seed;
  to.frames = frames;
  to.fps = h.synth.fps;
  h.trajectory = sim::planScanTrajectory(h.scene, to);
  h.T_world_file = sim::fileFrame(h.trajectory);
  fs::create_directories(cache);
  h.scan_path = cache / ("home-" + std::to_string(seed) + "-" + std::to_string(frames) + ".r3d");
  if (!fs::exists(h.scan_path)) {
    if (!quiet)
      std::fprintf(stderr, "bench: synthesizing seed %llu (%d frames) into %s\n", static_cast<unsigned long long>(seed),
                   frames, h.scan_path.string().c_str());
    sim::synthesizeScan(h.synth, h.scan_path);
  }
  return h;
}

perception::DetectorContext benchDetectorContext(const scan::Scan& scan, std::uint64_t seed) {
  mapping::MapOptions options;
  options.seed = seed;
  return server::detectorContext(scan, options);
}

mapping::MapResult cachedMap(const BenchHome& home, const perception::Backend& backend, ThreadPool& pool,
                             const fs::path& cache) {
  const fs::path dir = cache / (home.scan_path.stem().string() + "." + backend.info().backend + ".map");
  try {
    mapping::MapResult m = mapping::readMapFile(dir);
    if (m.perception.model_id == backend.info().model_id) return m;
  } catch (const Error&) {
    // not cached yet (or from another build): build it
  }
  const auto scan = scan::openScan(home.scan_path);
  const auto detector = backend.makeDetector(benchDetectorContext(*scan, home.synth.seed));
  mapping::MapResult m = mapping::buildMap(*scan, {}, backend.info(), detector.get(), pool);
  mapping::writeMapFile(dir, m);
  return m;
}

Eigen::Isometry3d baseToWorld(const Pose2D& base) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(base.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(base.x, base.y, 0);
  return T;
}

Pose2D mapPoseToWorld(const Eigen::Isometry3d& T_world_map, const Pose2D& pose_map) {
  const Eigen::Vector3d p = T_world_map * Eigen::Vector3d(pose_map.x, pose_map.y, 0);
  const Eigen::Vector3d x_axis = T_world_map.linear() * Eigen::Vector3d(std::cos(pose_map.yaw), std::sin(pose_map.yaw), 0);
  return {p.x(), p.y(), std::atan2(x_axis.y(), x_axis.x())};
}

manipulation::ReachCheck stretchReach(const model::StretchIk& ik, const Pose2D& base_world) {
  const Eigen::Isometry3d T_base_world = baseToWorld(base_world).inverse();
  return [&ik, T_base_world](const manipulation::Grasp& g) {
    for (const Eigen::Vector3d& p_world : {Eigen::Vector3d(g.center - 0.20 * g.approach), g.center})
      if (!ik.solve({T_base_world * p_world, std::nullopt}).ok()) return false;
    return true;
  };
}

model::JointValues stowedPosture() {
  return {{"joint_lift", 0.2}, {"joint_arm", 0.0}, {"joint_wrist_yaw", 3.0}, {"joint_wrist_pitch", 0.0},
          {"joint_wrist_roll", 0.0}};
}

}  // namespace okrobot::cli
