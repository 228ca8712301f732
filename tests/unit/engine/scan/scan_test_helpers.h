#pragma once
// Shared helpers of the scan unit tests: synthetic frames, scans written with R3dWriter, and ZIP
// rewriting to build broken files at test time.

#include <gtest/gtest.h>
#include <zip.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/frame.h"
#include "engine/scan/lzfse.h"
#include "engine/scan/r3d_writer.h"
#include "engine/scan/scan.h"

namespace okrobot::scan::testing {

inline std::filesystem::path sharedDir() { return OKROBOT_SHARED_DIR; }

inline std::filesystem::path record3dDir() { return sharedDir() / "testdata" / "record3d"; }

#define OKROBOT_REQUIRE_SHARED(file)                                                         \
  do {                                                                                       \
    if (!std::filesystem::exists(file))                                                      \
      GTEST_SKIP() << "shared test data not found: " << (file) << " (set OKROBOT_SHARED_DIR)"; \
  } while (0)

/// True when lzfseEncode supports `encoding` (the codec lands encodings one by one).
inline bool encodingAvailable(LzfseEncoding encoding) {
  const std::vector<std::uint8_t> probe(64, 7);
  try {
    lzfseEncode(probe, encoding);
    return true;
  } catch (const Error& e) {
    if (e.code() == Code::not_implemented) return false;
    throw;
  }
}

inline const char* encodingName(LzfseEncoding e) {
  switch (e) {
    case LzfseEncoding::stored: return "stored";
    case LzfseEncoding::lzvn: return "lzvn";
    case LzfseEncoding::lzfse: return "lzfse";
  }
  return "?";
}

/// A fresh temporary folder per test, removed at the end.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("okrobot_scan_") + (info ? info->test_suite_name() : "x") + "_" +
                       (info ? info->name() : "y");
    for (char& c : name)
      if (c == '/') c = '_';
    path_ = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// A smooth synthetic frame: RGB gradient, depth 0.5..~1.5 m, confidence (x + y + i) % 3, a camera
/// moving along +x while yawing, intrinsics at depth resolution.
inline Frame makeFrame(std::size_t i, int rgb_w, int rgb_h, int depth_w, int depth_h, bool conf) {
  Frame f;
  f.index = i;
  f.timestamp = static_cast<double>(i) / 60.0;
  f.rgb_width = rgb_w;
  f.rgb_height = rgb_h;
  f.rgb.resize(static_cast<std::size_t>(rgb_w) * rgb_h * 3);
  for (int y = 0; y < rgb_h; ++y)
    for (int x = 0; x < rgb_w; ++x) {
      std::uint8_t* p = &f.rgb[(static_cast<std::size_t>(y) * rgb_w + x) * 3];
      p[0] = static_cast<std::uint8_t>(255 * x / rgb_w);
      p[1] = static_cast<std::uint8_t>(255 * y / rgb_h);
      p[2] = static_cast<std::uint8_t>((40 * i) % 256);
    }
  f.depth_width = depth_w;
  f.depth_height = depth_h;
  f.depth.resize(static_cast<std::size_t>(depth_w) * depth_h);
  for (int y = 0; y < depth_h; ++y)
    for (int x = 0; x < depth_w; ++x)
      f.depth[static_cast<std::size_t>(y) * depth_w + x] =
          0.5f + 0.003f * static_cast<float>(x) + 0.002f * static_cast<float>(y) + 0.01f * i;
  if (conf) {
    f.confidence.resize(f.depth.size());
    for (std::size_t p = 0; p < f.confidence.size(); ++p)
      f.confidence[p] = static_cast<std::uint8_t>((p + i) % 3);
  }
  f.K << 0.9 * depth_w, 0, 0.5 * depth_w, 0, 0.9 * depth_w, 0.5 * depth_h, 0, 0, 1;
  f.T_world_camera = Eigen::Isometry3d::Identity();
  f.T_world_camera.linear() = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
  f.T_world_camera.translation() = Eigen::Vector3d(0.1 * i, 0.02 * i, -0.03 * i);
  return f;
}

struct SynthScanSpec {
  std::size_t frames = 3;
  int rgb_w = 96, rgb_h = 128, depth_w = 48, depth_h = 64;
  bool confidence = true;
  R3dWriterOptions options;
};

/// Write a scan with R3dWriter; returns the frames given to it.
inline std::vector<Frame> writeSynthScan(const std::filesystem::path& path, const SynthScanSpec& spec) {
  R3dWriter writer(path, spec.options);
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < spec.frames; ++i) {
    frames.push_back(makeFrame(i, spec.rgb_w, spec.rgb_h, spec.depth_w, spec.depth_h,
                               spec.confidence && !spec.options.faceid));
    writer.addFrame(frames.back());
  }
  writer.close();
  return frames;
}

/// All entries of a ZIP, by name (in archive order in `order`).
struct ZipContents {
  std::vector<std::string> order;
  std::map<std::string, std::vector<std::uint8_t>> bytes;
};

inline ZipContents readZip(const std::filesystem::path& path) {
  ZipContents out;
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!z) throw std::runtime_error("readZip: cannot open " + path.string());
  const zip_int64_t n = zip_get_num_entries(z, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st);
    std::vector<std::uint8_t> data(st.size);
    zip_file_t* f = zip_fopen_index(z, static_cast<zip_uint64_t>(i), 0);
    if (st.size) zip_fread(f, data.data(), st.size);
    zip_fclose(f);
    out.order.push_back(st.name);
    out.bytes[st.name] = std::move(data);
  }
  zip_discard(z);
  return out;
}

/// Write `entries` (name -> bytes, in the given order) as a ZIP; `deflate` picks the method.
inline void writeZip(const std::filesystem::path& path,
                     const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& entries,
                     bool deflate = true) {
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!z) throw std::runtime_error("writeZip: cannot create " + path.string());
  for (const auto& [name, data] : entries) {
    zip_source_t* src = zip_source_buffer(z, data.data(), data.size(), 0);
    const zip_int64_t idx = zip_file_add(z, name.c_str(), src, ZIP_FL_ENC_UTF_8 | ZIP_FL_OVERWRITE);
    if (idx < 0) throw std::runtime_error("writeZip: cannot add " + name + ": " + zip_strerror(z));
    zip_set_file_compression(z, static_cast<zip_uint64_t>(idx), deflate ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 9);
  }
  if (zip_close(z) != 0) throw std::runtime_error("writeZip: cannot write " + path.string());
}

/// Copy the ZIP `src` to `dst`, letting `edit` change (return new bytes), drop (return nullopt)
/// or keep (return the input) each entry, then append `extra` entries.
inline void rewriteZip(
    const std::filesystem::path& src, const std::filesystem::path& dst,
    const std::function<std::optional<std::vector<std::uint8_t>>(const std::string&,
                                                                 const std::vector<std::uint8_t>&)>& edit,
    const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& extra = {}) {
  const ZipContents in = readZip(src);
  std::vector<std::pair<std::string, std::vector<std::uint8_t>>> out;
  for (const std::string& name : in.order) {
    auto changed = edit(name, in.bytes.at(name));
    if (changed) out.emplace_back(name, std::move(*changed));
  }
  for (const auto& e : extra) out.push_back(e);
  writeZip(dst, out);
}

inline std::vector<std::uint8_t> bytesOf(const std::string& text) {
  return std::vector<std::uint8_t>(text.begin(), text.end());
}

inline std::string textOf(const std::vector<std::uint8_t>& bytes) {
  return std::string(bytes.begin(), bytes.end());
}

/// Run openScan (and, when `frame` is set, decode that frame) and return the Error it throws.
inline std::optional<Error> scanError(const std::filesystem::path& path, const ScanLimits& limits = {},
                                      std::optional<std::size_t> frame = std::nullopt) {
  try {
    const auto scan = openScan(path, limits);
    if (frame) scan->frame(*frame);
  } catch (const Error& e) {
    return e;
  }
  return std::nullopt;
}

}  // namespace okrobot::scan::testing
