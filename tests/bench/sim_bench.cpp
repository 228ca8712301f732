// Synthetic-home benchmarks: the software renderer at Record3D's sizes (720x960 RGB, 192x256 depth)
// and one full synthetic frame (render + sensor model + JPEG + LZFSE), on one core.
#include <benchmark/benchmark.h>
#include <turbojpeg.h>

#include "engine/scan/lzfse.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/sensor_model.h"
#include "engine/sim/synth.h"
#include "engine/sim/trajectory.h"

namespace {

using namespace okrobot::sim;

struct Fixture {
  Scene scene;
  SceneMesh mesh;
  Trajectory traj;
  SynthOptions options;
  Fixture() {
    SceneOptions so;
    so.seed = 1;
    scene = generateScene(so);
    mesh = buildSceneMesh(scene);
    TrajectoryOptions to;
    to.frames = 1800;
    traj = planScanTrajectory(scene, to);
  }
  Camera rgbCamera(std::size_t k) const { return phoneCamera(options, traj.T_world_camera[k % traj.T_world_camera.size()]); }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_RenderRgb720x960(benchmark::State& state) {
  const Fixture& f = fixture();
  RenderRequest req;
  req.depth = false;
  req.instance_ids = false;
  std::size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(render(f.mesh, f.rgbCamera(k += 37), req));
}
BENCHMARK(BM_RenderRgb720x960)->Unit(benchmark::kMillisecond);

void BM_RenderDepth192x256(benchmark::State& state) {
  const Fixture& f = fixture();
  RenderRequest req;
  req.rgb = false;
  req.incidence = true;
  req.material = true;
  std::size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(render(f.mesh, f.rgbCamera(k += 37).scaledTo(192, 256), req));
}
BENCHMARK(BM_RenderDepth192x256)->Unit(benchmark::kMillisecond);

void BM_RenderRgbdFrame(benchmark::State& state) {
  const Fixture& f = fixture();
  RenderRequest rgb_req;
  rgb_req.depth = false;
  rgb_req.instance_ids = false;
  RenderRequest depth_req;
  depth_req.rgb = false;
  depth_req.incidence = true;
  depth_req.material = true;
  std::size_t k = 0;
  for (auto _ : state) {
    const Camera cam = f.rgbCamera(k += 37);
    benchmark::DoNotOptimize(render(f.mesh, cam, rgb_req));
    benchmark::DoNotOptimize(render(f.mesh, cam.scaledTo(192, 256), depth_req));
  }
}
BENCHMARK(BM_RenderRgbdFrame)->Unit(benchmark::kMillisecond);

void BM_BuildSceneMesh(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(buildSceneMesh(f.scene));
  state.counters["triangles"] = static_cast<double>(f.mesh.triangles.size());
}
BENCHMARK(BM_BuildSceneMesh)->Unit(benchmark::kMillisecond);

// One frame as `okrobot synth` makes it, minus the ZIP write: render RGB + depth, sensor model,
// JPEG (libjpeg-turbo, quality 85, 4:2:0) and LZFSE of depth, confidence and instance ids.
void BM_FullSynthFrame(benchmark::State& state) {
  const Fixture& f = fixture();
  RenderRequest rgb_req;
  rgb_req.depth = false;
  rgb_req.instance_ids = false;
  RenderRequest depth_req;
  depth_req.rgb = false;
  depth_req.incidence = true;
  depth_req.material = true;
  const SensorOptions sensor;
  tjhandle tj = tjInitCompress();
  std::size_t k = 0;
  for (auto _ : state) {
    const Camera cam = f.rgbCamera(k += 37);
    RenderResult color = render(f.mesh, cam, rgb_req);
    const RenderResult depth = render(f.mesh, cam.scaledTo(192, 256), depth_req);
    const DepthFrame lidar = applySensorModel(depth, sensor, k);
    unsigned char* jpeg = nullptr;
    unsigned long jpeg_size = 0;
    tjCompress2(tj, color.rgb.data(), color.width, 0, color.height, TJPF_RGB, &jpeg, &jpeg_size, TJSAMP_420, 85,
                TJFLAG_FASTDCT);
    tjFree(jpeg);
    const auto* d = reinterpret_cast<const std::uint8_t*>(lidar.depth_m.data());
    benchmark::DoNotOptimize(okrobot::scan::lzfseEncode({d, lidar.depth_m.size() * 4}));
    benchmark::DoNotOptimize(okrobot::scan::lzfseEncode(lidar.confidence));
    const auto* ids = reinterpret_cast<const std::uint8_t*>(depth.instance_id.data());
    benchmark::DoNotOptimize(okrobot::scan::lzfseEncode({ids, depth.instance_id.size() * 2}));
  }
  tjDestroy(tj);
}
BENCHMARK(BM_FullSynthFrame)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
