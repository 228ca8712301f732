#pragma once
/// Seeded pseudo-random numbers for the synthetic homes. std::mt19937_64 is specified bit-exactly
/// by the standard, but std's distributions are not (they differ between libstdc++ and libc++), so
/// the distributions here are written out: every seed gives the same home on every platform.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>

namespace okrobot::sim {

/// A small seeded generator with portable distributions. Not thread-safe: give each thread (or
/// each frame) its own Rng, e.g. Rng(mix(seed, frame_index)).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  /// Raw 64 random bits.
  std::uint64_t bits() { return engine_(); }

  /// Uniform in [0, 1), 53 bits of precision.
  double uniform() { return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0); }

  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  /// Uniform integer in [0, n); n must be > 0. (Multiply-shift; bias is below 2^-32 for small n.)
  std::size_t index(std::size_t n) {
    return static_cast<std::size_t>((static_cast<unsigned __int128>(engine_()) * n) >> 64);
  }

  /// Uniform integer in [lo, hi] (inclusive).
  int range(int lo, int hi) { return lo + static_cast<int>(index(static_cast<std::size_t>(hi - lo + 1))); }

  /// True with probability p.
  bool chance(double p) { return uniform() < p; }

  /// Standard normal (Box-Muller, one value per call; the pair's second half is kept).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 1e-300) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

  /// Normal with mean `mean` and standard deviation `sigma`.
  double normal(double mean, double sigma) { return mean + sigma * normal(); }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// Mix a seed with a stream number (SplitMix64 finaliser) to get independent sub-seeds, so that
/// e.g. frame 7's noise does not depend on how many numbers frame 6 drew.
inline std::uint64_t mixSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace okrobot::sim
