#pragma once
/// Procedural synthetic homes: a grid of rooms joined by doors, furniture against the walls and in
/// the middle, receptacles and graspable objects on the support surfaces, with clutter and
/// same-label distractors (two mugs of different colours) on purpose. Deterministic per seed on
/// every platform (see rng.h).

#include <cstdint>

#include "engine/sim/scene.h"

namespace okrobot::sim {

/// Generator options.
struct SceneOptions {
  std::uint64_t seed = 1;  ///< same seed, same home
  int rooms = 3;           ///< 1..6; room kinds cycle living room, kitchen, bedroom, dining room, office, bedroom
  /// Graspable objects per support surface, on average (clutter level).
  double clutter = 1.0;
};

/// Build a home. Throws Error(invalid_argument) when rooms is outside 1..6. Pure function of the
/// options; thread-safe.
Scene generateScene(const SceneOptions& options);

}  // namespace okrobot::sim
