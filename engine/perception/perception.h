#pragma once
/// Perception interfaces: a Detector finds object instances in a posed RGB-D image, a TextEncoder
/// turns text into the embedding space the Detector's instance embeddings live in. Backends bundle
/// the two and are chosen by name (`perception.backend`) from backendRegistry(). Mapping and
/// query depend on this header only, never on a backend.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "engine/core/config.h"
#include "engine/core/registry.h"
#include "engine/core/rgbd_image.h"
#include "engine/core/stop_token.h"

namespace okrobot::perception {

/// An axis-aligned box in RGB pixels: [x0, x1) x [y0, y1).
struct BoxPx {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  float width() const noexcept { return x1 - x0; }
  float height() const noexcept { return y1 - y0; }
};

/// One object instance found in one image. A plain value.
struct Instance {
  std::string label;               ///< the prompt (label) it matched, as given in the prompts
  int label_index = -1;            ///< index of `label` in the detector's prompts; -1 if none
  float score = 0;                 ///< detector confidence, 0..1
  BoxPx box;                       ///< in RGB pixels of the image
  /// 1 = object, 0 = not, row-major at the image's DEPTH resolution (depthPixels() bytes), so
  /// mapping can take the depth of each mask pixel directly.
  std::vector<std::uint8_t> mask;
  /// L2-normalised, BackendInfo::embedding_dim floats (the space TextEncoder::encode maps into).
  std::vector<float> embedding;
};

/// What a map records about the perception that built it; a query must use the same encoder.
struct BackendInfo {
  std::string backend;      ///< registry name: labels | torch | none
  std::string model_id;     ///< e.g. "lexical-ngram-v1", "owlvit-base-patch32" (from the model files)
  int embedding_dim = 0;    ///< 0 for geometry-only backends
  bool semantic = false;    ///< false: no detector, no text encoder (the none backend)
};

/// Text -> embedding. Thread-safe.
class TextEncoder {
 public:
  virtual ~TextEncoder() = default;
  /// L2-normalised embedding of `text` (info().embedding_dim floats). Deterministic.
  virtual std::vector<float> encode(std::string_view text) const = 0;
  virtual BackendInfo info() const = 0;
};

/// Image -> instances. Thread-safe: detect() may run concurrently on many frames.
class Detector {
 public:
  virtual ~Detector() = default;
  /// The instances in `image`. `frame_key` identifies the frame (scan frame index, camera sequence)
  /// so that seeded randomness (the labels backend's realism) is the same for a frame whatever
  /// the thread or the order frames are processed in. Throws Error(Code::canceled) when stopped,
  /// Error(Code::perception_unavailable) when the image lacks what the backend needs.
  virtual std::vector<Instance> detect(const RgbdImage& image, std::uint64_t frame_key,
                                       const StopToken& stop = {}) const = 0;
  /// The prompts (labels) instances refer to by label_index.
  virtual const std::vector<std::string>& prompts() const = 0;
  /// Whether detect() reads the RGB pixels. False: it reads only their size (to give boxes in
  /// RGB pixels), so a caller may hand it an image whose RGB was decoded at a reduced scale and
  /// scale the boxes back.
  virtual bool readsRgbPixels() const { return true; }
};

/// What a detector may use besides the images.
struct DetectorContext {
  /// Labels to look for. Empty = the backend's default list (torch: preprocess.json's
  /// default_prompts, else a ScanNet-200-style household list; labels: every label of the scene
  /// plus the siblings it may be confused with).
  std::vector<std::string> prompts;
  /// The text of a synthetic scan's `okrobot/scene.json` (ground truth: instance id -> label), or
  /// empty for real scans. Only the labels backend reads it.
  std::string scene_json;
  /// Seed of the labels backend's realism (same seed, same detections).
  std::uint64_t seed = 1;
};

/// A perception backend: its identity, its text encoder and detectors for image sources.
class Backend {
 public:
  virtual ~Backend() = default;
  virtual BackendInfo info() const = 0;
  /// The text encoder; nullptr for geometry-only backends (none).
  virtual const TextEncoder* textEncoder() const = 0;
  /// A detector for images of one source (a scan, the head camera). nullptr for geometry-only
  /// backends. Throws Error(Code::perception_unavailable) when this backend cannot run on that
  /// source (labels without scene_json), naming the backends that would work.
  virtual std::unique_ptr<Detector> makeDetector(const DetectorContext& context) const = 0;
};

/// The backends by name (config key perception.backend): labels, torch, none. Built once;
/// read-only and thread-safe afterwards.
using BackendRegistry = Registry<Backend, const PerceptionConfig&>;
const BackendRegistry& backendRegistry();

/// Builds `config.backend` from backendRegistry(); throws Error(Code::invalid_config) listing the
/// registered names for an unknown one, and whatever the backend throws for bad files
/// (torch: Error(Code::invalid_config) naming perception.model_dir).
std::unique_ptr<Backend> makeBackend(const PerceptionConfig& config);

/// Cosine similarity of two L2-normalised embeddings (their dot product); 0 for a size mismatch.
float similarity(const std::vector<float>& a, const std::vector<float>& b) noexcept;

}  // namespace okrobot::perception
