#pragma once
/// Posed RGB-D frames as read from a phone scan (Record3D .r3d or its EXR + JPG export).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/rgbd_image.h"

namespace okrobot::scan {

/// Which iPhone sensor produced the depth.
enum class CameraType {
  lidar,   ///< rear LiDAR (Record3D cameraType 1); depth 192x256-class, has confidence maps
  faceid,  ///< front TrueDepth (cameraType 0); depth 640x480-class, no confidence
};

/// One posed RGB-D frame. A plain value: copy or move it freely.
///
/// Camera convention is OpenCV's (x right, y down, z forward). Record3D stores OpenGL axes;
/// readers convert (right-multiply by diag(1,-1,-1)) and the writer converts back.
struct Frame {
  std::size_t index = 0;   ///< frame number in the scan (0-based)
  double timestamp = 0.0;  ///< seconds since the first frame

  int rgb_width = 0;              ///< RGB pixels per row
  int rgb_height = 0;             ///< RGB rows
  std::vector<std::uint8_t> rgb;  ///< 8-bit RGB, row-major, rgb_width * rgb_height * 3 (may be empty if not requested)

  int depth_width = 0;        ///< depth pixels per row
  int depth_height = 0;       ///< depth rows
  std::vector<float> depth;   ///< metres along the optical axis, row-major; 0 or NaN = no reading

  /// Depth confidence per depth pixel (0 low, 1 medium, 2 high), row-major at depth resolution.
  /// Empty when the scan has none (FaceID, some exports).
  std::vector<std::uint8_t> confidence;

  /// Pinhole intrinsics at DEPTH resolution (pixels): [fx 0 cx; 0 fy cy; 0 0 1]. For RGB pixels
  /// scale row 0 by rgb_width / depth_width and row 1 by rgb_height / depth_height (the same
  /// plain scaling Record3D's metadata uses in the other direction).
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();

  /// Camera-to-world transform, OpenCV camera axes, metres. Maps camera points into the scan's
  /// world frame (the first camera pose in Record3D's convention; gravity is not known).
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  /// Ground-truth instance id per depth pixel (synthetic scans only: `okrobot synth` writes them;
  /// sim::kNoInstance = background), row-major at depth resolution. Empty unless requested with
  /// FrameParts::instance_ids and present in the file.
  std::vector<std::uint16_t> instance_ids;
};

/// Which parts of a frame to decode (skipping parts saves time).
struct FrameParts {
  bool rgb = true;            ///< decode the JPEG into Frame::rgb
  bool depth = true;          ///< decode Frame::depth
  bool confidence = true;     ///< decode Frame::confidence (if the scan has it)
  bool instance_ids = false;  ///< decode Frame::instance_ids (if the scan has them: synthetic scans)
  /// Decode the JPEG at 1/rgb_scale of its size: 1, 2, 4 or 8 (libjpeg's DCT scaling, which
  /// skips most of the inverse transform and the upsampling: a 720x960 frame decodes at 1/4 in
  /// 0.83 ms instead of 1.34 ms here; the entropy decoding stays). Frame::rgb_width and
  /// rgb_height give the size decoded; K stays at depth resolution. Other values:
  /// Error(Code::invalid_argument).
  int rgb_scale = 1;
};

/// The size along one side of an image of `pixels` decoded at 1/`scale` (FrameParts::rgb_scale):
/// rounded up, as libjpeg's scaled decode (TJSCALED) makes it.
inline int rgbScaledSize(int pixels, int scale) { return (pixels + scale - 1) / scale; }

/// The zip entry of frame `n`'s instance ids in a synthetic scan: "okrobot/instances/<n>.ids",
/// an LZFSE stream of uint16 little-endian ids at depth resolution. Writers and the reader use
/// this one name; callers read ids through FrameParts::instance_ids, not the raw entry.
std::string instanceIdsEntry(std::size_t n);

/// The frame as the engine-wide camera-frame type (intrinsics at depth resolution, OpenCV axes,
/// the scan's world frame). The rvalue overload moves the pixel buffers.
RgbdImage toRgbdImage(const Frame& frame);
RgbdImage toRgbdImage(Frame&& frame);

/// Convert a Record3D pose [qx,qy,qz,qw,tx,ty,tz] (OpenGL camera axes, camera-to-world) into
/// T_world_camera in OpenCV camera axes. The quaternion is normalised; it must be finite and nonzero
/// (callers validate).
Eigen::Isometry3d poseFromRecord3d(const double pose[7]);

/// Inverse of poseFromRecord3d: T_world_camera (OpenCV axes) -> [qx,qy,qz,qw,tx,ty,tz] (OpenGL axes).
void poseToRecord3d(const Eigen::Isometry3d& T_world_camera, double pose[7]);

}  // namespace okrobot::scan
