#pragma once
/// The one camera-frame type perception consumes: a posed RGB-D image. Phone scans
/// (scan::Frame), the robot's head camera (robot::CameraFrame) and the renderer (sim::RenderResult)
/// each convert into it at their edge, so no stage downstream knows where a frame came from.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace okrobot {

/// Pinhole intrinsics in pixels for an image of `width` x `height` (no distortion).
struct PinholeIntrinsics {
  double fx = 0, fy = 0;  ///< focal lengths, pixels
  double cx = 0, cy = 0;  ///< principal point, pixels (0,0 = centre of the top-left pixel)
  int width = 0;          ///< pixels per row these intrinsics describe
  int height = 0;         ///< rows

  /// [fx 0 cx; 0 fy cy; 0 0 1].
  Eigen::Matrix3d K() const {
    Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
    k(0, 0) = fx;
    k(1, 1) = fy;
    k(0, 2) = cx;
    k(1, 2) = cy;
    return k;
  }
  /// From a 3x3 camera matrix and the image size it belongs to.
  static PinholeIntrinsics fromK(const Eigen::Matrix3d& K, int width, int height) {
    return {K(0, 0), K(1, 1), K(0, 2), K(1, 2), width, height};
  }
  /// The same camera at another resolution: fx, cx scale by the width ratio, fy, cy by the height
  /// ratio (Record3D's convention between its RGB and depth images).
  PinholeIntrinsics scaledTo(int new_width, int new_height) const {
    const double sx = width > 0 ? static_cast<double>(new_width) / width : 1.0;
    const double sy = height > 0 ? static_cast<double>(new_height) / height : 1.0;
    return {fx * sx, fy * sy, cx * sx, cy * sy, new_width, new_height};
  }
  /// The camera-frame point (OpenCV axes: x right, y down, z forward) seen at pixel (u, v) with
  /// depth `z` metres along the optical axis.
  Eigen::Vector3d unproject(double u, double v, double z) const {
    return {(u - cx) / fx * z, (v - cy) / fy * z, z};
  }
};

/// One posed RGB-D image. A plain value. Depth, confidence and instance ids share the depth
/// resolution (`intrinsics.width` x `intrinsics.height`); RGB may be larger (scale the intrinsics
/// with scaledTo for RGB pixels).
struct RgbdImage {
  double timestamp_s = 0;         ///< seconds, in the source's clock (scan start, robot time, ...)
  int rgb_width = 0;              ///< RGB pixels per row
  int rgb_height = 0;             ///< RGB rows
  std::vector<std::uint8_t> rgb;  ///< 8-bit RGB, row-major, rgb_width * rgb_height * 3 (may be empty)
  /// Metres along the optical axis, row-major at depth resolution; 0 or NaN = no reading.
  std::vector<float> depth;
  /// Optional per-depth-pixel confidence (0 low, 1 medium, 2 high); empty when the source has none.
  std::vector<std::uint8_t> confidence;
  /// Optional per-depth-pixel instance ids (synthetic scans and the simulator; 0xffff or 0 =
  /// background as the source documents); empty otherwise.
  std::vector<std::uint16_t> instance_ids;
  /// Intrinsics at DEPTH resolution.
  PinholeIntrinsics intrinsics;
  /// Camera (OpenCV axes) -> world, metres. "World" is the source's frame: the scan's world for
  /// scans, odom for the robot, the scene's world for the renderer.
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();

  int depthWidth() const noexcept { return intrinsics.width; }
  int depthHeight() const noexcept { return intrinsics.height; }
  std::size_t depthPixels() const noexcept {
    return static_cast<std::size_t>(intrinsics.width) * static_cast<std::size_t>(intrinsics.height);
  }
  /// Sizes agree: depth (if any), confidence and ids (if present) have depthPixels() entries and
  /// rgb (if any) has rgb_width * rgb_height * 3 bytes.
  bool consistent() const noexcept {
    const std::size_t n = depthPixels();
    const std::size_t rgb_bytes = static_cast<std::size_t>(rgb_width) * rgb_height * 3;
    return (depth.empty() || depth.size() == n) && (confidence.empty() || confidence.size() == n) &&
           (instance_ids.empty() || instance_ids.size() == n) && (rgb.empty() || rgb.size() == rgb_bytes);
  }
};

}  // namespace okrobot
