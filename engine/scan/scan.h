#pragma once
/// Reading phone scans: Record3D `.r3d` files and Record3D "EXR + JPG" exports (a folder or a
/// ZIP of one) behind one `Scan` interface. Format facts: ../shared/REFERENCE.md section 2.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/scan/frame.h"

namespace okrobot {
class ThreadPool;
}

namespace okrobot::scan {

/// Resource bounds checked BEFORE anything is inflated or allocated. Exceeding a size limit throws
/// Error(Code::payload_too_large); an implausible compression ratio throws Error(Code::corrupt_input).
struct ScanLimits {
  std::uint64_t max_entry_bytes = 256ull << 20;     ///< declared uncompressed size of any one entry
  std::uint64_t max_metadata_bytes = 64ull << 20;   ///< metadata / metadata.json
  std::uint64_t max_total_bytes = 64ull << 30;      ///< sum of declared uncompressed sizes
  double max_compression_ratio = 500.0;             ///< uncompressed / compressed, per entry ...
  std::uint64_t ratio_check_min_bytes = 1ull << 20; ///< ... checked for entries at least this big
  std::size_t max_entries = 1'000'000;              ///< ZIP entries or files in an export folder
  std::size_t max_frames = 500'000;                 ///< frames in one scan
  int max_image_side = 16384;                       ///< RGB / depth width or height, pixels
  /// Decoded pixels per image: RGB (16.7 Mpx, 4096x4096; phones record 720x960 or 1440x1920)
  /// and depth (1 Mpx; LiDAR depth is 192x256, FaceID 640x480), so one frame's memory is bounded
  /// whatever the metadata declares.
  std::uint64_t max_rgb_pixels = 4096ull * 4096;
  std::uint64_t max_depth_pixels = 1024ull * 1024;
};

/// Where a scan came from.
enum class ScanFormat {
  r3d,      ///< Record3D .r3d (ZIP with `metadata`, `rgbd/N.jpg|depth|conf`)
  exr_jpg,  ///< Record3D EXR + JPG export (`metadata.json`, `rgb/N.jpg`, `depth/N.exr`)
};

/// Everything known about a scan without decoding frames. Plain data.
struct ScanInfo {
  ScanFormat format = ScanFormat::r3d;
  std::size_t frame_count = 0;
  double fps = 0.0;         ///< frames per second as recorded (`fps` key)
  double duration_s = 0.0;  ///< last timestamp - first timestamp + 1/fps
  int rgb_width = 0, rgb_height = 0;      ///< RGB pixels
  int depth_width = 0, depth_height = 0;  ///< depth pixels
  CameraType camera_type = CameraType::lidar;
  bool has_confidence = false;  ///< every frame has a confidence map
  /// Old metadata: no `dw`/`dh` (depth size inferred from the first depth buffer).
  bool depth_size_inferred = false;
  /// `perFrameIntrinsicCoeffs` was present (false for old metadata: every frame uses `K`).
  bool per_frame_intrinsics = false;
  std::vector<Eigen::Matrix3d> K;                 ///< per frame, at DEPTH resolution, pixels
  std::vector<Eigen::Isometry3d> T_world_camera;  ///< per frame, OpenCV camera axes, metres
  std::vector<double> timestamps;                 ///< per frame, seconds from the first frame
};

/// A readable scan. All methods are thread-safe; frame() may run concurrently from many threads
/// (decoding happens outside any lock; the archive is read through per-call handles).
/// Malformed content throws Error(Code::corrupt_input) naming the entry in `field`.
class Scan {
 public:
  virtual ~Scan() = default;

  /// Metadata, poses and intrinsics; validated at open.
  virtual const ScanInfo& info() const = 0;

  /// Decode frame `n` (0 <= n < frame_count, else Error(Code::invalid_argument)).
  virtual Frame frame(std::size_t n, const FrameParts& parts = {}) const = 0;

  /// The encoded JPEG of frame `n`'s RGB image, as stored (no re-encoding).
  virtual std::vector<std::uint8_t> rgbJpeg(std::size_t n) const = 0;

  /// The `icon` JPEG of a .r3d (empty when there is none); for an export, frame 0's JPEG.
  virtual std::vector<std::uint8_t> iconJpeg() const = 0;

  /// Names of okrobot's own extra entries (under `okrobot/`, e.g. ground truth of synthetic homes),
  /// sorted. Record3D files have none. Ignored by everything else.
  virtual std::vector<std::string> extraEntries() const = 0;

  /// Bytes of one extra entry (a name from extraEntries(); else Error(Code::not_found)).
  virtual std::vector<std::uint8_t> readExtraEntry(const std::string& name) const = 0;

  /// Approximate bytes this open reader keeps in memory (entry index, per-frame tables), for
  /// caches that budget open readers.
  virtual std::size_t memoryBytes() const = 0;
};

/// Open `path`, choosing the reader by content: a ZIP with `metadata` is a .r3d; a folder, or a ZIP,
/// holding `metadata.json` (possibly inside one top folder) is an EXR + JPG export.
/// Validates the metadata, the entry names and sizes, and that every frame's files exist.
/// Throws Error: not_found (no such path), corrupt_input (not a zip, no metadata, bad JSON, wrong
/// key types, missing keys or frames, count mismatches, non-finite K or poses, unsafe entry names,
/// zip-bomb ratios), payload_too_large (declared sizes over `limits`).
/// The first call sets OPENCV_IO_ENABLE_OPENEXR=1 (unless already set) so OpenCV reads EXR depth;
/// call it once before starting threads that read the environment if that matters to you.
std::unique_ptr<Scan> openScan(const std::filesystem::path& path, const ScanLimits& limits = {});

/// Decode frames [first, first + count) on `pool` (the calling thread helps) and hand each to
/// `sink`, which is called concurrently from worker threads in no particular order. Rethrows the
/// first decode error.
void forEachFrame(const Scan& scan, std::size_t first, std::size_t count, ThreadPool& pool,
                  const FrameParts& parts, const std::function<void(Frame&&)>& sink);

/// Decode frames [first, first + count) on `pool`; result[i] is frame first + i.
std::vector<Frame> decodeFrames(const Scan& scan, std::size_t first, std::size_t count,
                                ThreadPool& pool, const FrameParts& parts = {});

}  // namespace okrobot::scan
