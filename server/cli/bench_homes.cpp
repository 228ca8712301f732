#include "server/cli/bench_homes.h"

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/mapping/map_file.h"
#include "engine/scan/frame.h"
#include "engine/task/grasp_route.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim/scene_generator.h"
#include "server/map_library.h"

namespace okrobot::cli {

namespace fs = std::filesystem;

namespace {

/// Whether the cached scan at `path` came from this build's walk: the scan's okrobot/scene.json
/// records the file frame (the walk's first camera) and okrobot/true_poses.json the walk. A cache
/// made by another version of the synthesizer would pair this build's scene frames with an old scan.
bool cachedScanMatches(const fs::path& path, const sim::Trajectory& walk, const Eigen::Isometry3d& T_world_file) {
  try {
    const auto scan = scan::openScan(path);
    const auto entry = [&](const char* name) {
      const std::vector<std::uint8_t> bytes = scan->readExtraEntry(name);
      return nlohmann::json::parse(bytes.begin(), bytes.end());
    };
    const auto vec = [](const nlohmann::json& a, int first) {
      return Eigen::Vector3d(a.at(first).get<double>(), a.at(first + 1).get<double>(), a.at(first + 2).get<double>());
    };
    const nlohmann::json frame = entry("okrobot/scene.json").at("T_world_file");
    const auto& q = frame.at("q_xyzw");
    const Eigen::Quaterniond cached_q(q.at(3).get<double>(), q.at(0).get<double>(), q.at(1).get<double>(),
                                      q.at(2).get<double>());
    if ((vec(frame.at("t"), 0) - T_world_file.translation()).norm() > 1e-6 ||
        cached_q.angularDistance(Eigen::Quaterniond(T_world_file.linear())) > 1e-6)
      return false;
    // Every camera pose of the walk, in the file frame ([qx, qy, qz, qw, tx, ty, tz] per frame):
    // a walk that only turns the phone elsewhere ends where the old one did.
    const nlohmann::json poses = entry("okrobot/true_poses.json").at("poses");
    if (poses.size() != walk.T_world_camera.size()) return false;
    const Eigen::Isometry3d T_file_world = T_world_file.inverse();
    for (std::size_t k = 0; k < poses.size(); ++k) {
      double p[7];
      for (int i = 0; i < 7; ++i) p[i] = poses[k].at(i).get<double>();
      const Eigen::Isometry3d cached = scan::poseFromRecord3d(p);
      const Eigen::Isometry3d T = T_file_world * walk.T_world_camera[k];
      if ((cached.translation() - T.translation()).norm() > 1e-4 ||
          Eigen::AngleAxisd(cached.linear().transpose() * T.linear()).angle() > 1e-4)
        return false;
    }
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

BenchHome prepareHome(std::uint64_t seed, int frames, const fs::path& cache, bool quiet) {
  BenchHome h;
  h.synth.seed = seed;
  h.synth.frames = frames;
  sim::SceneOptions so;
  so.seed = seed;
  so.rooms = h.synth.rooms;
  h.scene = sim::generateScene(so);
  h.trajectory = sim::planScanTrajectory(h.scene, sim::walkOptions(h.synth));
  h.T_world_file = sim::fileFrame(h.trajectory);
  fs::create_directories(cache);
  h.scan_path = cache / ("home-" + std::to_string(seed) + "-" + std::to_string(frames) + ".r3d");
  if (fs::exists(h.scan_path) && !cachedScanMatches(h.scan_path, h.trajectory, h.T_world_file)) {
    if (!quiet)
      std::fprintf(stderr, "bench: %s is from another version of the synthesizer: making it again\n",
                   h.scan_path.string().c_str());
    fs::remove(h.scan_path);
    for (const auto& entry : fs::directory_iterator(cache))  // and the maps built from it
      if (entry.path().filename().string().rfind(h.scan_path.stem().string() + ".", 0) == 0 &&
          entry.path().extension() == ".map")
        fs::remove_all(entry.path());
  }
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
    // A map built with other options (or by a build from before an option existed) is rebuilt.
    if (m.perception.model_id == backend.info().model_id &&
        mapping::toJson(m.options) == mapping::toJson(mapping::MapOptions{}))
      return m;
  } catch (const Error&) {
    // not cached yet (or from another build): build it
  }
  const auto scan = scan::openScan(home.scan_path);
  const auto detector = backend.makeDetector(benchDetectorContext(*scan, home.synth.seed));
  mapping::MapResult m = mapping::buildMap(*scan, {}, backend.info(), detector.get(), pool);
  mapping::writeMapFile(dir, m);
  return m;
}

ScanVisibility scanVisibility(const BenchHome& h, const sim::OccupancyGrid* truth, const mapping::MapOptions& mo,
                              ThreadPool& pool) {
  const sim::SceneMesh mesh = sim::buildSceneMesh(h.scene);
  const std::size_t n = h.trajectory.T_world_camera.size();
  const std::size_t step = 5;
  const std::size_t count = (n + step - 1) / step;
  std::vector<std::vector<std::uint32_t>> hits(pool.workerSlots());
  std::vector<std::vector<std::uint32_t>> id_pixels(pool.workerSlots());
  pool.parallelFor(count, [&](std::size_t k, std::size_t worker) {
    auto& seen = hits[worker];
    auto& ids = id_pixels[worker];
    if (seen.empty() && truth) seen.assign(truth->cells.size(), 0);
    if (ids.empty()) ids.assign(65536, 0);
    const sim::Camera rgb = sim::phoneCamera(h.synth, h.trajectory.T_world_camera[k * step]);
    const sim::Camera cam = rgb.scaledTo(h.synth.depth_width, h.synth.depth_height);
    sim::RenderRequest req;
    req.rgb = false;
    req.incidence = true;
    const sim::RenderResult r = sim::render(mesh, cam, req);
    const auto& so = h.synth.sensor;
    for (int v = 0; v < r.height; ++v)
      for (int u = 0; u < r.width; ++u) {
        const std::size_t p = static_cast<std::size_t>(v) * r.width + u;
        const double d = r.depth_m[p];
        if (!(d >= mo.min_depth && d <= mo.max_depth)) continue;
        // Objects count as seen where the phone's LiDAR reports high confidence (what the
        // VoxelMap takes): close enough and not at a grazing angle.
        if (d <= so.conf_high_depth_m && r.cos_incidence[p] >= so.conf_high_cos) ++ids[r.instance_id[p]];
        if (!truth) continue;
        const Eigen::Vector3d pw = cam.T_world_camera * Eigen::Vector3d((u - cam.cx) / cam.fx * d, (v - cam.cy) / cam.fy * d, d);
        if (pw.z() < mo.obstacle_min_z || pw.z() > mo.obstacle_max_z) continue;
        const Eigen::Vector2i c = truth->cellOf(pw.head<2>());
        if (truth->inside(c.x(), c.y())) seen[static_cast<std::size_t>(c.y()) * truth->width + c.x()] = 1;
      }
  });
  ScanVisibility vis;
  if (truth) vis.obstacle_seen.assign(truth->cells.size(), 0);
  std::vector<std::uint64_t> ids(65536, 0);
  for (std::size_t w = 0; w < hits.size(); ++w) {
    for (std::size_t c = 0; c < hits[w].size(); ++c)
      if (hits[w][c] && truth->cells[c] == sim::Cell::occupied) vis.obstacle_seen[c] = 1;
    for (std::size_t i = 0; i < id_pixels[w].size(); ++i) ids[i] += id_pixels[w][i];
  }
  for (std::size_t i = 1; i < ids.size(); ++i)
    if (ids[i] >= 30) vis.objects_seen.push_back(static_cast<std::uint16_t>(i));
  return vis;
}

Eigen::Isometry3d baseToWorld(const Pose2D& base) { return task::planarPose(base); }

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
