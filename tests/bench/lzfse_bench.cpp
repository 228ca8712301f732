// LZFSE / LZVN throughput. bytes_per_second counts DECODED (uncompressed) bytes for decode and
// input bytes for encode; BM_Memcpy copies the same bytes in the same run as the baseline.
//   build-*/bin/okrobot_bench_lzfse_bench --benchmark_min_time=0.5
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "engine/scan/lzfse.h"

namespace {

using okrobot::scan::LzfseEncoding;
using Bytes = std::vector<std::uint8_t>;
namespace fs = std::filesystem;

// A 256x192 float32 depth image like the iPhone LiDAR's: a floor, a wall and a box in metres,
// with 1-2 mm sensor noise and a few invalid (zero) pixels.
Bytes depthImage(unsigned seed) {
  constexpr int kW = 192, kH = 256;
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.0015f);
  Bytes out(static_cast<std::size_t>(kW) * kH * 4);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      float d = y > 150 ? 0.9f + 0.004f * static_cast<float>(y - 150) : 2.2f + 0.0005f * static_cast<float>(x);
      if (x > 60 && x < 120 && y > 90 && y < 170) d = 1.1f + 0.001f * static_cast<float>(y - 90);
      d += noise(rng);
      if (rng() % 500 == 0) d = 0.0f;
      std::memcpy(out.data() + 4 * (static_cast<std::size_t>(y) * kW + x), &d, 4);
    }
  }
  return out;
}

// Confidence map (uint8 0/1/2, mostly 2): what .conf frames hold.
Bytes confidenceImage() {
  std::mt19937 rng(9);
  Bytes out(256 * 192);
  for (auto& b : out) b = rng() % 20 == 0 ? static_cast<std::uint8_t>(rng() % 2) : 2;
  return out;
}

Bytes snappyText() {
  const fs::path p = fs::path(OKROBOT_SHARED_DIR) / "testdata" / "lzfse" / "snappy" / "alice29.txt.lzfse";
  std::ifstream f(p, std::ios::binary);
  if (!f) return {};
  const Bytes packed((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return okrobot::scan::lzfseDecodeToVector(packed, 16 << 20);
}

const Bytes& dataset(int which) {
  static const Bytes depth = depthImage(1);
  static const Bytes conf = confidenceImage();
  static const Bytes text = snappyText();
  return which == 0 ? depth : which == 1 ? conf : text;
}

const char* datasetName(int which) { return which == 0 ? "depth_f32_256x192" : which == 1 ? "conf_u8_256x192" : "alice29_txt"; }

void BM_Memcpy(benchmark::State& state) {
  const Bytes& in = dataset(static_cast<int>(state.range(0)));
  if (in.empty()) {
    state.SkipWithError("snappy corpus absent");
    return;
  }
  Bytes out(in.size());
  for (auto _ : state) {
    std::memcpy(out.data(), in.data(), in.size());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(in.size()));
  state.SetLabel(datasetName(static_cast<int>(state.range(0))));
}

void BM_Decode(benchmark::State& state) {
  const Bytes& in = dataset(static_cast<int>(state.range(0)));
  if (in.empty()) {
    state.SkipWithError("snappy corpus absent");
    return;
  }
  const auto encoding = static_cast<LzfseEncoding>(state.range(1));
  const Bytes packed = okrobot::scan::lzfseEncode(in, encoding);
  Bytes out(in.size());
  for (auto _ : state) {
    benchmark::DoNotOptimize(okrobot::scan::lzfseDecode(packed, out));
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(in.size()));
  state.counters["ratio"] = static_cast<double>(in.size()) / static_cast<double>(packed.size());
  state.SetLabel(std::string(datasetName(static_cast<int>(state.range(0)))) +
                 (encoding == LzfseEncoding::lzvn ? " bvxn" : encoding == LzfseEncoding::lzfse ? " bvx2" : " bvx-"));
}

// Reference-encoded streams from the shared corpus (what Apple's encoder writes), if present, and
// last an Apple-encoded synthetic depth series named by the environment variable
// OKROBOT_BENCH_APPLE_DEPTH (skipped when unset). No Apple output is committed; to make one:
// `okrobot synth --seed 3 --out s3.r3d`, unzip rgbd/0..143.depth, decode each with
// `okrobot lzfse -d`, concatenate the float frames (28.3 MB) and encode them with Apple's
// `lzfse -encode` (23.4 MB).
const char* const kVectorNames[] = {"snappy/alice29.txt.lzfse", "snappy/html_x_4.lzfse",
                                    "snappy/fireworks.jpeg.lzfse", "synth/word08.lzfse", "$OKROBOT_BENCH_APPLE_DEPTH"};
constexpr int kVectorCount = static_cast<int>(std::size(kVectorNames));

fs::path vectorPath(int which) {
  if (which == kVectorCount - 1) {
    const char* env = std::getenv("OKROBOT_BENCH_APPLE_DEPTH");
    return env != nullptr ? fs::path(env) : fs::path();
  }
  return fs::path(OKROBOT_SHARED_DIR) / "testdata" / "lzfse" / kVectorNames[which];
}

/// The stream `state.range(0)` and its decoded bytes; false (and the benchmark skipped) when absent.
bool loadVector(benchmark::State& state, Bytes& packed, Bytes& ref) {
  const int which = static_cast<int>(state.range(0));
  const fs::path p = vectorPath(which);
  std::ifstream f(p, std::ios::binary);
  if (p.empty() || !f) {
    state.SkipWithError(which == kVectorCount - 1 ? "OKROBOT_BENCH_APPLE_DEPTH not set or unreadable"
                                                  : "test vectors absent");
    return false;
  }
  packed.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  ref = okrobot::scan::lzfseDecodeToVector(packed, 256 << 20);
  state.SetLabel(which == kVectorCount - 1 ? "apple_depth_series " + p.filename().string() : kVectorNames[which]);
  state.counters["ratio"] = static_cast<double>(ref.size()) / static_cast<double>(packed.size());
  return true;
}

void BM_DecodeVector(benchmark::State& state) {
  Bytes packed, ref;
  if (!loadVector(state, packed, ref)) return;
  Bytes out(ref.size());
  for (auto _ : state) {
    benchmark::DoNotOptimize(okrobot::scan::lzfseDecode(packed, out));
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(ref.size()));
}

void BM_MemcpyVector(benchmark::State& state) {
  Bytes packed, ref;
  if (!loadVector(state, packed, ref)) return;
  Bytes out(ref.size());
  for (auto _ : state) {
    std::memcpy(out.data(), ref.data(), ref.size());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(ref.size()));
}

void BM_Encode(benchmark::State& state) {
  const Bytes& in = dataset(static_cast<int>(state.range(0)));
  if (in.empty()) {
    state.SkipWithError("snappy corpus absent");
    return;
  }
  const auto encoding = static_cast<LzfseEncoding>(state.range(1));
  std::size_t packed = 0;
  for (auto _ : state) {
    const Bytes out = okrobot::scan::lzfseEncode(in, encoding);
    packed = out.size();
    benchmark::DoNotOptimize(out.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(in.size()));
  state.counters["ratio"] = static_cast<double>(in.size()) / static_cast<double>(packed);
  state.SetLabel(std::string(datasetName(static_cast<int>(state.range(0)))) +
                 (encoding == LzfseEncoding::lzvn ? " bvxn" : encoding == LzfseEncoding::lzfse ? " bvx2" : " bvx-"));
}

constexpr int kLzvn = static_cast<int>(LzfseEncoding::lzvn);
constexpr int kLzfse = static_cast<int>(LzfseEncoding::lzfse);

BENCHMARK(BM_Memcpy)->Arg(0)->Arg(1)->Arg(2)->UseRealTime();
BENCHMARK(BM_Decode)->Args({0, kLzvn})->Args({0, kLzfse})->Args({1, kLzvn})->Args({1, kLzfse})->Args({2, kLzvn})->Args({2, kLzfse})->UseRealTime();
// The vectors are timed by CPU time, not wall time, so that they compare with the reference's
// lzfse_decode_buffer timed by thread CPU time on a machine shared with builds (see the README).
BENCHMARK(BM_MemcpyVector)->DenseRange(0, kVectorCount - 1);
BENCHMARK(BM_DecodeVector)->DenseRange(0, kVectorCount - 1);
BENCHMARK(BM_Encode)->Args({0, kLzvn})->Args({0, kLzfse})->Args({1, kLzvn})->Args({1, kLzfse})->Args({2, kLzvn})->Args({2, kLzfse})->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
