#include "server/cli/bench_homes.h"

#include <cstdio>

#include "engine/core/error.h"
#include "engine/mapping/map_file.h"
#include "engine/sim/scene_generator.h"
#include "server/map_library.h"

namespace okrobot::cli {

namespace fs = std::filesystem;

BenchHome prepareHome(std::uint64_t seed, int frames, const fs::path& cache, bool quiet) {
  BenchHome h;
  h.synth.seed = seed;
  h.synth.frames = frames;
  sim::SceneOptions so;
  so.seed = seed;
  so.rooms = h.synth.rooms;
  h.scene = sim::generateScene(so);
  sim::TrajectoryOptions to;
  to.seed = seed;
  to.frames = frames;
  to.fps = h.synth.fps;
  h.trajectory = sim::planScanTrajectory(h.scene, to);
  h.T_world_file = sim::fileFrame(h.trajectory);
  fs::create_directories(cache);
  h.scan_path = cache / ("home-" + std::to_string(seed) + "-" + std::to_string(frames) + ".r3d");
  if (!fs::exists(h.scan_path)) {
    if (!quiet)
      std::fprintf(stderr, "bench: synthesizing seed %llu (%d frames) into %s\n", static_cast<unsigned long long>(seed),
                   frames, h.scan_path.string().c_str());
    sim::synthesizeScan(h.synth, h.scan_path);
  }
  return h;
}

perception::DetectorContext benchDetectorContext(const scan::Scan& scan, std::uint64_t seed) {
  mapping::MapOptions options;
  options.seed = seed;
  return server::detectorContext(scan, options);
}

mapping::MapResult cachedMap(const BenchHome& home, const perception::Backend& backend, ThreadPool& pool,
                             const fs::path& cache) {
  const fs::path dir = cache / (home.scan_path.stem().string() + "." + backend.info().backend + ".map");
  try {
    mapping::MapResult m = mapping::readMapFile(dir);
    if (m.perception.model_id == backend.info().model_id) return m;
  } catch (const Error&) {
    // not cached yet (or from another build): build it
  }
  const auto scan = scan::openScan(home.scan_path);
  const auto detector = backend.makeDetector(benchDetectorContext(*scan, home.synth.seed));
  mapping::MapResult m = mapping::buildMap(*scan, {}, backend.info(), detector.get(), pool);
  mapping::writeMapFile(dir, m);
  return m;
}

}  // namespace okrobot::cli
