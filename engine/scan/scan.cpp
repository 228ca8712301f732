#include "engine/scan/scan.h"

#include <turbojpeg.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>

#include "engine/core/error.h"
#include "engine/core/thread_pool.h"
#include "engine/scan/archive.h"
#include "engine/scan/image_codec.h"
#include "engine/scan/lzfse.h"
#include "engine/scan/metadata.h"
#include "engine/scan/zip_names.h"

namespace okrobot::scan {

namespace {

// Debian's OpenCV 4.6 reads EXR only when this is set (it caches the value on first use).
struct Layout {
  ScanFormat format;
  std::string prefix;  ///< folder inside the archive holding the scan ("" or "name/")
  const ArchiveEntry* metadata;
};

struct FrameEntries {
  const ArchiveEntry* rgb = nullptr;
  const ArchiveEntry* depth = nullptr;
  const ArchiveEntry* conf = nullptr;
};

/// Parses "<dir><N><ext>" with a canonical decimal N; returns false for anything else.
bool parseFrameName(std::string_view name, std::string_view dir, std::string_view ext,
                    std::size_t& n) {
  if (!name.starts_with(dir) || !name.ends_with(ext) || name.size() <= dir.size() + ext.size())
    return false;
  const std::string_view digits = name.substr(dir.size(), name.size() - dir.size() - ext.size());
  if (digits.size() > 1 && digits[0] == '0') return false;
  // from_chars refuses what does not fit; callers also bound n by ScanLimits::max_frames, so
  // count = n + 1 cannot wrap.
  const auto result = std::from_chars(digits.data(), digits.data() + digits.size(), n);
  return result.ec == std::errc() && result.ptr == digits.data() + digits.size();
}

Layout findLayout(const Archive& archive) {
  if (const ArchiveEntry* m = archive.find("metadata")) return {ScanFormat::r3d, "", m};
  if (const ArchiveEntry* m = archive.find("metadata.json")) return {ScanFormat::exr_jpg, "", m};
  // A zipped export folder: "<folder>/metadata.json" one level down.
  const ArchiveEntry* found = nullptr;
  for (const ArchiveEntry& e : archive.entries()) {
    const std::size_t slash = e.name.find('/');
    if (slash == std::string::npos || e.name.substr(slash + 1) != "metadata.json") continue;
    if (found)
      throw Error(Code::corrupt_input,
                  archive.origin() + ": several metadata.json files ('" + found->name + "', '" +
                      e.name + "'): which scan is meant?",
                  e.name);
    found = &e;
  }
  if (found)
    return {ScanFormat::exr_jpg, found->name.substr(0, found->name.size() - 13), found};
  throw Error(Code::corrupt_input,
              archive.origin() +
                  ": no metadata: neither 'metadata' (a Record3D .r3d) nor 'metadata.json' (an EXR + "
                  "JPG export) is in it",
              "metadata");
}

/// Depth size from a buffer of `count` floats, choosing the factorisation whose aspect matches
/// the RGB image's (Record3D depth has the RGB aspect: 192x256 portrait LiDAR for 720x960 RGB).
bool inferDepthSize(std::size_t count, int w, int h, int& dw, int& dh) {
  if (count == 0) return false;
  const double aspect = static_cast<double>(w) / h;
  const double guess = std::sqrt(static_cast<double>(count) * aspect);
  for (int delta = 0; delta <= 2; ++delta)
    for (const int sign : {1, -1}) {
      const long long cw = std::llround(guess) + sign * delta;
      if (cw <= 0 || count % static_cast<std::size_t>(cw) != 0) continue;
      const long long ch = static_cast<long long>(count / static_cast<std::size_t>(cw));
      if (std::abs(static_cast<double>(cw) / ch - aspect) > 0.02 * aspect) continue;
      dw = static_cast<int>(cw);
      dh = static_cast<int>(ch);
      return true;
    }
  return false;
}

/// Reads the `channels` attribute of an OpenEXR header and returns the name of its only channel.
/// Throws corrupt_input when the file is not EXR or holds other than one R/G/B/Y channel.
std::string exrSingleChannel(const std::vector<std::uint8_t>& bytes, const std::string& entry) {
  static constexpr std::uint8_t kMagic[4] = {0x76, 0x2f, 0x31, 0x01};
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 4) != 0)
    throw Error(Code::corrupt_input, entry + " is not an OpenEXR file", entry);
  const auto bad = [&](const std::string& why) -> Error {
    return Error(Code::corrupt_input, entry + ": " + why, entry);
  };
  std::size_t pos = 8;
  const auto readString = [&]() {
    const auto* start = bytes.data() + pos;
    const auto* end = static_cast<const std::uint8_t*>(std::memchr(start, 0, bytes.size() - pos));
    if (!end) throw bad("EXR header is truncated");
    std::string text(reinterpret_cast<const char*>(start), static_cast<std::size_t>(end - start));
    pos += text.size() + 1;
    return text;
  };
  while (pos < bytes.size()) {
    const std::string name = readString();
    if (name.empty()) break;  // end of header
    const std::string type = readString();
    if (pos + 4 > bytes.size()) throw bad("EXR header is truncated");
    std::uint32_t size = 0;
    std::memcpy(&size, bytes.data() + pos, 4);  // little-endian, as EXR is
    pos += 4;
    if (size > bytes.size() - pos) throw bad("EXR header attribute '" + name + "' overruns the file");
    if (name == "channels" && type == "chlist") {
      std::vector<std::string> channels;
      std::size_t p = pos;
      const std::size_t end = pos + size;
      while (p < end && bytes[p] != 0) {
        const auto* z = static_cast<const std::uint8_t*>(std::memchr(bytes.data() + p, 0, end - p));
        if (!z) throw bad("EXR channel list is malformed");
        channels.emplace_back(reinterpret_cast<const char*>(bytes.data() + p),
                              static_cast<std::size_t>(z - (bytes.data() + p)));
        p += channels.back().size() + 1 + 16;  // pixel type, pLinear + reserved, x/y sampling
      }
      if (channels.size() != 1)
        throw bad("EXR depth must hold one channel, it holds " + std::to_string(channels.size()));
      const std::string& c = channels[0];
      if (c != "R" && c != "G" && c != "B" && c != "Y")
        throw bad("EXR depth channel '" + c + "' is not one OpenCV reads (R, G, B or Y)");
      return c;
    }
    pos += size;
  }
  throw bad("EXR header has no channel list");
}

class TjDecoder {
 public:
  TjDecoder() : handle_(tjInitDecompress()) {
    if (!handle_) throw Error(Code::internal, "turbojpeg: cannot create a decompressor");
  }
  ~TjDecoder() { tjDestroy(handle_); }
  TjDecoder(const TjDecoder&) = delete;
  TjDecoder& operator=(const TjDecoder&) = delete;
  tjhandle get() const { return handle_; }

 private:
  tjhandle handle_;
};

class Record3dScan final : public Scan {
 public:
  Record3dScan(std::unique_ptr<Archive> archive, const Layout& layout, const ScanLimits& limits)
      : archive_(std::move(archive)),
        max_exr_pixels_(static_cast<std::size_t>(limits.max_image_side) * static_cast<std::size_t>(limits.max_image_side)),
        prefix_(layout.prefix) {
    info_.format = layout.format;
    const std::string meta_name = layout.metadata->name;
    if (layout.metadata->size > limits.max_metadata_bytes)
      throw Error(Code::payload_too_large,
                  archive_->origin() + ": " + meta_name + " declares " +
                      std::to_string(layout.metadata->size) + " bytes, over the limit of " +
                      std::to_string(limits.max_metadata_bytes),
                  meta_name);
    const Record3dMetadata meta =
        parseRecord3dMetadata(archive_->read(*layout.metadata), meta_name, limits.max_image_side);
    findFrames(limits);
    const std::size_t n = frames_.size();
    checkCount(meta.poses.size(), n, "poses", meta_name);
    if (meta.has_per_frame_intrinsics)
      checkCount(meta.per_frame_intrinsics.size(), n, "perFrameIntrinsicCoeffs", meta_name);
    if (meta.has_timestamps) checkCount(meta.timestamps.size(), n, "frameTimestamps", meta_name);

    info_.frame_count = n;
    info_.fps = meta.fps;
    info_.rgb_width = meta.w;
    info_.rgb_height = meta.h;
    info_.camera_type = meta.camera_type == 0 ? CameraType::faceid : CameraType::lidar;
    info_.has_confidence = frames_[0].conf != nullptr;
    info_.per_frame_intrinsics = meta.has_per_frame_intrinsics;
    if (meta.dw) {
      info_.depth_width = *meta.dw;
      info_.depth_height = *meta.dh;
    } else {
      inferDepthSizeFromFrame0(limits);
    }
    checkPixels(info_.rgb_width, info_.rgb_height, limits.max_rgb_pixels, "RGB", meta_name, "w");
    checkPixels(info_.depth_width, info_.depth_height, limits.max_depth_pixels, "depth", meta_name, "dw");

    const double sx = static_cast<double>(info_.depth_width) / info_.rgb_width;
    const double sy = static_cast<double>(info_.depth_height) / info_.rgb_height;
    info_.K.reserve(n);
    info_.T_world_camera.reserve(n);
    info_.timestamps.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      double fx = meta.K[0], fy = meta.K[4], cx = meta.K[6], cy = meta.K[7];  // column-major
      if (meta.has_per_frame_intrinsics) {
        const auto& c = meta.per_frame_intrinsics[i];
        fx = c[0], fy = c[1], cx = c[2], cy = c[3];
      }
      Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
      K(0, 0) = fx * sx;
      K(1, 1) = fy * sy;
      K(0, 2) = cx * sx;
      K(1, 2) = cy * sy;
      info_.K.push_back(K);
      info_.T_world_camera.push_back(poseFromRecord3d(meta.poses[i].data()));
      info_.timestamps.push_back(meta.has_timestamps ? meta.timestamps[i] - meta.timestamps[0]
                                                     : static_cast<double>(i) / meta.fps);
      if (i > 0 && info_.timestamps[i] < info_.timestamps[i - 1])
        throw Error(Code::corrupt_input,
                    meta_name + ": key 'frameTimestamps' goes backwards at frame " + std::to_string(i),
                    "frameTimestamps");
    }
    info_.duration_s = info_.timestamps.back() - info_.timestamps.front() + 1.0 / meta.fps;

    // Fail at open, not at frame 0, when the images do not match the metadata.
    checkJpegSize(archive_->read(*frames_[0].rgb), *frames_[0].rgb, nullptr);

    for (const ArchiveEntry& e : archive_->entries())
      if (e.name.starts_with(prefix_ + std::string(kExtraEntryPrefix)))
        extras_.push_back(e.name.substr(prefix_.size()));
    std::sort(extras_.begin(), extras_.end());
  }

  const ScanInfo& info() const override { return info_; }

  std::size_t memoryBytes() const override {
    std::size_t bytes = sizeof(*this);
    for (const ArchiveEntry& e : archive_->entries()) bytes += sizeof(ArchiveEntry) + e.name.capacity();
    bytes += frames_.capacity() * sizeof(FrameEntries);
    bytes += info_.K.capacity() * sizeof(Eigen::Matrix3d) + info_.timestamps.capacity() * sizeof(double) +
             info_.T_world_camera.capacity() * sizeof(info_.T_world_camera[0]);
    for (const auto& name : extras_) bytes += sizeof(name) + name.capacity();
    return bytes;
  }

  Frame frame(std::size_t n, const FrameParts& parts) const override {
    checkIndex(n);
    Frame f;
    f.index = n;
    f.timestamp = info_.timestamps[n];
    f.K = info_.K[n];
    f.T_world_camera = info_.T_world_camera[n];
    if (parts.rgb_scale != 1 && parts.rgb_scale != 2 && parts.rgb_scale != 4 && parts.rgb_scale != 8)
      throw Error(Code::invalid_argument,
                  "rgb_scale " + std::to_string(parts.rgb_scale) + " is not 1, 2, 4 or 8", "rgb_scale");
    f.rgb_width = rgbScaledSize(info_.rgb_width, parts.rgb_scale);
    f.rgb_height = rgbScaledSize(info_.rgb_height, parts.rgb_scale);
    f.depth_width = info_.depth_width;
    f.depth_height = info_.depth_height;
    const FrameEntries& e = frames_[n];
    if (parts.rgb) f.rgb = decodeJpeg(*e.rgb, f.rgb_width, f.rgb_height);
    if (parts.depth) f.depth = decodeDepth(*e.depth);
    if (parts.confidence && e.conf) f.confidence = decodeConfidence(*e.conf);
    if (parts.instance_ids) f.instance_ids = decodeInstanceIds(n);
    return f;
  }

  std::vector<std::uint8_t> rgbJpeg(std::size_t n) const override {
    checkIndex(n);
    return archive_->read(*frames_[n].rgb);
  }

  std::vector<std::uint8_t> iconJpeg() const override {
    if (info_.format == ScanFormat::r3d) {
      const ArchiveEntry* icon = archive_->find(prefix_ + "icon");
      return icon ? archive_->read(*icon) : std::vector<std::uint8_t>{};
    }
    return archive_->read(*frames_[0].rgb);
  }

  std::vector<std::string> extraEntries() const override { return extras_; }

  std::vector<std::uint8_t> readExtraEntry(const std::string& name) const override {
    if (!std::binary_search(extras_.begin(), extras_.end(), name))
      throw Error(Code::not_found, archive_->origin() + ": no extra entry '" + name + "'", name);
    return archive_->read(*archive_->find(prefix_ + name));
  }

 private:
  /// Frame n's ground-truth ids (synthetic scans); empty when the file has none.
  std::vector<std::uint16_t> decodeInstanceIds(std::size_t n) const {
    const std::string name = instanceIdsEntry(n);
    if (!std::binary_search(extras_.begin(), extras_.end(), name)) return {};
    const std::size_t pixels = static_cast<std::size_t>(info_.depth_width) * info_.depth_height;
    const auto bytes = lzfseDecodeToVector(archive_->read(*archive_->find(prefix_ + name)), pixels * 2);
    if (bytes.size() != pixels * 2)
      throw Error(Code::corrupt_input,
                  archive_->origin() + ": " + name + " holds " + std::to_string(bytes.size()) + " bytes, expected " +
                      std::to_string(pixels * 2) + " (uint16 per depth pixel)",
                  name);
    std::vector<std::uint16_t> ids(pixels);
    for (std::size_t k = 0; k < pixels; ++k)
      ids[k] = static_cast<std::uint16_t>(bytes[2 * k] | (static_cast<unsigned>(bytes[2 * k + 1]) << 8));
    return ids;
  }

  void checkPixels(int width, int height, std::uint64_t max_pixels, const char* what, const std::string& entry,
                   const std::string& key) const {
    const std::uint64_t pixels = static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height);
    if (pixels > max_pixels)
      throw Error(Code::payload_too_large,
                  entry + ": " + what + " images of " + std::to_string(width) + "x" + std::to_string(height) +
                      " are " + std::to_string(pixels) + " pixels, over the limit of " + std::to_string(max_pixels),
                  key);
  }

  void checkIndex(std::size_t n) const {
    if (n >= frames_.size())
      throw Error(Code::invalid_argument,
                  "frame " + std::to_string(n) + " is out of range (the scan has " +
                      std::to_string(frames_.size()) + " frames)",
                  "frame");
  }

  void checkCount(std::size_t have, std::size_t frames, const std::string& key,
                  const std::string& meta_name) const {
    if (have != frames)
      throw Error(Code::corrupt_input,
                  meta_name + ": key '" + key + "' has " + std::to_string(have) +
                      " entries but the scan has " + std::to_string(frames) + " frames",
                  key);
  }

  void findFrames(const ScanLimits& limits) {
    const bool r3d = info_.format == ScanFormat::r3d;
    const std::string rgb_dir = prefix_ + (r3d ? "rgbd/" : "rgb/");
    const std::string depth_dir = prefix_ + (r3d ? "rgbd/" : "depth/");
    const char* depth_ext = r3d ? ".depth" : ".exr";
    std::map<std::size_t, FrameEntries> found;
    for (const ArchiveEntry& e : archive_->entries()) {
      std::size_t n = 0;
      if (parseFrameName(e.name, rgb_dir, ".jpg", n)) found[n].rgb = &e;
      else if (parseFrameName(e.name, depth_dir, depth_ext, n)) found[n].depth = &e;
      else if (r3d && parseFrameName(e.name, rgb_dir, ".conf", n)) found[n].conf = &e;
    }
    if (found.empty())
      throw Error(Code::corrupt_input,
                  archive_->origin() + ": no frames: there are no " + rgb_dir + "N.jpg / " +
                      depth_dir + "N" + depth_ext +
                      " entries (a metadata-only file, e.g. one whose frames were removed)",
                  rgb_dir);
    const std::size_t last = found.rbegin()->first;
    if (last >= limits.max_frames)
      throw Error(Code::payload_too_large,
                  archive_->origin() + ": frame number " + std::to_string(last) + " is over the limit of " +
                      std::to_string(limits.max_frames) + " frames",
                  rgb_dir);
    const std::size_t count = last + 1;
    const bool any_conf = std::any_of(found.begin(), found.end(),
                                      [](const auto& kv) { return kv.second.conf != nullptr; });
    frames_.resize(count);
    for (std::size_t n = 0; n < count; ++n) {
      const auto it = found.find(n);
      const FrameEntries fe = it == found.end() ? FrameEntries{} : it->second;
      const auto missing = [&](const std::string& name) {
        throw Error(Code::corrupt_input,
                    archive_->origin() + ": frame " + std::to_string(n) + " of " +
                        std::to_string(count) + ": '" + name + "' is missing",
                    name);
      };
      if (!fe.rgb) missing(rgb_dir + std::to_string(n) + ".jpg");
      if (!fe.depth) missing(depth_dir + std::to_string(n) + depth_ext);
      if (any_conf && !fe.conf) missing(rgb_dir + std::to_string(n) + ".conf");
      frames_[n] = fe;
    }
  }

  void inferDepthSizeFromFrame0(const ScanLimits& limits) {
    info_.depth_size_inferred = true;
    const ArchiveEntry& e = *frames_[0].depth;
    if (info_.format == ScanFormat::exr_jpg) {
      const ExrChannel m = decodeExr(e);
      info_.depth_width = m.width;
      info_.depth_height = m.height;
      return;
    }
    const std::uint64_t side = static_cast<std::uint64_t>(limits.max_image_side);
    const std::size_t cap =
        static_cast<std::size_t>(std::min<std::uint64_t>({limits.max_entry_bytes, side * side * 4,
                                                           limits.max_depth_pixels * 4}));
    std::vector<std::uint8_t> raw;
    try {
      raw = lzfseDecodeToVector(archive_->read(e), cap);
    } catch (const Error& err) {
      throw Error(Code::corrupt_input, e.name + ": " + err.what(), e.name);
    }
    int dw = 0, dh = 0;
    if (raw.size() % 4 != 0 ||
        !inferDepthSize(raw.size() / 4, info_.rgb_width, info_.rgb_height, dw, dh))
      throw Error(Code::corrupt_input,
                  e.name + ": metadata has no dw/dh and the " + std::to_string(raw.size()) +
                      "-byte depth buffer is not a float32 image with the RGB aspect " +
                      std::to_string(info_.rgb_width) + ":" + std::to_string(info_.rgb_height),
                  e.name);
    info_.depth_width = dw;
    info_.depth_height = dh;
  }

  void checkJpegSize(const std::vector<std::uint8_t>& jpeg, const ArchiveEntry& e,
                     const TjDecoder* decoder) const {
    TjDecoder local;
    const TjDecoder& d = decoder ? *decoder : local;
    int w = 0, h = 0, subsamp = 0, colorspace = 0;
    if (tjDecompressHeader3(d.get(), jpeg.data(), static_cast<unsigned long>(jpeg.size()), &w, &h,
                            &subsamp, &colorspace) != 0)
      throw Error(Code::corrupt_input,
                  e.name + " is not a JPEG: " + tjGetErrorStr2(d.get()), e.name);
    if (w != info_.rgb_width || h != info_.rgb_height)
      throw Error(Code::corrupt_input,
                  e.name + " is " + std::to_string(w) + "x" + std::to_string(h) +
                      " but the metadata says w x h = " + std::to_string(info_.rgb_width) + "x" +
                      std::to_string(info_.rgb_height),
                  e.name);
  }

  // `width` x `height`: the JPEG's size or one of libjpeg's scaled sizes of it (rgbScaledSize),
  // which tjDecompress2 then decodes at that scale.
  std::vector<std::uint8_t> decodeJpeg(const ArchiveEntry& e, int width, int height) const {
    const std::vector<std::uint8_t> jpeg = archive_->read(e);
    const TjDecoder d;
    checkJpegSize(jpeg, e, &d);
    std::vector<std::uint8_t> rgb(static_cast<std::size_t>(width) * height * 3);
    // Warnings count as failures: a truncated JPEG "decodes" to grey rows otherwise.
    if (tjDecompress2(d.get(), jpeg.data(), static_cast<unsigned long>(jpeg.size()), rgb.data(),
                      width, 0, height, TJPF_RGB,
                      TJFLAG_FASTDCT | TJFLAG_STOPONWARNING) != 0)
      throw Error(Code::corrupt_input, e.name + ": JPEG decode failed: " + tjGetErrorStr2(d.get()),
                  e.name);
    return rgb;
  }

  std::size_t depthPixels() const {
    return static_cast<std::size_t>(info_.depth_width) * info_.depth_height;
  }

  std::vector<float> decodeDepth(const ArchiveEntry& e) const {
    if (info_.format == ScanFormat::exr_jpg) {
      ExrChannel m = decodeExr(e);
      if (m.width != info_.depth_width || m.height != info_.depth_height)
        throw Error(Code::corrupt_input,
                    e.name + " is " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                        " but the depth size is " + std::to_string(info_.depth_width) + "x" +
                        std::to_string(info_.depth_height),
                    e.name);
      return std::move(m.values);
    }
    std::vector<float> depth(depthPixels());
    decodeLzfseExact(e, {reinterpret_cast<std::uint8_t*>(depth.data()), depth.size() * sizeof(float)},
                     "dw*dh*4 (float32 depth)");
    return depth;
  }

  std::vector<std::uint8_t> decodeConfidence(const ArchiveEntry& e) const {
    std::vector<std::uint8_t> conf(depthPixels());
    decodeLzfseExact(e, conf, "dw*dh (uint8 confidence)");
    for (const std::uint8_t c : conf)
      if (c > 2)
        throw Error(Code::corrupt_input,
                    e.name + ": confidence value " + std::to_string(c) + " (expected 0, 1 or 2)",
                    e.name);
    return conf;
  }

  void decodeLzfseExact(const ArchiveEntry& e, std::span<std::uint8_t> out,
                        const char* what) const {
    const std::vector<std::uint8_t> compressed = archive_->read(e);
    std::size_t got = 0;
    const std::string expected = std::to_string(out.size()) + " = " + what + " for " +
                                 std::to_string(info_.depth_width) + "x" +
                                 std::to_string(info_.depth_height);
    try {
      got = lzfseDecode(compressed, out);
    } catch (const Error& err) {
      if (err.code() == Code::payload_too_large)
        throw Error(Code::corrupt_input,
                    e.name + ": decodes to more than the expected " + expected + " bytes", e.name);
      throw Error(Code::corrupt_input, e.name + ": " + err.what(), e.name);
    }
    if (got != out.size())
      throw Error(Code::corrupt_input,
                  e.name + ": decodes to " + std::to_string(got) + " bytes, expected " + expected,
                  e.name);
  }

  ExrChannel decodeExr(const ArchiveEntry& e) const {
    const std::vector<std::uint8_t> bytes = archive_->read(e);
    const std::string channel = exrSingleChannel(bytes, e.name);
    return decodeExrChannel(bytes, channel, e.name, max_exr_pixels_);
  }

  std::unique_ptr<Archive> archive_;
  std::size_t max_exr_pixels_ = 0;  // max_image_side squared
  std::string prefix_;
  ScanInfo info_;
  std::vector<FrameEntries> frames_;
  std::vector<std::string> extras_;
};

}  // namespace

std::unique_ptr<Scan> openScan(const std::filesystem::path& path, const ScanLimits& limits) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status))
    throw Error(Code::not_found, "no such scan file or folder: " + path.string());
  std::unique_ptr<Archive> archive;
  if (std::filesystem::is_directory(status)) {
    archive = openFolderArchive(path, limits);
  } else {
    if (!looksLikeZip(path))
      throw Error(Code::corrupt_input,
                  path.filename().string() +
                      " is not a zip file (neither a Record3D .r3d nor a zipped EXR + JPG export)");
    archive = openZipArchive(path, limits);
  }
  const Layout layout = findLayout(*archive);
  return std::make_unique<Record3dScan>(std::move(archive), layout, limits);
}

void forEachFrame(const Scan& scan, std::size_t first, std::size_t count, ThreadPool& pool,
                  const FrameParts& parts, const std::function<void(Frame&&)>& sink) {
  const std::size_t total = scan.info().frame_count;
  if (first > total || count > total - first)
    throw Error(Code::invalid_argument,
                "frames " + std::to_string(first) + "+" + std::to_string(count) +
                    " are out of range (the scan has " + std::to_string(total) + " frames)",
                "frame");
  pool.parallelFor(count, [&](std::size_t i) { sink(scan.frame(first + i, parts)); });
}

std::vector<Frame> decodeFrames(const Scan& scan, std::size_t first, std::size_t count,
                                ThreadPool& pool, const FrameParts& parts) {
  std::vector<Frame> frames(count);
  forEachFrame(scan, first, count, pool, parts,
               [&](Frame&& f) { frames[f.index - first] = std::move(f); });
  return frames;
}

}  // namespace okrobot::scan
