// `okrobot bench map`: map quality on synthetic homes, scored in the scene's world frame against
// the true occupancy, and build speed next to decode-only time of the same frames in the same run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/map_builder.h"
#include "engine/mapping/map_file.h"
#include "engine/perception/perception.h"
#include "engine/scan/scan.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim/synth.h"
#include "engine/sim/trajectory.h"
#include "server/cli/bench.h"
#include "server/cli/bench_homes.h"

namespace okrobot::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct Quality {
  double precision = 0, recall = 0, free_false_rate = 0, iou = 0;
  double floor_error_m = 0, tilt_error_deg = 0;
  double object_center_error_m = -1;  ///< max over seen graspable objects; -1 when not semantic
  int objects_scored = 0;
  std::vector<std::pair<std::string, double>> object_errors;
};

bool anyNear(const std::function<bool(int, int)>& pred, int i, int j) {
  for (int dj = -1; dj <= 1; ++dj)
    for (int di = -1; di <= 1; ++di)
      if (pred(i + di, j + dj)) return true;
  return false;
}

Quality score(const BenchHome& h, const mapping::MapResult& m, const sim::OccupancyGrid& truth, const ScanVisibility& vis,
              const perception::Backend& backend) {
  Quality q;
  const Eigen::Isometry3d T_world_map = h.T_world_file * m.T_scan_map;
  const Eigen::Isometry3d T_map_world = T_world_map.inverse();
  const auto& g = m.grid;
  auto truthOccupied = [&](int i, int j) { return truth.inside(i, j) && truth.at(i, j) == sim::Cell::occupied; };
  auto truthFree = [&](int i, int j) { return truth.inside(i, j) && truth.at(i, j) == sim::Cell::free; };
  auto mapObstacle = [&](int i, int j) { return g.inside(i, j) && g.at(i, j) == mapping::CellState::obstacle; };
  auto toTruth = [&](const Eigen::Vector2d& xy_map) {
    return truth.cellOf((T_world_map * Eigen::Vector3d(xy_map.x(), xy_map.y(), 0)).head<2>());
  };
  auto toMap = [&](const Eigen::Vector2d& xy_world) {
    return g.cellOf((T_map_world * Eigen::Vector3d(xy_world.x(), xy_world.y(), 0)).head<2>());
  };
  // Precision and the free-space false rate, over map cells.
  std::int64_t obstacles = 0, right = 0, free_cells = 0, free_wrong = 0;
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const auto state = g.at(i, j);
      if (state == mapping::CellState::unexplored) continue;
      const Eigen::Vector2i t = toTruth(g.center(i, j));
      if (state == mapping::CellState::obstacle) {
        ++obstacles;
        right += anyNear(truthOccupied, t.x(), t.y());
      } else {
        ++free_cells;
        // Wrong only when deep inside a true obstacle (no true free cell within one cell).
        if (truthOccupied(t.x(), t.y()) && !anyNear(truthFree, t.x(), t.y())) ++free_wrong;
      }
    }
  // Recall over the true obstacle cells the scan saw; strict IoU over truth cells, the map read at
  // each truth cell's centre.
  std::int64_t seen = 0, found = 0, inter = 0, uni = 0;
  for (int j = 0; j < truth.height; ++j)
    for (int i = 0; i < truth.width; ++i) {
      const std::size_t k = static_cast<std::size_t>(j) * truth.width + i;
      const Eigen::Vector2i c = toMap(truth.center(i, j));
      const bool map_here = mapObstacle(c.x(), c.y());
      const bool true_here = vis.obstacle_seen[k] != 0;
      if (true_here) {
        ++seen;
        found += anyNear(mapObstacle, c.x(), c.y());
      }
      inter += map_here && true_here;
      uni += map_here || true_here;
    }
  q.precision = obstacles ? static_cast<double>(right) / obstacles : 0;
  q.recall = seen ? static_cast<double>(found) / seen : 0;
  q.free_false_rate = free_cells ? static_cast<double>(free_wrong) / free_cells : 0;
  q.iou = uni ? static_cast<double>(inter) / uni : 0;
  // Floor: height of the true floor in the map over the home's extent, and the tilt of map z.
  const auto b = h.scene.bounds();
  for (double x : {b.min.x(), b.max.x()})
    for (double y : {b.min.y(), b.max.y()})
      q.floor_error_m = std::max(q.floor_error_m, std::abs((T_map_world * Eigen::Vector3d(x, y, 0)).z()));
  q.tilt_error_deg = std::acos(std::clamp(T_world_map.linear().col(2).z(), -1.0, 1.0)) * 180.0 / kPi;

  // Objects: the centre of the voxels near each seen graspable object whose embedding matches its
  // label best among the home's labels, each voxel weighted by its detection rate (as the query
  // weighs a candidate's voxels).
  const perception::TextEncoder* enc = backend.textEncoder();
  if (!enc || m.voxels.embedding_dim == 0) return q;
  std::vector<std::string> labels;
  for (const auto& o : h.scene.objects)
    if (o.kind != sim::ObjectKind::structure && std::find(labels.begin(), labels.end(), o.label) == labels.end())
      labels.push_back(o.label);
  std::vector<std::vector<float>> text;
  for (const auto& l : labels) text.push_back(enc->encode(l));
  std::vector<int> best_label(m.voxels.voxels.size(), -1);
  for (std::size_t v = 0; v < m.voxels.voxels.size(); ++v) {
    const auto& vox = m.voxels.voxels[v];
    if (vox.embedding_row < 0) continue;
    const std::vector<float> e = m.voxels.embedding(static_cast<std::size_t>(vox.embedding_row));
    float best = -2;
    for (std::size_t l = 0; l < text.size(); ++l) {
      const float s = perception::similarity(e, text[l]);
      if (s > best) {
        best = s;
        best_label[v] = static_cast<int>(l);
      }
    }
  }
  // Each labelled voxel belongs to the nearest object of its label within 0.3 m (the homes put
  // same-label distractors side by side on purpose: two apples must not share voxels).
  std::vector<const sim::Object*> owner(m.voxels.voxels.size(), nullptr);
  std::vector<Eigen::Vector3f> centres;
  std::vector<const sim::Object*> scored;
  for (const auto& o : h.scene.objects) {
    if (o.kind != sim::ObjectKind::graspable) continue;
    if (!std::binary_search(vis.objects_seen.begin(), vis.objects_seen.end(), o.id)) continue;
    const sim::Aabb box = sim::objectBounds(o);
    scored.push_back(&o);
    centres.push_back((T_map_world * (0.5 * (box.min + box.max))).cast<float>());
  }
  for (std::size_t v = 0; v < m.voxels.voxels.size(); ++v) {
    if (best_label[v] < 0) continue;
    float nearest = 0.3f;
    for (std::size_t k = 0; k < scored.size(); ++k) {
      if (labels[static_cast<std::size_t>(best_label[v])] != scored[k]->label) continue;
      const float d = (m.voxels.voxels[v].position - centres[k]).norm();
      if (d <= nearest) {
        nearest = d;
        owner[v] = scored[k];
      }
    }
  }
  q.object_center_error_m = 0;
  for (std::size_t k = 0; k < scored.size(); ++k) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double weight = 0;
    for (std::size_t v = 0; v < m.voxels.voxels.size(); ++v) {
      if (owner[v] != scored[k]) continue;
      const auto& vox = m.voxels.voxels[v];
      sum += vox.detectionRate() * vox.position.cast<double>();  // as a query's candidate centre
      weight += vox.detectionRate();
    }
    const Eigen::Vector3d off = weight > 0 ? Eigen::Vector3d(sum / weight - centres[k].cast<double>()) : Eigen::Vector3d::Zero();
    const double err = weight > 0 ? off.norm() : 99.0;
    if (const char* debug = std::getenv("OKROBOT_BENCH_DEBUG"); debug && weight > 0) {
      // Developers: which way each centre is off (scan drift shows as a turn about the first
      // camera); OKROBOT_BENCH_DEBUG=2 lists the object's voxels too.
      std::fprintf(stderr, "[map] %s#%d at (%.2f, %.2f, %.2f): centre off by (%.3f, %.3f, %.3f)\n", scored[k]->label.c_str(),
                   scored[k]->id, centres[k].x(), centres[k].y(), centres[k].z(), off.x(), off.y(), off.z());
      for (std::size_t v = 0; v < m.voxels.voxels.size() && debug[0] == '2'; ++v)
        if (owner[v] == scored[k]) {
          const auto& vox = m.voxels.voxels[v];
          std::fprintf(stderr, "[map]   voxel (%.3f, %.3f, %.3f) rate %.2f points %u\n", vox.position.x(), vox.position.y(),
                       vox.position.z(), vox.detectionRate(), static_cast<unsigned>(vox.points));
        }
    }
    q.object_errors.emplace_back(scored[k]->label + "#" + std::to_string(scored[k]->id), err);
    q.object_center_error_m = std::max(q.object_center_error_m, err);
    ++q.objects_scored;
  }
  return q;
}

struct Speed {
  std::size_t threads = 0;
  double decode_only_s = 0, build_s = 0;
  double decode_as_built_s = 0;  // the parts the build decodes (RGB at its reduced scale)
  mapping::MapTimings timing;
  int frames = 0;
};

// Run `fn` on a pool of `threads` workers from inside a worker, so exactly `threads` threads work.
template <class Fn>
auto onPool(std::size_t threads, Fn fn) {
  ThreadPool pool(threads);
  return pool.submit([&pool, &fn] { return fn(pool); }).get();
}

constexpr char kUsage[] =
    "usage: okrobot bench map [--seeds A-B] [--frames F] [--threads LIST] [--backend B]\n"
    "                         [--cache DIR] [--json] [--quiet]\n"
    "\n"
    "Builds the map of each synthetic home (okrobot synth, cached in DIR) and scores it in\n"
    "the scene's world frame against the true 10 cm occupancy, with a one-cell tolerance:\n"
    "obstacle precision, recall (over true obstacle cells the scan saw within the map's\n"
    "depth range), free cells inside true obstacles, strict cell IoU, floor height and tilt\n"
    "error, and each seen object's voxel centre error. Then times the build of the first\n"
    "home at each thread count next to decoding the same frames alone.\n"
    "\n"
    "  --seeds A-B      homes (default 1-5)\n"
    "  --frames F       frames per scan (default 1800 = 60 s)\n"
    "  --threads LIST   thread counts to time, comma-separated (default 1,2)\n"
    "  --backend B      perception backend: labels (default) or none\n"
    "  --options JSON   map options (as in POST /api/v1/maps), e.g. '{\"stride\":2}'\n"
    "  --cache DIR      where synthetic scans are kept (default /tmp/okrobot-bench)\n"
    "  --json           one JSON object on stdout (keys documented in the README)\n";

}  // namespace

int runMapBench(const std::vector<std::string>& args) {
  BenchCommonArgs common;
  std::vector<std::size_t> thread_counts = {1, 2};
  std::string backend_name = "labels";
  std::string options_json;
  const auto status = parseBenchArgs(args, "map", kUsage, common, [&](std::size_t& i) -> std::string {
    const std::string& a = args[i];
    const std::string* v = i + 1 < args.size() ? &args[i + 1] : nullptr;
    if (a == "--threads") {
      thread_counts.clear();
      if (!v || !parseThreadList(*v, thread_counts)) return "--threads expects e.g. 1,2";
    } else if (a == "--backend") {
      if (!v) return "--backend expects a name";
      backend_name = *v;
    } else if (a == "--options") {
      if (!v) return "--options expects a JSON object of map options";
      options_json = *v;
    } else {
      return unknownBenchArg(a);
    }
    ++i;
    return "";
  });
  if (status) return *status;

  const std::uint64_t seed_lo = common.seed_lo, seed_hi = common.seed_hi;
  const int frames = common.frames;
  const fs::path cache = common.cache;
  const bool as_json = common.json, quiet = common.quiet;
  try {
    PerceptionConfig pc;
    pc.backend = backend_name;
    const auto backend = perception::makeBackend(pc);
    const mapping::MapOptions options = mapping::mapOptionsFromJson(options_json);
    json per_seed = json::array();
    double sum_p = 0, sum_r = 0, sum_f = 0, sum_iou = 0, max_floor = 0, max_tilt = 0, max_obj = -1;
    double max_pose = 0, max_reported = 0;
    double build_s = 0;
    int homes = 0;
    ThreadPool pool(0);
    for (std::uint64_t seed = seed_lo; seed <= seed_hi; ++seed) {
      const BenchHome h = prepareHome(seed, frames, cache, quiet);
      const auto scan = scan::openScan(h.scan_path);
      const auto detector = backend->makeDetector(benchDetectorContext(*scan, seed));
      const auto t0 = Clock::now();
      const mapping::MapResult m = buildMap(*scan, options, backend->info(), detector.get(), pool);
      const double seconds = since(t0);
      // Default-option maps are what `bench query` reads: keep them.
      if (options_json.empty())
        mapping::writeMapFile(cache / (h.scan_path.stem().string() + "." + backend->info().backend + ".map"), m);
      const sim::OccupancyGrid truth = sim::groundTruthGrid(h.scene);
      const ScanVisibility vis = scanVisibility(h, &truth, options, pool);
      const Quality q = score(h, m, truth, vis, *backend);
      json objects = json::object();
      for (const auto& [name, err] : q.object_errors) objects[name] = err;
      // Camera positions against the true walk, in the file frame: as the scan reports them and
      // as the build used them (refined).
      double pose_max = 0, pose_sum = 0, reported_max = 0, reported_sum = 0;
      const Eigen::Isometry3d T_file_world = h.T_world_file.inverse();
      const std::size_t n_poses = std::min(h.trajectory.T_world_camera.size(), m.T_scan_camera.size());
      for (std::size_t k = 0; k < n_poses; ++k) {
        const Eigen::Vector3d truth_c = T_file_world * h.trajectory.T_world_camera[k].translation();
        const double e = (m.T_scan_camera[k].translation() - truth_c).norm();
        const double r = (scan->info().T_world_camera[k].translation() - truth_c).norm();
        pose_max = std::max(pose_max, e);
        pose_sum += e;
        reported_max = std::max(reported_max, r);
        reported_sum += r;
      }
      const double pose_n = std::max<std::size_t>(1, n_poses);
      max_pose = std::max(max_pose, pose_max);
      max_reported = std::max(max_reported, reported_max);
      per_seed.push_back({{"seed", seed}, {"obstacle_precision", q.precision}, {"obstacle_recall", q.recall},
                          {"free_false_rate", q.free_false_rate}, {"obstacle_iou", q.iou},
                          {"floor_error_m", q.floor_error_m}, {"tilt_error_deg", q.tilt_error_deg},
                          {"object_center_error_m", q.object_center_error_m < 0 ? json(nullptr) : json(q.object_center_error_m)},
                          {"objects_scored", q.objects_scored}, {"object_errors_m", objects},
                          {"build_s", seconds}, {"voxels", m.voxels.voxels.size()},
                          {"memory_bytes", m.voxels.memoryBytes()}, {"frames_used", m.frames_used},
                          {"wall_yaw_deg", m.floor.wall_yaw_deg}, {"min_obstacle_points", m.min_obstacle_points},
                          {"pose_error_m", {{"max", pose_max}, {"mean", pose_sum / pose_n}}},
                          {"reported_pose_error_m", {{"max", reported_max}, {"mean", reported_sum / pose_n}}},
                          {"pose_refinement", {{"enabled", m.pose_refinement.enabled},
                                               {"keyframes", m.pose_refinement.keyframes},
                                               {"accepted", m.pose_refinement.accepted},
                                               {"max_correction_m", m.pose_refinement.max_correction_m},
                                               {"max_correction_deg", m.pose_refinement.max_correction_deg},
                                               {"time_s", m.pose_refinement.time_s}}}});
      if (!quiet && !as_json)
        std::printf("seed %llu: precision %.3f recall %.3f free-false %.4f IoU %.3f floor %.3f m tilt %.2f deg "
                    "objects %d max-centre-error %.3f m, camera error max %.3f m (reported %.3f m), build %.1f s\n",
                    static_cast<unsigned long long>(seed), q.precision, q.recall, q.free_false_rate, q.iou,
                    q.floor_error_m, q.tilt_error_deg, q.objects_scored, q.object_center_error_m, pose_max, reported_max, seconds);
      sum_p += q.precision;
      sum_r += q.recall;
      sum_f += q.free_false_rate;
      sum_iou += q.iou;
      max_floor = std::max(max_floor, q.floor_error_m);
      max_tilt = std::max(max_tilt, q.tilt_error_deg);
      if (q.object_center_error_m >= 0) max_obj = std::max(max_obj, q.object_center_error_m);
      build_s += seconds;
      ++homes;
    }

    // Speed: the first home at each thread count, next to decoding the same frames alone.
    const BenchHome h = prepareHome(seed_lo, frames, cache, true);
    const auto scan = scan::openScan(h.scan_path);
    const auto detector = backend->makeDetector(benchDetectorContext(*scan, seed_lo));
    std::vector<Speed> speeds;
    for (std::size_t t : thread_counts) {
      Speed s;
      s.threads = t;
      scan::FrameParts parts;
      parts.instance_ids = detector != nullptr;
      const auto decodeAll = [&](const scan::FrameParts& what) {
        return onPool(t, [&](ThreadPool& p) {
          const auto t0 = Clock::now();
          p.parallelFor(scan->info().frame_count, [&](std::size_t i) { (void)scan->frame(i, what); });
          return since(t0);
        });
      };
      s.decode_only_s = decodeAll(parts);
      s.decode_as_built_s = decodeAll(mapping::mapFrameParts(scan->info(), detector.get()));
      const mapping::MapResult m = onPool(t, [&](ThreadPool& p) {
        return buildMap(*scan, options, backend->info(), detector.get(), p);
      });
      s.build_s = m.timing.total_s;
      s.timing = m.timing;
      s.frames = m.frames_used;
      speeds.push_back(s);
      if (!quiet && !as_json)
        std::printf("speed, %zu thread(s), %d frames: decode-only %.2f s, build %.2f s (%.2fx; %.2fx the %.2f s "
                    "decode of the parts the build reads); per frame: "
                    "decode %.2f ms, perception %.2f ms, fusion %.2f ms; floor %.2f s, grid %.2f s\n",
                    t, s.frames, s.decode_only_s, s.build_s, s.build_s / s.decode_only_s,
                    s.build_s / s.decode_as_built_s, s.decode_as_built_s,
                    1e3 * m.timing.decode_s / s.frames, 1e3 * m.timing.perception_s / s.frames,
                    1e3 * m.timing.fusion_s / s.frames, m.timing.floor_s, m.timing.grid_s);
    }
    const Speed& last = speeds.back();
    json speed_rows = json::array();
    for (const auto& s : speeds)
      speed_rows.push_back({{"threads", s.threads}, {"decode_only_s", s.decode_only_s}, {"build_s", s.build_s},
                            {"ratio", s.build_s / s.decode_only_s},
                            {"decode_as_built_s", s.decode_as_built_s},
                            {"ratio_as_built", s.build_s / s.decode_as_built_s},
                            {"per_frame_ms", {{"decode", 1e3 * s.timing.decode_s / s.frames},
                                              {"perception", 1e3 * s.timing.perception_s / s.frames},
                                              {"fusion", 1e3 * s.timing.fusion_s / s.frames}}},
                            {"floor_s", s.timing.floor_s}, {"grid_s", s.timing.grid_s}});
    const json out = {
        {"obstacle_precision", sum_p / homes}, {"obstacle_recall", sum_r / homes},
        {"free_false_rate", sum_f / homes},    {"obstacle_iou", sum_iou / homes},
        {"floor_error_m", max_floor},          {"tilt_error_deg", max_tilt},
        {"object_center_error_m", max_obj < 0 ? json(nullptr) : json(max_obj)},
        {"pose_error_m", max_pose},
        {"reported_pose_error_m", max_reported},
        {"build_s", last.build_s},             {"decode_only_s", last.decode_only_s},
        {"threads", last.threads},             {"frames", frames},
        {"backend", backend->info().backend},  {"seeds", {seed_lo, seed_hi}},
        {"mean_build_s", build_s / homes},     {"speed", speed_rows},
        {"per_seed", per_seed},
    };
    if (as_json) std::printf("%s\n", dumpJson(out).c_str());
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot bench map: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
