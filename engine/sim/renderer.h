#pragma once
/// Software z-buffer rasterizer for synthetic RGB-D: colour, metric depth and instance ids for any
/// pinhole camera. No GPU, no global state: every call is independent and may run on any thread,
/// many at once, over the same const SceneMesh.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/rgbd_image.h"
#include "engine/sim/scene.h"
#include "engine/sim/scene_mesh.h"

namespace okrobot::sim {

/// A pinhole camera. Pixel (u, v) has its centre at image coordinates (u, v) (OpenCV convention),
/// row 0 at the top.
struct Camera {
  int width = 0;   ///< pixels per row
  int height = 0;  ///< rows
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;  ///< intrinsics, pixels
  /// Camera-to-world transform in OpenCV camera axes (x right, y down, z forward), scene world frame
  /// (z up, floor at 0). A Record3D / OpenGL pose converts by right-multiplying diag(1, -1, -1).
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  double near_m = 0.05;  ///< near clipping distance along the optical axis
  double far_m = 30.0;   ///< nothing farther is drawn

  /// The same camera at another resolution (intrinsics scaled by the size ratio, as readers of
  /// Record3D files do to go from RGB to depth resolution).
  Camera scaledTo(int new_width, int new_height) const;
};

/// A camera `width` x `height` with focal length `focal_px` (both axes) and its principal point at
/// the image centre, at `T_world_camera`.
Camera centredCamera(int width, int height, double focal_px, const Eigen::Isometry3d& T_world_camera);

/// What to produce (skip what you do not need: depth + ids alone are several times cheaper).
struct RenderRequest {
  bool rgb = true;
  bool depth = true;
  bool instance_ids = true;
  bool incidence = false;  ///< per-pixel |cos| of the angle between surface normal and view ray
  bool material = false;   ///< per-pixel Material (for the LiDAR model)
};

/// Rendered images, all row-major width x height; vectors not requested are empty.
struct RenderResult {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;           ///< 8-bit RGB, 3 bytes per pixel; background is black
  std::vector<float> depth_m;              ///< distance along the optical axis (z), 0 where nothing
  std::vector<std::uint16_t> instance_id;  ///< Object::id per pixel, kNoInstance where nothing
  std::vector<float> cos_incidence;        ///< 0..1, 0 where nothing
  std::vector<std::uint8_t> material;      ///< Material per pixel
};

/// A render as the engine-wide camera-frame type: RGB, depth in metres, instance ids (all at the
/// camera's resolution), the camera's intrinsics and pose (scene world frame). `timestamp_s` is
/// the caller's (renders have no clock).
RgbdImage toRgbdImage(const RenderResult& result, const Camera& camera, double timestamp_s = 0);

/// Render `mesh` seen by `camera`. Throws Error(invalid_argument) for a camera with a non-positive
/// size or focal length. Thread-safe; each calling thread keeps its own scratch buffers (about
/// 8 bytes per pixel of the largest image it rendered) so repeated calls do not reallocate.
RenderResult render(const SceneMesh& mesh, const Camera& camera, const RenderRequest& request = {});

/// Convenience: build the mesh of `scene` and render it (use the SceneMesh overload for many views).
RenderResult render(const Scene& scene, const Camera& camera, const RenderRequest& request = {});

}  // namespace okrobot::sim
