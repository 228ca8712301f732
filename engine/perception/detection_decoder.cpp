#include "engine/perception/detection_decoder.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace okrobot::perception {

float boxIou(const BoxPx& a, const BoxPx& b) noexcept {
  const float area_a = std::max(0.0f, a.width()) * std::max(0.0f, a.height());
  const float area_b = std::max(0.0f, b.width()) * std::max(0.0f, b.height());
  if (area_a <= 0 || area_b <= 0) return 0.0f;
  const float iw = std::min(a.x1, b.x1) - std::max(a.x0, b.x0);
  const float ih = std::min(a.y1, b.y1) - std::max(a.y0, b.y0);
  if (iw <= 0 || ih <= 0) return 0.0f;
  const float inter = iw * ih;
  return inter / (area_a + area_b - inter);
}

std::vector<int> nonMaxSuppression(const std::vector<BoxPx>& boxes, const std::vector<float>& scores,
                                   float iou_threshold) {
  std::vector<int> order(boxes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b]; });
  std::vector<int> kept;
  for (const int i : order) {
    bool keep = true;
    if (iou_threshold < 1.0f)
      for (const int k : kept)
        if (boxIou(boxes[i], boxes[k]) > iou_threshold) {
          keep = false;
          break;
        }
    if (keep) kept.push_back(i);
  }
  return kept;
}

std::vector<Detection> decodeDetections(const float* logits, const float* boxes_cxcywh, int n, int queries,
                                        const DecodeOptions& o) {
  std::vector<Detection> candidates;
  if (queries <= 0) return candidates;
  for (int i = 0; i < n; ++i) {
    const float* row = logits + static_cast<std::size_t>(i) * queries;
    const int label = static_cast<int>(std::max_element(row, row + queries) - row);
    const float score = 1.0f / (1.0f + std::exp(-row[label]));
    if (!(score > o.score_threshold)) continue;
    const float* b = boxes_cxcywh + static_cast<std::size_t>(i) * 4;
    Detection d;
    d.index = i;
    d.label = label;
    d.score = score;
    d.box = {(b[0] - 0.5f * b[2]) * o.image_width, (b[1] - 0.5f * b[3]) * o.image_height,
             (b[0] + 0.5f * b[2]) * o.image_width, (b[1] + 0.5f * b[3]) * o.image_height};
    candidates.push_back(d);
  }
  std::vector<BoxPx> boxes;
  std::vector<float> scores;
  for (const auto& d : candidates) {
    boxes.push_back(d.box);
    scores.push_back(d.score);
  }
  std::vector<Detection> out;
  for (const int k : nonMaxSuppression(boxes, scores, o.nms_iou)) out.push_back(candidates[static_cast<std::size_t>(k)]);
  return out;
}

}  // namespace okrobot::perception
