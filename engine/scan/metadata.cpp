#include "engine/scan/metadata.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/core/json_io.h"

namespace okrobot::scan {

namespace {

using nlohmann::json;

class Checker {
 public:
  explicit Checker(std::string entry) : entry_(std::move(entry)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    throw Error(Code::corrupt_input, entry_ + ": key '" + key + "' " + why, key);
  }

  static std::string typeOf(const json& j) { return j.type_name(); }

  const json& require(const json& root, const std::string& key) const {
    const auto it = root.find(key);
    if (it == root.end()) fail(key, "is missing");
    return *it;
  }

  double number(const json& j, const std::string& key) const {
    if (!j.is_number()) fail(key, "must be a number, got " + typeOf(j));
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(key, "must be finite");
    return v;
  }

  int positiveInt(const json& j, const std::string& key, int max_value) const {
    if (!j.is_number()) fail(key, "must be a positive integer, got " + typeOf(j));
    const double v = j.get<double>();
    if (!std::isfinite(v) || v != std::floor(v) || v < 1 || v > max_value)
      fail(key, "must be an integer in 1.." + std::to_string(max_value) + ", got " + quoteInput(dumpJson(j)));
    return static_cast<int>(v);
  }

  template <std::size_t N>
  std::array<double, N> fixedArray(const json& j, const std::string& key) const {
    if (!j.is_array()) fail(key, "must be an array of " + std::to_string(N) + " numbers, got " + typeOf(j));
    if (j.size() != N)
      fail(key, "must have " + std::to_string(N) + " numbers, has " + std::to_string(j.size()));
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) {
      if (!j[i].is_number()) fail(key, "[" + std::to_string(i) + "] must be a number, got " + typeOf(j[i]));
      out[i] = j[i].get<double>();
      // JSON cannot spell NaN, but nlohmann may read huge literals as inf.
      if (!std::isfinite(out[i])) fail(key, "[" + std::to_string(i) + "] is not finite");
    }
    return out;
  }

  template <std::size_t N>
  std::vector<std::array<double, N>> arrayOfArrays(const json& j, const std::string& key) const {
    if (!j.is_array()) fail(key, "must be an array, got " + typeOf(j));
    std::vector<std::array<double, N>> out;
    out.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i)
      out.push_back(fixedArray<N>(j[i], key + "[" + std::to_string(i) + "]"));
    return out;
  }

 private:
  std::string entry_;
};

}  // namespace

Record3dMetadata parseRecord3dMetadata(std::span<const std::uint8_t> bytes,
                                       const std::string& entry_name, int max_image_side) {
  // Bounded: Record3D's metadata is 2 levels deep; a value nested 200k levels must be refused while
  // parsing, before anything recurses over it. Syntax errors, numbers like 1e999 that overflow and
  // invalid UTF-8 are refused here too.
  const json root = parseJsonBounded(
      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), entry_name,
      {.max_bytes = bytes.size(), .max_depth = 16}, static_cast<int>(Code::corrupt_input));
  const Checker c(entry_name);
  if (!root.is_object())
    throw Error(Code::corrupt_input, entry_name + " must be a JSON object, got " + root.type_name(),
                entry_name);

  Record3dMetadata m;
  m.w = c.positiveInt(c.require(root, "w"), "w", max_image_side);
  m.h = c.positiveInt(c.require(root, "h"), "h", max_image_side);
  const bool has_dw = root.contains("dw"), has_dh = root.contains("dh");
  if (has_dw != has_dh) c.fail(has_dw ? "dh" : "dw", "is missing while its partner is present");
  if (has_dw) {
    m.dw = c.positiveInt(root["dw"], "dw", max_image_side);
    m.dh = c.positiveInt(root["dh"], "dh", max_image_side);
  }
  m.K = c.fixedArray<9>(c.require(root, "K"), "K");
  if (m.K[0] <= 0 || m.K[4] <= 0) c.fail("K", "must have positive focal lengths (K[0], K[4])");
  if (root.contains("perFrameIntrinsicCoeffs")) {
    m.per_frame_intrinsics = c.arrayOfArrays<4>(root["perFrameIntrinsicCoeffs"], "perFrameIntrinsicCoeffs");
    m.has_per_frame_intrinsics = true;
    for (std::size_t i = 0; i < m.per_frame_intrinsics.size(); ++i)
      if (m.per_frame_intrinsics[i][0] <= 0 || m.per_frame_intrinsics[i][1] <= 0)
        c.fail("perFrameIntrinsicCoeffs[" + std::to_string(i) + "]", "must have positive fx, fy");
  }
  m.poses = c.arrayOfArrays<7>(c.require(root, "poses"), "poses");
  for (std::size_t i = 0; i < m.poses.size(); ++i) {
    const auto& p = m.poses[i];
    const double norm = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]);
    if (norm < 1e-6) c.fail("poses[" + std::to_string(i) + "]", "has a zero quaternion");
  }
  if (root.contains("frameTimestamps")) {
    const json& ts = root["frameTimestamps"];
    if (!ts.is_array()) c.fail("frameTimestamps", "must be an array, got " + std::string(ts.type_name()));
    m.timestamps.reserve(ts.size());
    for (std::size_t i = 0; i < ts.size(); ++i)
      m.timestamps.push_back(c.number(ts[i], "frameTimestamps[" + std::to_string(i) + "]"));
    m.has_timestamps = true;
  }
  m.fps = c.number(c.require(root, "fps"), "fps");
  if (m.fps <= 0 || m.fps > 1000) c.fail("fps", "must be in (0, 1000], got " + quoteInput(dumpJson(root["fps"])));
  if (root.contains("cameraType")) {
    const json& ct = root["cameraType"];
    if (!ct.is_number_integer() || (ct.get<int>() != 0 && ct.get<int>() != 1))
      c.fail("cameraType", "must be 0 (FaceID) or 1 (LiDAR), got " + quoteInput(dumpJson(ct)));
    m.camera_type = ct.get<int>();
  }
  return m;
}

}  // namespace okrobot::scan
