// Full frame decode (RGB JPEG + LZFSE depth + confidence) throughput on a .r3d written at start-up
// with R3dWriter: 720x960 RGB, 192x256 LiDAR depth, per block encoding (lzvn, lzfse).
//   build-*/bin/okrobot_bench_scan_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <unistd.h>

#include "engine/core/error.h"
#include "engine/core/thread_pool.h"
#include "engine/scan/frame.h"
#include "engine/scan/r3d_writer.h"
#include "engine/scan/scan.h"

namespace {

using namespace okrobot;
using namespace okrobot::scan;

constexpr int kFrames = 48;

Frame benchFrame(std::size_t i, std::mt19937& rng) {
  Frame f;
  f.rgb_width = 720, f.rgb_height = 960;
  f.rgb.resize(720 * 960 * 3);
  std::uniform_int_distribution<int> noise(-12, 12);
  for (int y = 0; y < 960; ++y)
    for (int x = 0; x < 720; ++x) {
      std::uint8_t* p = &f.rgb[(static_cast<std::size_t>(y) * 720 + x) * 3];
      const int base = ((x / 24 + y / 24 + static_cast<int>(i)) % 2) ? 180 : 70;  // texture + noise
      p[0] = static_cast<std::uint8_t>(std::clamp(base + noise(rng), 0, 255));
      p[1] = static_cast<std::uint8_t>(std::clamp(base / 2 + x / 6 + noise(rng), 0, 255));
      p[2] = static_cast<std::uint8_t>(std::clamp(255 - base + noise(rng), 0, 255));
    }
  f.depth_width = 192, f.depth_height = 256;
  f.depth.resize(192 * 256);
  f.confidence.resize(192 * 256);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 192; ++x) {
      const std::size_t k = static_cast<std::size_t>(y) * 192 + x;
      // A room-like depth: a slanted floor and walls, quantised like real LiDAR output.
      const float d = 1.0f + 0.01f * static_cast<float>(y) + (x > 120 ? 0.4f : 0.0f) + 0.02f * i;
      f.depth[k] = std::round(d * 512.0f) / 512.0f;
      f.confidence[k] = static_cast<std::uint8_t>(x < 8 || y < 8 ? 0 : (x > 180 ? 1 : 2));
    }
  f.K << 160, 0, 96, 0, 160, 128, 0, 0, 1;
  f.T_world_camera.translation() = Eigen::Vector3d(0.01 * i, 0, 0);
  return f;
}

/// One scan per encoding, written once into a temporary folder.
const Scan& benchScan(LzfseEncoding encoding) {
  static std::map<LzfseEncoding, std::unique_ptr<Scan>> scans;
  static const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("okrobot_scan_bench_" + std::to_string(::getpid()));
  auto& scan = scans[encoding];
  if (!scan) {
    std::filesystem::create_directories(dir);
    const auto path = dir / ("bench_" + std::to_string(static_cast<int>(encoding)) + ".r3d");
    R3dWriter writer(path, {.encoding = encoding});
    std::mt19937 rng(42);
    for (int i = 0; i < kFrames; ++i) writer.addFrame(benchFrame(static_cast<std::size_t>(i), rng));
    writer.close();
    scan = openScan(path);
  }
  return *scan;
}

bool available(LzfseEncoding encoding) {
  try {
    lzfseEncode(std::vector<std::uint8_t>(16, 1), encoding);
    return true;
  } catch (const Error&) {
    return false;
  }
}

// range(0): encoding (1 lzvn, 2 lzfse); range(1): decoding threads (the caller counts as one).
void BM_FullFrameDecode(benchmark::State& state) {
  const auto encoding = static_cast<LzfseEncoding>(state.range(0));
  const auto threads = static_cast<std::size_t>(state.range(1));
  if (!available(encoding)) {
    state.SkipWithError("lzfseEncode does not implement this encoding yet");
    return;
  }
  const Scan& scan = benchScan(encoding);
  std::unique_ptr<ThreadPool> pool = threads > 1 ? std::make_unique<ThreadPool>(threads - 1) : nullptr;
  std::size_t frames = 0;
  for (auto _ : state) {
    if (pool) {
      forEachFrame(scan, 0, kFrames, *pool, {}, [](Frame&& f) { benchmark::DoNotOptimize(f.depth.data()); });
    } else {
      for (std::size_t n = 0; n < kFrames; ++n) {
        Frame f = scan.frame(n);
        benchmark::DoNotOptimize(f.depth.data());
      }
    }
    frames += kFrames;
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.SetLabel(encoding == LzfseEncoding::lzvn ? "lzvn" : "lzfse");
}
BENCHMARK(BM_FullFrameDecode)
    ->ArgNames({"encoding", "threads"})
    ->Args({1, 1})->Args({1, 2})->Args({2, 1})->Args({2, 2})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// Depth + confidence only (what mapping and summaries decode besides RGB).
void BM_DepthOnlyDecode(benchmark::State& state) {
  const auto encoding = static_cast<LzfseEncoding>(state.range(0));
  if (!available(encoding)) {
    state.SkipWithError("lzfseEncode does not implement this encoding yet");
    return;
  }
  const Scan& scan = benchScan(encoding);
  std::size_t frames = 0;
  for (auto _ : state) {
    for (std::size_t n = 0; n < kFrames; ++n) {
      Frame f = scan.frame(n, {.rgb = false});
      benchmark::DoNotOptimize(f.depth.data());
    }
    frames += kFrames;
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.SetLabel(encoding == LzfseEncoding::lzvn ? "lzvn" : "lzfse");
}
BENCHMARK(BM_DepthOnlyDecode)->ArgNames({"encoding"})->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ec;
  std::filesystem::remove_all(
      std::filesystem::temp_directory_path() / ("okrobot_scan_bench_" + std::to_string(::getpid())), ec);
  return 0;
}
