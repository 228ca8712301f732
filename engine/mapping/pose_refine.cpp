// PoseRefiner: keyframe-to-model point-to-plane ICP in four degrees of freedom, and a filter.
//
// The model is two sparse grids of surface cells (30 cm for the first iterations, which pull in
// drift of several centimetres, 15 cm for the rest); each cell keeps the sums of its points (and
// of their outer products) and of their camera-facing normals, so its plane is the points'
// principal plane. Each keyframe's points, once registered, are added to the model until a cell
// is full.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "engine/mapping/depth_mask.h"
#include "engine/mapping/pose_refine.h"
#include "engine/mapping/voxel_accumulator.h"
#include "engine/scan/scan.h"

namespace okrobot::mapping {

namespace {

constexpr double kPi = 3.14159265358979323846;

// One keyframe's samples, in its camera frame.
struct KeyframeSamples {
  std::size_t frame = 0;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;  // unit, facing the camera
};

// About 48 x 64 points with normals on a 192 x 256 depth image (whatever its size), not across
// depth steps, not at grazing angles (noisy depth, unreliable normals).
KeyframeSamples sampleKeyframe(const scan::Frame& f, const MapOptions& o) {
  KeyframeSamples out;
  out.frame = f.index;
  std::vector<std::uint8_t> ok;
  depthMask(f, o, ok);
  const int step = std::max(1, std::min(f.depth_width, f.depth_height) / 48);
  for (const SurfacePoint& s : surfacePoints(f, ok, step, step, 0.3, 0.2)) {
    out.points.push_back(s.p);
    out.normals.push_back(s.n);
  }
  return out;
}

// A sparse grid of surface cells. A cell's plane is the principal plane of its points; a cell
// whose points are not one thin plane (an edge, a corner, an object in front of a wall) is not
// used, nor one whose normals disagree on the side it is seen from.
class SurfaceGrid {
 public:
  SurfaceGrid(double cell, double max_thickness, std::uint32_t full)
      : inv_(1.0 / cell), max_thickness_(max_thickness), full_(full) {}

  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    const std::uint64_t key = keyOf(p);
    if (key == FlatIndex::kEmpty) return;
    bool inserted = false;
    const std::uint32_t i = index_.findOrInsert(key, static_cast<std::uint32_t>(cells_.size()), inserted);
    if (inserted) cells_.emplace_back();
    Cell& c = cells_[i];
    // A cell that has its points takes no more: the model stays where the surfaces were first
    // seen, and later keyframes, drifting, cannot drag it along.
    if (c.count >= full_) return;
    c.sum_p += p;
    c.sum_pp += p * p.transpose();
    c.sum_n += n;
    ++c.count;
    c.dirty = true;
  }

  // The plane of the cell holding `p`: false when the cell is empty, thin or not planar.
  bool plane(const Eigen::Vector3d& p, Eigen::Vector3d& centre, Eigen::Vector3d& normal) {
    const std::uint64_t key = keyOf(p);
    if (key == FlatIndex::kEmpty) return false;
    const std::uint32_t i = index_.find(key);
    if (i == FlatIndex::kNone) return false;
    Cell& c = cells_[i];
    if (c.dirty) fit(c);
    if (!c.planar) return false;
    centre = c.centre;
    normal = c.normal;
    return true;
  }

 private:
  struct Cell {
    Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sum_pp = Eigen::Matrix3d::Zero();
    Eigen::Vector3d sum_n = Eigen::Vector3d::Zero();
    std::uint32_t count = 0;
    bool dirty = true, planar = false;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  };
  void fit(Cell& c) const {
    c.dirty = false;
    c.planar = false;
    if (c.count < 6) return;
    const Eigen::Vector3d mean_n = c.sum_n / c.count;
    if (mean_n.norm() < 0.7) return;
    c.centre = c.sum_p / c.count;
    const Eigen::Matrix3d cov = c.sum_pp / c.count - c.centre * c.centre.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(cov);  // closed form: a tenth of the iterative solver's time
    const Eigen::Vector3d l = eig.eigenvalues().cwiseMax(0.0);  // ascending
    if (std::sqrt(l[0]) > max_thickness_ || l[0] > 0.2 * l[1]) return;
    c.normal = eig.eigenvectors().col(0);
    if (c.normal.dot(mean_n) < 0) c.normal = -c.normal;
    if (c.normal.dot(mean_n.normalized()) < 0.8) return;
    c.planar = true;
  }
  std::uint64_t keyOf(const Eigen::Vector3d& p) const {
    return packVoxelKey(static_cast<std::int64_t>(std::floor(p.x() * inv_)), static_cast<std::int64_t>(std::floor(p.y() * inv_)),
                        static_cast<std::int64_t>(std::floor(p.z() * inv_)));
  }
  double inv_, max_thickness_;
  std::uint32_t full_;
  FlatIndex index_{4096};
  std::vector<Cell> cells_;
};

// A correction: a turn by `yaw` about `up` through the origin, then a translation.
struct Correction {
  double yaw = 0;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Isometry3d iso(const Eigen::Vector3d& up) const {
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    D.linear() = Eigen::AngleAxisd(yaw, up).toRotationMatrix();
    D.translation() = t;
    return D;
  }
};

// A turn by theta about `up` through `pivot`, then a shift by dt, composed after `c`.
Correction compose(const Correction& c, double theta, const Eigen::Vector3d& dt, const Eigen::Vector3d& pivot,
                   const Eigen::Vector3d& up) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(theta, up).toRotationMatrix();
  Correction out;
  out.yaw = c.yaw + theta;
  out.t = R * (c.t - pivot) + pivot + dt;
  return out;
}

// Registration uses at most about this many of a keyframe's points (the model takes them all).
constexpr std::size_t kMaxRegistrationPoints = 1000;

struct IcpResult {
  bool ok = false;
  double theta = 0;
  Eigen::Vector3d dt = Eigen::Vector3d::Zero();
  int inliers = 0;
  Eigen::Matrix4d information = Eigen::Matrix4d::Zero();  ///< of (dt, theta), from the surfaces alone
};

// Register `s` (camera frame) posed at `T` against `coarse` then `fine`: the increment about the
// camera centre.
IcpResult registerKeyframe(const KeyframeSamples& s, const Eigen::Isometry3d& T, SurfaceGrid& coarse,
                           SurfaceGrid& fine, const Eigen::Vector3d& up) {
  IcpResult res;
  const Eigen::Vector3d pivot = T.translation();
  constexpr double kSigma = 0.01;                 // depth noise on a surface, metres
  constexpr double kHuber = 0.02;
  // A weak pull toward no increment, for directions the surfaces leave open (a keyframe facing
  // one flat wall); the filter (PoseRefiner::State) decides how much of the increment to take.
  const double prior_t = 1.0 / (0.05 * 0.05), prior_yaw = 1.0 / (0.05 * 0.05);
  Eigen::Vector4d x = Eigen::Vector4d::Zero();  // dt, theta
  const std::size_t stride = std::max<std::size_t>(1, s.points.size() / kMaxRegistrationPoints);
  const int iterations = 10;
  for (int it = 0; it < iterations; ++it) {
    const bool coarse_level = it < 4;
    SurfaceGrid& grid = coarse_level ? coarse : fine;
    const double max_d = coarse_level ? 0.15 : 0.06;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(x[3], up).toRotationMatrix();
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    int inliers = 0;
    for (std::size_t k = 0; k < s.points.size(); k += stride) {
      const Eigen::Vector3d q = R * (T * s.points[k] - pivot) + pivot + x.head<3>();
      const Eigen::Vector3d nq = R * (T.linear() * s.normals[k]);
      Eigen::Vector3d c, m;
      if (!grid.plane(q, c, m)) continue;
      if (nq.dot(m) < 0.7) continue;
      const double r = m.dot(q - c);
      if (std::abs(r) > max_d) continue;
      Eigen::Vector4d J;
      J.head<3>() = m;
      J[3] = m.dot(up.cross(q - pivot));
      const double w = std::abs(r) <= kHuber ? 1.0 : kHuber / std::abs(r);
      H += w * J * J.transpose();
      g += w * J * r;
      ++inliers;
    }
    res.inliers = inliers;
    if (inliers < 100) return res;
    H /= kSigma * kSigma;
    g /= kSigma * kSigma;
    res.information = H;
    H.diagonal() += Eigen::Vector4d(prior_t, prior_t, prior_t, prior_yaw);
    g += Eigen::Vector4d(prior_t, prior_t, prior_t, prior_yaw).cwiseProduct(x);
    const Eigen::Vector4d dx = -H.ldlt().solve(g);
    if (!dx.allFinite()) return res;
    x += dx;
    if (dx.head<3>().norm() < 1e-4 && std::abs(dx[3]) < 1e-4 && !coarse_level) break;
  }
  res.ok = true;
  res.dt = x.head<3>();
  res.theta = x[3];
  return res;
}

// The filter on the correction. Drift is a slow random walk (ARKit: about 1.5 mm and 0.03
// degrees per square-root second); one registration is far noisier than its point count says
// (its errors come from the model's surfaces, which neighbouring points share), so it counts as
// kEffectivePoints independent points. The uncertainty grows while the camera sees only new
// space, and a keyframe that sees old surfaces again then pulls the correction in quickly.
constexpr double kDriftT = 0.0015, kDriftYaw = 0.0006;  // per square-root second
constexpr double kEffectivePoints = 4.0;
// A registration that moves a keyframe further than this is wrong (drift between keyframes is
// millimetres): it is not used.
constexpr double kMaxStep = 0.05, kMaxStepYaw = 2.0 * kPi / 180.0;

}  // namespace

struct PoseRefiner::State {
  const scan::ScanInfo& info;
  MapOptions options;
  Eigen::Vector3d up;
  std::vector<std::size_t> keys;  // keyframes' frame numbers, ascending
  std::vector<int> key_of_frame;  // frame -> keyframe number, -1 for other frames
  // Cells wide enough that LiDAR noise (1-2 cm at 2-3 m) leaves their planes clear.
  SurfaceGrid coarse{0.3, 0.04, 120};
  SurfaceGrid fine{0.15, 0.04, 30};
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();  // the filter's covariance of the correction
  // Under the mutex: the corrections of keyframes 0 .. registered - 1, and the stats.
  mutable std::mutex mutex;
  std::condition_variable cv;
  std::vector<Correction> corrections;
  int registered = 0;
  bool failed = false;
  PoseRefinement stats;

  State(const scan::ScanInfo& i, const MapOptions& o, const Eigen::Vector3d& u) : info(i), options(o), up(u.normalized()) {}

  double timeOf(std::size_t frame) const {
    return frame < info.timestamps.size() ? info.timestamps[frame] : static_cast<double>(frame) / 30.0;
  }
  int keyBefore(std::size_t frame) const {
    return static_cast<int>(std::upper_bound(keys.begin(), keys.end(), frame) - keys.begin()) - 1;
  }
  // The keyframe whose correction frame `frame` takes: its own for a keyframe; for another frame
  // the keyframe before the one before it. That one was registered long before (a frame right
  // after a keyframe would otherwise wait for its registration, idling a core each time); the
  // correction changes slowly, so the lag of one keyframe costs next to nothing.
  int keyFor(std::size_t frame) const {
    if (frame < key_of_frame.size() && key_of_frame[frame] >= 0) return key_of_frame[frame];
    return keyBefore(frame) - 1;
  }
  bool waitFor(int k, const StopToken& stop) {
    std::unique_lock lock(mutex);
    while (registered <= k) {
      if (failed || stop.stopRequested()) return false;
      cv.wait_for(lock, std::chrono::milliseconds(20));
    }
    return true;
  }

  // Only one thread runs this at a time, in keyframe order: every keyframe before k is
  // registered and none after starts before k is.
  Eigen::Isometry3d registerAndAdd(std::size_t k, const KeyframeSamples& s, const Eigen::Isometry3d& reported) {
    const auto t0 = std::chrono::steady_clock::now();
    Correction current;
    if (k > 0) {
      std::lock_guard lock(mutex);
      current = corrections[k - 1];
    }
    Eigen::Isometry3d T = current.iso(up) * reported;
    if (k > 0) {
      const double elapsed = std::max(1e-3, timeOf(keys[k]) - timeOf(keys[k - 1]));
      P.diagonal() += Eigen::Vector4d(kDriftT * kDriftT, kDriftT * kDriftT, kDriftT * kDriftT, kDriftYaw * kDriftYaw) * elapsed;
      const IcpResult r = registerKeyframe(s, T, coarse, fine, up);
      if (r.ok && r.inliers >= 150 && r.dt.norm() <= kMaxStep && std::abs(r.theta) <= kMaxStepYaw) {
        const Eigen::Matrix4d R_inv = r.information * (kEffectivePoints / r.inliers);
        const Eigen::Matrix4d P_post = (P.inverse() + R_inv).inverse();
        Eigen::Vector4d z;
        z << r.dt, r.theta;
        const Eigen::Vector4d step = P_post * R_inv * z;
        P = P_post;
        current = compose(current, step[3], step.head<3>(), T.translation(), up);
        T = current.iso(up) * reported;
        std::lock_guard lock(mutex);
        ++stats.accepted;
      }
    }
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const Eigen::Vector3d p = T * s.points[i];
      const Eigen::Vector3d n = T.linear() * s.normals[i];
      coarse.add(p, n);
      fine.add(p, n);
    }
    const Eigen::Vector3d c = reported.translation();
    std::lock_guard lock(mutex);
    corrections[k] = current;
    stats.max_correction_m = std::max(stats.max_correction_m, (current.iso(up) * c - c).norm());
    stats.max_correction_deg = std::max(stats.max_correction_deg, std::abs(current.yaw) * 180.0 / kPi);
    registered = static_cast<int>(k) + 1;
    stats.time_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cv.notify_all();
    return T;
  }
};

PoseRefiner::PoseRefiner(const scan::ScanInfo& info, const std::vector<std::size_t>& frames, const MapOptions& options,
                         const Eigen::Vector3d& up)
    : state_(std::make_unique<State>(info, options, up)) {
  State& st = *state_;
  st.stats.enabled = options.refine_poses && frames.size() >= 2;
  st.key_of_frame.assign(info.frame_count, -1);
  if (!st.stats.enabled) return;
  // Keyframes: the first selected frame, then one every refine_interval_s of the scan's time.
  double last = -1e30;
  for (std::size_t i : frames) {
    const double t = st.timeOf(i);
    if (st.keys.empty() || t - last >= options.refine_interval_s - 1e-9) {
      st.keys.push_back(i);
      last = t;
    }
  }
  for (std::size_t k = 0; k < st.keys.size(); ++k)
    if (st.keys[k] < st.key_of_frame.size()) st.key_of_frame[st.keys[k]] = static_cast<int>(k);
  st.corrections.resize(st.keys.size());
  st.stats.keyframes = static_cast<int>(st.keys.size());
}

PoseRefiner::~PoseRefiner() = default;

std::optional<Eigen::Isometry3d> PoseRefiner::pose(const scan::Frame& f, const StopToken& stop) {
  State& st = *state_;
  const Eigen::Isometry3d reported = f.index < st.info.T_world_camera.size() ? st.info.T_world_camera[f.index] : f.T_world_camera;
  if (!st.stats.enabled) return reported;
  const int key = f.index < st.key_of_frame.size() ? st.key_of_frame[f.index] : -1;
  if (key < 0) {
    const int k = st.keyFor(f.index);
    if (k < 0) return reported;
    if (!st.waitFor(k, stop)) return std::nullopt;
    std::lock_guard lock(st.mutex);
    return st.corrections[static_cast<std::size_t>(k)].iso(st.up) * reported;
  }
  try {
    const KeyframeSamples s = sampleKeyframe(f, st.options);  // before waiting: alongside the keyframe before
    if (key > 0 && !st.waitFor(key - 1, stop)) return std::nullopt;
    return st.registerAndAdd(static_cast<std::size_t>(key), s, reported);
  } catch (...) {
    std::lock_guard lock(st.mutex);
    st.failed = true;
    st.cv.notify_all();
    throw;
  }
}

std::vector<Eigen::Isometry3d> PoseRefiner::allPoses() const {
  const State& st = *state_;
  std::vector<Eigen::Isometry3d> out = st.info.T_world_camera;
  out.resize(st.info.frame_count, Eigen::Isometry3d::Identity());
  if (!st.stats.enabled) return out;
  std::lock_guard lock(st.mutex);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const int k = std::min(st.keyFor(i), st.registered - 1);
    if (k >= 0) out[i] = st.corrections[static_cast<std::size_t>(k)].iso(st.up) * out[i];
  }
  return out;
}

void PoseRefiner::abandon() {
  std::lock_guard lock(state_->mutex);
  state_->failed = true;
  state_->cv.notify_all();
}

PoseRefinement PoseRefiner::stats() const {
  std::lock_guard lock(state_->mutex);
  return state_->stats;
}

}  // namespace okrobot::mapping
