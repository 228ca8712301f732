// `okrobot bench tasks`: every feasible task of each synthetic home, run end to end against the
// simulated Stretch over real DDS (loopback, a private domain) with the job's state machine, scored
// with the simulator's ground truth (is the object in/on the receptacle at the end?).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <random>

#include <nlohmann/json.hpp>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/core/thread_pool.h"
#include "engine/mapping/obstacle_grid.h"
#include "engine/model/stretch_model.h"
#include "engine/planning/lattice_planner.h"
#include "engine/robot/robot_link.h"
#include "engine/scan/scan.h"
#include "engine/sim/ground_truth.h"
#include "engine/sim/tasks.h"
#include "engine/sim_robot/sim_stretch.h"
#include "engine/task/grasp_route.h"
#include "engine/task/pick_drop.h"
#include "server/cli/bench.h"
#include "server/cli/bench_homes.h"

namespace okrobot::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kUsage[] =
    "usage: okrobot bench tasks [--seeds A-B] [--frames F] [--cache DIR] [--max-tasks K] [--task K]\n"
    "                           [--speed N] [--domain D] [--click-error M:DEG] [--json] [--quiet]\n"
    "Runs every feasible pick-and-drop task of each synthetic home against `okrobot sim`'s robot\n"
    "(in-process, real Cyclone DDS on loopback) and scores it with the simulator's ground truth.\n"
    "The alignment is given as a user would click it: off by up to M metres and DEG degrees\n"
    "(default 0.2:8), seeded per task.\n";

/// Median and largest of the tasks' drop misses (null when no task let go of anything).
json dropMissSummary(std::vector<double> misses) {
  if (misses.empty()) return nullptr;
  std::sort(misses.begin(), misses.end());
  return {{"tasks", misses.size()}, {"median", misses[misses.size() / 2]}, {"max", misses.back()}};
}

/// Is object `id` in or on `place` in `scene`? (On its surface, or inside its bounds in x, y and
/// above its bottom.)
bool placedIn(const sim::Scene& scene, std::uint16_t id, std::uint16_t place) {
  const sim::Object* object = nullptr;
  const sim::Object* receptacle = nullptr;
  for (const auto& o : scene.objects) {
    if (o.id == id) object = &o;
    if (o.id == place) receptacle = &o;
  }
  if (!object || !receptacle) return false;
  if (object->support_id == place) return true;
  const sim::Aabb box = sim::objectBounds(*receptacle);
  const Eigen::Vector3d p = object->T_world_object.translation();
  return p.x() >= box.min.x() - 0.02 && p.x() <= box.max.x() + 0.02 && p.y() >= box.min.y() - 0.02 &&
         p.y() <= box.max.y() + 0.02 && p.z() >= box.min.z() - 0.02 && p.z() <= box.max.z() + 0.3;
}

/// Where the Stretch's base can get to in a scene from where the simulator starts it. The task
/// generator tests a 0.22 m disc, which passes jogs that the 0.34 x 0.33 m base box, with
/// base_link at its front, cannot turn through; this is the lattice planner's reach for the box
/// with that disc about base_link (driving forwards and backwards, turning in place, no margin) on
/// the scene's true occupancy at 5 cm, obstacles 2 cm to 1.5 m over the floor as the generator
/// has them.
struct BaseReach {
  sim::OccupancyGrid truth;         ///< world frame
  std::vector<std::uint8_t> cells;  ///< per cell of `truth`: the base can stand there

  /// Whether the base can stand with base_link within [min_m, max_m] of `xy` (world), as the
  /// generator asks of a stand.
  bool within(const Eigen::Vector2d& xy, double min_m, double max_m) const {
    for (int j = 0; j < truth.height; ++j)
      for (int i = 0; i < truth.width; ++i) {
        if (!cells[static_cast<std::size_t>(j) * truth.width + i]) continue;
        const double d = (truth.center(i, j) - xy).norm();
        if (d >= min_m && d <= max_m) return true;
      }
    return false;
  }
};

BaseReach baseReach(const sim::Scene& scene, const Eigen::AlignedBox3d& base_box, double radius,
                    const Eigen::Vector3d& start) {
  sim::GridOptions go;
  go.resolution = 0.05;
  go.z_min = 0.02;
  go.z_max = 1.5;
  BaseReach out{sim::groundTruthGrid(scene, go), {}};
  mapping::ObstacleGrid grid;
  grid.resolution = out.truth.resolution;
  grid.origin = out.truth.origin;
  grid.width = out.truth.width;
  grid.height = out.truth.height;
  grid.cells.reserve(out.truth.cells.size());
  for (const sim::Cell c : out.truth.cells)
    grid.cells.push_back(c == sim::Cell::occupied ? mapping::CellState::obstacle
                         : c == sim::Cell::free   ? mapping::CellState::free
                                                  : mapping::CellState::unexplored);
  planning::LatticeOptions lo;
  lo.margin_m = 0.0;
  lo.subdivision = 1;
  lo.reverse_cost_factor = 2.0;
  lo.max_expansions = std::numeric_limits<std::size_t>::max();
  lo.disc_radius_m = radius;
  const planning::LatticePlanner lattice(grid, {base_box.min().head<2>(), base_box.max().head<2>()}, lo);
  out.cells = lattice.reachableCells({start.x(), start.y(), start.z()});
  return out;
}

Pose2D planar(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  return {T.translation().x(), T.translation().y(), std::atan2(R(1, 0), R(0, 0))};
}

bool waitConnected(const robot::RobotLink& link, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    const robot::RobotState s = link.state();
    if (s.connected && s.homed && s.updates > 3) return true;  // homed arrives on a slower topic
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

}  // namespace

int runTasksBench(const std::vector<std::string>& args) {
  BenchCommonArgs common;
  common.seed_hi = 1;
  int max_tasks = 1000;
  int only_task = -1;
  int domain = 77;
  double speed = 1;
  double click_m = 0.2, click_deg = 8;
  const auto status = parseBenchArgs(args, "tasks", kUsage, common, [&](std::size_t& i) -> std::string {
    const std::string& a = args[i];
    long long x = 0;
    if (a == "--max-tasks" && takeBenchInt(args, i, 1, 1000, x)) {
      max_tasks = static_cast<int>(x);
    } else if (a == "--task" && takeBenchInt(args, i, 0, 999, x)) {
      only_task = static_cast<int>(x);
    } else if (a == "--domain" && takeBenchInt(args, i, 0, 216, x)) {
      domain = static_cast<int>(x);
    } else if (a == "--speed" && takeBenchInt(args, i, 1, 50, x)) {
      speed = static_cast<double>(x);
    } else if (a == "--click-error" && i + 1 < args.size()) {
      const std::string v = args[++i];
      const auto colon = v.find(':');
      try {
        if (colon == std::string::npos) throw std::invalid_argument(v);
        click_m = std::stod(v.substr(0, colon));
        click_deg = std::stod(v.substr(colon + 1));
      } catch (const std::exception&) {
        return "--click-error expects METRES:DEGREES, e.g. 0.2:8";
      }
      if (!(click_m >= 0 && click_m <= 1 && click_deg >= 0 && click_deg <= 45))
        return "--click-error: metres 0..1, degrees 0..45";
    } else {
      return "unknown or incomplete argument " + quoteInput(a);
    }
    return "";
  });
  if (status) return *status;

  try {
    PerceptionConfig pc;
    const auto backend = perception::makeBackend(pc);  // labels, realism on
    const model::StretchModel model = model::StretchModel::load(model::StretchModel::defaultUrdfPath());
    ThreadPool pool(0);
    task::TaskOptions options;
    int tasks_run = 0, succeeded = 0, collisions = 0, hard_collisions = 0;
    double wall_total = 0;
    double worst_localization_m = 0, worst_localization_deg = 0;  // of any refinement, by the truth
    std::vector<double> drop_misses;  // drop_miss_m of every task that let go of the object
    std::map<std::string, int> failures, phase_failures;
    json rows = json::array();
    json skipped = json::array();  // generated tasks the base cannot get to
    for (std::uint64_t seed = common.seed_lo; seed <= common.seed_hi; ++seed) {
      const BenchHome home = prepareHome(seed, common.frames, common.cache, common.quiet);
      const mapping::MapResult map = cachedMap(home, *backend, pool, common.cache);
      const Eigen::Isometry3d T_world_map = home.T_world_file * map.T_scan_map;
      const Eigen::Isometry3d T_map_world = T_world_map.inverse();
      const auto scan = scan::openScan(home.scan_path);
      const auto detector = backend->makeDetector(benchDetectorContext(*scan, seed));
      sim::TaskOptions to;
      to.seed = seed;
      const auto tasks = sim::generateTasks(home.scene, to);
      // From where the simulator starts the robot (the same for every task of the home).
      const Eigen::Vector3d sim_start = [&] {
        sim::SimStretchOptions so;
        so.domain = domain;
        return sim::SimStretch(home.scene, so).basePoseWorld();
      }();
      const BaseReach base_reach = baseReach(home.scene, model.linkBox("base_link"), to.robot_radius, sim_start);
      int seed_tasks = 0;
      for (std::size_t k = 0; k < tasks.size() && seed_tasks < max_tasks; ++k, ++seed_tasks) {
        if (only_task >= 0 && static_cast<int>(k) != only_task) continue;
        const sim::Task& t = tasks[k];
        // Tasks the base's box cannot get to are not feasible, whatever the disc test said: listed,
        // not run, not counted.
        std::string beyond;
        for (const auto& [id, what] : {std::pair{t.pick_id, t.pick.text}, std::pair{t.place_id, t.place.text}})
          for (const auto& o : home.scene.objects)
            if (o.id == id && beyond.empty() &&
                !base_reach.within(o.T_world_object.translation().head<2>(), to.min_reach, to.max_reach))
              beyond = what;
        if (!beyond.empty()) {
          skipped.push_back({{"seed", seed}, {"task", k}, {"pick", t.pick.text}, {"place", t.place.text},
                             {"why", "the base's box cannot get within reach of " + beyond}});
          if (!common.quiet && !common.json)
            std::printf("seed %llu task %2zu skip %-28s -> %-22s the base's box cannot get within reach of %s\n",
                        static_cast<unsigned long long>(seed), k, t.pick.text.c_str(), t.place.text.c_str(),
                        beyond.c_str());
          continue;
        }
        const auto started = std::chrono::steady_clock::now();
        sim::SimStretchOptions so;
        // A fresh domain per task (of 16): nothing of the last task's participants is still discovered.
        const int task_domain = domain + static_cast<int>(tasks_run % 16);
        so.domain = task_domain;
        so.speed = speed;
        sim::SimStretch simulated(home.scene, so);
        simulated.start();
        robot::RobotLinkOptions lo;
        lo.link = "dds";
        lo.domain = task_domain;
        const auto link = robot::makeRobotLink(lo);
        json row = {{"seed", seed}, {"task", k}, {"pick", t.pick.text}, {"place", t.place.text}};
        task::TaskOutcome outcome;
        double localization_off_m = 0, localization_off_deg = 0;  // the worst, after any refinement
        json start_localization;  // the start's: what ICP corrected and how far that left the base
        if (!waitConnected(*link, 10)) {
          outcome.code = task::FailCode::robot_link_lost;
          outcome.message = "the simulated robot did not connect";
        } else {
          // The alignment a person would click: the true pose, off by up to click_m / click_deg.
          std::mt19937_64 rng(seed * 1000003ull + k);
          std::uniform_real_distribution<double> unit(-1.0, 1.0);
          const Eigen::Vector3d world = simulated.basePoseWorld();
          const Eigen::Isometry3d T_world_base = task::planarPose({world.x(), world.y(), world.z()});
          const Eigen::Isometry3d T_world_odom = T_world_base * task::planarPose(link->state().odom_pose).inverse();
          Pose2D in_map = planar(T_map_world * T_world_base);
          const double angle = unit(rng) * M_PI;
          const double r = click_m * std::sqrt(std::abs(unit(rng)));
          in_map.x += r * std::cos(angle);
          in_map.y += r * std::sin(angle);
          in_map.yaw = wrapAngle(in_map.yaw + unit(rng) * click_deg * M_PI / 180);
          task::TaskContext ctx{.map = map,
                                .perception = *backend,
                                .head_detector = detector.get(),
                                .robot = *link,
                                .model = model,
                                .alignment = {in_map, link->state().odom_pose}};
          task::PickDropRequest request{t.pick.text, t.place.text, std::nullopt, std::nullopt};
          const StopToken stop;
          // Developers: every phase change and message of the task on stderr.
          std::function<void(const task::TaskUpdate&)> trace;
          if (std::getenv("OKROBOT_BENCH_DEBUG"))
            trace = [last = std::string()](const task::TaskUpdate& u) mutable {
              if (u.message == last) return;
              last = u.message;
              std::fprintf(stderr, "  [%s #%d] %s\n", task::phaseName(u.phase), u.attempt, u.message.c_str());
            };
          // Runs the task; developers (OKROBOT_BENCH_DEBUG): how far the click and each
          // localisation left the robot from the truth.
          const bool debug = std::getenv("OKROBOT_BENCH_DEBUG") != nullptr;
          auto run = [&] {
            if (debug) {
              const Pose2D truth = planar(T_map_world * T_world_base);
              std::fprintf(stderr, "  true start (%.3f, %.3f, %.3f), clicked (%.3f, %.3f, %.3f)\n", truth.x, truth.y,
                           truth.yaw, in_map.x, in_map.y, in_map.yaw);
            }
            task::TaskOutcome o = task::runPickDrop(ctx, request, options, trace, stop);
            // Where each localisation put the base against where it was (the simulator's odometry
            // is exact, so the truth then is the start's odometry-to-world transform applied).
            for (const auto& l : o.plan.localizations) {
              const Pose2D truth = planar(T_map_world * T_world_odom * task::planarPose(l.odom));
              const double off_m = std::hypot(l.map.x - truth.x, l.map.y - truth.y);
              const double off_deg = std::abs(angleDiff(l.map.yaw, truth.yaw)) * 180 / M_PI;
              localization_off_m = std::max(localization_off_m, off_m);
              localization_off_deg = std::max(localization_off_deg, off_deg);
              if (&l == &o.plan.localizations.front())
                start_localization = {{"correction_m", std::hypot(l.dx, l.dy)},
                                      {"correction_deg", l.dyaw * 180 / M_PI},
                                      {"fitness_m", l.fitness_m},
                                      {"accepted", l.accepted},
                                      {"error_m", off_m},
                                      {"error_deg", off_deg}};
              if (debug)
                std::fprintf(stderr, "  localisation: correction (%.3f, %.3f, %.3f), fitness %.3f m, %s; then off by %.3f m, %.2f deg\n",
                             l.dx, l.dy, l.dyaw, l.fitness_m, l.accepted ? "accepted" : "refused", off_m, off_deg);
            }
            if (!debug) return o;
            const Eigen::Vector3d w = simulated.basePoseWorld();
            const Pose2D now = planar(T_map_world * task::planarPose({w.x(), w.y(), w.z()}));
            std::fprintf(stderr, "  true end (%.3f, %.3f, %.3f)\n", now.x, now.y, now.yaw);
            return o;
          };
          outcome = run();
          // What a person does in the web app: confirm the candidate that is the object they
          // have in mind, the task's own (at most once for the pick and once for the place);
          // where no candidate is within kConfirmRadius of it, the one nearest any object the
          // words fit. (Nearest any: seed 5's "apple" was confirmed as the apple on a 1.29 m
          // shelf, which the generator had left out as above the lift, not the one on the counter.)
          constexpr double kConfirmRadius = 0.3;
          for (int round = 0; round < 2 && outcome.code == task::FailCode::ambiguous_query &&
                              !outcome.plan.candidates.empty();
               ++round) {
            const bool pick = outcome.plan.ambiguous != "place";
            const std::vector<std::uint16_t> own = {pick ? t.pick_id : t.place_id};
            const std::vector<std::uint16_t>& fitting = pick ? t.pick.matches : t.place.matches;
            double best = 1e9;
            Eigen::Vector3d chosen = outcome.plan.candidates.front();
            for (const std::vector<std::uint16_t>* meant : {&own, &fitting}) {
              for (const auto& c : outcome.plan.candidates)
                for (const auto& o : home.scene.objects)
                  if (std::find(meant->begin(), meant->end(), o.id) != meant->end()) {
                    const double d = ((T_world_map * c) - o.T_world_object.translation()).head<2>().norm();
                    if (d < best) best = d, chosen = c;
                  }
              if (best <= kConfirmRadius) break;
            }
            (pick ? request.confirm_pick : request.confirm_place) = task::ConfirmedTarget{chosen, Eigen::Vector3d::Zero()};
            row[pick ? "confirmed_pick" : "confirmed_place"] = true;
            outcome = run();
          }
        }
        simulated.stop();
        const sim::Scene after = simulated.sceneNow();
        const sim::SimStats stats = simulated.stats();
        bool ok = outcome.succeeded;
        std::uint16_t placed_id = t.pick_id;
        // Ambiguous picks: any object the text means counts.
        bool placed = false;
        for (std::uint16_t id : t.pick.matches)
          if (placedIn(after, id, t.place_id)) placed = true, placed_id = id;
        (void)placed_id;
        std::string code = outcome.succeeded ? "" : task::failCodeName(outcome.code);
        if (ok && !placed) {
          ok = false;
          code = "not_in_receptacle";
          outcome.phase = task::Phase::done;
          // Where the moved object ended, what under it, and where the robot meant to drop it.
          const auto labelOf = [&](std::uint16_t id) {
            for (const auto& o : after.objects)
              if (o.id == id) return o.label;
            return std::string(id == sim::kNoInstance ? "floor" : "?");
          };
          for (std::uint16_t id : t.pick.matches)
            for (std::size_t i = 0; i < after.objects.size() && i < home.scene.objects.size(); ++i) {
              const auto& now = after.objects[i];
              if (now.id != id) continue;
              const Eigen::Vector3d p = now.T_world_object.translation();
              if ((p - home.scene.objects[i].T_world_object.translation()).norm() < 0.05) continue;
              const sim::Aabb box = [&] {
                for (const auto& o : after.objects)
                  if (o.id == t.place_id) return sim::objectBounds(o);
                return sim::Aabb{};
              }();
              row["ended"] = {{"position", {p.x(), p.y(), p.z()}},
                              {"on", labelOf(now.support_id)},
                              {"held", stats.held_object == static_cast<int>(id)},
                              {"receptacle_min", {box.min.x(), box.min.y(), box.min.z()}},
                              {"receptacle_max", {box.max.x(), box.max.y(), box.max.z()}}};
            }
          if (outcome.plan.drop_point) {
            const Eigen::Vector3d d = T_world_map * *outcome.plan.drop_point;
            row["drop_point_world"] = {d.x(), d.y(), d.z()};
          }
        }
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
        ++tasks_run;
        succeeded += ok;
        wall_total += wall;
        collisions += static_cast<int>(stats.collisions);
        hard_collisions += static_cast<int>(stats.hard_collisions);
        if (!ok) {
          ++failures[code];
          ++phase_failures[task::phaseName(outcome.phase)];
        }
        // How far from the drop point (across the floor) the object came to rest, wherever it landed.
        if (outcome.plan.drop_point) {
          const Eigen::Vector2d aimed = (T_world_map * *outcome.plan.drop_point).head<2>();
          for (std::uint16_t id : t.pick.matches)
            for (std::size_t i = 0; i < after.objects.size() && i < home.scene.objects.size(); ++i) {
              const Eigen::Vector3d now = after.objects[i].T_world_object.translation();
              if (after.objects[i].id != id || stats.held_object == static_cast<int>(id) ||
                  (now - home.scene.objects[i].T_world_object.translation()).norm() < 0.05)
                continue;
              const double miss = (now.head<2>() - aimed).norm();
              row["drop_miss_m"] = miss;
              drop_misses.push_back(miss);
            }
        }
        // How far the job's target was from the object meant (the paper's "wrong object" failures).
        if (outcome.plan.pick_target) {
          double best = 1e9;
          const Eigen::Vector3d target_world = T_world_map * *outcome.plan.pick_target;
          for (const auto& o : home.scene.objects)
            if (std::find(t.pick.matches.begin(), t.pick.matches.end(), o.id) != t.pick.matches.end())
              best = std::min(best, (target_world - o.T_world_object.translation()).head<2>().norm());
          row["pick_target_error_m"] = best;
        }
        row["succeeded"] = ok;
        row["code"] = code;
        row["phase"] = task::phaseName(outcome.phase);
        row["message"] = outcome.message;
        row["attempts"] = outcome.attempts;
        row["collisions"] = stats.collisions;
        row["hard_collisions"] = stats.hard_collisions;
        if (stats.hard_collisions > 0) row["last_hard_collision"] = stats.last_hard_collision;
        row["wall_s"] = wall;
        row["max_cmd_vel_gap_s"] = stats.max_cmd_vel_gap_s;
        row["localization_error_m"] = localization_off_m;
        row["localization_error_deg"] = localization_off_deg;
        if (!start_localization.is_null()) row["start_localization"] = start_localization;
        worst_localization_m = std::max(worst_localization_m, localization_off_m);
        worst_localization_deg = std::max(worst_localization_deg, localization_off_deg);
        rows.push_back(row);
        if (!common.quiet && !common.json)
          std::printf("seed %llu task %2zu %-4s %-28s -> %-22s %6.1f s  target off %5.2f m  %s%s\n",
                      static_cast<unsigned long long>(seed), k, ok ? "ok" : "FAIL", t.pick.text.c_str(),
                      t.place.text.c_str(), wall, row.value("pick_target_error_m", -1.0), code.c_str(),
                      ok ? "" : (" (" + std::string(task::phaseName(outcome.phase)) + ": " + outcome.message + ")").c_str());
        std::fflush(stdout);
      }
    }
    const double rate = tasks_run > 0 ? static_cast<double>(succeeded) / tasks_run : 0.0;
    json out = {{"success_rate", rate},
                {"tasks", tasks_run},
                {"succeeded", succeeded},
                {"failures", failures},
                {"phase_failures", phase_failures},
                {"collisions", collisions},
                {"hard_collisions", hard_collisions},
                {"collisions_per_task", tasks_run > 0 ? static_cast<double>(collisions) / tasks_run : 0.0},
                {"wall_s_per_task", tasks_run > 0 ? wall_total / tasks_run : 0.0},
                {"wall_s", wall_total},
                {"max_localization_error_m", worst_localization_m},
                {"max_localization_error_deg", worst_localization_deg},
                {"drop_miss_m", dropMissSummary(drop_misses)},
                {"speed", speed},
                {"click_error_m", click_m},
                {"click_error_deg", click_deg},
                {"seeds", {common.seed_lo, common.seed_hi}},
                {"skipped", skipped.size()},
                {"skipped_tasks", skipped}};
    if (common.json) {
      out["runs"] = rows;
      std::printf("%s\n", dumpJson(out).c_str());
    } else {
      std::printf("\n%d/%d tasks succeeded (%.1f%%), %d collisions (%d hard), %.1f s wall per task at speed %g; "
                  "%zu generated tasks skipped (the base cannot get there)\n",
                  succeeded, tasks_run, 100 * rate, collisions, hard_collisions,
                  tasks_run > 0 ? wall_total / tasks_run : 0.0, speed, skipped.size());
      for (const auto& [code, n] : failures) std::printf("  failure %-22s %d\n", code.c_str(), n);
      for (const auto& [phase, n] : phase_failures) std::printf("  in phase %-24s %d\n", phase.c_str(), n);
    }
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot bench tasks: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
