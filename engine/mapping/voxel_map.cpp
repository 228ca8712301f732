#include "engine/mapping/voxel_map.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace okrobot::mapping {

std::uint16_t floatToHalf(float value) noexcept {
  const std::uint32_t f = std::bit_cast<std::uint32_t>(value);
  const std::uint32_t sign = (f >> 16) & 0x8000u;
  const std::uint32_t abs = f & 0x7fffffffu;
  if (abs >= 0x7f800000u) {  // inf or NaN (keep NaN a NaN)
    return static_cast<std::uint16_t>(sign | 0x7c00u | (abs > 0x7f800000u ? 0x200u : 0u));
  }
  if (abs >= 0x477ff000u) return static_cast<std::uint16_t>(sign | 0x7c00u);  // rounds to inf
  if (abs < 0x38800000u) {  // result is subnormal (or zero): shift the mantissa with rounding
    if (abs < 0x33000000u) return static_cast<std::uint16_t>(sign);  // below half the smallest subnormal
    const std::uint32_t exp = abs >> 23;
    const std::uint32_t mant = (abs & 0x7fffffu) | 0x800000u;
    const std::uint32_t shift = 126 - exp;  // 14..24 (exp 113..102)
    std::uint32_t half = mant >> shift;
    const std::uint32_t rem = mant & ((1u << shift) - 1);
    const std::uint32_t halfway = 1u << (shift - 1);
    if (rem > halfway || (rem == halfway && (half & 1u))) ++half;
    return static_cast<std::uint16_t>(sign | half);
  }
  // Normal: rebias the exponent, round the 13 dropped mantissa bits to nearest even.
  std::uint32_t half = ((abs >> 13) - ((127 - 15) << 10));
  const std::uint32_t rem = abs & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (half & 1u))) ++half;  // may carry into the exponent: fine
  return static_cast<std::uint16_t>(sign | half);
}

float halfToFloat(std::uint16_t bits) noexcept {
  const std::uint32_t sign = static_cast<std::uint32_t>(bits & 0x8000u) << 16;
  const std::uint32_t exp = (bits >> 10) & 0x1fu;
  std::uint32_t mant = bits & 0x3ffu;
  std::uint32_t f;
  if (exp == 0) {
    if (mant == 0) {
      f = sign;
    } else {  // subnormal half: normalise
      int e = -1;
      do {
        ++e;
        mant <<= 1;
      } while ((mant & 0x400u) == 0);
      f = sign | static_cast<std::uint32_t>(127 - 15 - e) << 23 | (mant & 0x3ffu) << 13;
    }
  } else if (exp == 31) {
    f = sign | 0x7f800000u | mant << 13;
  } else {
    f = sign | (exp + 127 - 15) << 23 | mant << 13;
  }
  return std::bit_cast<float>(f);
}

std::vector<float> VoxelMap::embedding(std::size_t row) const {
  std::vector<float> out(static_cast<std::size_t>(embedding_dim));
  const std::size_t base = row * out.size();
  if (float16) {
    for (std::size_t k = 0; k < out.size(); ++k) out[k] = halfToFloat(embeddings_f16[base + k]);
  } else {
    std::memcpy(out.data(), embeddings_f32.data() + base, out.size() * sizeof(float));
  }
  return out;
}

std::size_t VoxelMap::memoryBytes() const noexcept {
  return voxels.capacity() * sizeof(Voxel) + embeddings_f16.capacity() * sizeof(std::uint16_t) +
         embeddings_f32.capacity() * sizeof(float) + coarse_rows.capacity() + coarse_scale.capacity() * sizeof(float);
}

void addCoarseRows(VoxelMap& map) {
  const std::size_t rows = map.embeddingRows();
  const std::size_t dim = static_cast<std::size_t>(std::max(map.embedding_dim, 0));
  map.coarse_rows.assign(rows * dim, 0);
  map.coarse_scale.assign(rows, 0.0f);
  std::vector<float> row(dim);
  for (std::size_t r = 0; r < rows; ++r) {
    float peak = 0;
    bool finite = true;
    for (std::size_t k = 0; k < dim; ++k) {
      row[k] = map.float16 ? halfToFloat(map.embeddings_f16[r * dim + k]) : map.embeddings_f32[r * dim + k];
      finite = finite && std::isfinite(row[k]);
      peak = std::max(peak, std::abs(row[k]));
    }
    if (!finite) {
      map.coarse_scale[r] = -1;  // no coarse copy: always read exactly
      continue;
    }
    if (peak == 0) continue;
    const float scale = peak / 127.0f;
    map.coarse_scale[r] = scale;
    for (std::size_t k = 0; k < dim; ++k)
      map.coarse_rows[r * dim + k] =
          static_cast<std::int8_t>(std::clamp(std::lround(row[k] / scale), -127L, 127L));
  }
}

std::pair<Eigen::Vector3f, Eigen::Vector3f> VoxelMap::bounds() const {
  if (voxels.empty()) return {Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero()};
  Eigen::Vector3f lo = voxels.front().position, hi = lo;
  for (const Voxel& v : voxels) {
    lo = lo.cwiseMin(v.position);
    hi = hi.cwiseMax(v.position);
  }
  return {lo, hi};
}

}  // namespace okrobot::mapping
