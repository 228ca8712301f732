#pragma once
/// The semantic VoxelMap: 5 cm voxels in the map frame (z up, floor at z = 0), each with the mean
/// position and colour of the points that fell in it, and, for voxels inside detected instances,
/// the detector-score-weighted mean embedding (OK-Robot, REFERENCE.md section 1 step 3).
/// A plain value; queries read it by const reference.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace okrobot::mapping {

/// The view that saw a voxel best (highest detection score): for thumbnails.
struct BestView {
  std::int32_t frame = -1;            ///< scan frame index; -1 = never inside a detection
  float score = 0;                    ///< that detection's score
  std::array<float, 4> box{0, 0, 0, 0};  ///< x0, y0, x1, y1 in that frame's RGB pixels
};

/// One voxel. Position and colour average every point that fell in it (uniform weights: geometry
/// does not depend on what the detector thought); the embedding averages the points inside
/// detections, weighted by detection score.
struct Voxel {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  ///< mean point, map frame, metres
  std::array<std::uint8_t, 3> rgb{0, 0, 0};            ///< mean colour, sRGB 0..255
  std::uint32_t points = 0;       ///< points that fell in the voxel (observations)
  float weight = 0;               ///< sum of detection scores of its points; 0 = no embedding
  /// Row of this voxel's embedding in VoxelMap::embeddings_*; -1 when weight == 0.
  std::int32_t embedding_row = -1;
  BestView best;

  /// weight / points: the detection score its points carried, on average (0 when no detection
  /// covered it). How surely the voxel belongs to what was detected there, whatever the number of
  /// pixels that saw it.
  double detectionRate() const noexcept { return points > 0 ? static_cast<double>(weight) / points : 0.0; }
};

/// The map. Voxels are sorted by (iz, iy, ix) of their integer key, so the layout is the same
/// for any thread count and any run.
struct VoxelMap {
  double voxel_size = 0.05;       ///< metres
  int embedding_dim = 0;          ///< floats per embedding (0: geometry-only map)
  bool float16 = true;            ///< embeddings stored as IEEE half (else float32)
  std::vector<Voxel> voxels;
  /// Embedding rows (rows * embedding_dim values, L2-normalised), half floats as raw uint16 bits;
  /// used when float16.
  std::vector<std::uint16_t> embeddings_f16;
  /// The same, as float32; used when !float16.
  std::vector<float> embeddings_f32;
  /// A coarse copy of the embedding rows for the query's first pass: 8 bits per value and one
  /// scale per row (value ~= coarse_rows[row * dim + k] * coarse_scale[row], off by at most half
  /// the scale; a scale of -1 marks a row with non-finite values, read exactly). Half the bytes of
  /// float16 rows; the query re-reads exactly only the rows the coarse pass cannot rule out. Derived (never in map files): filled by addCoarseRows; empty =
  /// no first pass.
  std::vector<std::int8_t> coarse_rows;
  std::vector<float> coarse_scale;

  std::size_t embeddingRows() const noexcept {
    if (embedding_dim <= 0) return 0;
    return (float16 ? embeddings_f16.size() : embeddings_f32.size()) / static_cast<std::size_t>(embedding_dim);
  }
  /// Embedding row `row` as float32 (embedding_dim values).
  std::vector<float> embedding(std::size_t row) const;
  /// Bytes held by the voxels and embeddings.
  std::size_t memoryBytes() const noexcept;
  /// Axis-aligned bounds of the voxel positions (min, max); zeros when empty.
  std::pair<Eigen::Vector3f, Eigen::Vector3f> bounds() const;
};

/// Fills map.coarse_rows / coarse_scale from the embedding rows (map builds and map loads call it).
void addCoarseRows(VoxelMap& map);

/// IEEE 754 half <-> float (round to nearest even; exact for every half).
std::uint16_t floatToHalf(float value) noexcept;
float halfToFloat(std::uint16_t bits) noexcept;

}  // namespace okrobot::mapping
