#pragma once
/// perception.backend: torch. TorchScript OWL-ViT (and optionally a SAM-style box -> mask model)
/// exported by scripts/export_models.py, run through LibTorch. This header names no torch type:
/// LibTorch is included by torch_backend.cpp only.
///
/// perception.model_dir holds (names fixed by preprocess.json, which the export script writes):
///   preprocess.json      format "okrobot-perception-models/1": model id, file names and every
///                        preprocessing value (image size, resample filter, rescale, mean, std,
///                        tokenizer max_length, pad / bos / eos ids, prompt template)
///   detector (.pt)       forward(pixel_values f32[1,3,H,W], query_embeds f32[Q,D])
///                          -> (logits f32[1,N,Q], pred_boxes f32[1,N,4] normalised cx,cy,w,h,
///                              class_embeds f32[1,N,D])
///   text encoder (.pt)   forward(input_ids i64[Q,L], attention_mask i64[Q,L]) -> text_embeds f32[Q,D]
///   vocab.json, merges.txt  the CLIP byte-level BPE tokenizer (ClipTokenizer)
///   sam (.pt, optional)  forward(pixel_values f32[1,3,S,S], boxes f32[1,B,4] x0,y0,x1,y1 in resized
///                          input pixels) -> mask_logits f32[1,B,h,w] over the padded S x S input

#include <memory>

#include "engine/perception/perception.h"

namespace okrobot::perception {

/// Loads the models of config.model_dir on config.device (cpu | cuda). Throws
/// Error(Code::invalid_config, field "perception.model_dir") when a file is missing or malformed
/// or a model does not have the expected inputs and outputs, and Error(Code::invalid_config,
/// field "perception.device") for cuda when LibTorch has no usable CUDA device.
std::unique_ptr<Backend> makeTorchBackend(const PerceptionConfig& config);

}  // namespace okrobot::perception
