#include "engine/sim/trajectory.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <queue>

#include "engine/core/error.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/renderer.h"
#include "engine/sim/rng.h"
#include "engine/sim/scene_mesh.h"

namespace okrobot::sim {

namespace {

using Eigen::Vector2d;
using Eigen::Vector2i;

/// The walker's clearance where the usual one leaves no way through (metres): a person turned sideways.
constexpr double kSqueezeClearance = 0.2;

struct Walkable {
  OccupancyGrid grid;
  std::vector<std::uint8_t> ok;  // 1 where the walker may stand
  bool at(int i, int j) const { return grid.inside(i, j) && ok[static_cast<std::size_t>(j) * grid.width + i]; }
};

Walkable walkableGrid(const Scene& scene, double clearance) {
  GridOptions go;
  go.resolution = 0.1;
  go.z_min = 0.02;
  go.z_max = 2.0;
  Walkable w{groundTruthGrid(scene, go), {}};
  const OccupancyGrid& g = w.grid;
  w.ok.assign(g.cells.size(), 1);
  const int r = static_cast<int>(std::ceil(clearance / g.resolution));
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      if (g.at(i, j) == Cell::free) continue;
      for (int dj = -r; dj <= r; ++dj)
        for (int di = -r; di <= r; ++di) {
          if (!g.inside(i + di, j + dj)) continue;
          if ((di * di + dj * dj) * g.resolution * g.resolution > (clearance + 0.05) * (clearance + 0.05)) continue;
          w.ok[static_cast<std::size_t>(j + dj) * g.width + i + di] = 0;
        }
    }
  return w;
}

// Nearest walkable cell to `xy` within `max_cells` (breadth-first), or (-1, -1).
Vector2i snap(const Walkable& w, const Vector2d& xy, int max_cells) {
  const Vector2i start = w.grid.cellOf(xy);
  Vector2i best(-1, -1);
  double best_d = 1e30;
  for (int dj = -max_cells; dj <= max_cells; ++dj)
    for (int di = -max_cells; di <= max_cells; ++di) {
      const int i = start.x() + di, j = start.y() + dj;
      if (!w.at(i, j)) continue;
      const double d = di * di + dj * dj;
      if (d < best_d) {
        best_d = d;
        best = {i, j};
      }
    }
  return best;
}

// 8-connected A* on the walkable cells; empty when unreachable.
std::vector<Vector2i> astar(const Walkable& w, Vector2i from, Vector2i to) {
  const int W = w.grid.width, H = w.grid.height;
  auto index = [&](const Vector2i& c) { return static_cast<std::size_t>(c.y()) * W + c.x(); };
  std::vector<double> g(static_cast<std::size_t>(W) * H, 1e30);
  std::vector<std::int64_t> parent(g.size(), -1);
  using Item = std::pair<double, std::size_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  auto h = [&](const Vector2i& c) {
    const double dx = std::abs(c.x() - to.x()), dy = std::abs(c.y() - to.y());
    return std::max(dx, dy) + (std::sqrt(2.0) - 1.0) * std::min(dx, dy);
  };
  g[index(from)] = 0;
  open.push({h(from), index(from)});
  while (!open.empty()) {
    const auto [f, idx] = open.top();
    open.pop();
    const Vector2i c(static_cast<int>(idx % W), static_cast<int>(idx / W));
    if (c == to) break;
    if (f - h(c) > g[idx] + 1e-9) continue;
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        if (!di && !dj) continue;
        const Vector2i n(c.x() + di, c.y() + dj);
        if (!w.at(n.x(), n.y())) continue;
        const double cost = g[idx] + ((di && dj) ? std::sqrt(2.0) : 1.0);
        const std::size_t ni = index(n);
        if (cost < g[ni]) {
          g[ni] = cost;
          parent[ni] = static_cast<std::int64_t>(idx);
          open.push({cost + h(n), ni});
        }
      }
  }
  std::vector<Vector2i> path;
  if (g[index(to)] >= 1e30) return path;
  for (std::int64_t i = static_cast<std::int64_t>(index(to)); i >= 0; i = parent[static_cast<std::size_t>(i)])
    path.push_back(Vector2i(static_cast<int>(i % W), static_cast<int>(i / W)));
  std::reverse(path.begin(), path.end());
  return path;
}

// Points every `step` metres along a polyline.
std::vector<Vector2d> resample(const std::vector<Vector2d>& pts, double step) {
  std::vector<Vector2d> out;
  if (pts.empty()) return out;
  out.push_back(pts.front());
  double carry = 0.0;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const Vector2d a = pts[i - 1], b = pts[i];
    const double len = (b - a).norm();
    double t = step - carry;
    while (t <= len) {
      out.push_back(a + (b - a) * (t / len));
      t += step;
    }
    carry = len - (t - step);
  }
  if ((out.back() - pts.back()).norm() > 1e-6) out.push_back(pts.back());
  return out;
}

double unwrapNear(double angle, double reference) {
  while (angle - reference > M_PI) angle -= 2 * M_PI;
  while (angle - reference < -M_PI) angle += 2 * M_PI;
  return angle;
}

/// Where the phone is and how it is turned, per frame, before the poses are built.
struct Gaze {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0, pitch = 0.0, roll = 0.0;
  Eigen::Isometry3d pose() const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = cameraRotation(yaw, pitch, roll);
    T.translation() = position;
    return T;
  }
};

/// The steepest a look tilts the phone down (the walk never points it at the ceiling).
constexpr double kLookPitchMin = -1.05, kLookPitchMax = -0.05;
/// The view planner renders every this many frames.
constexpr std::size_t kLookStep = 5;

/// Yaw and pitch from `from` towards `to` (pitch clamped to the band a person holds a phone in).
std::pair<double, double> aimAt(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  const Eigen::Vector3d v = to - from;
  return {std::atan2(v.y(), v.x()), std::clamp(std::atan2(v.z(), v.head<2>().norm()), kLookPitchMin, kLookPitchMax)};
}

/// Ids the view planner counts beyond the objects': the floor round door d counts as kDoorId + d,
/// the floor of lattice cell c (0.5 m squares over the home) as kFloorId + c.
constexpr std::uint16_t kDoorId = kDoorLookId;
constexpr std::uint16_t kFloorId = kFloorLookId;
/// How far from a door's centre the floor counts as the door's (metres).
constexpr double kDoorFloorRadius = 0.5;
/// A door's floor is seen in a view with this many times the pixels an object needs ...
constexpr int kDoorPixelFactor = 10;
/// ... a floor cell's with this many times.
constexpr int kFloorPixelFactor = 5;
/// The floor lattice's cell size (metres).
constexpr double kFloorCell = 0.5;

/// What the view planner looks for besides objects: the floor round the doors, which the walk
/// crosses looking ahead into the room, not down (the map then closes the doorway), and the floor
/// everywhere a robot could stand (a corner of a room the walk never turns to is a hole in the
/// map that no path crosses).
struct FloorSpots {
  std::vector<std::uint8_t> is_floor;  // per instance id
  std::vector<Eigen::Vector2d> doors;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // lattice corner
  int width = 0, height = 0;                         // lattice cells
  std::vector<int> spot;  // per lattice cell: its index among the wanted floor cells, -1 none

  void add(const Eigen::Vector2d& xy, const std::function<void(std::uint16_t)>& count) const {
    for (std::size_t k = 0; k < doors.size(); ++k)
      if ((xy - doors[k]).squaredNorm() <= kDoorFloorRadius * kDoorFloorRadius) count(static_cast<std::uint16_t>(kDoorId + k));
    const int i = static_cast<int>(std::floor((xy.x() - origin.x()) / kFloorCell));
    const int j = static_cast<int>(std::floor((xy.y() - origin.y()) / kFloorCell));
    if (i < 0 || j < 0 || i >= width || j >= height) return;
    const int sp = spot[static_cast<std::size_t>(j) * width + i];
    if (sp >= 0) count(static_cast<std::uint16_t>(kFloorId + sp));
  }
};

/// Good pixels per object in one view (close enough, not grazing), as (id, count) sorted by id;
/// floor pixels count again under their door's and floor cell's ids.
std::vector<std::pair<std::uint16_t, int>> goodPixels(const SceneMesh& mesh, const TrajectoryOptions& o,
                                                      const FloorSpots& floor, const Eigen::Isometry3d& T_world_camera) {
  Camera cam = centredCamera(o.view_width, o.view_height, o.view_focal_px, T_world_camera);
  cam.far_m = o.look_max_depth_m;
  RenderRequest req;
  req.rgb = false;
  req.incidence = true;
  const RenderResult r = render(mesh, cam, req);
  std::vector<int> count(65536, 0);
  std::vector<std::uint16_t> ids;
  const std::function<void(std::uint16_t)> add = [&](std::uint16_t id) {
    if (count[id]++ == 0) ids.push_back(id);
  };
  for (int v = 0; v < r.height; ++v)
    for (int u = 0; u < r.width; ++u) {
      const std::size_t p = static_cast<std::size_t>(v) * r.width + u;
      const float d = r.depth_m[p];
      if (!(d > 0.1f && d <= o.look_max_depth_m && r.cos_incidence[p] >= o.look_min_cos)) continue;
      const std::uint16_t id = r.instance_id[p];
      if (id == kNoInstance) continue;
      add(id);
      if (!floor.is_floor[id]) continue;
      floor.add((T_world_camera * Eigen::Vector3d((u - cam.cx) / cam.fx * d, (v - cam.cy) / cam.fy * d, d)).head<2>(), add);
    }
  std::sort(ids.begin(), ids.end());
  std::vector<std::pair<std::uint16_t, int>> out;
  out.reserve(ids.size());
  for (const std::uint16_t id : ids) out.emplace_back(id, count[id]);
  return out;
}

/// Good pixels of object `id` in a view's counts (0 when absent).
int pixelsOf(const std::vector<std::pair<std::uint16_t, int>>& frame, std::uint16_t id) {
  const auto it = std::lower_bound(frame.begin(), frame.end(), std::make_pair(id, 0));
  return it != frame.end() && it->first == id ? it->second : 0;
}

/// Something the walk should see: an object (its box's centre) or a door's floor.
struct Wanted {
  std::uint16_t id = kNoInstance;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  int min_pixels = 0;  ///< good pixels that make a view of it
  int min_views = 0;   ///< views that make it seen enough
  int priority = 0;    ///< lower first: objects, doors, floor
};

/// A look: the phone turned to the middle of `targets` around frame `centre`, fully over the
/// middle `half - ramp` frames each side, turning there and back with a raised-cosine ramp.
struct Look {
  std::size_t centre = 0, half = 0, ramp = 1;
  std::vector<Eigen::Vector3d> targets;
  std::vector<std::uint16_t> ids;
  Eigen::Vector3d aim() const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const auto& t : targets) sum += t;
    return sum / static_cast<double>(targets.size());
  }
  std::size_t first() const { return centre - half; }
  std::size_t last() const { return centre + half; }
  double weight(std::size_t k) const {
    const std::size_t d = k > centre ? k - centre : centre - k;
    if (d >= half) return 0.0;
    const std::size_t flat = half - ramp;
    if (d <= flat) return 1.0;
    return 0.5 + 0.5 * std::cos(M_PI * static_cast<double>(d - flat) / static_cast<double>(ramp));
  }
};

/// The view planner: for each object (not walls or floor) that the walk sees in fewer than
/// `look_min_views` sampled frames, least seen first, a look from the place on the walk that
/// sees most of it (or an existing look widened to take it in), kept only where it loses no
/// other object; looks never overlap.
class LookPlanner {
 public:
  LookPlanner(const Scene& scene, const TrajectoryOptions& o, std::vector<Gaze>& gaze)
      : scene_(scene), o_(o), mesh_(buildSceneMesh(scene)), gaze_(gaze), base_(gaze),
        seen_((gaze.size() + kLookStep - 1) / kLookStep) {
    floor_.is_floor.assign(65536, 0);
    for (const Object& obj : scene.objects)
      if (obj.label == "floor") floor_.is_floor[obj.id] = 1;
    for (const Object& obj : scene.objects) {
      if (obj.kind == ObjectKind::structure) continue;
      const Aabb box = objectBounds(obj);
      wanted_.push_back({obj.id, 0.5 * (box.min + box.max), o.look_min_pixels, o.look_min_views, 0});
    }
    for (std::size_t k = 0; k < scene.doors.size() && k < kFloorId - kDoorId; ++k) {
      floor_.doors.push_back(scene.doors[k].center);
      wanted_.push_back({static_cast<std::uint16_t>(kDoorId + k), Eigen::Vector3d(scene.doors[k].center.x(), scene.doors[k].center.y(), 0.0),
                         kDoorPixelFactor * o.look_min_pixels, o.look_min_views, 1});
    }
    // Floor cells a robot could stand in (a 0.25 m disc free round the centre), half the views.
    const Aabb bounds = scene.bounds();
    floor_.origin = bounds.min.head<2>();
    floor_.width = static_cast<int>(std::ceil((bounds.max.x() - bounds.min.x()) / kFloorCell));
    floor_.height = static_cast<int>(std::ceil((bounds.max.y() - bounds.min.y()) / kFloorCell));
    floor_.spot.assign(static_cast<std::size_t>(floor_.width) * floor_.height, -1);
    int spots = 0;
    for (int j = 0; j < floor_.height; ++j)
      for (int i = 0; i < floor_.width && spots < 65536 - kFloorId; ++i) {
        const Eigen::Vector2d c = floor_.origin + kFloorCell * Eigen::Vector2d(i + 0.5, j + 0.5);
        if (!scene.roomAt(c) || !isDiscFree(scene, c, 0.25)) continue;
        floor_.spot[static_cast<std::size_t>(j) * floor_.width + i] = spots;
        wanted_.push_back({static_cast<std::uint16_t>(kFloorId + spots), Eigen::Vector3d(c.x(), c.y(), 0.0),
                           kFloorPixelFactor * o.look_min_pixels, std::max(1, o.look_min_views / 2), 2});
        ++spots;
      }
    for (std::size_t s = 0; s < seen_.size(); ++s) seen_[s] = goodPixels(mesh_, o_, floor_, gaze_[s * kLookStep].pose());
  }

  /// Sampled frames in which `w` has enough good pixels.
  int views(const Wanted& w) const {
    int v = 0;
    for (const auto& frame : seen_) v += pixelsOf(frame, w.id) >= w.min_pixels;
    return v;
  }

  /// Plans the looks; returns what they were for (object ids, kDoorId + door, kFloorId + floor cell).
  std::vector<std::uint16_t> run() {
    std::vector<std::uint16_t> tried, looked;
    for (;;) {
      const Wanted* want = nullptr;
      int want_views = 0;
      for (const Wanted& w : wanted_) {
        if (want && w.priority > want->priority) break;  // wanted_ is in priority order
        if (std::find(tried.begin(), tried.end(), w.id) != tried.end()) continue;
        const int v = views(w);
        if (v < w.min_views && (!want || v < want_views)) {
          want = &w;
          want_views = v;
        }
      }
      if (!want) break;
      tried.push_back(want->id);
      if (place(*want)) looked.push_back(want->id);
    }
    return looked;
  }

 private:
  /// A look at `aim` around `centre`: ramps as short as the phone's turn rate allows (at most
  /// `look_turn_rate` anywhere in the look, following the target as the walker moves on), or
  /// nothing when no ramp up to 4 s keeps to it.
  std::optional<Look> shapedFor(std::size_t centre, std::vector<Eigen::Vector3d> targets, std::vector<std::uint16_t> ids) const {
    Look look;
    look.centre = centre;
    look.targets = std::move(targets);
    look.ids = std::move(ids);
    const auto hold = static_cast<std::size_t>(std::ceil(0.5 * o_.look_hold_s * o_.fps));
    double ramp_s = std::max(0.5, M_PI_2 * turnAt(centre, look.aim()) / o_.look_turn_rate);
    for (int attempt = 0; attempt < 4 && ramp_s <= 4.0; ++attempt, ramp_s *= 1.4) {
      look.ramp = static_cast<std::size_t>(std::ceil(ramp_s * o_.fps));
      look.half = look.ramp + hold;
      if (centre < look.half || centre + look.half >= gaze_.size()) return std::nullopt;
      const std::vector<Gaze> g = blended(look);
      double rate = 0.0;
      for (std::size_t i = 1; i < g.size(); ++i)
        rate = std::max(rate, Eigen::AngleAxisd(g[i - 1].pose().linear().transpose() * g[i].pose().linear()).angle());
      if (rate * o_.fps <= o_.look_turn_rate) return look;
    }
    return std::nullopt;
  }

  /// The largest turn (yaw or pitch) a look to `aim` at frame k asks for.
  double turnAt(std::size_t k, const Eigen::Vector3d& aim) const {
    const auto [yaw, pitch] = aimAt(base_[k].position, aim);
    return std::max(std::abs(std::remainder(yaw - base_[k].yaw, 2 * M_PI)), std::abs(pitch - base_[k].pitch));
  }

  /// The gaze over the look's frames [first, last]: the walk's, turned towards the aim by the
  /// look's weight; the turn is followed continuously from the centre outwards.
  std::vector<Gaze> blended(const Look& look) const {
    const Eigen::Vector3d aim = look.aim();
    std::vector<Gaze> g(base_.begin() + static_cast<std::ptrdiff_t>(look.first()),
                        base_.begin() + static_cast<std::ptrdiff_t>(look.last() + 1));
    std::vector<double> turn(g.size());
    const std::size_t mid = look.half;
    auto rawTurn = [&](std::size_t i) { return std::remainder(aimAt(g[i].position, aim).first - g[i].yaw, 2 * M_PI); };
    turn[mid] = rawTurn(mid);
    for (std::size_t i = mid + 1; i < g.size(); ++i) turn[i] = turn[i - 1] + std::remainder(rawTurn(i) - turn[i - 1], 2 * M_PI);
    for (std::size_t i = mid; i-- > 0;) turn[i] = turn[i + 1] + std::remainder(rawTurn(i) - turn[i + 1], 2 * M_PI);
    for (std::size_t i = 0; i < g.size(); ++i) {
      const double w = look.weight(look.first() + i);
      g[i].yaw += w * turn[i];
      g[i].pitch += w * (aimAt(g[i].position, aim).second - g[i].pitch);
    }
    return g;
  }

  bool fits(const Look& look, const Look* replacing) const {
    if (look.centre < look.half || look.centre + look.half >= gaze_.size()) return false;
    for (const Look& l : looks_) {
      if (&l == replacing) continue;
      if ((l.centre > look.centre ? l.centre - look.centre : look.centre - l.centre) < l.half + look.half) return false;
    }
    return true;
  }

  /// Good pixels of the look's weakest target when the phone is turned to its aim at its centre,
  /// as a multiple of what that target needs in a view.
  double weakestTarget(const Look& look) const {
    Gaze aimed = base_[look.centre];
    std::tie(aimed.yaw, aimed.pitch) = aimAt(aimed.position, look.aim());
    const auto px = goodPixels(mesh_, o_, floor_, aimed.pose());
    double weakest = 1e30;
    for (const std::uint16_t id : look.ids) weakest = std::min(weakest, pixelsOf(px, id) / static_cast<double>(need(id)));
    return weakest;
  }

  int need(std::uint16_t id) const {
    for (const Wanted& w : wanted_)
      if (w.id == id) return w.min_pixels;
    return o_.look_min_pixels;
  }

  /// Write the look into the gaze and re-render its sampled frames.
  void apply(const Look& look) {
    const std::vector<Gaze> g = blended(look);
    std::copy(g.begin(), g.end(), gaze_.begin() + static_cast<std::ptrdiff_t>(look.first()));
    resample(look.first(), look.last());
  }

  void restore(std::size_t first, std::size_t last) {
    for (std::size_t k = first; k <= last; ++k) gaze_[k] = base_[k];
    resample(first, last);
  }

  void resample(std::size_t first, std::size_t last) {
    for (std::size_t s = (first + kLookStep - 1) / kLookStep; s < seen_.size() && s * kLookStep <= last; ++s)
      seen_[s] = goodPixels(mesh_, o_, floor_, gaze_[s * kLookStep].pose());
  }

  /// Whether something seen enough before a change is not after it.
  bool losesAnother(const std::vector<int>& before) const {
    for (std::size_t i = 0; i < wanted_.size(); ++i)
      if (before[i] >= wanted_[i].min_views && views(wanted_[i]) < wanted_[i].min_views) return true;
    return false;
  }

  /// Place a look for `obj`: a new look, or an existing one widened to take it in too; the best
  /// few candidates are tried in turn and the first that loses no other object is kept.
  bool place(const Wanted& obj) {
    const Eigen::Vector3d& target = obj.point;
    struct Candidate {
      double score;
      Look look;
      std::ptrdiff_t replaces;  // index into looks_, -1 for a new look
    };
    std::vector<Candidate> candidates;
    for (std::size_t k = 0; k < gaze_.size(); k += kLookStep) {
      const double reach = (target - base_[k].position).head<2>().norm();
      if (reach < 0.3 || reach > o_.look_max_depth_m) continue;
      const double turn = turnAt(k, target);
      std::optional<Look> look = shapedFor(k, {target}, {obj.id});
      if (!look || !fits(*look, nullptr)) continue;
      const double px = weakestTarget(*look);
      if (px >= 2.0) candidates.push_back({px / (1.0 + turn), std::move(*look), -1});
    }
    for (std::size_t i = 0; i < looks_.size(); ++i) {
      const Look& old = looks_[i];
      if ((target - base_[old.centre].position).head<2>().norm() > o_.look_max_depth_m) continue;
      std::vector<Eigen::Vector3d> targets = old.targets;
      std::vector<std::uint16_t> ids = old.ids;
      targets.push_back(target);
      ids.push_back(obj.id);
      std::optional<Look> widened = shapedFor(old.centre, std::move(targets), std::move(ids));
      if (!widened || !fits(*widened, &old)) continue;
      const double px = weakestTarget(*widened);
      if (px >= 2.0)
        candidates.push_back({px / (1.0 + turnAt(old.centre, widened->aim())), std::move(*widened), static_cast<std::ptrdiff_t>(i)});
    }
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
    std::vector<int> before(wanted_.size());
    for (std::size_t i = 0; i < wanted_.size(); ++i) before[i] = views(wanted_[i]);
    for (std::size_t c = 0; c < std::min<std::size_t>(candidates.size(), 6); ++c) {
      const Candidate& cand = candidates[c];
      const Look* old = cand.replaces >= 0 ? &looks_[static_cast<std::size_t>(cand.replaces)] : nullptr;
      const std::size_t first = std::min(cand.look.first(), old ? old->first() : cand.look.first());
      const std::size_t last = std::max(cand.look.last(), old ? old->last() : cand.look.last());
      restore(first, last);
      apply(cand.look);
      if (!losesAnother(before)) {
        if (old)
          looks_[static_cast<std::size_t>(cand.replaces)] = cand.look;
        else
          looks_.push_back(cand.look);
        return true;
      }
      restore(first, last);
      if (old) apply(*old);
    }
    return false;
  }

  const Scene& scene_;
  const TrajectoryOptions& o_;
  const SceneMesh mesh_;
  FloorSpots floor_;
  std::vector<Wanted> wanted_;
  std::vector<Gaze>& gaze_;
  const std::vector<Gaze> base_;  // the walk's own gaze, without looks
  std::vector<std::vector<std::pair<std::uint16_t, int>>> seen_;  // per sampled frame
  std::vector<Look> looks_;
};

}  // namespace

Eigen::Matrix3d cameraRotation(double yaw, double pitch, double roll) {
  const Eigen::Vector3d f(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch));
  const Eigen::Vector3d r0(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d d0 = f.cross(r0);
  // Roll about the optical axis.
  const Eigen::Vector3d r = std::cos(roll) * r0 + std::sin(roll) * d0;
  const Eigen::Vector3d d = f.cross(r);
  Eigen::Matrix3d R;
  R.col(0) = r;
  R.col(1) = d;
  R.col(2) = f;
  return R;
}

Trajectory planScanTrajectory(const Scene& scene, const TrajectoryOptions& options) {
  if (options.frames < 1) throw Error(Code::invalid_argument, "frames must be >= 1", "frames");
  if (options.fps < 1 || options.fps > 240) throw Error(Code::invalid_argument, "fps must be 1..240", "fps");
  if (!(options.min_height > 0.2 && options.max_height > options.min_height && options.max_height < 2.4))
    throw Error(Code::invalid_argument, "height band must satisfy 0.2 < min < max < 2.4", "min_height");
  Rng rng(mixSeed(options.seed, 0x7a1c));
  const Walkable w = walkableGrid(scene, options.clearance);
  // Where furniture narrows a door below that, a person squeezes through rather than leaving the
  // room behind it unscanned (legs that the clearance allows are walked as before).
  const Walkable squeeze = walkableGrid(scene, std::min(options.clearance, kSqueezeClearance));

  // Waypoints: a loop around each room, inset from its walls, in room order.
  std::vector<Vector2i> waypoints;
  std::vector<std::size_t> room_of;  // per waypoint: the index of its room
  for (const auto& room : scene.rooms) {
    const Vector2d size = room.max - room.min;
    const double inset = std::min(1.1, 0.33 * std::min(size.x(), size.y()));
    const Vector2d lo = room.min + Vector2d(inset, inset), hi = room.max - Vector2d(inset, inset);
    const Vector2d mid = 0.5 * (lo + hi);
    std::vector<Vector2d> loop = {{lo.x(), lo.y()}, {mid.x(), lo.y()}, {hi.x(), lo.y()}, {hi.x(), mid.y()},
                                  {hi.x(), hi.y()}, {mid.x(), hi.y()}, {lo.x(), hi.y()}, {lo.x(), mid.y()}};
    if (rng.chance(0.5)) std::reverse(loop.begin(), loop.end());
    // Start at the loop point nearest to where we are.
    std::size_t first = 0;
    if (!waypoints.empty()) {
      const Vector2d here = w.grid.center(waypoints.back().x(), waypoints.back().y());
      double best = 1e30;
      for (std::size_t i = 0; i < loop.size(); ++i)
        if ((loop[i] - here).norm() < best) {
          best = (loop[i] - here).norm();
          first = i;
        }
    }
    for (std::size_t k = 0; k <= loop.size(); ++k) {
      const Vector2i c = snap(w, loop[(first + k) % loop.size()], 8);
      if (c.x() >= 0 && (waypoints.empty() || waypoints.back() != c)) {
        waypoints.push_back(c);
        room_of.push_back(static_cast<std::size_t>(&room - scene.rooms.data()));
      }
    }
  }
  if (waypoints.empty()) throw Error(Code::conflict, "the scene has no walkable floor for a scan");

  std::vector<Vector2d> path = {w.grid.center(waypoints.front().x(), waypoints.front().y())};
  Vector2i at = waypoints.front();
  // Room by room: the legs the clearance allows; a room none of whose waypoints it reaches (a door
  // narrowed by furniture) is walked with the squeeze clearance instead.
  for (std::size_t first = 1; first < waypoints.size();) {
    std::size_t end = first;
    while (end < waypoints.size() && room_of[end] == room_of[first]) ++end;
    for (const Walkable* grid : {&w, &squeeze}) {
      std::vector<Vector2d> walked;
      Vector2i here = at;
      bool reached = false;
      for (std::size_t k = first; k < end; ++k) {
        const std::vector<Vector2i> leg = astar(*grid, here, waypoints[k]);
        if (leg.empty()) continue;  // unreachable (furniture closed it off): skip that waypoint
        for (std::size_t i = 1; i < leg.size(); ++i) walked.push_back(w.grid.center(leg[i].x(), leg[i].y()));
        here = waypoints[k];
        reached = true;
      }
      if (!reached && grid == &w) continue;
      path.insert(path.end(), walked.begin(), walked.end());
      at = here;
      break;
    }
    first = end;
  }
  // Smooth: resample, then moving averages (endpoints held).
  std::vector<Vector2d> pts = resample(path, 0.05);
  for (int pass = 0; pass < 4 && pts.size() > 3; ++pass) {
    std::vector<Vector2d> next = pts;
    const int half = 8;
    for (std::size_t i = 1; i + 1 < pts.size(); ++i) {
      Vector2d sum = Vector2d::Zero();
      int n = 0;
      for (int d = -half; d <= half; ++d) {
        const auto j = static_cast<std::ptrdiff_t>(i) + d;
        if (j < 0 || j >= static_cast<std::ptrdiff_t>(pts.size())) continue;
        sum += pts[static_cast<std::size_t>(j)];
        ++n;
      }
      next[i] = sum / n;
    }
    pts = std::move(next);
  }
  std::vector<double> arc(pts.size(), 0.0);
  for (std::size_t i = 1; i < pts.size(); ++i) arc[i] = arc[i - 1] + (pts[i] - pts[i - 1]).norm();
  const double duration = static_cast<double>(options.frames) / options.fps;
  double length = arc.back();
  const double max_speed = 0.75;  // a person scanning walks slowly; longer homes get a partial walk
  if (length > max_speed * duration) length = max_speed * duration;

  auto pointAt = [&](double s) -> Vector2d {
    s = std::clamp(s, 0.0, arc.back());
    const auto it = std::upper_bound(arc.begin(), arc.end(), s);
    if (it == arc.end()) return pts.back();
    const std::size_t i = static_cast<std::size_t>(it - arc.begin());
    if (i == 0) return pts.front();
    const double seg = arc[i] - arc[i - 1];
    return pts[i - 1] + (pts[i] - pts[i - 1]) * (seg > 0 ? (s - arc[i - 1]) / seg : 0.0);
  };

  const double ph[8] = {rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI),
                        rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI),
                        rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI)};
  const double base_height = rng.uniform(1.25, 1.4);
  const double cycles = std::max(1.0, std::round(duration / 10.0));  // walk-and-linger rhythm

  Trajectory out;
  out.path_length_m = length;
  const std::size_t n = static_cast<std::size_t>(options.frames);
  std::vector<Vector2d> xy(n);
  std::vector<double> heading(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double u = n > 1 ? static_cast<double>(k) / (n - 1) : 0.0;
    const double s = length * (u - 0.6 * std::sin(2 * M_PI * cycles * u) / (2 * M_PI * cycles));
    xy[k] = pointAt(s);
    const Vector2d d = pointAt(s + 0.4) - pointAt(s - 0.4);
    const double walk = d.norm() > 1e-6 ? std::atan2(d.y(), d.x()) : (k ? heading[k - 1] : 0.0);
    // Look across the room (towards its centre) more than along the walk: that frames the
    // furniture on the far side at 1.5-3 m, as a person scanning a room does.
    double look = walk;
    if (const Room* room = scene.roomAt(xy[k])) {
      const Vector2d to = 0.5 * (room->min + room->max) - xy[k];
      if (to.norm() > 0.3) look = std::atan2(to.y(), to.x());
    }
    const double mix = unwrapNear(look, walk);
    heading[k] = walk + 0.7 * (mix - walk);
    if (k) heading[k] = unwrapNear(heading[k], heading[k - 1]);
  }
  // Low-pass the heading both ways (about a second) so turns are smooth.
  const double alpha = 1.0 - std::exp(-1.0 / (1.2 * options.fps));
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t k = 1; k < n; ++k) heading[k] = heading[k - 1] + alpha * (heading[k] - heading[k - 1]);
    for (std::size_t k = n - 1; k-- > 0;) heading[k] = heading[k + 1] + alpha * (heading[k] - heading[k + 1]);
  }
  const double j = options.jitter;
  std::vector<Gaze> gaze(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / options.fps;
    const double sweep = 0.9 * std::sin(2 * M_PI * t / 11.0 + ph[0]) + 0.15 * std::sin(2 * M_PI * t / 4.3 + ph[1]);
    gaze[k].yaw = heading[k] + sweep + j * 0.004 * std::sin(2 * M_PI * 1.7 * t + ph[2]);
    gaze[k].pitch = -0.42 + 0.16 * std::sin(2 * M_PI * t / 7.3 + ph[3]) + j * 0.004 * std::sin(2 * M_PI * 2.9 * t + ph[4]);
    gaze[k].roll = 0.03 * std::sin(2 * M_PI * t / 5.1 + ph[5]) + j * 0.003 * std::sin(2 * M_PI * 2.3 * t + ph[6]);
    double z = base_height + 0.12 * std::sin(2 * M_PI * t / 13.0 + ph[7]) + j * 0.008 * std::sin(2 * M_PI * 1.8 * t);
    z = std::clamp(z, options.min_height + 0.01, options.max_height - 0.01);
    const Vector2d hand = j * 0.003 * Vector2d(std::sin(2 * M_PI * 1.3 * t + ph[1]), std::sin(2 * M_PI * 2.1 * t + ph[2]));
    gaze[k].position = Eigen::Vector3d(xy[k].x() + hand.x(), xy[k].y() + hand.y(), z);
  }
  if (options.look_at_missed) out.looked_at = LookPlanner(scene, options, gaze).run();
  for (std::size_t k = 0; k < n; ++k) {
    out.T_world_camera.push_back(gaze[k].pose());
    out.timestamps.push_back(static_cast<double>(k) / options.fps);
  }
  return out;
}

}  // namespace okrobot::sim
