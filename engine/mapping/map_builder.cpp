// buildMap: select frames, fit the floor on a sample of them, then one parallel pass over the
// frames (decode, detect, back-project, fuse into per-worker integer accumulators), then merge,
// and the obstacle grid. Integer sums make the result independent of thread count and order.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>

#include "engine/core/error.h"
#include "engine/mapping/depth_mask.h"
#include "engine/mapping/floor.h"
#include "engine/mapping/pose_refine.h"
#include "engine/mapping/map_builder.h"
#include "engine/mapping/voxel_accumulator.h"
#include "engine/scan/scan.h"

namespace okrobot::mapping {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// floor() without a libm call (baseline x86-64 has no SSE4.1 round instruction).
inline std::int64_t floorToInt(float x) {
  const auto i = static_cast<std::int64_t>(x);
  return i - (static_cast<float>(i) > x);
}

void validate(const MapOptions& o) {
  auto bad = [](const std::string& key, const std::string& why) {
    throw Error(Code::invalid_argument, "options." + key + ": " + why, "options." + key);
  };
  if (o.stride < 1) bad("stride", "must be at least 1");
  if (o.max_frames < 0) bad("max_frames", "must be >= 0");
  if (!(o.min_depth > 0) || !(o.max_depth > o.min_depth)) bad("max_depth", "needs 0 < min_depth < max_depth");
  if (!(o.voxel_size >= 0.01 && o.voxel_size <= 0.5)) bad("voxel_size", "must be within 0.01..0.5 m");
  if (!(o.cell_size >= 0.02 && o.cell_size <= 1)) bad("cell_size", "must be within 0.02..1 m");
  if (!(o.obstacle_max_z > o.obstacle_min_z)) bad("obstacle_max_z", "must exceed obstacle_min_z");
  if (!(o.inflation_radius >= 0 && o.inflation_radius <= 2)) bad("inflation_radius", "must be within 0..2 m");
}

// Frames to use: every stride-th, minus fast-moving ones, evenly thinned to max_frames.
std::vector<std::size_t> selectFrames(const scan::ScanInfo& info, const MapOptions& o) {
  std::vector<std::size_t> out;
  const std::size_t n = info.frame_count;
  const double max_turn = o.max_turn_dps * kPi / 180.0;
  for (std::size_t i = 0; i < n; i += static_cast<std::size_t>(o.stride)) {
    if (i > 0 && i < info.timestamps.size()) {
      const double dt = info.timestamps[i] - info.timestamps[i - 1];
      if (dt > 1e-6) {
        const auto& a = info.T_world_camera[i - 1];
        const auto& b = info.T_world_camera[i];
        const double speed = (b.translation() - a.translation()).norm() / dt;
        const double turn = Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() / dt;
        if (speed > o.max_speed_mps || turn > max_turn) continue;
      }
    }
    out.push_back(i);
  }
  if (o.max_frames > 0 && out.size() > static_cast<std::size_t>(o.max_frames)) {
    std::vector<std::size_t> thin;
    const std::size_t m = static_cast<std::size_t>(o.max_frames);
    for (std::size_t k = 0; k < m; ++k) thin.push_back(out[k * out.size() / m]);
    out.swap(thin);
  }
  return out;
}

// Floor samples of one frame: points on a coarse pixel lattice with normals from neighbours.
void floorSamples(const scan::Frame& f, const MapOptions& o, FloorSamples& out) {
  std::vector<std::uint8_t> ok;
  depthMask(f, o, ok);
  // Normals from neighbours 6 px apart (about 13 cm at 2 m): closer ones drown in depth noise.
  const Eigen::Matrix3d R = f.T_world_camera.linear();
  const Eigen::Vector3d t = f.T_world_camera.translation();
  for (const SurfacePoint& s : surfacePoints(f, ok, 3, 6, 0.15, 0)) {
    out.points.push_back((R * s.p + t).cast<float>());
    out.normals.push_back((R * s.n).cast<float>());
  }
}

// Per-worker state of the frame pass.
struct WorkerState {
  explicit WorkerState(int dim) : voxels(dim) {}
  VoxelAccumulator voxels;
  std::vector<std::uint32_t> floor_count, band_count;  // grid cells
  std::int64_t points = 0;
  Clock::duration decode{}, perception{}, fusion{};
  // scratch
  std::vector<std::uint8_t> ok;
  std::vector<std::uint8_t> owner;
  std::vector<std::int64_t> emb_q;  // detections * dim: embeddings scaled by kEmbeddingScale
  FlatIndex pairs{1024};
  std::vector<std::uint32_t> pair_count;
  std::vector<std::uint64_t> pair_key;
  std::vector<float> xn;       // (u - cx) / fx per column
  std::vector<int> rgb_col;    // RGB column of each depth column
};

}  // namespace

scan::FrameParts mapFrameParts(const scan::ScanInfo& info, const perception::Detector* detector) {
  scan::FrameParts parts;
  parts.instance_ids = detector != nullptr;
  if (detector && detector->readsRgbPixels()) return parts;
  for (int scale : {8, 4, 2}) {
    if (10 * scan::rgbScaledSize(info.rgb_width, scale) >= 9 * info.depth_width &&
        10 * scan::rgbScaledSize(info.rgb_height, scale) >= 9 * info.depth_height) {
      parts.rgb_scale = scale;
      break;
    }
  }
  return parts;
}

MapResult buildMap(const scan::Scan& scan, const MapOptions& options, const perception::BackendInfo& backend,
                   const perception::Detector* detector, ThreadPool& pool, const Progress& progress,
                   const StopToken& caller_stop) {
  validate(options);
  const auto t_start = Clock::now();
  const StopToken stop = StopToken::anyOf(caller_stop, progress.stop);
  const scan::ScanInfo& info = scan.info();
  MapResult result;
  result.options = options;
  result.perception = backend;
  result.frames_total = static_cast<int>(info.frame_count);
  const std::vector<std::size_t> frames = selectFrames(info, options);
  if (frames.empty())
    throw Error(Code::corrupt_input, "no usable frames (all skipped by stride or the motion filter)", "frames");
  result.frames_used = static_cast<int>(frames.size());
  const int dim = (detector && backend.semantic) ? backend.embedding_dim : 0;

  // 1. Floor and gravity, from up to 48 frames spread over the scan (depth only: cheap), posed as
  // the scan reports them (drift hardly turns the floor plane; the refinement comes in step 3).
  progress(0.0, "floor");
  const auto t_floor = Clock::now();
  Eigen::Vector3d up_guess = Eigen::Vector3d::Zero();
  for (std::size_t i : frames) up_guess -= info.T_world_camera[i].linear().col(1);  // camera up = -y
  if (up_guess.norm() < 1e-9) up_guess = -info.T_world_camera[frames.front()].linear().col(1);
  up_guess.normalize();
  FloorSamples samples;
  samples.up_guess = up_guess;
  if (!options.floor_plane || options.align_walls) {
    const std::size_t count = std::min<std::size_t>(48, frames.size());
    std::vector<FloorSamples> per(count);
    scan::FrameParts depth_only;
    depth_only.rgb = false;
    pool.parallelFor(
        count,
        [&](std::size_t k, std::size_t) {
          const scan::Frame f = scan.frame(frames[k * frames.size() / count], depth_only);
          floorSamples(f, options, per[k]);
        },
        stop);
    for (auto& s : per) {
      samples.points.insert(samples.points.end(), s.points.begin(), s.points.end());
      samples.normals.insert(samples.normals.end(), s.normals.begin(), s.normals.end());
    }
  }
  if (options.floor_plane) {
    result.floor.plane_scan = *options.floor_plane;
    result.floor.overridden = true;
    const Eigen::Vector3d n = options.floor_plane->head<3>().normalized();
    result.floor.tilt_deg = std::acos(std::clamp(n.dot(up_guess), -1.0, 1.0)) * 180.0 / kPi;
  } else {
    result.floor = fitFloor(samples);
  }
  result.T_scan_map = mapFrameFromFloor(result.floor.plane_scan, info.T_world_camera[frames.front()]);
  if (options.align_walls) {
    const double yaw = dominantWallYaw(samples, result.T_scan_map.inverse());
    result.T_scan_map = result.T_scan_map * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
    result.floor.wall_yaw_deg = yaw * 180.0 / kPi;
  }
  const Eigen::Isometry3d T_map_scan = result.T_scan_map.inverse();
  result.timing.floor_s = seconds(Clock::now() - t_floor);
  stop.throwIfStopped();

  // 2. The grid covers every camera position plus the depth range around it.
  Eigen::Vector2d lo(1e30, 1e30), hi(-1e30, -1e30);
  for (std::size_t i : frames) {
    const Eigen::Vector3d c = T_map_scan * info.T_world_camera[i].translation();
    lo = lo.cwiseMin(c.head<2>());
    hi = hi.cwiseMax(c.head<2>());
  }
  const double margin = options.max_depth + 2 * options.cell_size;
  ObstacleGrid& grid = result.grid;
  grid.resolution = options.cell_size;
  grid.origin = Eigen::Vector2d(std::floor((lo.x() - margin) / grid.resolution) * grid.resolution,
                                std::floor((lo.y() - margin) / grid.resolution) * grid.resolution);
  grid.width = static_cast<int>(std::ceil((hi.x() + margin - grid.origin.x()) / grid.resolution));
  grid.height = static_cast<int>(std::ceil((hi.y() + margin - grid.origin.y()) / grid.resolution));
  if (static_cast<double>(grid.width) * grid.height > 16e6)
    throw Error(Code::corrupt_input,
                "the scan spans " + std::to_string(grid.width) + " x " + std::to_string(grid.height) +
                    " cells: larger than 16 million (poses far apart?); use a larger options.cell_size",
                "options.cell_size");
  const std::size_t cells = static_cast<std::size_t>(grid.width) * grid.height;

  // 3. The frame pass, with pose refinement (pose_refine.h) inside it.
  PoseRefiner refiner(info, frames, options, up_guess);
  std::vector<std::unique_ptr<WorkerState>> workers;
  for (std::size_t w = 0; w < pool.workerSlots(); ++w) workers.push_back(std::make_unique<WorkerState>(dim));
  const scan::FrameParts parts = mapFrameParts(info, detector);
  std::atomic<std::size_t> done{0};
  std::mutex progress_mutex;
  const auto t_frames = Clock::now();
  const float vinv = static_cast<float>(1.0 / options.voxel_size);
  const float ginv = static_cast<float>(1.0 / grid.resolution);
  const float band_lo = static_cast<float>(options.obstacle_min_z), band_hi = static_cast<float>(options.obstacle_max_z);
  const float floor_tol = 0.05f;
  const float gox = static_cast<float>(grid.origin.x()), goy = static_cast<float>(grid.origin.y());

  auto countCell = [&](WorkerState& ws, const Eigen::Vector3f& pm) {
    const auto gi = floorToInt((pm.x() - gox) * ginv);
    const auto gj = floorToInt((pm.y() - goy) * ginv);
    if (gi < 0 || gj < 0 || gi >= grid.width || gj >= grid.height) return;
    const std::size_t cell = static_cast<std::size_t>(gj) * grid.width + gi;
    if (std::abs(pm.z()) <= floor_tol) ++ws.floor_count[cell];
    else if (pm.z() >= band_lo && pm.z() <= band_hi) ++ws.band_count[cell];
  };
  auto processFrame = [&](std::size_t k, std::size_t worker) {
    WorkerState& ws = *workers[worker];
    if (ws.floor_count.empty()) {
      ws.floor_count.assign(cells, 0);
      ws.band_count.assign(cells, 0);
    }
    const auto t0 = Clock::now();
    scan::Frame f = scan.frame(frames[k], parts);
    ws.decode += Clock::now() - t0;
    // Not timed as decode: the registration's own time is in pose_refinement.time_s.
    const std::optional<Eigen::Isometry3d> T_scan_camera = refiner.pose(f, stop);
    if (!T_scan_camera) return;  // stopped, or a keyframe failed (its error ends the build)
    const auto t1 = Clock::now();
    const int w = f.depth_width, h = f.depth_height;
    const std::size_t n = static_cast<std::size_t>(w) * h;

    // Detections, and which detection owns each depth pixel (the highest score wins).
    std::vector<perception::Instance> instances;
    std::vector<std::int64_t> weight_q;
    std::vector<std::uint32_t> emb_id;  // VoxelAccumulator::embeddingId of each detection's embedding
    if (detector) {
      // The frame's buffers lent to the detector's image and taken back for the fusion below:
      // a copy of each frame's RGB cost as much as the labels backend's detection.
      RgbdImage image = scan::toRgbdImage(std::move(f));
      instances = detector->detect(image, f.index, stop);
      if (f.rgb_width != info.rgb_width) {  // RGB decoded at a reduced scale: boxes in full-size pixels
        const float bx = static_cast<float>(info.rgb_width) / static_cast<float>(f.rgb_width);
        const float by = static_cast<float>(info.rgb_height) / static_cast<float>(f.rgb_height);
        for (auto& inst : instances) inst.box = {inst.box.x0 * bx, inst.box.y0 * by, inst.box.x1 * bx, inst.box.y1 * by};
      }
      f.rgb = std::move(image.rgb);
      f.depth = std::move(image.depth);
      f.confidence = std::move(image.confidence);
      f.instance_ids = std::move(image.instance_ids);
      if (instances.size() > 254) {
        std::stable_sort(instances.begin(), instances.end(),
                         [](const auto& a, const auto& b) { return a.score > b.score; });
        instances.resize(254);
      }
      ws.owner.assign(n, 255);
      for (std::size_t i = 0; i < instances.size(); ++i) {
        const auto& inst = instances[i];
        if (inst.mask.size() != n) continue;
        // Eight mask bytes at a time: a mask covers a small part of the frame.
        for (std::size_t p0 = 0; p0 < n; p0 += 8) {
          const std::size_t end = std::min(n, p0 + 8);
          if (end - p0 == 8) {
            std::uint64_t word = 0;
            std::memcpy(&word, inst.mask.data() + p0, 8);
            if (word == 0) continue;
          }
          for (std::size_t p = p0; p < end; ++p)
            if (inst.mask[p] && (ws.owner[p] == 255 || instances[ws.owner[p]].score < inst.score))
              ws.owner[p] = static_cast<std::uint8_t>(i);
        }
      }
      ws.emb_q.assign(instances.size() * static_cast<std::size_t>(dim), 0);
      for (std::size_t i = 0; i < instances.size(); ++i) {
        const auto& inst = instances[i];
        weight_q.push_back(std::max<std::int64_t>(1, std::llround(std::clamp(inst.score, 0.0f, 1.0f) * kScoreScale)));
        std::int64_t* q = ws.emb_q.data() + i * static_cast<std::size_t>(dim);
        if (static_cast<int>(inst.embedding.size()) == dim)
          for (int c = 0; c < dim; ++c) q[c] = std::llround(inst.embedding[c] * kEmbeddingScale);
        emb_id.push_back(ws.voxels.embeddingId(dim > 0 ? q : nullptr));
      }
    }
    const auto t2 = Clock::now();
    ws.perception += t2 - t1;

    // Back-project and fuse.
    depthMask(f, options, ws.ok);
    const Eigen::Isometry3d T_map_camera = T_map_scan * *T_scan_camera;
    const Eigen::Matrix3f R = T_map_camera.linear().cast<float>();
    const Eigen::Vector3f t = T_map_camera.translation().cast<float>();
    const float fx = static_cast<float>(f.K(0, 0)), fy = static_cast<float>(f.K(1, 1));
    const float cx = static_cast<float>(f.K(0, 2)), cy = static_cast<float>(f.K(1, 2));
    const bool has_rgb = !f.rgb.empty();
    const double sx = has_rgb ? static_cast<double>(f.rgb_width) / w : 0, sy = has_rgb ? static_cast<double>(f.rgb_height) / h : 0;
    ws.pairs.clear();
    ws.pair_count.clear();
    ws.pair_key.clear();
    std::uint64_t last_pair = ~0ull;  // (voxel << 8 | detection) of the last pixel, and its slot
    std::uint32_t last_slot = 0;
    // Per-column factors, computed once per frame.
    ws.xn.resize(static_cast<std::size_t>(w));
    ws.rgb_col.resize(static_cast<std::size_t>(w));
    for (int u = 0; u < w; ++u) {
      ws.xn[u] = (static_cast<float>(u) - cx) / fx;
      ws.rgb_col[u] = has_rgb ? std::min(f.rgb_width - 1, static_cast<int>((u + 0.5) * sx)) : 0;
    }
    for (int v = 0; v < h; ++v) {
      const float yn = (static_cast<float>(v) - cy) / fy;
      const int rv = has_rgb ? std::min(f.rgb_height - 1, static_cast<int>((v + 0.5) * sy)) : 0;
      const Eigen::Vector3f row_base = R.col(1) * yn + R.col(2);  // R * (0, yn, 1)
      for (int u = 0; u < w; ++u) {
        const std::size_t p = static_cast<std::size_t>(v) * w + u;
        const std::uint8_t grade = ws.ok[p];
        if (!grade) continue;
        const float d = f.depth[p];
        const Eigen::Vector3f pm = (R.col(0) * ws.xn[u] + row_base) * d + t;
        if (grade == 1) {  // obstacle grid only
          countCell(ws, pm);
          continue;
        }
        const std::uint64_t key = packVoxelKey(floorToInt(pm.x() * vinv), floorToInt(pm.y() * vinv), floorToInt(pm.z() * vinv));
        if (key == FlatIndex::kEmpty) continue;
        const std::uint8_t* rgb = nullptr;
        if (has_rgb) rgb = &f.rgb[(static_cast<std::size_t>(rv) * f.rgb_width + ws.rgb_col[u]) * 3];
        const std::uint32_t voxel = ws.voxels.addPoint(key, pm, rgb);
        ++ws.points;
        if (detector && ws.owner[p] != 255) {
          const std::uint64_t pk = static_cast<std::uint64_t>(voxel) << 8 | ws.owner[p];
          if (pk != last_pair) {  // neighbouring pixels mostly share voxel and detection
            bool inserted = false;
            last_slot = ws.pairs.findOrInsert(pk, static_cast<std::uint32_t>(ws.pair_count.size()), inserted);
            last_pair = pk;
            if (inserted) {
              ws.pair_count.push_back(0);
              ws.pair_key.push_back(pk);
            }
          }
          ++ws.pair_count[last_slot];
        }
        countCell(ws, pm);
      }
    }
    for (std::size_t s = 0; s < ws.pair_key.size(); ++s) {
      const auto voxel = static_cast<std::uint32_t>(ws.pair_key[s] >> 8);
      const auto inst = static_cast<std::size_t>(ws.pair_key[s] & 0xff);
      const auto& in = instances[inst];
      BestView best;
      best.frame = static_cast<std::int32_t>(f.index);
      best.score = in.score;
      best.box = {in.box.x0, in.box.y0, in.box.x1, in.box.y1};
      ws.voxels.addDetection(voxel, ws.pair_count[s], weight_q[inst],
                             dim > 0 ? ws.emb_q.data() + inst * static_cast<std::size_t>(dim) : nullptr, emb_id[inst], best);
    }
    ws.fusion += Clock::now() - t2;

    const std::size_t finished = ++done;
    if (finished % 16 == 0 || finished == frames.size()) {
      std::lock_guard lock(progress_mutex);
      const double elapsed = seconds(Clock::now() - t_frames);
      const double eta = elapsed / static_cast<double>(finished) * static_cast<double>(frames.size() - finished);
      progress(0.05 + 0.85 * static_cast<double>(finished) / frames.size(),
               "frames " + std::to_string(finished) + "/" + std::to_string(frames.size()) + ", eta " +
                   std::to_string(static_cast<int>(std::ceil(eta))) + " s");
    }
  };
  pool.parallelFor(
      frames.size(),
      [&](std::size_t k, std::size_t worker) {
        try {
          processFrame(k, worker);
        } catch (...) {
          refiner.abandon();  // else frames waiting for a keyframe this one was would wait forever
          throw;
        }
      },
      stop);

  // 4. Merge (integer sums: the order does not matter) and finish the voxels.
  progress(0.9, "grid");
  const auto t_merge = Clock::now();
  VoxelAccumulator& total = workers.front()->voxels;
  std::vector<std::uint32_t> floor_count(cells, 0), band_count(cells, 0);
  for (std::size_t w = 0; w < workers.size(); ++w) {
    WorkerState& ws = *workers[w];
    if (w > 0) total.merge(ws.voxels);
    result.points_used += ws.points;
    result.timing.decode_s += seconds(ws.decode);
    result.timing.perception_s += seconds(ws.perception);
    result.timing.fusion_s += seconds(ws.fusion);
    if (ws.floor_count.empty()) continue;
    for (std::size_t c = 0; c < cells; ++c) {
      floor_count[c] += ws.floor_count[c];
      band_count[c] += ws.band_count[c];
    }
  }
  stop.throwIfStopped();
  result.voxels = total.finish(options.voxel_size, options.float16);
  workers.clear();

  // 5. Obstacle grid. The point threshold scales with the sampling density: points per cell grow
  // with frames used and depth pixels per frame. Reference: 20 points for 1800 frames at
  // 192 x 256 (a 60 s LiDAR scan), never fewer than 3.
  if (options.min_obstacle_points > 0) {
    result.min_obstacle_points = options.min_obstacle_points;
  } else {
    const double density = static_cast<double>(frames.size()) / 1800.0 *
                           static_cast<double>(info.depth_width) * info.depth_height / (192.0 * 256.0) *
                           (grid.resolution * grid.resolution) / (0.1 * 0.1);
    result.min_obstacle_points = std::max(3, static_cast<int>(std::lround(20.0 * density)));
  }
  const std::uint32_t need = static_cast<std::uint32_t>(result.min_obstacle_points);
  const std::uint32_t need_floor = std::max<std::uint32_t>(1, need / 4);
  grid.cells.assign(cells, CellState::unexplored);
  for (std::size_t c = 0; c < cells; ++c) {
    if (band_count[c] >= need) grid.cells[c] = CellState::obstacle;
    else if (floor_count[c] >= need_floor) grid.cells[c] = CellState::free;
  }
  grid.inflation_radius = options.inflation_radius;
  grid.inflated = inflateObstacles(grid, options.inflation_radius);
  grid.largest_free_region_cells = largestFreeRegion(grid.inflated, grid.width, grid.height);
  result.timing.grid_s = seconds(Clock::now() - t_merge);
  result.pose_refinement = refiner.stats();
  result.T_scan_camera = refiner.allPoses();
  result.timing.total_s = seconds(Clock::now() - t_start);
  progress(1.0, "done");
  return result;
}

}  // namespace okrobot::mapping
