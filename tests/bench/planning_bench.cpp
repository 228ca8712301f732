// Base navigation costs on a 30 m x 30 m grid (300 x 300 cells at 10 cm) with a house-like
// clutter: a 4 x 4 grid of rooms with doors, furniture blocks, small clutter and unexplored
// patches; obstacles inflated by 20 cm (a disc) here, by hand. A* (the planner's core) runs next
// to a plain Dijkstra (binary heap, no heuristic) over the same cost, on the same queries.
// Arm side: IK solves and OMPL joint-space plans (rrtconnect, prm) between random valid
// configurations around a table top and a cluttered shelf, 1 s budget each, success rate counted.
//   build/bin/okrobot_bench_planning_bench --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <random>

#include "engine/model/stretch_ik.h"
#include "engine/planning/arm_planner.h"
#include "engine/planning/astar.h"
#include "engine/planning/base_placement.h"
#include "engine/planning/path_planner.h"
#include "engine/planning/proximity_cost.h"

namespace {

using namespace okrobot::planning;
using okrobot::mapping::CellState;
using okrobot::mapping::ObstacleGrid;

ObstacleGrid clutteredHouse() {
  ObstacleGrid g;
  g.resolution = 0.1;
  g.width = g.height = 300;
  g.cells.assign(300 * 300, CellState::free);
  auto block = [&](int i0, int j0, int i1, int j1, CellState s = CellState::obstacle) {
    for (int j = std::max(j0, 0); j <= std::min(j1, 299); ++j)
      for (int i = std::max(i0, 0); i <= std::min(i1, 299); ++i) g.cells[g.index(i, j)] = s;
  };
  std::mt19937 rng(2024);
  // Outer walls and room walls every 75 cells (7.5 m), 1 cell thick, one or two 1 m doors each.
  block(0, 0, 299, 0), block(0, 299, 299, 299), block(0, 0, 0, 299), block(299, 0, 299, 299);
  std::uniform_int_distribution<int> door(10, 55);
  for (int k = 1; k < 4; ++k) {
    block(75 * k, 0, 75 * k, 299);
    block(0, 75 * k, 299, 75 * k);
    for (int room = 0; room < 4; ++room) {
      const int d1 = 75 * room + door(rng), d2 = 75 * room + door(rng);
      block(75 * k, d1, 75 * k, d1 + 9, CellState::free);
      block(d2, 75 * k, d2 + 9, 75 * k, CellState::free);
    }
  }
  // Furniture: 6 blocks per room, 0.4-1.6 m on a side, plus 30 small clutter cells per room.
  std::uniform_int_distribution<int> size(4, 16), offset(5, 60), small(2, 72);
  for (int rj = 0; rj < 4; ++rj)
    for (int ri = 0; ri < 4; ++ri) {
      for (int f = 0; f < 6; ++f) {
        const int i0 = 75 * ri + offset(rng), j0 = 75 * rj + offset(rng);
        block(i0, j0, i0 + size(rng), j0 + size(rng));
      }
      for (int c = 0; c < 30; ++c) {
        const int i0 = 75 * ri + small(rng), j0 = 75 * rj + small(rng);
        block(i0, j0, i0 + 1, j0 + 1);
      }
      // An unexplored patch under a bed or sofa.
      const int i0 = 75 * ri + offset(rng), j0 = 75 * rj + offset(rng);
      block(i0, j0, i0 + 5, j0 + 8, CellState::unexplored);
    }
  // Inflate by a 0.2 m disc (2 cells), as the mapping stage does.
  g.inflated = g.cells;
  for (int j = 0; j < 300; ++j)
    for (int i = 0; i < 300; ++i) {
      if (g.cells[g.index(i, j)] != CellState::obstacle) continue;
      for (int dj = -2; dj <= 2; ++dj)
        for (int di = -2; di <= 2; ++di)
          if (di * di + dj * dj <= 4 && g.inside(i + di, j + dj) && g.inflated[g.index(i + di, j + dj)] == CellState::free)
            g.inflated[g.index(i + di, j + dj)] = CellState::obstacle;
    }
  return g;
}

const ObstacleGrid& house() {
  static const ObstacleGrid g = clutteredHouse();
  return g;
}

// Queries: 32 random reachable free pairs at least 10 m apart, plus corner-to-corner rooms.
const std::vector<std::pair<GridCell, GridCell>>& queries() {
  static const auto q = [] {
    const GridView v = GridView::inflatedOf(house());
    std::vector<std::pair<GridCell, GridCell>> out{{{5, 5}, {294, 294}}};
    std::mt19937 rng(99);
    std::uniform_int_distribution<int> u(3, 296);
    const auto reach = reachableFrom(v, {5, 5});
    while (out.size() < 33) {
      GridCell a{u(rng), u(rng)}, b{u(rng), u(rng)};
      if (!reach[v.index(a.i, a.j)] || !reach[v.index(b.i, b.j)]) continue;
      if (std::hypot(a.i - b.i, a.j - b.j) < 100) continue;
      out.push_back({a, b});
    }
    return out;
  }();
  return q;
}

// A plain Dijkstra over the same moves and cost (binary heap, lazy deletion, no heuristic).
double dijkstra(const GridView& v, GridCell s, GridCell t, const CellCost& penalty, std::size_t& expanded) {
  const std::size_t n = static_cast<std::size_t>(v.width) * v.height;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<std::uint8_t> done(n, 0);
  using Item = std::pair<double, std::int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  const auto si = static_cast<std::int32_t>(v.index(s.i, s.j)), ti = static_cast<std::int32_t>(v.index(t.i, t.j));
  dist[si] = 0;
  open.push({0, si});
  expanded = 0;
  while (!open.empty()) {
    const auto [d, u] = open.top();
    open.pop();
    if (done[u]) continue;
    done[u] = 1;
    ++expanded;
    if (u == ti) return d;
    const int ui = u % v.width, uj = u / v.width;
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        if ((di == 0 && dj == 0) || !v.passable(ui + di, uj + dj)) continue;
        if (di != 0 && dj != 0 && !(v.passable(ui + di, uj) && v.passable(ui, uj + dj))) continue;
        const auto w = static_cast<std::int32_t>(v.index(ui + di, uj + dj));
        const double nd = d + ((di && dj) ? v.resolution * std::sqrt(2.0) : v.resolution) * (1 + penalty(ui + di, uj + dj));
        if (nd < dist[w]) {
          dist[w] = nd;
          open.push({nd, w});
        }
      }
  }
  return std::numeric_limits<double>::infinity();
}

void BM_ProximityField(benchmark::State& state) {
  const GridView v = GridView::inflatedOf(house());
  for (auto _ : state) benchmark::DoNotOptimize(ProximityCost(v));
  state.SetLabel("300x300 distance field, once per map");
}
BENCHMARK(BM_ProximityField)->Unit(benchmark::kMillisecond);

// Arg 0: corner to corner; arg 1: the 32 random queries in turn.
void BM_AStar(benchmark::State& state) {
  const GridView v = GridView::inflatedOf(house());
  const ProximityCost prox(v);
  const CellCost cost = prox.function();
  const auto& q = queries();
  std::size_t k = 0, expanded = 0, runs = 0;
  double length = 0;
  for (auto _ : state) {
    const auto& [s, t] = state.range(0) == 0 ? q[0] : q[1 + (k++ % 32)];
    const GridPath p = searchAStar(v, s, t, cost);
    if (!p.ok()) state.SkipWithError("no path");
    expanded += p.expanded;
    length += p.length_m;
    ++runs;
  }
  state.counters["expanded"] = double(expanded) / std::max<std::size_t>(runs, 1);
  state.counters["path_m"] = length / std::max<std::size_t>(runs, 1);
}
BENCHMARK(BM_AStar)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_DijkstraBaseline(benchmark::State& state) {
  const GridView v = GridView::inflatedOf(house());
  const ProximityCost prox(v);
  const CellCost cost = prox.function();
  const auto& q = queries();
  std::size_t k = 0, expanded = 0, runs = 0, e = 0;
  for (auto _ : state) {
    const auto& [s, t] = state.range(0) == 0 ? q[0] : q[1 + (k++ % 32)];
    const GridPath check = runs == 0 ? searchAStar(v, s, t, cost) : GridPath{};
    const double d = dijkstra(v, s, t, cost, e);
    // Same optimum as A* (checked once per run, outside the hot loop's cost model).
    if (runs == 0 && std::abs(d - check.cost) > 1e-6) state.SkipWithError("Dijkstra and A* disagree");
    expanded += e;
    ++runs;
  }
  state.counters["expanded"] = double(expanded) / std::max<std::size_t>(runs, 1);
}
BENCHMARK(BM_DijkstraBaseline)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The whole plan: search + line-of-sight shortcutting + waypoints (the field is built once).
void BM_PlanPath(benchmark::State& state) {
  const PathPlanner planner(house());
  const auto& q = queries();
  std::size_t k = 0, waypoints = 0, runs = 0;
  for (auto _ : state) {
    const auto& [s, t] = state.range(0) == 0 ? q[0] : q[1 + (k++ % 32)];
    const Eigen::Vector2d a = planner.view().center(s), b = planner.view().center(t);
    const BasePath p = planner.plan({a.x(), a.y(), 0}, {b.x(), b.y(), 0});
    if (!p.ok()) state.SkipWithError("no path");
    waypoints += p.waypoints.size();
    ++runs;
  }
  state.counters["waypoints"] = double(waypoints) / std::max<std::size_t>(runs, 1);
}
BENCHMARK(BM_PlanPath)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_BasePlacement(benchmark::State& state) {
  const GridView v = GridView::inflatedOf(house());
  const auto& q = queries();
  std::size_t k = 0;
  for (auto _ : state) {
    const auto& [s, t] = q[1 + (k++ % 32)];
    const Eigen::Vector2d a = v.center(s);
    benchmark::DoNotOptimize(placeBase(v, v.center(t), {a.x(), a.y(), 0}));
  }
  state.SetLabel("includes the reachability flood fill from the start");
}
BENCHMARK(BM_BasePlacement)->Unit(benchmark::kMillisecond);

const okrobot::model::StretchModel& stretch() {
  static const auto m = okrobot::model::StretchModel::load(okrobot::model::StretchModel::defaultUrdfPath());
  return m;
}

// A table top (0.6 m x 0.8 m at 0.75 m) beside the robot, where the arm reaches, and a few
// hundred clutter points on it: what a head-camera cloud of a table holds.
std::vector<Eigen::Vector3d> tableScene() {
  std::vector<Eigen::Vector3d> pts;
  for (double x = -0.5; x <= 0.3; x += 0.02)
    for (double y = -0.95; y >= -1.4; y -= 0.02) pts.emplace_back(x, y, 0.75);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-0.5, 0.3), uy(-1.4, -0.95), uz(0.75, 0.95);
  for (int k = 0; k < 400; ++k) pts.emplace_back(ux(rng), uy(rng), uz(rng));
  return pts;
}

// Random valid configurations in the scene (fixed seed).
std::vector<okrobot::model::JointValues> validConfigurations(const ArmCollisionChecker& checker, std::size_t n) {
  std::mt19937 rng(17);
  std::vector<okrobot::model::JointValues> out;
  std::vector<std::uniform_real_distribution<double>> dist;
  for (const auto& name : armPlanJoints()) {
    const auto lim = *stretch().limits(name);
    dist.emplace_back(lim.first, lim.second);
  }
  while (out.size() < n) {
    okrobot::model::JointValues q;
    for (std::size_t k = 0; k < dist.size(); ++k) q[armPlanJoints()[k]] = dist[k](rng);
    if (checker.valid(q)) out.push_back(q);
  }
  return out;
}

// Arg 0: rrtconnect, 1: prm. Each iteration plans between the next pair of valid configurations.
void BM_ArmPlan(benchmark::State& state) {
  const ArmCollisionChecker checker(stretch(), tableScene());
  const std::string name = state.range(0) == 0 ? "rrtconnect" : "prm";
  const auto planner = armPlannerRegistry().create(name, stretch(), checker);
  const auto configs = validConfigurations(checker, 64);
  std::size_t k = 0, ok = 0, runs = 0;
  double worst = 0;
  for (auto _ : state) {
    ArmPlanRequest r;
    r.start = configs[(2 * k) % configs.size()];
    r.goal = configs[(2 * k + 1) % configs.size()];
    ++k;
    r.time_budget_s = 1.0;
    const ArmPlan p = planner->plan(r, okrobot::StopToken());
    ok += p.ok();
    worst = std::max(worst, p.planning_s);
    ++runs;
  }
  state.counters["success_rate"] = double(ok) / std::max<std::size_t>(runs, 1);
  state.counters["worst_s"] = worst;
  state.counters["points"] = double(checker.pointCount());
  state.SetLabel(name);
}
BENCHMARK(BM_ArmPlan)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(32);

void BM_ArmValidityCheck(benchmark::State& state) {
  const ArmCollisionChecker checker(stretch(), tableScene());
  const auto configs = validConfigurations(checker, 64);
  std::size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(checker.valid(configs[k++ % configs.size()]));
}
BENCHMARK(BM_ArmValidityCheck)->Unit(benchmark::kMicrosecond);

// IK for reachable grasp poses (from random joint values): position + orientation.
void BM_StretchIk(benchmark::State& state) {
  const okrobot::model::StretchIk ik(stretch());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> lift(0.1, 1.0), arm(0.05, 0.48), yaw(-1.5, 3.5), pitch(-1.4, 0.4);
  std::vector<Eigen::Isometry3d> targets;
  for (int k = 0; k < 32; ++k)
    targets.push_back(ik.graspPose(0, 0.3, {{"joint_lift", lift(rng)}, {"joint_arm", arm(rng)},
                                            {"joint_wrist_yaw", yaw(rng)}, {"joint_wrist_pitch", pitch(rng)}}));
  std::size_t k = 0, ok = 0, runs = 0;
  for (auto _ : state) {
    const Eigen::Isometry3d& T = targets[k++ % targets.size()];
    ok += ik.solve({T.translation(), T.linear()}).ok();
    ++runs;
  }
  state.counters["success_rate"] = double(ok) / std::max<std::size_t>(runs, 1);
}
BENCHMARK(BM_StretchIk)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
