// `okrobot bench plan`: the plan preview (queries, base goals within reach, A* paths) on every
// task of synthetic homes, scored against the scene's ground truth: base goals collision-free
// (the Stretch's base box on the true occupancy) and within reach (IK); A* time over all legs and
// on a 30 m x 30 m synthetic grid; the task's arm routes (and OMPL alone, as a baseline) from the
// stowed posture to the pre-grasp and along the approach of the grasps found from the pick base
// goals; crashes (exceptions) per task.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <random>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/manipulation/grasp_proposer.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/planning/arm_collision.h"
#include "engine/planning/arm_planner.h"
#include "engine/planning/base_placement.h"
#include "engine/planning/path_planner.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/tasks.h"
#include "engine/task/grasp_route.h"
#include "engine/task/plan_preview.h"
#include "server/cli/bench.h"
#include "server/cli/bench_homes.h"
#include "tests/unit/engine/manipulation/grasp_views.h"

namespace okrobot::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace views = manipulation::testing;

double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

/// True when map-frame point `p_map` lies in (the box of, +10 cm) one of the objects `ids`.
bool pointIs(const Eigen::Vector3d& p_map, const BenchHome& h, const Eigen::Isometry3d& T_world_map,
             const std::vector<std::uint16_t>& ids) {
  const Eigen::Vector3d p = T_world_map * p_map;
  for (std::uint16_t id : ids) {
    const sim::Object* o = h.scene.find(id);
    if (!o) continue;
    const sim::Aabb box = sim::objectBounds(*o);
    const Eigen::Vector3d pad = Eigen::Vector3d::Constant(0.10);
    if ((p.array() >= (box.min - pad).array()).all() && (p.array() <= (box.max + pad).array()).all()) return true;
  }
  return false;
}

/// The Stretch's base footprint: the base_link collision box of the model, in base_link x, y.
struct Footprint {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  Eigen::Vector2d half = Eigen::Vector2d(0.17, 0.165);
};

Footprint baseFootprint(const model::StretchModel& model) {
  Footprint f;
  for (const auto& s : model.collisionShapes())
    if (s.link == "base_link" && s.type == model::CollisionShape::Type::box) {
      f.center = s.T_link_shape.translation().head<2>();
      f.half = s.size.head<2>() / 2;
      break;
    }
  return f;
}

/// Every point of the footprint (sampled every 2 cm, edges included) at `base_world` lies on a
/// free cell of the ground-truth grid.
bool footprintFree(const sim::OccupancyGrid& gt, const Footprint& f, const Pose2D& base_world) {
  const double c = std::cos(base_world.yaw), s = std::sin(base_world.yaw);
  const int nx = static_cast<int>(std::ceil(2 * f.half.x() / 0.02)), ny = static_cast<int>(std::ceil(2 * f.half.y() / 0.02));
  for (int a = 0; a <= nx; ++a)
    for (int b = 0; b <= ny; ++b) {
      const Eigen::Vector2d q = f.center + Eigen::Vector2d(-f.half.x() + 2 * f.half.x() * a / nx, -f.half.y() + 2 * f.half.y() * b / ny);
      const Eigen::Vector2d w(base_world.x + c * q.x() - s * q.y(), base_world.y + s * q.x() + c * q.y());
      const Eigen::Vector2i cell = gt.cellOf(w);
      if (!gt.inside(cell.x(), cell.y()) || gt.at(cell.x(), cell.y()) != sim::Cell::free) return false;
    }
  return true;
}

/// A disc of `radius` around the base origin is free on the ground-truth grid (what the planner's
/// inflated grid models).
bool discFree(const sim::OccupancyGrid& gt, double radius, const Pose2D& base_world) {
  const int r = static_cast<int>(std::ceil(radius / gt.resolution)) + 1;
  const Eigen::Vector2i c0 = gt.cellOf({base_world.x, base_world.y});
  for (int dj = -r; dj <= r; ++dj)
    for (int di = -r; di <= r; ++di) {
      const int i = c0.x() + di, j = c0.y() + dj;
      if (!gt.inside(i, j)) return false;
      if (gt.at(i, j) == sim::Cell::free) continue;
      // nearest point of the cell square to the base origin
      const Eigen::Vector2d lo = gt.origin + gt.resolution * Eigen::Vector2d(i, j);
      const Eigen::Vector2d hi = lo + Eigen::Vector2d::Constant(gt.resolution);
      const Eigen::Vector2d p(base_world.x, base_world.y);
      const Eigen::Vector2d n = p.cwiseMax(lo).cwiseMin(hi);
      if ((n - p).norm() < radius) return false;
    }
  return true;
}

/// The kind of a route's refusal: its words up to the first ':' ("raise the lift", "approach the
/// object", "line up the base").
std::string routeReason(const std::string& why) {
  const std::size_t colon = why.find(':');
  return colon == std::string::npos ? why : why.substr(0, colon);
}

/// Outcome of the arm motions of one grasp.
struct ArmOutcome {
  bool ok = false;
  std::string why;         ///< "ok" or the first failing step
  double max_plan_s = 0;   ///< longest single plan
  int segments = 0;        ///< plans made
};

/// Stowed -> pre-grasp (p - 0.20a), then along the approach (p - 0.08a, p - 0.04a, p), each plan
/// with `budget_s`. The base first makes IK's small motion for the pre-grasp; the approach is
/// solved with the base held there. Obstacles: `points_world` (map voxels) in that base frame.
ArmOutcome planGraspMotion(const model::StretchModel& model, const model::StretchIk& ik,
                           const model::StretchIk& ik_fixed_base, const std::string& planner_name,
                           const manipulation::Grasp& grasp, const Pose2D& base_world,
                           const std::vector<Eigen::Vector3d>& points_world, double budget_s) {
  ArmOutcome out;
  const Eigen::Isometry3d T_world_base = baseToWorld(base_world);
  const model::IkSolution pre = ik.solve({T_world_base.inverse() * grasp.waypoints[0], std::nullopt});
  if (!pre.ok()) {
    out.why = "ik_pre_grasp_" + model::toString(pre.status);
    return out;
  }
  Eigen::Isometry3d T_world_moved = T_world_base;
  T_world_moved.translate(Eigen::Vector3d(pre.base_translation_m, 0, 0));
  T_world_moved.rotate(Eigen::AngleAxisd(pre.base_rotation_rad, Eigen::Vector3d::UnitZ()));
  const Eigen::Isometry3d T_moved_world = T_world_moved.inverse();
  std::vector<model::JointValues> goals;
  for (std::size_t k = 0; k < grasp.waypoints.size(); ++k) {
    const model::IkSolution s = ik_fixed_base.solve({T_moved_world * grasp.waypoints[k], std::nullopt});
    if (!s.ok()) {
      if (k == 0) {
        goals.push_back(pre.joints);  // the first solve already reached it from this base pose
        continue;
      }
      out.why = "ik_approach_" + model::toString(s.status);
      return out;
    }
    goals.push_back(s.joints);
  }
  std::vector<Eigen::Vector3d> points_base;
  points_base.reserve(points_world.size());
  for (const auto& p : points_world) {
    const Eigen::Vector3d q = T_moved_world * p;
    if (q.head<2>().norm() < 1.5) points_base.push_back(q);
  }
  const planning::ArmCollisionChecker checker(model, std::move(points_base));
  const auto planner = planning::armPlannerRegistry().create(planner_name, model, checker);
  model::JointValues from = stowedPosture();
  for (const auto& goal : goals) {
    planning::ArmPlanRequest request;
    request.start = from;
    request.goal = goal;
    request.time_budget_s = budget_s;
    const planning::ArmPlan plan = planner->plan(request, StopToken());
    ++out.segments;
    out.max_plan_s = std::max(out.max_plan_s, plan.planning_s);
    if (!plan.ok()) {
      out.why = "segment_" + std::to_string(out.segments) + "_" + planning::toString(plan.status);
      return out;
    }
    from = goal;
  }
  out.ok = true;
  out.why = "ok";
  return out;
}

/// A 30 m x 30 m grid (300 x 300 at 10 cm) like a large home: a 4 x 4 grid of 7.5 m rooms with 1 m
/// doors, 6 furniture blocks and 30 clutter cells per room, inflated by a 0.2 m disc.
mapping::ObstacleGrid syntheticGrid30m(std::uint64_t seed) {
  mapping::ObstacleGrid g;
  g.resolution = 0.1;
  g.width = g.height = 300;
  g.cells.assign(300 * 300, mapping::CellState::free);
  const auto block = [&](int i, int j) {
    if (i >= 0 && j >= 0 && i < 300 && j < 300) g.cells[g.index(i, j)] = mapping::CellState::obstacle;
  };
  for (int k = 0; k <= 4; ++k) {
    const int w = std::min(299, k * 75);
    for (int t = 0; t < 300; ++t) {
      const int in_room = t % 75;
      const bool door = k > 0 && k < 4 && in_room >= 32 && in_room < 42;
      if (!door) {
        block(w, t);
        block(t, w);
      }
    }
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pos(3, 71), size(4, 16), clutter(1, 73);
  for (int ri = 0; ri < 4; ++ri)
    for (int rj = 0; rj < 4; ++rj) {
      for (int b = 0; b < 6; ++b) {
        const int i0 = ri * 75 + pos(rng), j0 = rj * 75 + pos(rng), si = size(rng), sj = size(rng);
        for (int j = j0; j < std::min(j0 + sj, rj * 75 + 72); ++j)
          for (int i = i0; i < std::min(i0 + si, ri * 75 + 72); ++i) block(i, j);
      }
      for (int c = 0; c < 30; ++c) block(ri * 75 + clutter(rng), rj * 75 + clutter(rng));
    }
  g.inflation_radius = 0.2;
  g.inflated = g.cells;
  for (int j = 0; j < 300; ++j)
    for (int i = 0; i < 300; ++i) {
      if (g.cells[g.index(i, j)] != mapping::CellState::obstacle) continue;
      for (int dj = -2; dj <= 2; ++dj)
        for (int di = -2; di <= 2; ++di)
          if (di * di + dj * dj <= 4 && i + di >= 0 && j + dj >= 0 && i + di < 300 && j + dj < 300)
            g.inflated[g.index(i + di, j + dj)] = mapping::CellState::obstacle;
    }
  return g;
}

/// A* (full PathPlanner::plan) times on the 30 m grid: corner room to corner room, then random
/// free pairs at least 10 m apart. Returns the times (ms) and the number of paths found.
std::pair<std::vector<double>, int> time30m(int pairs) {
  const mapping::ObstacleGrid g = syntheticGrid30m(7);
  const planning::PathPlanner planner(g);
  std::vector<std::pair<Pose2D, Pose2D>> queries = {{{1.0, 1.0, 0}, {29.0, 29.0, 0}}, {{29.0, 1.0, 0}, {1.0, 29.0, 0}}};
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.5, 29.5);
  const auto isFree = [&](const Pose2D& p) {
    const auto c = planner.view().cellOf({p.x, p.y});
    return planner.view().passable(c);
  };
  // Random boxes can wall off pockets (or a door, once inflated): a pair counts only when its ends
  // are connected, so every query has a path to find.
  const auto connected = [&](const Pose2D& a, const Pose2D& b) {
    const auto mask = planning::reachableFrom(planner.view(), planner.view().cellOf({a.x, a.y}));
    const auto c = planner.view().cellOf({b.x, b.y});
    return mask[static_cast<std::size_t>(c.j) * static_cast<std::size_t>(g.width) + static_cast<std::size_t>(c.i)] != 0;
  };
  // The corner-to-corner queries too (a corner may lie in a walled-off pocket of this seed).
  std::erase_if(queries, [&](const auto& q) { return !isFree(q.first) || !isFree(q.second) || !connected(q.first, q.second); });
  for (int tries = 0; static_cast<int>(queries.size()) < pairs + 2 && tries < 100000; ++tries) {
    const Pose2D a{u(rng), u(rng), 0}, b{u(rng), u(rng), 0};
    if (isFree(a) && isFree(b) && distance(a, b) >= 10 && connected(a, b)) queries.push_back({a, b});
  }
  std::vector<double> ms;
  int found = 0;
  for (const auto& [a, b] : queries) {
    const auto t0 = Clock::now();
    const auto path = planner.plan(a, b);
    ms.push_back(msSince(t0));
    found += path.ok();
    if (!path.ok() && std::getenv("OKROBOT_BENCH_DEBUG"))
      std::fprintf(stderr, "30 m grid: no path (%.2f, %.2f) -> (%.2f, %.2f): %s\n", a.x, a.y, b.x, b.y,
                   planning::toString(path.reason).c_str());
  }
  return {ms, found};
}

constexpr char kUsage[] =
    "usage: okrobot bench plan [--seeds A-B] [--frames F] [--cache DIR] [--arm rrtconnect|prm]\n"
    "                          [--arm-budget S] [--no-arm] [--json] [--quiet]\n"
    "\n"
    "Plans every task of each synthetic home on its map (labels backend, realism on; maps cached\n"
    "in DIR, shared with `bench map|query`): queries, base goals within the arm's reach, A* paths.\n"
    "Ambiguous answers are resolved as a person would (the candidate that is the intended object).\n"
    "Scores base goals against the ground truth (the Stretch's base box on the true occupancy,\n"
    "IK ok), times A* on every leg and on a 30 m x 30 m grid, and routes the arm to the grasp found\n"
    "from each pick base goal as the task does (engine/task GraspRouter: ordered moves, else OMPL\n"
    "with S s budget per plan, default 1; then the approach, the base's line-up and slides, all\n"
    "checked against the head camera's points and the map's voxels). Next to it, in the same run,\n"
    "OMPL alone through every waypoint of the best grasp (arm_ompl_only_rate). Counts exceptions\n"
    "per task as crashes.\n";

}  // namespace

int runPlanBench(const std::vector<std::string>& args) {
  BenchCommonArgs common;
  std::string arm = "rrtconnect";
  double arm_budget_s = 1.0;
  bool arm_plans = true;
  const auto status = parseBenchArgs(args, "plan", kUsage, common, [&](std::size_t& i) -> std::string {
    const std::string& a = args[i];
    long long x = 0;
    if (a == "--arm") {
      if (i + 1 >= args.size() || !planning::armPlannerRegistry().find(args[i + 1])) {
        std::string names;
        for (const auto& n : planning::armPlannerRegistry().names()) names += (names.empty() ? "" : "|") + n;
        return "--arm expects " + names;
      }
      arm = args[++i];
    } else if (a == "--arm-budget") {
      if (!takeBenchInt(args, i, 1, 60, x)) return "--arm-budget expects 1..60 (seconds)";
      arm_budget_s = static_cast<double>(x);
    } else if (a == "--no-arm") {
      arm_plans = false;
    } else {
      return unknownBenchArg(a);
    }
    return "";
  });
  if (status) return *status;

  try {
    PerceptionConfig pc;
    const auto backend = perception::makeBackend(pc);  // labels, realism on
    const model::StretchModel model = model::StretchModel::load(model::StretchModel::defaultUrdfPath());
    const model::StretchIk ik(model);
    model::IkOptions fixed;
    fixed.max_base_translation_m = 0;
    fixed.max_base_rotation_rad = 0;
    const model::StretchIk ik_fixed_base(model, fixed);
    const Footprint footprint = baseFootprint(model);
    ThreadPool pool(0);

    int tasks_total = 0, crashes = 0, legs = 0, targeted = 0, goals_valid = 0, goals_valid_disc = 0, goals_ok = 0, goals_behind = 0,
        paths_ok = 0, query_failures = 0, grasps_tried = 0, grasps_found = 0, arm_ok = 0, ompl_ok = 0;
    std::vector<double> astar_ms;
    double arm_s_max = 0;
    std::map<std::string, int> reasons, arm_reasons, ompl_reasons;
    task::GraspRouteOptions route_options;
    route_options.arm_planner = arm;
    route_options.arm_plan_budget_s = arm_budget_s;
    const task::GraspRouter router(model, route_options);
    json failures = json::array(), per_seed = json::array();
    for (std::uint64_t seed = common.seed_lo; seed <= common.seed_hi; ++seed) {
      const BenchHome h = prepareHome(seed, common.frames, common.cache, common.quiet);
      const mapping::MapResult m = cachedMap(h, *backend, pool, common.cache);
      const Eigen::Isometry3d T_world_map = h.T_world_file * m.T_scan_map;
      const Eigen::Isometry3d T_map_world = T_world_map.inverse();
      sim::GridOptions go;
      go.resolution = 0.05;
      go.z_min = 0.02;
      go.z_max = 1.5;
      const sim::OccupancyGrid gt = sim::groundTruthGrid(h.scene, go);
      const sim::SceneMesh mesh = sim::buildSceneMesh(h.scene);
      const planning::PathPlanner planner(m.grid);
      std::vector<Eigen::Vector3d> voxels_world;
      voxels_world.reserve(m.voxels.voxels.size());
      for (const auto& v : m.voxels.voxels) voxels_world.push_back(T_world_map * v.position.cast<double>());
      // The robot starts where the scan walk began (free floor), in the map frame.
      const Eigen::Vector3d start_map = T_map_world * h.trajectory.T_world_camera.front().translation();
      const Pose2D start{start_map.x(), start_map.y(), 0};
      sim::TaskOptions to;
      to.seed = seed;
      const auto tasks = sim::generateTasks(h.scene, to);
      int seed_crashes = 0, seed_valid = 0, seed_targeted = 0;
      for (std::size_t ti = 0; ti < tasks.size(); ++ti) {
        const sim::Task& t = tasks[ti];
        ++tasks_total;
        try {
          const task::PlanPreviewOptions options;
          const task::PlanPreview preview = task::previewPickDrop(m, *backend->textEncoder(), ik, t.pick.text, t.place.text, start);
          // Resolve each leg as a person would: an ambiguous answer is settled by choosing the
          // candidate that is the intended object; a wrong or missing object is a query failure.
          const auto resolve = [&](const task::PlanLeg& leg, const sim::TaskQuery& q, bool is_place, const Pose2D& from,
                                   bool replan) -> std::optional<task::PlanLeg> {
            const query::Candidate* chosen = nullptr;
            for (const auto& c : leg.query.candidates)
              if (pointIs(c.center.cast<double>(), h, T_world_map, q.matches)) {
                chosen = &c;
                break;
              }
            const bool found_right = leg.query.status == query::QueryStatus::found && !leg.query.candidates.empty() &&
                                     chosen == &leg.query.candidates.front();
            if (!chosen || (leg.query.status == query::QueryStatus::found && !found_right)) return std::nullopt;
            if (found_right && !replan) return leg;
            const Eigen::Vector3d target = is_place ? task::dropTarget(*chosen, options.drop_clearance_m, ik) : chosen->center.cast<double>();
            task::PlanLeg out = task::planLeg(m, planner, ik, target, from, options);
            out.text = leg.text;
            out.query = leg.query;
            return out;
          };
          const std::optional<task::PlanLeg> pick = resolve(preview.pick, t.pick, false, start, false);
          const bool pick_replanned = pick && preview.pick.query.status != query::QueryStatus::found;
          const Pose2D place_from = pick && pick->target && pick->placement.ok() ? pick->placement.placement.pose : start;
          const std::optional<task::PlanLeg> place = resolve(preview.place, t.place, true, place_from, pick_replanned || !pick);
          const std::pair<const std::optional<task::PlanLeg>*, Pose2D> both[2] = {{&pick, start}, {&place, place_from}};
          for (int k = 0; k < 2; ++k) {
            const auto& leg = *both[k].first;
            ++legs;
            if (!leg) {
              ++query_failures;
              if (failures.size() < 60)
                failures.push_back({{"seed", seed}, {"task", ti}, {"leg", k ? "place" : "pick"},
                                    {"query", k ? t.place.text : t.pick.text}, {"reason", "query_failed"},
                                    {"status", query::statusName(k ? preview.place.query.status : preview.pick.query.status)}});
              continue;
            }
            ++targeted;
            ++seed_targeted;
            ++reasons[leg->reason];
            bool valid = false;
            if (leg->placement.ok()) {
              ++goals_ok;
              const Pose2D goal_world = mapPoseToWorld(T_world_map, leg->placement.placement.pose);
              const bool box_free = footprintFree(gt, footprint, goal_world);
              valid = box_free;
              goals_valid_disc += discFree(gt, m.grid.inflation_radius, goal_world);
              goals_behind += leg->behindObstacle();
              const auto t0 = Clock::now();
              const planning::BasePath path = planner.plan(both[k].second, leg->placement.placement.pose);
              astar_ms.push_back(msSince(t0));
              paths_ok += leg->path.ok();  // (A* timed above with the map's own inflation)
              if (!box_free && failures.size() < 60)
                failures.push_back({{"seed", seed}, {"task", ti}, {"leg", k ? "place" : "pick"}, {"reason", "footprint_collides"},
                                    {"goal_world", {goal_world.x, goal_world.y, goal_world.yaw}}});
            } else if (failures.size() < 60) {
              json f = {{"seed", seed}, {"task", ti}, {"leg", k ? "place" : "pick"}, {"reason", leg->reason},
                        {"ik", model::toString(leg->placement.ik.status)}, {"ik_message", leg->placement.ik.message}};
              if (leg->target) {
                const Eigen::Vector3d w = T_world_map * *leg->target;
                f["target_world"] = {w.x(), w.y(), w.z()};
              }
              const Eigen::Vector3d from = T_world_map * Eigen::Vector3d(both[k].second.x, both[k].second.y, 0);
              f["from_world"] = {from.x(), from.y()};
              failures.push_back(std::move(f));
            }
            goals_valid += valid;
            seed_valid += valid;
          }
          // Arm plans for the grasp found from the pick base goal.
          if (arm_plans && pick && pick->placement.ok()) {
            const Pose2D base_world = mapPoseToWorld(T_world_map, pick->placement.placement.pose);
            const sim::Object* object = h.scene.find(t.pick_id);
            const auto view = object && object->kind == sim::ObjectKind::graspable
                                  ? views::viewObject(h.scene, mesh, t.pick_id, Eigen::Vector2d(base_world.x, base_world.y))
                                  : std::nullopt;
            if (view) {
              ++grasps_tried;
              // As the task does it: grasps that its IK reaches (tilted for high side grasps), then the
              // first whose route from the stowed arm clears the head camera's points and the map's
              // voxels near the base.
              const Eigen::Isometry3d T_base_world = baseToWorld(base_world).inverse();
              manipulation::GraspOptions go2;
              go2.reach = [&](const manipulation::Grasp& g) { return router.solve(g, T_base_world).has_value(); };
              const manipulation::GraspResult g = manipulation::proposeGrasp(view->image, view->mask, go2);
              if (g.found) {
                ++grasps_found;
                std::vector<manipulation::Grasp> ranked = g.ranked;
                if (ranked.empty()) ranked.push_back(g.best);
                const std::vector<Eigen::Vector3d> obstacles = task::graspObstacles(
                    view->image, view->mask, m.voxels, T_world_map, Eigen::Vector2d(base_world.x, base_world.y));
                const auto t0 = Clock::now();
                const task::ChosenGrasp choice = router.choose(ranked, 0, obstacles, T_base_world, stowedPosture(), StopToken());
                arm_s_max = std::max(arm_s_max, msSince(t0) / 1000);
                arm_ok += choice.chosen.has_value();
                ++arm_reasons[choice.chosen ? "ok" : choice.blocked.empty() ? "no_ik" : routeReason(choice.blocked)];
                if (!choice.chosen && failures.size() < 60)
                  failures.push_back({{"seed", seed}, {"task", ti}, {"leg", "pick"}, {"reason", "arm_route_refused"},
                                      {"why", choice.blocked.empty() ? "no ranked grasp reachable" : choice.blocked}});
                // The baseline in the same run: OMPL alone from the stowed arm through every waypoint
                // of the best grasp, base held after the pre-grasp, against the map's voxels only.
                const sim::Aabb box = sim::objectBounds(*object);
                std::vector<Eigen::Vector3d> points;
                for (const auto& p : voxels_world) {
                  if (p.z() < 0.03) continue;
                  if ((p.array() >= box.min.array() - 0.03).all() && (p.array() <= box.max.array() + 0.03).all()) continue;
                  points.push_back(p);
                }
                const ArmOutcome a = planGraspMotion(model, ik, ik_fixed_base, arm, g.best, base_world, points, arm_budget_s);
                ompl_ok += a.ok;
                ++ompl_reasons[a.why];
              }
            }
          }
        } catch (const std::exception& e) {
          ++crashes;
          ++seed_crashes;
          if (failures.size() < 60) failures.push_back({{"seed", seed}, {"task", ti}, {"reason", "exception"}, {"what", e.what()}});
        }
      }
      per_seed.push_back({{"seed", seed}, {"tasks", tasks.size()}, {"legs_targeted", seed_targeted},
                          {"goals_valid", seed_valid}, {"crashes", seed_crashes}});
      if (!common.quiet && !common.json)
        std::printf("seed %llu: %zu tasks, %d/%d base goals valid, %d crashes\n", static_cast<unsigned long long>(seed),
                    tasks.size(), seed_valid, seed_targeted, seed_crashes);
    }
    const auto [grid_ms, grid_found] = time30m(32);
    json reason_counts = json::object(), arm_counts = json::object(), ompl_counts = json::object();
    for (const auto& [k, v] : reasons) reason_counts[k] = v;
    for (const auto& [k, v] : arm_reasons) arm_counts[k] = v;
    for (const auto& [k, v] : ompl_reasons) ompl_counts[k] = v;
    const json out = {{"goal_valid_rate", targeted ? double(goals_valid) / targeted : 0.0},
                      {"goal_valid_rate_disc", targeted ? double(goals_valid_disc) / targeted : 0.0},
                      {"goal_found_rate", targeted ? double(goals_ok) / targeted : 0.0},
                      {"goals_behind_obstacle", goals_behind},
                      {"path_ok_rate", goals_ok ? double(paths_ok) / goals_ok : 0.0},
                      {"astar_ms_max", astar_ms.empty() ? 0.0 : *std::max_element(astar_ms.begin(), astar_ms.end())},
                      {"astar_ms_p50", percentile(astar_ms, 0.5)},
                      {"astar_30m_ms_max", *std::max_element(grid_ms.begin(), grid_ms.end())},
                      {"astar_30m_ms_p50", percentile(grid_ms, 0.5)},
                      {"astar_30m_paths", {{"queries", grid_ms.size()}, {"found", grid_found}}},
                      {"arm_plan_rate", grasps_found ? double(arm_ok) / grasps_found : 0.0},
                      {"arm_plan_s_max", arm_s_max},
                      {"arm_ompl_only_rate", grasps_found ? double(ompl_ok) / grasps_found : 0.0},
                      {"arm_ompl_only_outcomes", ompl_counts},
                      {"arm_planner", arm},
                      {"arm_budget_s", arm_budget_s},
                      {"crashes", crashes},
                      {"tasks", tasks_total},
                      {"legs", legs},
                      {"legs_targeted", targeted},
                      {"query_failures", query_failures},
                      {"grasps_tried", grasps_tried},
                      {"grasps_found", grasps_found},
                      {"arm_plans_ok", arm_ok},
                      {"leg_reasons", reason_counts},
                      {"arm_outcomes", arm_counts},
                      {"footprint", {{"center", {footprint.center.x(), footprint.center.y()}},
                                     {"size", {2 * footprint.half.x(), 2 * footprint.half.y()}}}},
                      {"per_seed", per_seed},
                      {"failures", failures}};
    if (common.json) {
      std::printf("%s\n", dumpJson(out).c_str());
    } else {
      std::printf("%-24s %s\n", "tasks / legs targeted", (std::to_string(tasks_total) + " / " + std::to_string(targeted)).c_str());
      std::printf("%-24s %.3f (disc %.3f, IK ok %.3f)\n", "goal_valid_rate", out["goal_valid_rate"].get<double>(),
                  out["goal_valid_rate_disc"].get<double>(), out["goal_found_rate"].get<double>());
      std::printf("%-24s %.3f\n", "path_ok_rate", out["path_ok_rate"].get<double>());
      std::printf("%-24s %.2f ms (p50 %.2f)\n", "astar_ms_max", out["astar_ms_max"].get<double>(), out["astar_ms_p50"].get<double>());
      std::printf("%-24s %.2f ms (p50 %.2f, %d/%zu found)\n", "astar_30m_ms_max", out["astar_30m_ms_max"].get<double>(),
                  out["astar_30m_ms_p50"].get<double>(), grid_found, grid_ms.size());
      std::printf("%-24s %.3f (%d/%d grasps, %s, worst route %.3f s; OMPL alone %.3f)\n", "arm_plan_rate",
                  out["arm_plan_rate"].get<double>(), arm_ok, grasps_found, arm.c_str(), arm_s_max,
                  out["arm_ompl_only_rate"].get<double>());
      std::printf("%-24s %d\n", "crashes", crashes);
      std::printf("%-24s %d\n", "query_failures", query_failures);
      std::printf("leg reasons: %s\narm outcomes: %s\n", dumpJson(reason_counts).c_str(), dumpJson(arm_counts).c_str());
      for (const auto& f : failures) std::printf("  %s\n", dumpJson(f).c_str());
    }
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot bench plan: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
