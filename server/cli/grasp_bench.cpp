// `okrobot bench grasp`: grasp proposals on head-camera frames the renderer draws from each task's
// stand point, looking at each graspable task object (ground-truth instance mask), with the reach
// check wired to the Stretch IK from that stand pose. Found rate, validity against the scene's
// ground truth (centre inside the object, jaws wide enough, fingers clear along the approach),
// and the time per grasp computation.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/manipulation/grasp_proposer.h"
#include "engine/model/stretch_ik.h"
#include "engine/model/stretch_model.h"
#include "engine/planning/base_placement.h"
#include "server/cli/bench.h"
#include "server/cli/bench_homes.h"
#include "tests/unit/engine/manipulation/grasp_views.h"

namespace okrobot::cli {

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace views = manipulation::testing;

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

/// The grasp holds up against the scene: centre inside the object's box (+1 cm), the object's
/// true extent across the jaws at the grasp height fits the opening, fingers clear of solids.
bool graspValid(const sim::Scene& scene, const sim::Object& object, const manipulation::Grasp& g,
                const manipulation::GripperModel& gripper) {
  const sim::Aabb box = sim::objectBounds(object);
  const double tol = 0.01;
  if (!((g.center.array() >= box.min.array() - tol).all() && (g.center.array() <= box.max.array() + tol).all()))
    return false;
  const double extent = views::extentAlong(object, g.closing.normalized(), g.center.z() - 0.015, g.center.z() + 0.015);
  if (!(g.width > 0.005 && g.width <= gripper.max_opening && extent <= manipulation::openingFor(gripper, g.width) + 0.005))
    return false;
  return views::fingersCollisionFree(scene, gripper, g);
}

constexpr char kUsage[] =
    "usage: okrobot bench grasp [--seeds A-B] [--reach ik|conservative] [--json] [--quiet]\n"
    "\n"
    "Renders a head-camera frame (320 x 240, 1.2 m high) from each feasible task's stand point\n"
    "towards each distinct graspable pick object of the synthetic homes, takes the ground-truth\n"
    "mask and runs proposeGrasp; the reach check is the Stretch IK from the stand pose (pre-grasp\n"
    "and grasp centre, position only) unless --reach conservative. Prints found and valid rates\n"
    "and the time per grasp computation (p50, p99).\n";

}  // namespace

int runGraspBench(const std::vector<std::string>& args) {
  BenchCommonArgs common;
  bool ik_reach = true;
  const auto status = parseBenchArgs(args, "grasp", kUsage, common, [&](std::size_t& i) -> std::string {
    const std::string& a = args[i];
    if (a != "--reach") return unknownBenchArg(a);
    if (i + 1 >= args.size() || (args[i + 1] != "ik" && args[i + 1] != "conservative"))
      return "--reach expects ik or conservative";
    ik_reach = args[++i] == "ik";
    return "";
  });
  if (status) return *status;

  try {
    const model::StretchModel model = model::StretchModel::load(model::StretchModel::defaultUrdfPath());
    const model::StretchIk ik(model);
    int objects = 0, unseen = 0, found = 0, valid = 0;
    std::vector<double> ms;
    json per_seed = json::array(), misses = json::array();
    for (std::uint64_t seed = common.seed_lo; seed <= common.seed_hi; ++seed) {
      sim::SceneOptions so;
      so.seed = seed;
      const sim::Scene scene = sim::generateScene(so);
      const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
      int seed_objects = 0, seed_found = 0, seed_valid = 0;
      for (const auto& target : views::graspableTargets(scene, seed)) {
        const sim::Object& object = *scene.find(target.id);
        ++objects;
        ++seed_objects;
        const auto view = views::viewObject(scene, mesh, target.id, target.stand_xy);
        if (!view) {
          ++unseen;
          if (misses.size() < 40) misses.push_back({{"seed", seed}, {"object", object.label}, {"reason", "not_visible"}});
          continue;
        }
        manipulation::GraspOptions options;
        const sim::Aabb box = sim::objectBounds(object);
        const Eigen::Vector2d object_xy = 0.5 * (box.min + box.max).head<2>();
        const Pose2D stand{target.stand_xy.x(), target.stand_xy.y(), planning::armFacingYaw(target.stand_xy, object_xy)};
        if (ik_reach) options.reach = stretchReach(ik, stand);
        const auto t0 = Clock::now();
        const manipulation::GraspResult r = manipulation::proposeGrasp(view->image, view->mask, options);
        ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        const bool ok = r.found && graspValid(scene, object, r.best, options.gripper);
        found += r.found;
        valid += ok;
        seed_found += r.found;
        seed_valid += ok;
        if (!ok && misses.size() < 40)
          misses.push_back({{"seed", seed},
                            {"object", object.label},
                            {"reason", r.found ? "invalid" : manipulation::graspFailureName(r.reason)},
                            {"mask_pixels", view->mask_pixels},
                            {"candidates", r.candidates},
                            {"in_mask", r.in_mask},
                            {"collision_free", r.collision_free},
                            {"reachable", r.reachable}});
      }
      per_seed.push_back({{"seed", seed}, {"objects", seed_objects}, {"found", seed_found}, {"valid", seed_valid}});
      if (!common.quiet && !common.json)
        std::printf("seed %llu: %d objects, %d grasps found, %d valid\n", static_cast<unsigned long long>(seed),
                    seed_objects, seed_found, seed_valid);
    }
    const json out = {{"grasp_found_rate", objects ? double(found) / objects : 0.0},
                      {"grasp_valid_rate", objects ? double(valid) / objects : 0.0},
                      {"grasp_ms_p50", percentile(ms, 0.5)},
                      {"grasp_ms_p99", percentile(ms, 0.99)},
                      {"grasp_ms_max", ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end())},
                      {"objects", objects},
                      {"unseen", unseen},
                      {"found", found},
                      {"valid", valid},
                      {"reach", ik_reach ? "stretch_ik" : "conservative"},
                      {"camera", {{"width", 320}, {"height", 240}, {"height_m", 1.2}}},
                      {"per_seed", per_seed},
                      {"misses", misses}};
    if (common.json) {
      std::printf("%s\n", dumpJson(out).c_str());
    } else {
      std::printf("grasp found %.3f, valid %.3f (%d objects, %d unseen), time p50 %.1f ms p99 %.1f ms (reach: %s)\n",
                  out["grasp_found_rate"].get<double>(), out["grasp_valid_rate"].get<double>(), objects, unseen,
                  out["grasp_ms_p50"].get<double>(), out["grasp_ms_p99"].get<double>(),
                  ik_reach ? "Stretch IK" : "conservative");
      for (const auto& m : misses) std::printf("  miss: %s\n", dumpJson(m).c_str());
    }
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot bench grasp: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
