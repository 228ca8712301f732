#include "engine/query/similarity.h"

#include <cstdint>
#include <cstring>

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

std::vector<float> rowSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text) {
  checkDim(map, text);
  const int dim = map.embedding_dim;
  const std::size_t rows = map.embeddingRows();
  std::vector<float> out(rows);
  const bool simd = simdSimilarityAvailable();
  std::vector<float> scratch(static_cast<std::size_t>(dim));
  for (std::size_t r = 0; r < rows; ++r) {
    if (map.float16) {
      const std::uint16_t* row = map.embeddings_f16.data() + r * dim;
#if defined(__x86_64__)
      out[r] = simd ? dotHalfAvx2(row, text.data(), dim) : dotHalfPortable(row, text.data(), dim, scratch);
#else
      out[r] = dotHalfPortable(row, text.data(), dim, scratch);
#endif
    } else {
      const float* row = map.embeddings_f32.data() + r * dim;
#if defined(__x86_64__)
      if (simd) {
        out[r] = dotFloatAvx2(row, text.data(), dim);
        continue;
      }
#endif
      float total = 0;
      for (int k = 0; k < dim; ++k) total += row[k] * text[k];
      out[r] = total;
    }
  }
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
