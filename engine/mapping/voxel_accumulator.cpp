#include "engine/mapping/voxel_accumulator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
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

void VoxelAccumulator::writeBack(CachedVoxel& c) {
  if (c.points > 0) sums_[c.voxel].add(c);
  c = CachedVoxel{};
}

void VoxelAccumulator::writeBackAll() {
  for (CachedVoxel& c : cache_) writeBack(c);
}

std::uint32_t VoxelAccumulator::voxel(std::uint64_t key) {
  bool inserted = false;
  const auto v = index_.findOrInsert(key, static_cast<std::uint32_t>(keys_.size()), inserted);
  if (inserted) {
    keys_.push_back(key);
    sums_.emplace_back();
    pending_.emplace_back();
    best_.push_back(BestView{});
  }
  return v;
}

std::uint32_t VoxelAccumulator::embeddingId(const std::int64_t* embedding_q) {
  if (dim_ <= 0 || !embedding_q) return FlatIndex::kNone;
  std::uint64_t h = 0x9e3779b97f4a7c15ull;
  for (int k = 0; k < dim_; ++k) h = mix(h ^ static_cast<std::uint64_t>(embedding_q[k]));
  if (h == FlatIndex::kEmpty) h = 0;
  const std::size_t bytes = static_cast<std::size_t>(dim_) * sizeof(std::int64_t);
  const std::uint32_t found = embedding_index_.find(h);
  if (found != FlatIndex::kNone)  // the same hash of other values: no id (sums stay right)
    return std::memcmp(embeddingValues(found), embedding_q, bytes) == 0 ? found : FlatIndex::kNone;
  if (embedding_index_.size() >= kMaxEmbeddingIds) return FlatIndex::kNone;
  bool inserted = false;
  const auto id = embedding_index_.findOrInsert(h, static_cast<std::uint32_t>(embedding_index_.size()), inserted);
  embeddings_.insert(embeddings_.end(), embedding_q, embedding_q + dim_);
  return id;
}

void VoxelAccumulator::addToRow(std::uint32_t v, std::int64_t weight_q, const std::int64_t* embedding_q) {
  Sums& a = sums_[v];
  if (a.emb_row < 0) {
    a.emb_row = static_cast<std::int32_t>(emb_sum_.size() / static_cast<std::size_t>(dim_));
    emb_sum_.resize(emb_sum_.size() + static_cast<std::size_t>(dim_), 0);
  }
  std::int64_t* row = emb_sum_.data() + static_cast<std::size_t>(a.emb_row) * dim_;
  for (int k = 0; k < dim_; ++k) row[k] += weight_q * embedding_q[k];
}

void VoxelAccumulator::addDetection(std::uint32_t v, std::uint32_t count, std::int64_t weight_q,
                                    const std::int64_t* embedding_q, std::uint32_t embedding_id,
                                    const BestView& best) {
  const std::int64_t w = weight_q * static_cast<std::int64_t>(count);
  sums_[v].weight_q += w;
  if (dim_ > 0 && embedding_q) {
    Pending& p = pending_[v];
    if (embedding_id == FlatIndex::kNone) {
      addToRow(v, w, embedding_q);
    } else if (p.id == embedding_id) {
      p.weight_q += w;
    } else {
      if (p.id != FlatIndex::kNone) addToRow(v, p.weight_q, embeddingValues(p.id));
      p = {embedding_id, w};
    }
  }
  if (better(best, best_[v])) best_[v] = best;
}

void VoxelAccumulator::merge(VoxelAccumulator& o) {
  writeBackAll();
  o.writeBackAll();
  // o's embedding ids as ids of this accumulator (the same values), so that pending weights on
  // the same embedding merge as weights.
  std::vector<std::uint32_t> id_here(o.embedding_index_.size(), FlatIndex::kNone);
  for (std::uint32_t id = 0; id < id_here.size(); ++id) id_here[id] = embeddingId(o.embeddingValues(id));
  for (std::size_t s = 0; s < o.keys_.size(); ++s) {
    const std::uint32_t v = voxel(o.keys_[s]);
    Sums& a = sums_[v];
    const Sums& b = o.sums_[s];
    a.add(b);
    a.weight_q += b.weight_q;
    if (b.emb_row >= 0 && dim_ > 0) addToRow(v, 1, o.emb_sum_.data() + static_cast<std::size_t>(b.emb_row) * dim_);
    if (const Pending& p = o.pending_[s]; p.id != FlatIndex::kNone) {
      Pending& here = pending_[v];
      if (id_here[p.id] != FlatIndex::kNone && (here.id == id_here[p.id] || here.id == FlatIndex::kNone)) {
        here.id = id_here[p.id];
        here.weight_q += p.weight_q;
      } else {
        addToRow(v, p.weight_q, o.embeddingValues(p.id));
      }
    }
    if (better(o.best_[s], best_[v])) best_[v] = o.best_[s];
  }
}

VoxelMap VoxelAccumulator::finish(double voxel_size, bool float16) {
  writeBackAll();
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
    if (hasEmbedding(v)) ++rows;
  if (float16) map.embeddings_f16.reserve(rows * static_cast<std::size_t>(std::max(dim_, 0)));
  else map.embeddings_f32.reserve(rows * static_cast<std::size_t>(std::max(dim_, 0)));
  std::vector<double> e(static_cast<std::size_t>(std::max(dim_, 0)));
  std::int32_t next_row = 0;
  for (std::uint32_t v : order) {
    const Sums& a = sums_[v];
    if (a.points == 0) continue;
    Voxel out;
    const double n = a.points;
    out.position = Eigen::Vector3f(static_cast<float>(a.x / n / kPositionScale), static_cast<float>(a.y / n / kPositionScale),
                                   static_cast<float>(a.z / n / kPositionScale));
    if (a.colored > 0) {
      const double c = a.colored;
      out.rgb = {static_cast<std::uint8_t>(std::lround(a.r / c)), static_cast<std::uint8_t>(std::lround(a.g / c)),
                 static_cast<std::uint8_t>(std::lround(a.b / c))};
    }
    out.points = a.points;
    out.weight = static_cast<float>(a.weight_q / kScoreScale);
    out.best = best_[v];
    if (hasEmbedding(v)) {
      const std::int64_t* row = a.emb_row >= 0 ? emb_sum_.data() + static_cast<std::size_t>(a.emb_row) * dim_ : nullptr;
      const Pending& p = pending_[v];
      const std::int64_t* pending = p.id != FlatIndex::kNone ? embeddingValues(p.id) : nullptr;
      double norm2 = 0;
      for (int k = 0; k < dim_; ++k) {
        const std::int64_t sum = (row ? row[k] : 0) + (pending ? p.weight_q * pending[k] : 0);
        e[k] = static_cast<double>(sum);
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
  addCoarseRows(map);
  return map;
}

}  // namespace okrobot::mapping
