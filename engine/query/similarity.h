#pragma once
/// Text-to-voxel similarity over a VoxelMap's embeddings: one dot product per embedding row.
/// Float16 rows are widened with the CPU's F16C instructions and multiplied with AVX2/FMA when the
/// CPU has them (checked at run time), else a portable loop.

#include <cstddef>
#include <vector>

#include "engine/mapping/voxel_map.h"

namespace okrobot::query {

/// similarity[row] = dot(embedding row, text) for every embedding row of `map`
/// (text.size() must equal map.embedding_dim). Thread-safe.
std::vector<float> rowSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text);

/// The same where it matters, reading about half the bytes: a first pass over the map's coarse
/// rows (addCoarseRows) bounds every row's similarity; rows that may reach `floor`, or may be the
/// best row, are then computed exactly (bit-identical to the function above), the others get
/// their lower bound, which is under `floor` and under the best row's value. Without coarse rows
/// (or without AVX2) every row is exact. `exact_rows`, when given, receives how many were.
std::vector<float> rowSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text, float floor,
                                   std::size_t* exact_rows = nullptr);

/// The same with the plainest scalar loop (halfToFloat per element): the benchmark's baseline
/// and the tests' reference.
std::vector<float> rowSimilaritiesNaive(const mapping::VoxelMap& map, const std::vector<float>& text);

/// True when rowSimilarities uses the F16C/AVX2 path on this CPU.
bool simdSimilarityAvailable();

}  // namespace okrobot::query
