#include "engine/query/similarity.h"

#include <cstdint>
#include <cstring>
#include <limits>
#include <cmath>

#if defined(__x86_64__)
#include <cpuid.h>
#include <immintrin.h>
#endif

#include "engine/core/error.h"

namespace okrobot::query {

namespace {

void checkDim(const mapping::VoxelMap& map, const std::vector<float>& text) {
  if (map.embedding_dim <= 0 || static_cast<int>(text.size()) != map.embedding_dim)
    throw Error(Code::invalid_argument,
                "text embedding has " + std::to_string(text.size()) + " values, the map's have " +
                    std::to_string(map.embedding_dim),
                "text");
}

#if defined(__x86_64__)
__attribute__((target("avx2,fma,f16c"))) float dotHalfAvx2(const std::uint16_t* row, const float* q, int dim) {
  __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
  int k = 0;
  for (; k + 16 <= dim; k += 16) {
    const __m256 a = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + k)));
    const __m256 b = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + k + 8)));
    acc0 = _mm256_fmadd_ps(a, _mm256_loadu_ps(q + k), acc0);
    acc1 = _mm256_fmadd_ps(b, _mm256_loadu_ps(q + k + 8), acc1);
  }
  for (; k + 8 <= dim; k += 8) {
    const __m256 a = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + k)));
    acc0 = _mm256_fmadd_ps(a, _mm256_loadu_ps(q + k), acc0);
  }
  const __m256 acc = _mm256_add_ps(acc0, acc1);
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
  s = _mm_hadd_ps(s, s);
  s = _mm_hadd_ps(s, s);
  float total = _mm_cvtss_f32(s);
  for (; k < dim; ++k) total += mapping::halfToFloat(row[k]) * q[k];
  return total;
}

__attribute__((target("avx2,fma"))) float dotFloatAvx2(const float* row, const float* q, int dim) {
  __m256 acc = _mm256_setzero_ps();
  int k = 0;
  for (; k + 8 <= dim; k += 8) acc = _mm256_fmadd_ps(_mm256_loadu_ps(row + k), _mm256_loadu_ps(q + k), acc);
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
  s = _mm_hadd_ps(s, s);
  s = _mm_hadd_ps(s, s);
  float total = _mm_cvtss_f32(s);
  for (; k < dim; ++k) total += row[k] * q[k];
  return total;
}

// Eight int8 values as floats.
__attribute__((target("avx2,fma"))) inline __m256 widen(const std::int8_t* p) {
  return _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
}

// dot(coarse row, q) before the row's scale: int8 widened to float, four accumulators.
__attribute__((target("avx2,fma"))) float dotCoarseAvx2(const std::int8_t* row, const float* q, int dim) {
  __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps(), acc2 = _mm256_setzero_ps(),
         acc3 = _mm256_setzero_ps();
  int k = 0;
  for (; k + 32 <= dim; k += 32) {
    acc0 = _mm256_fmadd_ps(widen(row + k), _mm256_loadu_ps(q + k), acc0);
    acc1 = _mm256_fmadd_ps(widen(row + k + 8), _mm256_loadu_ps(q + k + 8), acc1);
    acc2 = _mm256_fmadd_ps(widen(row + k + 16), _mm256_loadu_ps(q + k + 16), acc2);
    acc3 = _mm256_fmadd_ps(widen(row + k + 24), _mm256_loadu_ps(q + k + 24), acc3);
  }
  for (; k + 8 <= dim; k += 8) acc0 = _mm256_fmadd_ps(widen(row + k), _mm256_loadu_ps(q + k), acc0);
  const __m256 acc = _mm256_add_ps(_mm256_add_ps(acc0, acc1), _mm256_add_ps(acc2, acc3));
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
  s = _mm_hadd_ps(s, s);
  s = _mm_hadd_ps(s, s);
  float total = _mm_cvtss_f32(s);
  for (; k < dim; ++k) total += static_cast<float>(row[k]) * q[k];
  return total;
}
#endif

// Portable fallback: widen a row into a small buffer, then a plain loop the compiler vectorises.
float dotHalfPortable(const std::uint16_t* row, const float* q, int dim, std::vector<float>& scratch) {
  for (int k = 0; k < dim; ++k) scratch[k] = mapping::halfToFloat(row[k]);
  float total = 0;
  for (int k = 0; k < dim; ++k) total += scratch[k] * q[k];
  return total;
}

}  // namespace

bool simdSimilarityAvailable() {
#if defined(__x86_64__)
  // F16C is CPUID leaf 1, ECX bit 29 (clang's __builtin_cpu_supports does not know "f16c").
  static const bool ok = [] {
    unsigned a = 0, b = 0, c = 0, d = 0;
    const bool f16c = __get_cpuid(1, &a, &b, &c, &d) && (c & (1u << 29)) != 0;
    return f16c && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return ok;
#else
  return false;
#endif
}

namespace {

// dot(embedding row r, text) in full precision (the map's float16 or float32).
float exactRow(const mapping::VoxelMap& map, std::size_t r, const std::vector<float>& text, bool simd,
               std::vector<float>& scratch) {
  const int dim = map.embedding_dim;
  if (map.float16) {
    const std::uint16_t* row = map.embeddings_f16.data() + r * dim;
#if defined(__x86_64__)
    if (simd) return dotHalfAvx2(row, text.data(), dim);
#endif
    return dotHalfPortable(row, text.data(), dim, scratch);
  }
  const float* row = map.embeddings_f32.data() + r * dim;
#if defined(__x86_64__)
  if (simd) return dotFloatAvx2(row, text.data(), dim);
#endif
  (void)simd;
  float total = 0;
  for (int k = 0; k < dim; ++k) total += row[k] * text[k];
  return total;
}

}  // namespace

std::vector<float> rowSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text) {
  checkDim(map, text);
  const std::size_t rows = map.embeddingRows();
  std::vector<float> out(rows);
  const bool simd = simdSimilarityAvailable();
  std::vector<float> scratch(static_cast<std::size_t>(map.embedding_dim));
  for (std::size_t r = 0; r < rows; ++r) out[r] = exactRow(map, r, text, simd, scratch);
  return out;
}

std::vector<float> rowSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text, float floor,
                                   std::size_t* exact_rows) {
  checkDim(map, text);
  const std::size_t rows = map.embeddingRows();
  const std::size_t dim = static_cast<std::size_t>(map.embedding_dim);
  const bool simd = simdSimilarityAvailable();
  if (!simd || map.coarse_rows.size() != rows * dim || map.coarse_scale.size() != rows) {
    if (exact_rows) *exact_rows = rows;
    return rowSimilarities(map, text);
  }
  // A coarse value is off by at most half its row's scale, so a coarse dot product is off by at
  // most scale / 2 * |text|_1; float rounding of the two sums adds well under 0.2 % of the
  // largest the products can add up to (127 * scale * |text|_1).
  double l1 = 0;
  for (float x : text) l1 += std::abs(x);
  const float bound_per_scale = static_cast<float>((0.5 + 127 * 2e-3) * l1);
  constexpr float kRounding = 1e-6f;
  std::vector<float> out(rows);
  float best_lower = -std::numeric_limits<float>::infinity();
#if defined(__x86_64__)
  for (std::size_t r = 0; r < rows; ++r) {
    const float scale = map.coarse_scale[r];
    if (scale < 0) continue;  // non-finite values: read exactly below
    out[r] = scale * dotCoarseAvx2(map.coarse_rows.data() + r * dim, text.data(), static_cast<int>(dim));
    best_lower = std::max(best_lower, out[r] - (scale * bound_per_scale + kRounding));
  }
#endif
  // Exact where the row may reach the floor, or may be the best row (the answer reports the best
  // similarity); elsewhere the lower bound, which is under both.
  const float cut = std::min(floor, best_lower);
  std::vector<float> scratch(dim);
  std::size_t exact = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    const float scale = map.coarse_scale[r];
    const float bound = scale * bound_per_scale + kRounding;
    if (scale < 0 || !(out[r] + bound < cut)) {
      out[r] = exactRow(map, r, text, simd, scratch);
      ++exact;
    } else {
      out[r] -= bound;
    }
  }
  if (exact_rows) *exact_rows = exact;
  return out;
}

std::vector<float> rowSimilaritiesNaive(const mapping::VoxelMap& map, const std::vector<float>& text) {
  checkDim(map, text);
  const std::size_t dim = static_cast<std::size_t>(map.embedding_dim);
  std::vector<float> out(map.embeddingRows());
  for (std::size_t r = 0; r < out.size(); ++r) {
    float total = 0;
    for (std::size_t k = 0; k < dim; ++k)
      total += (map.float16 ? mapping::halfToFloat(map.embeddings_f16[r * dim + k]) : map.embeddings_f32[r * dim + k]) * text[k];
    out[r] = total;
  }
  return out;
}

}  // namespace okrobot::query
