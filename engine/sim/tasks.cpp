#include "engine/sim/tasks.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <queue>

#include "engine/sim/ground_truth.h"
#include "engine/sim/rng.h"

namespace okrobot::sim {

namespace {

// Free floor the robot base can occupy, restricted to the largest connected free area.
struct RobotFloor {
  OccupancyGrid grid;
  std::vector<std::uint8_t> main;  // 1 = in the main connected free component
};

RobotFloor robotFloor(const Scene& scene, const TaskOptions& o) {
  GridOptions go;
  go.resolution = 0.1;
  go.z_min = 0.02;
  go.z_max = 1.5;
  RobotFloor f{groundTruthGrid(scene, go), {}};
  const OccupancyGrid& g = f.grid;
  std::vector<std::uint8_t> ok(g.cells.size(), 0);
  const int r = static_cast<int>(std::ceil(o.robot_radius / g.resolution));
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      if (g.at(i, j) != Cell::free) continue;
      bool clear = true;
      for (int dj = -r; dj <= r && clear; ++dj)
        for (int di = -r; di <= r && clear; ++di) {
          if (!g.inside(i + di, j + dj)) continue;
          // cell-centre distance, minus half a cell: conservative for the disc
          if (std::hypot(di, dj) * g.resolution - 0.5 * g.resolution > o.robot_radius) continue;
          if (g.at(i + di, j + dj) != Cell::free) clear = false;
        }
      ok[static_cast<std::size_t>(j) * g.width + i] = clear;
    }
  // Largest 4-connected component.
  std::vector<int> label(ok.size(), -1);
  int best_label = -1;
  std::size_t best_size = 0;
  int next = 0;
  for (std::size_t s = 0; s < ok.size(); ++s) {
    if (!ok[s] || label[s] >= 0) continue;
    std::size_t size = 0;
    std::queue<std::size_t> q;
    q.push(s);
    label[s] = next;
    while (!q.empty()) {
      const std::size_t c = q.front();
      q.pop();
      ++size;
      const int ci = static_cast<int>(c % g.width), cj = static_cast<int>(c / g.width);
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int ni = ci + di[k], nj = cj + dj[k];
        if (!g.inside(ni, nj)) continue;
        const std::size_t nidx = static_cast<std::size_t>(nj) * g.width + ni;
        if (!ok[nidx] || label[nidx] >= 0) continue;
        label[nidx] = next;
        q.push(nidx);
      }
    }
    if (size > best_size) {
      best_size = size;
      best_label = next;
    }
    ++next;
  }
  f.main.assign(ok.size(), 0);
  for (std::size_t s = 0; s < ok.size(); ++s) f.main[s] = label[s] == best_label && best_label >= 0;
  return f;
}

Reachability reachFrom(const RobotFloor& f, const Scene& scene, const Object& o, const TaskOptions& opt) {
  Reachability r;
  const Aabb b = objectBounds(o);
  if (b.min.z() > opt.max_height) return r;
  const Eigen::Vector2d c = o.T_world_object.translation().head<2>();
  const OccupancyGrid& g = f.grid;
  double best = 1e30;
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      if (!f.main[static_cast<std::size_t>(j) * g.width + i]) continue;
      const double d = (g.center(i, j) - c).norm();
      if (d < opt.min_reach || d > opt.max_reach) continue;
      if (d < best) {
        best = d;
        r.reachable = true;
        r.stand_xy = g.center(i, j);
      }
    }
  (void)scene;
  return r;
}

// Extents of an object in its own frame (x, y, z), from its parts.
Eigen::Vector3d localExtents(const Object& o) {
  Aabb b;
  for (const auto& p : o.parts) {
    const Eigen::Isometry3d T = yawPose(p.center, p.yaw);
    const Eigen::Vector3d h = 0.5 * p.size;
    for (int i = 0; i < 8; ++i)
      b.extend(T * Eigen::Vector3d((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z()));
  }
  return b.max - b.min;
}

bool isPlaceFurniture(const std::string& label) {
  return label == "coffee table" || label == "dining table" || label == "kitchen counter" || label == "desk" ||
         label == "nightstand" || label == "dresser" || label == "cabinet";
}

std::string spokenName(const Object& o) {
  if (o.label == "sink") return "kitchen sink";
  return o.label;
}

class TaskMaker {
 public:
  TaskMaker(const Scene& scene, const TaskOptions& options)
      : scene_(scene), opt_(options), floor_(robotFloor(scene, options)), rng_(mixSeed(options.seed, 0x7a5c)) {}

  std::vector<Task> run() {
    std::vector<const Object*> picks, places;
    for (const auto& o : scene_.objects) {
      if (o.kind == ObjectKind::graspable && graspable(o)) picks.push_back(&o);
      if (o.kind == ObjectKind::receptacle || (o.kind == ObjectKind::furniture && isPlaceFurniture(o.label)))
        places.push_back(&o);
    }
    // Shuffle the picks (Fisher-Yates with our own generator).
    for (std::size_t i = picks.size(); i > 1; --i) std::swap(picks[i - 1], picks[rng_.index(i)]);
    std::vector<Task> tasks;
    static const QueryKind order[] = {QueryKind::color, QueryKind::on, QueryKind::ambiguous, QueryKind::near,
                                      QueryKind::plain};
    std::size_t turn = 0;
    int used[5] = {0, 0, 0, 0, 0};
    for (int round = 0; round < 2 && static_cast<int>(tasks.size()) < opt_.max_tasks; ++round) {
      for (const Object* o : picks) {
        if (static_cast<int>(tasks.size()) >= opt_.max_tasks) break;
        if (round == 1 && tasks.size() >= 10) break;  // a second task per object only to reach 10
        const Reachability pr = reach(*o);
        if (!pr.reachable) continue;
        std::vector<const Object*> fits;
        for (const Object* p : places)
          if (p->id != o->support_id && placeFits(*o, *p) && reach(*p).reachable) fits.push_back(p);
        if (fits.empty()) continue;
        // Prefer receptacles (what the paper's tasks drop into).
        std::vector<const Object*> receptacles;
        for (const Object* p : fits)
          if (p->kind == ObjectKind::receptacle) receptacles.push_back(p);
        const auto& pool = (!receptacles.empty() && rng_.chance(0.7)) ? receptacles : fits;
        const Object* place = pool[rng_.index(pool.size())];
        // The applicable query kind used least so far (so every kind the scene allows shows up).
        std::optional<TaskQuery> pq;
        for (std::size_t k = 0; k < 5; ++k) {
          const QueryKind kind = order[(turn + k) % 5];
          auto q = pickQuery(*o, kind);
          if (q && (!pq || used[static_cast<int>(kind)] < used[static_cast<int>(pq->kind)])) pq = std::move(q);
        }
        ++turn;
        if (!pq) continue;
        ++used[static_cast<int>(pq->kind)];
        Task t;
        t.pick_id = o->id;
        t.place_id = place->id;
        t.pick = *pq;
        t.place = placeQuery(*place);
        t.pick_stand_xy = pr.stand_xy;
        t.place_stand_xy = reach(*place).stand_xy;
        bool duplicate = false;
        for (const auto& e : tasks)
          if (e.pick.text == t.pick.text && e.place.text == t.place.text) duplicate = true;
        if (!duplicate) tasks.push_back(std::move(t));
      }
    }
    return tasks;
  }

  Reachability reach(const Object& o) {
    for (const auto& [id, r] : reach_cache_)
      if (id == o.id) return r;
    const Reachability r = reachFrom(floor_, scene_, o, opt_);
    reach_cache_.push_back({o.id, r});
    return r;
  }

 private:
  bool graspable(const Object& o) const {
    const Eigen::Vector3d e = localExtents(o);
    return std::min(e.x(), e.y()) <= opt_.max_grip && e.z() >= 0.015 &&
           o.T_world_object.translation().z() + e.z() <= opt_.max_height + 0.2;
  }

  bool placeFits(const Object& o, const Object& place) const {
    const Eigen::Vector3d e = localExtents(o);
    const double lo = std::min(e.x(), e.y()), hi = std::max(e.x(), e.y());
    const Aabb pb = objectBounds(place);
    if (pb.max.z() > opt_.max_height + 0.1) return false;
    for (const auto& s : place.surfaces) {
      const double smin = std::min(s.size.x(), s.size.y()), smax = std::max(s.size.x(), s.size.y());
      if (smin >= lo + 0.03 && std::hypot(s.size.x(), s.size.y()) >= hi + 0.03 && smax >= lo + 0.03) return true;
    }
    return false;
  }

  std::vector<const Object*> withLabel(const std::string& label) const {
    std::vector<const Object*> v;
    for (const auto& o : scene_.objects)
      if (o.label == label) v.push_back(&o);
    return v;
  }

  static std::vector<std::uint16_t> ids(const std::vector<const Object*>& v) {
    std::vector<std::uint16_t> out;
    for (const Object* o : v) out.push_back(o->id);
    return out;
  }

  // Nearest non-structure object with another label and not the support, within 0.7 m.
  const Object* neighbour(const Object& o) const {
    const Object* best = nullptr;
    double best_d = 0.7;
    const Eigen::Vector3d c = o.T_world_object.translation();
    for (const auto& x : scene_.objects) {
      if (x.kind == ObjectKind::structure || x.label == o.label || x.id == o.support_id ||
          x.support_id == o.id || x.kind == ObjectKind::furniture)
        continue;
      const double d = (x.T_world_object.translation() - c).norm();
      if (d < best_d) {
        best_d = d;
        best = &x;
      }
    }
    return best;
  }

  std::optional<TaskQuery> pickQuery(const Object& o, QueryKind kind) const {
    const auto same = withLabel(o.label);
    TaskQuery q;
    q.kind = kind;
    switch (kind) {
      case QueryKind::plain:
        if (same.size() != 1) return std::nullopt;
        q.text = o.label;
        q.matches = {o.id};
        return q;
      case QueryKind::ambiguous:
        if (same.size() < 2) return std::nullopt;
        q.text = o.label;
        q.matches = ids(same);
        return q;
      case QueryKind::color: {
        if (same.size() < 2 || o.color_name.empty()) return std::nullopt;
        std::vector<const Object*> m;
        for (const Object* x : same)
          if (x->color_name == o.color_name) m.push_back(x);
        if (m.size() != 1) return std::nullopt;  // colour does not single it out: not a colour query
        q.text = "the " + o.color_name + " " + o.label;
        q.matches = ids(m);
        return q;
      }
      case QueryKind::on: {
        const Object* sup = scene_.find(o.support_id);
        if (!sup) return std::nullopt;
        const bool in = sup->kind == ObjectKind::receptacle;
        std::vector<const Object*> m;
        for (const Object* x : same) {
          const Object* xs = scene_.find(x->support_id);
          if (xs && xs->label == sup->label) m.push_back(x);
        }
        q.text = "the " + o.label + (in ? " in the " : " on the ") + spokenName(*sup);
        q.matches = ids(m);
        return q;
      }
      case QueryKind::near: {
        const Object* nb = neighbour(o);
        if (!nb) return std::nullopt;
        std::vector<const Object*> m;
        for (const Object* x : same) {
          const Object* xn = neighbour(*x);
          if (xn && xn->label == nb->label) m.push_back(x);
        }
        q.text = "the " + o.label + " near the " + nb->label;
        q.matches = ids(m);
        return q;
      }
    }
    return std::nullopt;
  }

  TaskQuery placeQuery(const Object& p) const {
    const auto same = withLabel(p.label);
    TaskQuery q;
    if (same.size() == 1) {
      q.kind = QueryKind::plain;
      q.text = spokenName(p);
      q.matches = {p.id};
      return q;
    }
    if (!p.color_name.empty()) {
      std::vector<const Object*> m;
      for (const Object* x : same)
        if (x->color_name == p.color_name) m.push_back(x);
      if (m.size() == 1) {
        q.kind = QueryKind::color;
        q.text = "the " + p.color_name + " " + spokenName(p);
        q.matches = ids(m);
        return q;
      }
    }
    const Object* sup = scene_.find(p.support_id);
    if (sup) {
      std::vector<const Object*> m;
      for (const Object* x : same) {
        const Object* xs = scene_.find(x->support_id);
        if (xs && xs->label == sup->label) m.push_back(x);
      }
      if (m.size() == 1) {
        q.kind = QueryKind::on;
        q.text = "the " + spokenName(p) + " on the " + spokenName(*sup);
        q.matches = ids(m);
        return q;
      }
    }
    std::vector<const Object*> m;
    for (const Object* x : same)
      if (x->room == p.room) m.push_back(x);
    q.kind = QueryKind::ambiguous;
    q.text = "the " + spokenName(p) + " in the " + p.room;
    q.matches = ids(m);
    return q;
  }

  const Scene& scene_;
  TaskOptions opt_;
  RobotFloor floor_;
  Rng rng_;
  std::vector<std::pair<std::uint16_t, Reachability>> reach_cache_;
};

}  // namespace

const char* queryKindName(QueryKind kind) {
  switch (kind) {
    case QueryKind::plain: return "plain";
    case QueryKind::color: return "color";
    case QueryKind::on: return "on";
    case QueryKind::near: return "near";
    case QueryKind::ambiguous: return "ambiguous";
  }
  return "plain";
}

Reachability reachability(const Scene& scene, std::uint16_t id, const TaskOptions& options) {
  const Object* o = scene.find(id);
  if (!o) return {};
  return reachFrom(robotFloor(scene, options), scene, *o, options);
}

std::vector<Task> generateTasks(const Scene& scene, const TaskOptions& options) {
  return TaskMaker(scene, options).run();
}

std::string tasksToJson(const Scene& scene, const std::vector<Task>& tasks) {
  using nlohmann::json;
  auto query = [](const TaskQuery& q) {
    return json{{"text", q.text}, {"kind", queryKindName(q.kind)}, {"matches", q.matches}};
  };
  json list = json::array();
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const Task& t = tasks[i];
    const Object* p = scene.find(t.pick_id);
    const Object* r = scene.find(t.place_id);
    list.push_back({{"index", i},
                    {"pick_id", t.pick_id},
                    {"pick_label", p ? p->label : ""},
                    {"place_id", t.place_id},
                    {"place_label", r ? r->label : ""},
                    {"pick", query(t.pick)},
                    {"place", query(t.place)},
                    {"feasible", true},
                    {"pick_stand_xy", {t.pick_stand_xy.x(), t.pick_stand_xy.y()}},
                    {"place_stand_xy", {t.place_stand_xy.x(), t.place_stand_xy.y()}}});
  }
  const json j = {{"format", "okrobot-synth-tasks/1"},
                  {"seed", scene.seed},
                  {"frame", "ids are Object ids of okrobot/scene.json; stand_xy in the scene world frame"},
                  {"tasks", list}};
  return j.dump(1);
}

}  // namespace okrobot::sim
