#pragma once
/// perception.backend: labels. For synthetic homes only: instances come from the scan's ground
/// truth (instance-id images + okrobot/scene.json), text from the lexical n-gram encoder. So that
/// a benchmark on it is not a lookup table, realism knobs (on by default) make it err the way a
/// detector does: it misses instances, confuses siblings (mug/cup), gets mask borders wrong and
/// is unsure of its scores. Colours are never read from ground truth.

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/perception/lexical_encoder.h"
#include "engine/perception/perception.h"
#include "engine/perception/scene_labels.h"

namespace okrobot::perception {

/// How wrong the labels detector is on purpose. Every draw is seeded by (seed, frame key,
/// instance id) only, so detections do not depend on threads or frame order.
struct LabelsRealism {
  double miss_rate = 0.15;      ///< probability an instance is left out of a frame, 0..1
  double confusion_rate = 0.05; ///< probability its label becomes a sibling present in the prompts, 0..1
  int mask_jitter_px = 2;       ///< masks eroded or dilated (50/50) by 0..this many depth pixels (square element), 0..8
  double score_jitter = 0.1;    ///< scores uniform in (1 - score_jitter, 1], 0..0.9

  /// The knobs of `config` (perception.miss_rate, ...), checked: a value out of range throws
  /// Error(Code::invalid_config) naming its key.
  static LabelsRealism fromConfig(const PerceptionConfig& config);
  /// No errors at all: every instance, true labels, exact masks, score 1.
  static LabelsRealism exact() { return {0.0, 0.0, 0, 0.0}; }
};

/// Ground-truth detector over one synthetic source. Thread-safe (detect is const and keeps no state).
class LabelsDetector final : public Detector {
 public:
  /// `prompts` empty = every detectable label of `scene` plus the siblings it can be confused
  /// with (sorted). Instances whose (possibly confused) label is not among the prompts are not
  /// reported: the detector was not asked for them.
  LabelsDetector(SceneLabels scene, std::vector<std::string> prompts, LabelsRealism realism, std::uint64_t seed);

  /// One instance per detectable ground-truth id in `image.instance_ids` (ascending id) that
  /// survives the miss draw and whose jittered mask is not empty. Mask at depth resolution, box
  /// = the mask's bounding box in RGB pixels (depth pixels scaled by rgb/depth size; depth pixels
  /// when the image has no RGB size), embedding = the lexical encoding of the label.
  /// Throws Error(Code::perception_unavailable) when the image has no instance ids,
  /// Error(Code::invalid_argument) when their count is not depthPixels(), Error(Code::corrupt_input)
  /// for an id that scene.json does not list, Error(Code::canceled/timeout) when `stop` is set.
  std::vector<Instance> detect(const RgbdImage& image, std::uint64_t frame_key,
                               const StopToken& stop = {}) const override;
  /// The prompts instances refer to by label_index (the constructor's, or the default list).
  const std::vector<std::string>& prompts() const override { return prompts_; }
  /// False: masks and labels come from the instance ids; the RGB gives only the boxes' scale.
  bool readsRgbPixels() const override { return false; }

 private:
  SceneLabels scene_;
  std::vector<std::string> prompts_;
  std::unordered_map<std::string, int> prompt_index_;
  std::vector<std::vector<float>> prompt_embeddings_;  ///< per prompt, LexicalEncoder
  LabelsRealism realism_;
  std::uint64_t seed_;
};

/// The labels backend: BackendInfo{"labels", "lexical-ngram-v1", 256, true}.
class LabelsBackend final : public Backend {
 public:
  /// Reads the realism knobs (LabelsRealism::fromConfig).
  explicit LabelsBackend(const PerceptionConfig& config);
  /// {"labels", "lexical-ngram-v1", 256, true}.
  BackendInfo info() const override { return encoder_.info(); }
  /// The lexical encoder (lives as long as the backend).
  const TextEncoder* textEncoder() const override { return &encoder_; }
  /// A LabelsDetector over context.scene_json. Throws Error(Code::perception_unavailable) when
  /// scene_json is empty (a real scan) naming the backends that work there (torch, none), and
  /// Error(Code::corrupt_input) for a malformed scene.json.
  std::unique_ptr<Detector> makeDetector(const DetectorContext& context) const override;

 private:
  LabelsRealism realism_;
  LexicalEncoder encoder_;
};

}  // namespace okrobot::perception
