#include "engine/scan/r3d_writer.h"

#include <zip.h>
#include <turbojpeg.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>
#include <nlohmann/json.hpp>
#include <system_error>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/frame.h"
#include "engine/scan/zip_names.h"

namespace okrobot::scan {

namespace {

std::vector<std::uint8_t> encodeJpeg(const std::uint8_t* rgb, int width, int height, int quality) {
  tjhandle handle = tjInitCompress();
  if (!handle) throw Error(Code::internal, "turbojpeg: cannot create a compressor");
  unsigned char* out = nullptr;
  unsigned long out_size = 0;
  const int rc = tjCompress2(handle, rgb, width, 0, height, TJPF_RGB, &out, &out_size, TJSAMP_420,
                             quality, TJFLAG_FASTDCT);
  std::vector<std::uint8_t> bytes;
  if (rc == 0) bytes.assign(out, out + out_size);
  const std::string why = rc == 0 ? std::string() : std::string(tjGetErrorStr2(handle));
  tjFree(out);
  tjDestroy(handle);
  if (rc != 0) throw Error(Code::internal, "turbojpeg: cannot encode a JPEG: " + why);
  return bytes;
}

}  // namespace

struct R3dWriter::Impl {
  std::filesystem::path path;
  std::filesystem::path tmp_path;    // the ZIP, renamed to `path` at close
  std::filesystem::path spool_path;  // encoded entry bytes, back to back, until close
  R3dWriterOptions options;
  std::FILE* spool = nullptr;
  std::uint64_t spool_size = 0;
  struct Pending {
    std::string name;
    std::uint64_t offset, size;
    bool deflate;
  };
  std::vector<Pending> pending;
  std::set<std::string> names;
  bool closed = false;
  std::size_t frames = 0;
  int rgb_width = 0, rgb_height = 0, depth_width = 0, depth_height = 0;
  bool has_confidence = false;
  nlohmann::json poses = nlohmann::json::array();
  nlohmann::json intrinsics = nlohmann::json::array();
  nlohmann::json timestamps = nlohmann::json::array();
  nlohmann::json first_K;

  // Entries go to the spool file at once (memory stays at one frame); the ZIP is assembled from
  // file ranges at close(), because libzip writes the whole archive in zip_close.
  void add(const std::string& name, std::span<const std::uint8_t> bytes, bool deflate) {
    if (!names.insert(name).second)
      throw Error(Code::invalid_argument, "zip entry '" + name + "' was already added", name);
    if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), spool) != bytes.size())
      throw Error(Code::io_error, "cannot write " + spool_path.string() + ": " + std::strerror(errno));
    pending.push_back({name, spool_size, bytes.size(), deflate});
    spool_size += bytes.size();
  }

  void discard() {
    if (spool) std::fclose(spool);
    spool = nullptr;
    std::error_code ignored;
    std::filesystem::remove(spool_path, ignored);
    std::filesystem::remove(tmp_path, ignored);
  }

  void writeZip() {
    if (std::fflush(spool) != 0)
      throw Error(Code::io_error, "cannot write " + spool_path.string() + ": " + std::strerror(errno));
    int err = 0;
    zip_t* zip = zip_open(tmp_path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
    if (!zip) {
      zip_error_t error;
      zip_error_init_with_code(&error, err);
      const std::string why = zip_error_strerror(&error);
      zip_error_fini(&error);
      throw Error(Code::io_error, "cannot create " + tmp_path.string() + ": " + why);
    }
    try {
      for (const Pending& p : pending) {
        // A zero length means "to the end of the file" to zip_source_file.
        zip_source_t* source =
            p.size == 0 ? zip_source_buffer(zip, nullptr, 0, 0)
                        : zip_source_file(zip, spool_path.c_str(), p.offset,
                                          static_cast<zip_int64_t>(p.size));
        if (!source) throw Error(Code::io_error, std::string("libzip: ") + zip_strerror(zip), p.name);
        const zip_int64_t index = zip_file_add(zip, p.name.c_str(), source, ZIP_FL_ENC_UTF_8);
        if (index < 0) {
          zip_source_free(source);
          throw Error(Code::internal, "cannot add zip entry '" + p.name + "': " + zip_strerror(zip), p.name);
        }
        // JPEG and LZFSE data do not deflate; storing them keeps reading cheap.
        zip_set_file_compression(zip, static_cast<zip_uint64_t>(index),
                                 p.deflate ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 0);
      }
      if (zip_close(zip) != 0)
        throw Error(Code::io_error, "cannot write " + tmp_path.string() + ": " + zip_strerror(zip));
    } catch (...) {
      zip_discard(zip);
      throw;
    }
  }
};

R3dWriter::R3dWriter(std::filesystem::path path, R3dWriterOptions options)
    : impl_(std::make_unique<Impl>()) {
  if (options.jpeg_quality < 1 || options.jpeg_quality > 100)
    throw Error(Code::invalid_argument, "jpeg_quality must be 1..100", "jpeg_quality");
  if (options.fps <= 0) throw Error(Code::invalid_argument, "fps must be positive", "fps");
  impl_->path = std::move(path);
  impl_->tmp_path = impl_->path;
  impl_->tmp_path += ".tmp";
  impl_->spool_path = impl_->path;
  impl_->spool_path += ".tmp.spool";
  impl_->options = options;
  impl_->spool = std::fopen(impl_->spool_path.c_str(), "wb");
  if (!impl_->spool)
    throw Error(Code::io_error,
                "cannot create " + impl_->spool_path.string() + ": " + std::strerror(errno));
}

R3dWriter::~R3dWriter() {
  if (impl_ && !impl_->closed) impl_->discard();
}

std::size_t R3dWriter::frameCount() const { return impl_->frames; }

void R3dWriter::addFrame(const Frame& frame) {
  Impl& s = *impl_;
  if (s.closed) throw Error(Code::conflict, "R3dWriter: addFrame after close");
  const std::string n = std::to_string(s.frames);
  if (frame.rgb_width <= 0 || frame.rgb_height <= 0 ||
      frame.rgb.size() != static_cast<std::size_t>(frame.rgb_width) * frame.rgb_height * 3)
    throw Error(Code::invalid_argument,
                "frame " + n + ": rgb must hold rgb_width * rgb_height * 3 bytes", "rgb");
  if (frame.depth_width <= 0 || frame.depth_height <= 0 ||
      frame.depth.size() != static_cast<std::size_t>(frame.depth_width) * frame.depth_height)
    throw Error(Code::invalid_argument,
                "frame " + n + ": depth must hold depth_width * depth_height floats", "depth");
  const bool want_conf = !s.options.faceid && !frame.confidence.empty();
  if (want_conf && frame.confidence.size() != frame.depth.size())
    throw Error(Code::invalid_argument,
                "frame " + n + ": confidence must have one byte per depth pixel", "confidence");
  if (s.frames == 0) {
    s.rgb_width = frame.rgb_width;
    s.rgb_height = frame.rgb_height;
    s.depth_width = frame.depth_width;
    s.depth_height = frame.depth_height;
    s.has_confidence = want_conf;
  } else if (frame.rgb_width != s.rgb_width || frame.rgb_height != s.rgb_height ||
             frame.depth_width != s.depth_width || frame.depth_height != s.depth_height) {
    throw Error(Code::invalid_argument, "frame " + n + ": size differs from frame 0", "rgb");
  } else if (want_conf != s.has_confidence) {
    throw Error(Code::invalid_argument,
                "frame " + n + ": confidence must be given for all frames or none", "confidence");
  }
  if (!frame.K.allFinite() || !frame.T_world_camera.matrix().allFinite())
    throw Error(Code::invalid_argument, "frame " + n + ": K and T_world_camera must be finite", "K");

  // Intrinsics are stored at RGB resolution.
  const double sx = static_cast<double>(s.rgb_width) / s.depth_width;
  const double sy = static_cast<double>(s.rgb_height) / s.depth_height;
  const double fx = frame.K(0, 0) * sx, fy = frame.K(1, 1) * sy;
  const double cx = frame.K(0, 2) * sx, cy = frame.K(1, 2) * sy;
  if (s.frames == 0) s.first_K = {fx, 0.0, 0.0, 0.0, fy, 0.0, cx, cy, 1.0};  // column-major
  s.intrinsics.push_back({fx, fy, cx, cy});
  double pose[7];
  poseToRecord3d(frame.T_world_camera, pose);
  s.poses.push_back(std::vector<double>(pose, pose + 7));
  s.timestamps.push_back(frame.timestamp);

  std::vector<std::uint8_t> jpeg =
      encodeJpeg(frame.rgb.data(), frame.rgb_width, frame.rgb_height, s.options.jpeg_quality);
  if (s.frames == 0 && s.options.write_icon) s.add("icon", jpeg, false);
  s.add("rgbd/" + n + ".jpg", jpeg, false);
  const auto* depth_bytes = reinterpret_cast<const std::uint8_t*>(frame.depth.data());
  s.add("rgbd/" + n + ".depth",
        lzfseEncode({depth_bytes, frame.depth.size() * sizeof(float)}, s.options.encoding), false);
  if (want_conf)
    s.add("rgbd/" + n + ".conf", lzfseEncode(frame.confidence, s.options.encoding), false);
  ++s.frames;
}

void R3dWriter::addEntry(const std::string& name, std::span<const std::uint8_t> bytes) {
  Impl& s = *impl_;
  if (s.closed) throw Error(Code::conflict, "R3dWriter: addEntry after close");
  if (const std::string why = unsafeZipNameReason(name); !why.empty())
    throw Error(Code::invalid_argument, "extra entry name '" + name + "' " + why, name);
  if (isRecord3dEntryName(name))
    throw Error(Code::invalid_argument,
                "extra entry name '" + name + "' collides with a Record3D entry", name);
  s.add(name, bytes, true);
}

void R3dWriter::close() {
  Impl& s = *impl_;
  if (s.closed) throw Error(Code::conflict, "R3dWriter: close called twice");
  if (s.frames == 0) throw Error(Code::invalid_argument, "R3dWriter: no frames were added");
  nlohmann::json meta = {
      {"w", s.rgb_width},
      {"h", s.rgb_height},
      {"K", s.first_K},
      {"poses", s.poses},
      {"initPose", {0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0}},
      {"fps", s.options.fps},
      {"cameraType", s.options.faceid ? 0 : 1},
  };
  if (!s.options.old_style_metadata) {
    meta["dw"] = s.depth_width;
    meta["dh"] = s.depth_height;
    meta["perFrameIntrinsicCoeffs"] = s.intrinsics;
    meta["frameTimestamps"] = s.timestamps;
  }
  const std::string text = meta.dump();
  s.add("metadata", {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, true);
  s.closed = true;
  try {
    s.writeZip();
  } catch (...) {
    s.discard();
    throw;
  }
  std::fclose(s.spool);
  s.spool = nullptr;
  std::error_code ignored;
  std::filesystem::remove(s.spool_path, ignored);
  std::error_code ec;
  std::filesystem::rename(s.tmp_path, s.path, ec);
  if (ec) throw Error(Code::io_error, "cannot rename " + s.tmp_path.string() + ": " + ec.message());
}

}  // namespace okrobot::scan
