// OWL-ViT post-processing on outputs made by hand: score, label, corners, threshold, NMS.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/perception/detection_decoder.h"

namespace okrobot::perception {
namespace {

TEST(DecodeDetections, ScoresLabelsCornersThresholdAndNms) {
  // 3 boxes x 2 queries.
  const std::vector<float> logits = {0.0f, 2.0f,    // label 1, sigmoid(2) = 0.880797
                                     1.0f, -1.0f,   // label 0, sigmoid(1) = 0.731059
                                     -3.0f, -2.0f}; // best -2: sigmoid = 0.119203 < 0.15
  // cx, cy, w, h normalised; image 100 x 50.
  const std::vector<float> boxes = {0.5f, 0.5f, 0.2f, 0.4f,    // (40, 15) - (60, 35)
                                    0.52f, 0.5f, 0.2f, 0.4f,   // (42, 15) - (62, 35): IoU 360 / 440
                                    0.1f, 0.1f, 0.1f, 0.1f};
  DecodeOptions o;
  o.score_threshold = 0.15f;
  o.nms_iou = 0.9f;
  o.image_width = 100;
  o.image_height = 50;
  auto d = decodeDetections(logits.data(), boxes.data(), 3, 2, o);
  ASSERT_EQ(d.size(), 2u) << "box 2 is under the threshold; IoU 0.818 < 0.9 keeps both";
  EXPECT_EQ(d[0].index, 0);
  EXPECT_EQ(d[0].label, 1);
  EXPECT_NEAR(d[0].score, 1.0 / (1.0 + std::exp(-2.0)), 1e-6);
  EXPECT_NEAR(d[0].box.x0, 40.0f, 1e-4);
  EXPECT_NEAR(d[0].box.y0, 15.0f, 1e-4);
  EXPECT_NEAR(d[0].box.x1, 60.0f, 1e-4);
  EXPECT_NEAR(d[0].box.y1, 35.0f, 1e-4);
  EXPECT_EQ(d[1].index, 1);
  EXPECT_EQ(d[1].label, 0);
  EXPECT_NEAR(boxIou(d[0].box, d[1].box), 360.0 / 440.0, 1e-5);

  o.nms_iou = 0.3f;
  d = decodeDetections(logits.data(), boxes.data(), 3, 2, o);
  ASSERT_EQ(d.size(), 1u) << "NMS drops the weaker overlapping box";
  EXPECT_EQ(d[0].index, 0);

  o.score_threshold = 0.9f;
  EXPECT_TRUE(decodeDetections(logits.data(), boxes.data(), 3, 2, o).empty());
  o.score_threshold = 0.0f;
  o.nms_iou = 1.0f;
  EXPECT_EQ(decodeDetections(logits.data(), boxes.data(), 3, 2, o).size(), 3u) << "nms_iou 1 = no NMS";
}

TEST(NonMaxSuppression, GreedyByScoreWithStableTies) {
  const std::vector<BoxPx> boxes = {{0, 0, 10, 10}, {1, 1, 11, 11}, {20, 20, 30, 30}, {0, 0, 10, 10}};
  const std::vector<float> scores = {0.5f, 0.9f, 0.5f, 0.5f};
  // Box 1 first; box 0 and 3 overlap it (IoU 81/119 = 0.68); box 2 is apart.
  EXPECT_EQ(nonMaxSuppression(boxes, scores, 0.5f), (std::vector<int>{1, 2}));
  EXPECT_EQ(nonMaxSuppression(boxes, scores, 0.7f), (std::vector<int>{1, 0, 2})) << "0 and 3 coincide: 3 goes";
  EXPECT_FLOAT_EQ(boxIou({0, 0, 10, 10}, {5, 0, 15, 10}), 50.0f / 150.0f);
  EXPECT_FLOAT_EQ(boxIou({0, 0, 0, 10}, {0, 0, 10, 10}), 0.0f);
}

}  // namespace
}  // namespace okrobot::perception
