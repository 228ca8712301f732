#pragma once
/// OWL-ViT's post-processing, in plain C++ (no LibTorch): per-box score and label from the query
/// logits, boxes from normalised centre/size to pixel corners, a score threshold and
/// class-agnostic non-maximum suppression.

#include <vector>

#include "engine/perception/perception.h"

namespace okrobot::perception {

/// One kept box.
struct Detection {
  int index = 0;      ///< row in the model's outputs (which of the N boxes; picks its class embedding)
  int label = 0;      ///< argmax over queries of the logits (first one on ties)
  float score = 0;    ///< sigmoid of the largest logit
  BoxPx box;          ///< corners in pixels of the original image, not clipped (as Hugging Face does)
};

/// How to turn raw outputs into detections.
struct DecodeOptions {
  float score_threshold = 0.15f;  ///< keep boxes scoring strictly above this (perception.score_threshold)
  float nms_iou = 0.3f;           ///< drop a box overlapping a better kept one by IoU > this; >= 1 = no NMS
  int image_width = 0;            ///< original image size the normalised boxes are scaled to, pixels
  int image_height = 0;           ///< (height of that image)
};

/// Intersection over union of two boxes (0 when either is empty).
float boxIou(const BoxPx& a, const BoxPx& b) noexcept;

/// Greedy NMS: indices into `boxes`, best score first; a box is kept when its IoU with every box
/// kept before it is <= `iou_threshold`. Ties in score keep the lower index first.
std::vector<int> nonMaxSuppression(const std::vector<BoxPx>& boxes, const std::vector<float>& scores,
                                   float iou_threshold);

/// `logits`: n x queries row-major; `boxes_cxcywh`: n x 4 (cx, cy, w, h in 0..1 of the image).
/// score = sigmoid(max logit), label = argmax; corners = (cx -+ w/2, cy -+ h/2) times the image
/// size; then the threshold and NMS. Result ordered by score, best first.
std::vector<Detection> decodeDetections(const float* logits, const float* boxes_cxcywh, int n, int queries,
                                        const DecodeOptions& options);

}  // namespace okrobot::perception
