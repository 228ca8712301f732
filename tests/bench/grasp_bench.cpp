// Time per grasp computation (cloud + normals + candidates + checks) on head-camera frames the
// simulator renders in front of the graspable task objects of seeds 1-5 (320 x 240).
//   build/bin/okrobot_bench_grasp_bench --benchmark_min_time=2
#include <vector>

#include <benchmark/benchmark.h>

#include "engine/manipulation/grasp_proposer.h"
#include "tests/unit/engine/manipulation/grasp_views.h"

namespace {

using namespace okrobot;

const std::vector<manipulation::testing::ObjectView>& views() {
  static const std::vector<manipulation::testing::ObjectView> all = [] {
    std::vector<manipulation::testing::ObjectView> out;
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      sim::SceneOptions so;
      so.seed = seed;
      const sim::Scene scene = sim::generateScene(so);
      const sim::SceneMesh mesh = sim::buildSceneMesh(scene);
      for (const auto& t : manipulation::testing::graspableTargets(scene, seed)) {
        if (auto v = manipulation::testing::viewObject(scene, mesh, t.id, t.stand_xy)) out.push_back(std::move(*v));
      }
    }
    return out;
  }();
  return all;
}

void BM_ProposeGrasp(benchmark::State& state) {
  const auto& all = views();
  const manipulation::GraspOptions options;
  std::size_t i = 0, found = 0, calls = 0;
  for (auto _ : state) {
    const auto& v = all[i++ % all.size()];
    const auto r = manipulation::proposeGrasp(v.image, v.mask, options);
    found += r.found;
    ++calls;
    benchmark::DoNotOptimize(r.best.center);
  }
  state.counters["views"] = double(all.size());
  state.counters["found_fraction"] = calls ? double(found) / calls : 0.0;
}
BENCHMARK(BM_ProposeGrasp)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
