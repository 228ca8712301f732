#pragma once
/// The contents of perception.model_dir as the torch backend reads them: `preprocess.json`
/// (written by scripts/export_models.py from the Hugging Face processor's own config) names the
/// model files and holds every preprocessing value. No LibTorch here.
///
/// preprocess.json, format "okrobot-perception-models/1":
/// {
///   "format": "okrobot-perception-models/1",
///   "model_id": "google/owlvit-base-patch32",     // recorded in maps (BackendInfo::model_id)
///   "embedding_dim": 512,                          // D of text_embeds and class_embeds
///   "prompt_template": "a photo of {}",            // "{}" is replaced by the label / query text
///   "default_prompts": ["mug", ...],               // optional: labels when a map asks for none
///   "detector": {"file": "owlvit_detector.pt", "nms_iou": 0.3, "image": IMAGE},
///   "text": {"file": "owlvit_text.pt", "vocab": "vocab.json", "merges": "merges.txt",
///            "max_length": 16, "pad_token_id": 0, "bos_token": "<|startoftext|>",
///            "eos_token": "<|endoftext|>"},
///   "sam": null | {"file": "sam_box_to_mask.pt", "mask_threshold": 0.0, "image": IMAGE}
/// }
/// IMAGE = {"resize": {"height": 768, "width": 768} | {"longest_edge": 1024},
///          "resample": "bicubic" | "bilinear", "center_crop": null | {"height": H, "width": W},
///          "rescale_factor": 0.00392156862745098 | null, "mean": [r, g, b] | null,
///          "std": [r, g, b] | null, "pad": null | {"height": H, "width": W}}

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/perception/clip_tokenizer.h"
#include "engine/perception/image_preprocess.h"

namespace okrobot::perception {

/// Name of the manifest inside perception.model_dir.
inline constexpr const char* kPreprocessJson = "preprocess.json";

/// The optional box -> mask model.
struct SamFiles {
  std::filesystem::path model;   ///< TorchScript file (absolute)
  ImagePreprocessing image;      ///< its input: longest edge, ImageNet mean/std, padding
  float mask_threshold = 0.0f;   ///< mask logit above this = object
};

/// Everything in preprocess.json, with file names resolved against the folder.
struct ModelFiles {
  std::filesystem::path dir;            ///< perception.model_dir
  std::string model_id;                 ///< BackendInfo::model_id, e.g. "google/owlvit-base-patch32"
  int embedding_dim = 0;                ///< D of text_embeds and class_embeds
  std::string prompt_template;          ///< contains "{}"
  std::vector<std::string> default_prompts;  ///< may be empty
  std::filesystem::path detector;       ///< TorchScript image + class/box heads
  ImagePreprocessing detector_image;    ///< the detector's input preprocessing
  float nms_iou = 0.3f;                 ///< class-agnostic NMS threshold
  std::filesystem::path text;           ///< TorchScript text encoder
  std::filesystem::path vocab, merges;  ///< the tokenizer's files
  ClipTokenizerOptions tokenizer;       ///< max_length, pad id, special tokens
  std::optional<SamFiles> sam;          ///< absent: masks are the boxes

  /// The prompt for one label: prompt_template with "{}" replaced by `label`.
  std::string prompt(const std::string& label) const;
};

/// Reads `dir`/preprocess.json and checks that every file it names exists. Throws
/// Error(Code::invalid_config, field "perception.model_dir") with the key or file at fault:
/// empty dir, missing or malformed JSON, wrong format, a missing key, a value of the wrong type or
/// out of range, a missing file.
ModelFiles loadModelFiles(const std::filesystem::path& dir);

}  // namespace okrobot::perception
