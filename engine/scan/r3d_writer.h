#pragma once
/// Writes a real Record3D `.r3d` file (a ZIP): `metadata` JSON, `icon` JPEG, `rgbd/N.jpg`,
/// `rgbd/N.depth` and `rgbd/N.conf` (LZFSE-compressed), plus optional extra entries
/// (e.g. ground truth under `okrobot/`). Used by the synthetic-home generator and by tests.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

#include "engine/scan/lzfse.h"

namespace okrobot::scan {

struct Frame;

/// How the file is written.
struct R3dWriterOptions {
  /// Sensor recorded in `cameraType`. FaceID scans get no `.conf` entries (any confidence given
  /// to addFrame is ignored). Default: LiDAR.
  bool faceid = false;
  /// Block kind for `.depth` / `.conf` (the app writes lzfse/bvx2; stored and lzvn are faster).
  LzfseEncoding encoding = LzfseEncoding::lzvn;
  /// `fps` metadata key (integer in the app's files).
  int fps = 60;
  /// JPEG quality 1..100 for `rgbd/N.jpg` and `icon`.
  int jpeg_quality = 90;
  /// Old-style metadata as in 2021-2022 app versions: no `dw`/`dh`, no `perFrameIntrinsicCoeffs`,
  /// no `frameTimestamps` (readers infer the depth size from the buffer and use `K` for all frames).
  bool old_style_metadata = false;
  /// Write `icon` (a JPEG of the first frame).
  bool write_icon = true;
};

/// Streaming .r3d writer: add frames one by one, then close(). Frames must all have the same RGB
/// and depth sizes. The file appears at `path` only after a successful close(): encoded entries
/// (JPEG + LZFSE bytes) are appended to `path`.tmp.spool as they come, so memory stays at about one
/// frame; close() assembles the ZIP from the spool into `path`.tmp and renames it. A writer
/// destroyed without close() removes both temporary files. Disk use peaks at twice the scan size.
/// Not thread-safe: use one writer from one thread at a time. Errors throw okrobot::Error
/// (invalid_argument for bad frames/names, io_error for the file system).
class R3dWriter {
 public:
  /// Creates `path`.tmp.spool at once (throws Error(io_error) if it cannot).
  explicit R3dWriter(std::filesystem::path path, R3dWriterOptions options = {});
  ~R3dWriter();
  R3dWriter(const R3dWriter&) = delete;
  R3dWriter& operator=(const R3dWriter&) = delete;

  /// Append the next frame (its `index` field is ignored; frames are numbered 0, 1, ... in call
  /// order). Needs rgb and depth filled; `K` is at depth resolution and is written scaled to RGB
  /// resolution; `T_world_camera` is in OpenCV axes and written in Record3D's OpenGL axes.
  /// Confidence is written for LiDAR when non-empty (all frames must then have it).
  void addFrame(const Frame& frame);

  /// Add an extra ZIP entry `name` (relative, no `..`, not one of the Record3D names) with `bytes`
  /// (copied). Readers ignore them unless asked (Scan::extraEntries, Scan::readExtraEntry).
  void addEntry(const std::string& name, std::span<const std::uint8_t> bytes);

  /// Frames added so far.
  std::size_t frameCount() const;

  /// Write metadata, finalize the ZIP and rename `path`.tmp to `path`. Throws if no frame was added.
  /// The writer is unusable afterwards.
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace okrobot::scan
