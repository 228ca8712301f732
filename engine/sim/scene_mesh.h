#pragma once
/// Triangle mesh of a Scene for the software renderer, with lighting baked into vertex colours
/// (one ceiling light per room, a soft fill light, darkening near floor contacts) so that images
/// are shaded, not flat. Build it once per scene state and render it from many cameras and
/// threads; rebuild it after moving objects (it takes about a millisecond).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/sim/scene.h"

namespace okrobot::sim {

/// A static, world-frame triangle soup. Plain value; read-only use is thread-safe.
struct SceneMesh {
  /// One triangle: counter-clockwise seen from the side its surface faces.
  struct Triangle {
    std::uint32_t v[3];                 ///< indices into the vertex arrays
    std::uint16_t instance_id = 0;      ///< Object::id it belongs to
    Material material = Material::matte;
    Texture texture = Texture::none;
  };
  std::vector<Eigen::Vector3f> positions;  ///< world frame, metres
  std::vector<Eigen::Vector3f> colors;     ///< lit colour, 0..255 per channel
  std::vector<Eigen::Vector2f> uvs;        ///< texture coordinates, metres in the face's plane
  std::vector<Triangle> triangles;
};

/// Mesh building options.
struct MeshOptions {
  double max_edge = 0.5;   ///< large faces are split so no edge is longer (for smooth lighting)
  int round_segments = 20; ///< segments around cylinders and tubes
  bool lighting = true;    ///< false: plain albedo (flat colours, for tests)
};

/// Build the mesh of every object of `scene`. Thread-safe (pure).
SceneMesh buildSceneMesh(const Scene& scene, const MeshOptions& options = {});

}  // namespace okrobot::sim
