#pragma once
/// Fusion state of a map build: integer (fixed-point) sums per voxel, so that adding observations
/// in any order, on any number of threads, gives bit-identical results. One accumulator per
/// worker; merged at the end. Internal to the mapping stage.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/mapping/voxel_map.h"

namespace okrobot::mapping {

/// Open-addressing hash map uint64 key -> uint32 value (linear probing, power-of-two capacity).
/// Key ~0 is reserved (never a valid packed voxel key).
class FlatIndex {
 public:
  static constexpr std::uint64_t kEmpty = ~0ull;
  static constexpr std::uint32_t kNone = ~0u;

  explicit FlatIndex(std::size_t initial_capacity = 1024);
  /// The value for `key`, inserting `next_value` when absent (then `inserted` is true).
  std::uint32_t findOrInsert(std::uint64_t key, std::uint32_t next_value, bool& inserted);
  /// The value for `key`, or kNone.
  std::uint32_t find(std::uint64_t key) const;
  std::size_t size() const noexcept { return size_; }
  /// Remove every entry (cost proportional to the entries, not the capacity).
  void clear();

 private:
  void grow();
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> values_;
  std::vector<std::uint32_t> used_;  // slots in use, for clear()
  std::size_t size_ = 0;
  std::uint64_t mask_ = 0;
};

/// Fixed-point scales of the sums.
inline constexpr double kPositionScale = 1 << 20;  ///< metres -> ~1 micrometre units
inline constexpr double kScoreScale = 4096;        ///< detection score -> integer weight
inline constexpr double kEmbeddingScale = 65536;   ///< embedding component -> integer

/// Packs a voxel's integer coordinates (each within +-2^20) so that sorting the keys orders
/// voxels by (iz, iy, ix). Returns FlatIndex::kEmpty for coordinates out of range.
std::uint64_t packVoxelKey(std::int64_t ix, std::int64_t iy, std::int64_t iz) noexcept;

/// Sums for many voxels (structure of arrays).
class VoxelAccumulator {
 public:
  explicit VoxelAccumulator(int embedding_dim) : dim_(embedding_dim) {}

  /// Index of the voxel `key`, created empty on first use.
  std::uint32_t voxel(std::uint64_t key);
  /// One point at `p_map` (metres) with colour `rgb` (may be null) in the voxel `key` (created on
  /// first use); returns the voxel's index. Points are summed in a cache of the voxels around the
  /// last ones touched and written to the voxels when evicted, by merge and by finish.
  std::uint32_t addPoint(std::uint64_t key, const Eigen::Vector3f& p_map, const std::uint8_t* rgb) {
    // Depth noise moves neighbouring pixels between adjacent voxels (the voxel changes every two
    // points or so) and the voxels outgrow the caches: a direct-mapped cache over the low four
    // bits of (ix, iy, iz) keeps the sums of a frame's neighbourhood close at hand.
    CachedVoxel& c = cache_[(key & 15) | ((key >> 17) & 0xF0) | ((key >> 34) & 0xF00)];
    if (c.key != key) {
      writeBack(c);
      c.key = key;
      c.voxel = voxel(key);
    }
    c.x += static_cast<std::int64_t>(static_cast<double>(p_map.x()) * kPositionScale);
    c.y += static_cast<std::int64_t>(static_cast<double>(p_map.y()) * kPositionScale);
    c.z += static_cast<std::int64_t>(static_cast<double>(p_map.z()) * kPositionScale);
    if (rgb) {
      c.r += rgb[0];
      c.g += rgb[1];
      c.b += rgb[2];
      ++c.colored;
    }
    ++c.points;
    return c.voxel;
  }
  /// An id for the embedding `embedding_q` (dim values, scaled by kEmbeddingScale): the same id
  /// for the same values, so that detections sharing an embedding (a label backend's prompt, seen
  /// frame after frame) add to a voxel as one weight instead of dim products each. FlatIndex::kNone
  /// once kMaxEmbeddingIds distinct embeddings are held (a backend whose every detection has its
  /// own embedding): such detections add their products at once.
  std::uint32_t embeddingId(const std::int64_t* embedding_q);
  static constexpr std::uint32_t kMaxEmbeddingIds = 1024;
  /// `count` points of one detection (integer weight `weight_q` each, embedding `embedding_q`
  /// already scaled by kEmbeddingScale, `embedding_id` = embeddingId(embedding_q) or
  /// FlatIndex::kNone) fell in voxel `v`; `best` is that detection's view. The sums are the same
  /// integers whichever id is given.
  void addDetection(std::uint32_t v, std::uint32_t count, std::int64_t weight_q, const std::int64_t* embedding_q,
                    std::uint32_t embedding_id, const BestView& best);
  /// Add everything of `other` (any order of merges gives the same sums). Writes back the point
  /// caches of both.
  void merge(VoxelAccumulator& other);
  std::size_t size() const noexcept { return keys_.size(); }

  /// The finished map: voxels sorted by key, positions and colours averaged, embeddings
  /// normalised and stored as float16 or float32. Writes back the point cache first.
  VoxelMap finish(double voxel_size, bool float16);

 private:
  static bool better(const BestView& a, const BestView& b) {
    return a.score > b.score || (a.score == b.score && a.frame >= 0 && (b.frame < 0 || a.frame < b.frame));
  }
  // What points add to a voxel.
  struct PointSums {
    std::int64_t x = 0, y = 0, z = 0;  // position, kPositionScale units
    std::uint32_t r = 0, g = 0, b = 0;  // colour sums (< 2^32 / 255 points per voxel)
    std::uint32_t points = 0, colored = 0;
    void add(const PointSums& o) {
      x += o.x;
      y += o.y;
      z += o.z;
      r += o.r;
      g += o.g;
      b += o.b;
      points += o.points;
      colored += o.colored;
    }
  };
  // One record per voxel: the sums a point touches share one 64-byte line (a structure of arrays
  // cost a cache miss per array each time a row of pixels entered a new voxel).
  struct alignas(64) Sums : PointSums {
    std::int32_t emb_row = -1;
    std::int64_t weight_q = 0;
  };
  // A voxel's weight on one embedding id not yet added to its row (most voxels only ever see one
  // label: their 2 KB row is then written once, at the end, not once per frame).
  struct Pending {
    std::uint32_t id = FlatIndex::kNone;
    std::int64_t weight_q = 0;
  };
  void addToRow(std::uint32_t v, std::int64_t weight_q, const std::int64_t* embedding_q);
  bool hasEmbedding(std::uint32_t v) const {
    return dim_ > 0 && sums_[v].weight_q > 0 && (sums_[v].emb_row >= 0 || pending_[v].id != FlatIndex::kNone);
  }
  const std::int64_t* embeddingValues(std::uint32_t id) const {
    return embeddings_.data() + static_cast<std::size_t>(id) * dim_;
  }
  int dim_;
  FlatIndex index_{4096};
  std::vector<std::uint64_t> keys_;
  std::vector<Sums> sums_;
  std::vector<std::int64_t> emb_sum_;  // rows * dim_
  std::vector<Pending> pending_;       // per voxel
  std::vector<BestView> best_;
  // Point sums of one voxel not yet added to its Sums.
  struct alignas(64) CachedVoxel : PointSums {
    std::uint64_t key = FlatIndex::kEmpty;
    std::uint32_t voxel = 0;
  };
  static_assert(sizeof(Sums) == 64 && sizeof(CachedVoxel) == 64, "one cache line each");
  void writeBack(CachedVoxel& c);
  void writeBackAll();
  std::vector<CachedVoxel> cache_ = std::vector<CachedVoxel>(4096);  // 16 x 16 x 16 voxels
  FlatIndex embedding_index_{64};      // hash of an embedding's values -> id
  std::vector<std::int64_t> embeddings_;  // ids * dim_
};

}  // namespace okrobot::mapping
