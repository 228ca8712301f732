#include "engine/mapping/voxel_accumulator.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace okrobot::mapping {

namespace {
std::uint64_t mix(std::uint64_t k) noexcept {  // splitmix64 finaliser: spreads packed keys
  k ^= k >> 30;
  k *= 0xbf58476d1ce4e5b9ull;
  k ^= k >> 27;
  k *= 0x94d049bb133111ebull;
  return k ^ (k >> 31);
}
constexpr std::int64_t kKeyBias = 1 << 20;
}  // namespace

FlatIndex::FlatIndex(std::size_t initial_capacity) {
  std::size_t cap = 16;
  while (cap < initial_capacity) cap <<= 1;
  keys_.assign(cap, kEmpty);
  values_.assign(cap, kNone);
  mask_ = cap - 1;
}

std::uint32_t FlatIndex::findOrInsert(std::uint64_t key, std::uint32_t next_value, bool& inserted) {
  if ((size_ + 1) * 2 > keys_.size()) grow();
  std::uint64_t slot = mix(key) & mask_;
  while (true) {
    if (keys_[slot] == key) {
      inserted = false;
      return values_[slot];
    }
    if (keys_[slot] == kEmpty) {
      keys_[slot] = key;
      values_[slot] = next_value;
      used_.push_back(static_cast<std::uint32_t>(slot));
      ++size_;
      inserted = true;
      return next_value;
    }
    slot = (slot + 1) & mask_;
  }
}

std::uint32_t FlatIndex::find(std::uint64_t key) const {
  std::uint64_t slot = mix(key) & mask_;
  while (true) {
    if (keys_[slot] == key) return values_[slot];
    if (keys_[slot] == kEmpty) return kNone;
    slot = (slot + 1) & mask_;
  }
}

void FlatIndex::clear() {
  for (std::uint32_t s : used_) {
    keys_[s] = kEmpty;
    values_[s] = kNone;
  }
  used_.clear();
  size_ = 0;
}

void FlatIndex::grow() {
  std::vector<std::uint64_t> old_keys(keys_.size() * 2, kEmpty);
  std::vector<std::uint32_t> old_values(values_.size() * 2, kNone);
  old_keys.swap(keys_);
  old_values.swap(values_);
  mask_ = keys_.size() - 1;
  std::vector<std::uint32_t> old_used;
  old_used.swap(used_);
  for (std::uint32_t s : old_used) {
    std::uint64_t slot = mix(old_keys[s]) & mask_;
    while (keys_[slot] != kEmpty) slot = (slot + 1) & mask_;
    keys_[slot] = old_keys[s];
    values_[slot] = old_values[s];
    used_.push_back(static_cast<std::uint32_t>(slot));
  }
}

std::uint64_t packVoxelKey(std::int64_t ix, std::int64_t iy, std::int64_t iz) noexcept {
  ix += kKeyBias;
  iy += kKeyBias;
  iz += kKeyBias;
  constexpr std::int64_t kMax = (1 << 21) - 1;
  if (ix < 0 || iy < 0 || iz < 0 || ix > kMax || iy > kMax || iz > kMax) return FlatIndex::kEmpty;
  return static_cast<std::uint64_t>(iz) << 42 | static_cast<std::uint64_t>(iy) << 21 | static_cast<std::uint64_t>(ix);
}

std::uint32_t VoxelAccumulator::voxel(std::uint64_t key) {
  bool inserted = false;
  const auto v = index_.findOrInsert(key, static_cast<std::uint32_t>(keys_.size()), inserted);
  if (inserted) {
    keys_.push_back(key);
    sum_x_.push_back(0);
    sum_y_.push_back(0);
    sum_z_.push_back(0);
    sum_r_.push_back(0);
    sum_g_.push_back(0);
    sum_b_.push_back(0);
    points_.push_back(0);
    colored_.push_back(0);
    weight_q_.push_back(0);
    emb_row_.push_back(-1);
    best_.push_back(BestView{});
  }
  return v;
}

void VoxelAccumulator::addDetection(std::uint32_t v, std::uint32_t count, std::int64_t weight_q,
                                    const std::int64_t* embedding_q, const BestView& best) {
  const std::int64_t w = weight_q * static_cast<std::int64_t>(count);
  weight_q_[v] += w;
  if (dim_ > 0 && embedding_q) {
    if (emb_row_[v] < 0) {
      emb_row_[v] = static_cast<std::int32_t>(emb_sum_.size() / static_cast<std::size_t>(dim_));
      emb_sum_.resize(emb_sum_.size() + static_cast<std::size_t>(dim_), 0);
    }
    std::int64_t* row = emb_sum_.data() + static_cast<std::size_t>(emb_row_[v]) * dim_;
    for (int k = 0; k < dim_; ++k) row[k] += w * embedding_q[k];
  }
  if (better(best, best_[v])) best_[v] = best;
}

void VoxelAccumulator::merge(const VoxelAccumulator& o) {
  for (std::size_t s = 0; s < o.keys_.size(); ++s) {
    const std::uint32_t v = voxel(o.keys_[s]);
    sum_x_[v] += o.sum_x_[s];
    sum_y_[v] += o.sum_y_[s];
    sum_z_[v] += o.sum_z_[s];
    sum_r_[v] += o.sum_r_[s];
    sum_g_[v] += o.sum_g_[s];
    sum_b_[v] += o.sum_b_[s];
    points_[v] += o.points_[s];
    colored_[v] += o.colored_[s];
    weight_q_[v] += o.weight_q_[s];
    if (o.emb_row_[s] >= 0 && dim_ > 0) {
      if (emb_row_[v] < 0) {
        emb_row_[v] = static_cast<std::int32_t>(emb_sum_.size() / static_cast<std::size_t>(dim_));
        emb_sum_.resize(emb_sum_.size() + static_cast<std::size_t>(dim_), 0);
      }
      std::int64_t* dst = emb_sum_.data() + static_cast<std::size_t>(emb_row_[v]) * dim_;
      const std::int64_t* src = o.emb_sum_.data() + static_cast<std::size_t>(o.emb_row_[s]) * dim_;
      for (int k = 0; k < dim_; ++k) dst[k] += src[k];
    }
    if (better(o.best_[s], best_[v])) best_[v] = o.best_[s];
  }
}

VoxelMap VoxelAccumulator::finish(double voxel_size, bool float16) const {
  VoxelMap map;
  map.voxel_size = voxel_size;
  map.embedding_dim = dim_;
  map.float16 = float16;
  std::vector<std::uint32_t> order(keys_.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return keys_[a] < keys_[b]; });
  map.voxels.reserve(order.size());
  std::size_t rows = 0;
  for (std::uint32_t v : order)
    if (emb_row_[v] >= 0 && weight_q_[v] > 0) ++rows;
  if (float16) map.embeddings_f16.reserve(rows * static_cast<std::size_t>(std::max(dim_, 0)));
  else map.embeddings_f32.reserve(rows * static_cast<std::size_t>(std::max(dim_, 0)));
  std::vector<double> e(static_cast<std::size_t>(std::max(dim_, 0)));
  std::int32_t next_row = 0;
  for (std::uint32_t v : order) {
    if (points_[v] == 0) continue;
    Voxel out;
    const double n = points_[v];
    out.position = Eigen::Vector3f(static_cast<float>(sum_x_[v] / n / kPositionScale),
                                   static_cast<float>(sum_y_[v] / n / kPositionScale),
                                   static_cast<float>(sum_z_[v] / n / kPositionScale));
    if (colored_[v] > 0) {
      const double c = colored_[v];
      out.rgb = {static_cast<std::uint8_t>(std::lround(sum_r_[v] / c)), static_cast<std::uint8_t>(std::lround(sum_g_[v] / c)),
                 static_cast<std::uint8_t>(std::lround(sum_b_[v] / c))};
    }
    out.points = points_[v];
    out.weight = static_cast<float>(weight_q_[v] / kScoreScale);
    out.best = best_[v];
    if (dim_ > 0 && emb_row_[v] >= 0 && weight_q_[v] > 0) {
      const std::int64_t* row = emb_sum_.data() + static_cast<std::size_t>(emb_row_[v]) * dim_;
      double norm2 = 0;
      for (int k = 0; k < dim_; ++k) {
        e[k] = static_cast<double>(row[k]);
        norm2 += e[k] * e[k];
      }
      const double inv = norm2 > 0 ? 1.0 / std::sqrt(norm2) : 0.0;
      for (int k = 0; k < dim_; ++k) {
        const float x = static_cast<float>(e[k] * inv);
        if (float16) map.embeddings_f16.push_back(floatToHalf(x));
        else map.embeddings_f32.push_back(x);
      }
      out.embedding_row = next_row++;
    }
    map.voxels.push_back(out);
  }
  return map;
}

}  // namespace okrobot::mapping
