#include "engine/sim/synth.h"

#include <chrono>
#include <deque>
#include <future>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/core/error.h"
#include "engine/scan/frame.h"
#include "engine/scan/r3d_writer.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/renderer.h"
#include "engine/sim/rng.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim/tasks.h"

namespace okrobot::sim {

namespace {

constexpr const char* kReadme =
    "okrobot synthetic scan: ground truth entries (the Record3D app never writes these).\n"
    "scene.json       objects (id, label, colour, kind, room, support_id, pose_world, pose_file, aabb_world,\n"
    "                 parts, surfaces), rooms, doors, and T_world_file (file frame -> scene world).\n"
    "                 Scene world: z up, floor at z = 0, metres. File frame: the first camera (OpenGL axes).\n"
    "tasks.json       feasible pick/place tasks: queries a person would type and the ids they may mean.\n"
    "gt_grid.json     true 10 cm occupancy of the floor plan (obstacles 0.1-1.5 m over the floor), scene world.\n"
    "true_poses.json  the undrifted camera poses, same layout and frame as metadata 'poses'.\n"
    "instances/N.ids  LZFSE stream of uint16 little-endian instance ids, depth resolution (dw x dh),\n"
    "                 row-major; 0 = nothing; ids are scene.json object ids.\n";

void validate(const SynthOptions& o) {
  if (o.frames < 1 || o.frames > 20000) throw Error(Code::invalid_argument, "frames must be 1..20000", "frames");
  if (o.fps < 1 || o.fps > 120) throw Error(Code::invalid_argument, "fps must be 1..120", "fps");
  if (o.rgb_width < 16 || o.rgb_height < 16 || o.depth_width < 4 || o.depth_height < 4 || o.rgb_width > 4096 ||
      o.rgb_height > 4096 || o.depth_width > o.rgb_width || o.depth_height > o.rgb_height)
    throw Error(Code::invalid_argument, "image sizes must be 16..4096 (RGB) and 4..RGB (depth)", "rgb_width");
  if (!(o.fx_rgb > 1.0)) throw Error(Code::invalid_argument, "fx_rgb must be > 1 pixel", "fx_rgb");
  if (o.jpeg_quality < 1 || o.jpeg_quality > 100)
    throw Error(Code::invalid_argument, "jpeg_quality must be 1..100", "jpeg_quality");
}

Eigen::Isometry3d glFlip() {
  Eigen::Isometry3d F = Eigen::Isometry3d::Identity();
  F.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  return F;
}

struct RenderedFrame {
  scan::Frame frame;
  std::vector<std::uint8_t> ids_lzfse;
};

}  // namespace

Camera phoneCamera(const SynthOptions& o, const Eigen::Isometry3d& T_world_camera) {
  return centredCamera(o.rgb_width, o.rgb_height, o.fx_rgb, T_world_camera);
}

TrajectoryOptions walkOptions(const SynthOptions& o) {
  TrajectoryOptions to;
  to.seed = o.seed;
  to.frames = o.frames;
  to.fps = o.fps;
  const Camera view = phoneCamera(o, Eigen::Isometry3d::Identity()).scaledTo(to.view_width, to.view_width * o.rgb_height / o.rgb_width);
  to.view_height = view.height;
  to.view_focal_px = view.fx;
  to.look_max_depth_m = o.sensor.conf_high_depth_m;
  to.look_min_cos = o.sensor.conf_high_cos;
  return to;
}

Eigen::Isometry3d fileFrame(const Trajectory& trajectory) {
  if (trajectory.T_world_camera.empty()) return Eigen::Isometry3d::Identity();
  return trajectory.T_world_camera.front() * glFlip();
}

SynthResult synthesizeScan(const SynthOptions& options, const std::filesystem::path& out,
                           const Progress& progress) {
  validate(options);
  const auto t0 = std::chrono::steady_clock::now();
  progress(0.0, "generating the home");
  SceneOptions so;
  so.seed = options.seed;
  so.rooms = options.rooms;
  const Scene scene = generateScene(so);
  const Trajectory traj = planScanTrajectory(scene, walkOptions(options));
  TaskOptions tko;
  tko.seed = options.seed;
  const std::vector<Task> tasks = generateTasks(scene, tko);
  const SceneMesh mesh = buildSceneMesh(scene);
  const Eigen::Isometry3d T_world_file = fileFrame(traj);
  const Eigen::Isometry3d T_file_world = T_world_file.inverse();
  std::vector<Eigen::Isometry3d> true_file(traj.T_world_camera.size());
  for (std::size_t i = 0; i < true_file.size(); ++i) true_file[i] = T_file_world * traj.T_world_camera[i];
  const std::vector<Eigen::Isometry3d> reported =
      applyPoseDrift(true_file, traj.timestamps, options.sensor, mixSeed(options.seed, 0xd21f7));

  scan::R3dWriterOptions wo;
  wo.encoding = options.encoding;
  wo.fps = options.fps;
  wo.jpeg_quality = options.jpeg_quality;
  scan::R3dWriter writer(out, wo);

  auto renderFrame = [&](std::size_t i) {
    RenderedFrame r;
    const Camera rgb_cam = phoneCamera(options, traj.T_world_camera[i]);
    const Camera depth_cam = rgb_cam.scaledTo(options.depth_width, options.depth_height);
    RenderRequest color_only;
    color_only.depth = false;
    color_only.instance_ids = false;
    RenderResult color = render(mesh, rgb_cam, color_only);
    RenderRequest depth_req;
    depth_req.rgb = false;
    depth_req.incidence = true;
    depth_req.material = true;
    const RenderResult depth = render(mesh, depth_cam, depth_req);
    DepthFrame lidar = applySensorModel(depth, options.sensor, mixSeed(options.seed, 1000003ull + i));
    scan::Frame& f = r.frame;
    f.index = i;
    f.timestamp = traj.timestamps[i];
    f.rgb_width = color.width;
    f.rgb_height = color.height;
    f.rgb = std::move(color.rgb);
    f.depth_width = depth.width;
    f.depth_height = depth.height;
    f.depth = std::move(lidar.depth_m);
    f.confidence = std::move(lidar.confidence);
    f.K << depth_cam.fx, 0.0, depth_cam.cx, 0.0, depth_cam.fy, depth_cam.cy, 0.0, 0.0, 1.0;
    f.T_world_camera = reported[i];
    if (options.instance_ids) {
      std::vector<std::uint8_t> bytes(depth.instance_id.size() * 2);
      for (std::size_t k = 0; k < depth.instance_id.size(); ++k) {
        bytes[2 * k] = static_cast<std::uint8_t>(depth.instance_id[k] & 0xff);
        bytes[2 * k + 1] = static_cast<std::uint8_t>(depth.instance_id[k] >> 8);
      }
      r.ids_lzfse = scan::lzfseEncode(bytes, scan::LzfseEncoding::lzvn);
    }
    return r;
  };

  ThreadPool pool(options.threads);
  const std::size_t window = 2 * pool.threadCount() + 2;
  const std::size_t n = traj.T_world_camera.size();
  std::deque<std::future<RenderedFrame>> pending;
  std::size_t next = 0;
  auto fill = [&] {
    while (next < n && pending.size() < window) {
      const std::size_t i = next++;
      pending.push_back(pool.submit([&renderFrame, i] { return renderFrame(i); }));
    }
  };
  try {
    fill();
    for (std::size_t i = 0; i < n; ++i) {
      progress.stop.throwIfStopped();
      RenderedFrame r = pending.front().get();
      pending.pop_front();
      fill();
      writer.addFrame(r.frame);
      if (options.instance_ids) writer.addEntry(scan::instanceIdsEntry(i), r.ids_lzfse);
      if (i % 30 == 0 || i + 1 == n)
        progress(0.95 * static_cast<double>(i + 1) / n, "rendered " + std::to_string(i + 1) + "/" + std::to_string(n));
    }
  } catch (...) {
    // The workers reference this frame's locals: let every queued render finish before unwinding.
    for (auto& f : pending) {
      try {
        f.get();
      } catch (const std::exception& e) {
        // The first error is the one rethrown below; later ones are only logged.
        spdlog::debug("synth: frame render failed while unwinding: {}", e.what());
      }
    }
    throw;
  }

  auto addText = [&](const std::string& name, const std::string& text) {
    writer.addEntry(name, std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
  };
  addText("okrobot/README", kReadme);
  addText("okrobot/scene.json", sceneToJson(scene, T_world_file));
  addText("okrobot/tasks.json", tasksToJson(scene, tasks));
  addText("okrobot/gt_grid.json", gridToJson(groundTruthGrid(scene)));
  nlohmann::json poses = nlohmann::json::array();
  for (const auto& T : true_file) {
    double p[7];
    scan::poseToRecord3d(T, p);
    poses.push_back(std::vector<double>(p, p + 7));
  }
  addText("okrobot/true_poses.json", nlohmann::json{{"poses", poses}}.dump());
  progress(0.97, "writing the file");
  writer.close();

  SynthResult result;
  result.path = out;
  result.frames = static_cast<int>(n);
  result.tasks = static_cast<int>(tasks.size());
  result.objects = static_cast<int>(scene.objects.size());
  result.duration_s = static_cast<double>(n) / options.fps;
  result.path_length_m = traj.path_length_m;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::error_code ec;
  result.bytes = std::filesystem::file_size(out, ec);
  progress(1.0, "done");
  return result;
}

}  // namespace okrobot::sim
