// The labels backend on a real synthetic scan: ground-truth masks, seeded realism, refusals.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <thread>

#include "engine/core/error.h"
#include "engine/perception/labels_backend.h"
#include "engine/perception/scene_labels.h"
#include "engine/scan/scan.h"
#include "engine/sim/synth.h"

namespace okrobot::perception {
namespace {

// One small synthetic scan shared by the tests of this file (rendering is the slow part).
class LabelsOnSynthScan : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                     ("okrobot_perception_test_" + std::to_string(::getpid())));
    std::filesystem::create_directories(*dir_);
    sim::SynthOptions o;
    o.seed = 3;
    o.rooms = 2;
    o.frames = 12;
    o.fps = 1;  // 12 s of walking: frames far apart, many objects
    o.rgb_width = 360;
    o.rgb_height = 480;
    o.fx_rgb = 350;
    o.threads = 2;
    sim::synthesizeScan(o, *dir_ / "gt.r3d");
    o.instance_ids = false;
    o.frames = 1;
    sim::synthesizeScan(o, *dir_ / "no_ids.r3d");
    const auto scan = scan::openScan(*dir_ / "gt.r3d");
    const auto bytes = scan->readExtraEntry("okrobot/scene.json");
    scene_json_ = new std::string(bytes.begin(), bytes.end());
    scan::FrameParts parts;
    parts.rgb = false;  // the labels backend never looks at colours
    parts.instance_ids = true;
    images_ = new std::vector<RgbdImage>;
    for (std::size_t n = 0; n < scan->info().frame_count; ++n) images_->push_back(scan::toRgbdImage(scan->frame(n, parts)));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete scene_json_;
    delete images_;
  }

  static std::unique_ptr<Detector> detector(const PerceptionConfig& config, std::uint64_t seed = 1,
                                            std::vector<std::string> prompts = {}) {
    DetectorContext context;
    context.scene_json = *scene_json_;
    context.seed = seed;
    context.prompts = std::move(prompts);
    return LabelsBackend(config).makeDetector(context);
  }
  static PerceptionConfig exactConfig() {
    PerceptionConfig c;
    c.miss_rate = c.confusion_rate = c.score_jitter = 0;
    c.mask_jitter_px = 0;
    return c;
  }
  // The scene's labels and kinds read straight from the JSON (not through parseSceneLabels).
  static std::map<int, std::pair<std::string, std::string>> truth() {
    std::map<int, std::pair<std::string, std::string>> t;
    const nlohmann::json scene = nlohmann::json::parse(*scene_json_);
    for (const auto& o : scene["objects"])
      t[o["id"].get<int>()] = {o["label"].get<std::string>(), o["kind"].get<std::string>()};
    return t;
  }

  static std::filesystem::path* dir_;
  static std::string* scene_json_;
  static std::vector<RgbdImage>* images_;
};
std::filesystem::path* LabelsOnSynthScan::dir_ = nullptr;
std::string* LabelsOnSynthScan::scene_json_ = nullptr;
std::vector<RgbdImage>* LabelsOnSynthScan::images_ = nullptr;

bool sameInstances(const std::vector<Instance>& a, const std::vector<Instance>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].label != b[i].label || a[i].label_index != b[i].label_index || a[i].score != b[i].score ||
        a[i].mask != b[i].mask || a[i].box.x0 != b[i].box.x0 || a[i].box.y1 != b[i].box.y1 ||
        a[i].embedding != b[i].embedding)
      return false;
  return true;
}

TEST_F(LabelsOnSynthScan, ExactMasksAreTheGroundTruthIds) {
  const auto t = truth();
  const auto det = detector(exactConfig());
  const LexicalEncoder encoder;
  int instances = 0;
  std::set<std::string> labels_seen;
  for (std::size_t n = 0; n < images_->size(); ++n) {
    const RgbdImage& image = (*images_)[n];
    const int w = image.depthWidth(), h = image.depthHeight();
    std::map<int, int> pixels;  // detectable ids in the frame -> pixel count
    for (const auto id : image.instance_ids)
      if (id != 0 && t.at(id).second != "structure") ++pixels[id];
    const auto found = det->detect(image, n);
    ASSERT_EQ(found.size(), pixels.size()) << "frame " << n << ": every detectable object, once";
    for (const Instance& inst : found) {
      // Which id? The one whose pixels the mask covers.
      int id = -1;
      for (std::size_t k = 0; k < inst.mask.size(); ++k)
        if (inst.mask[k]) {
          id = image.instance_ids[k];
          break;
        }
      ASSERT_GT(id, 0);
      ASSERT_EQ(inst.mask.size(), image.depthPixels());
      int x0 = w, y0 = h, x1 = -1, y1 = -1;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const std::size_t k = static_cast<std::size_t>(y) * w + x;
          ASSERT_EQ(inst.mask[k], image.instance_ids[k] == id ? 1 : 0) << "pixel " << x << "," << y;
          if (image.instance_ids[k] != id) continue;
          x0 = std::min(x0, x);
          y0 = std::min(y0, y);
          x1 = std::max(x1, x);
          y1 = std::max(y1, y);
        }
      EXPECT_EQ(inst.label, t.at(id).first);
      ASSERT_GE(inst.label_index, 0);
      EXPECT_EQ(det->prompts()[inst.label_index], inst.label);
      EXPECT_EQ(inst.score, 1.0f);
      EXPECT_EQ(inst.embedding, encoder.encode(inst.label));
      // Box in RGB pixels: 360x480 RGB over 192x256 depth = 1.875 per depth pixel.
      EXPECT_FLOAT_EQ(inst.box.x0, x0 * 1.875f);
      EXPECT_FLOAT_EQ(inst.box.y0, y0 * 1.875f);
      EXPECT_FLOAT_EQ(inst.box.x1, (x1 + 1) * 1.875f);
      EXPECT_FLOAT_EQ(inst.box.y1, (y1 + 1) * 1.875f);
      labels_seen.insert(inst.label);
      ++instances;
    }
  }
  EXPECT_GT(instances, 20) << "the scan should show a good number of objects";
  EXPECT_GE(labels_seen.size(), 4u);
  EXPECT_EQ(labels_seen.count("wall"), 0u) << "structure is not detected";
  EXPECT_EQ(labels_seen.count("floor"), 0u);
}

TEST_F(LabelsOnSynthScan, DefaultPromptsAreSceneLabelsAndSiblings) {
  const auto det = detector(exactConfig());
  const auto& prompts = det->prompts();
  EXPECT_TRUE(std::is_sorted(prompts.begin(), prompts.end()));
  std::set<std::string> expected;
  for (const auto& [id, lk] : truth())
    if (lk.second != "structure") {
      expected.insert(lk.first);
      for (const auto& s : labelSiblings(lk.first)) expected.insert(s);
    }
  EXPECT_EQ(std::set<std::string>(prompts.begin(), prompts.end()), expected);
}

TEST_F(LabelsOnSynthScan, OnlyPromptedLabelsAreReported) {
  const auto t = truth();
  const std::vector<std::string> prompts = {"zebra", "sofa", "chair"};
  const auto det = detector(exactConfig(), 1, prompts);
  EXPECT_EQ(det->prompts(), prompts);
  for (std::size_t n = 0; n < images_->size(); ++n)
    for (const Instance& inst : det->detect((*images_)[n], n)) {
      EXPECT_TRUE(inst.label == "sofa" || inst.label == "chair") << inst.label;
      EXPECT_EQ(inst.label_index, inst.label == "sofa" ? 1 : 2);
    }
}

// Rates are drawn per (seed, frame key, id): many frame keys over the same images sample them.
TEST_F(LabelsOnSynthScan, MissRateIsMeasuredWithinTolerance) {
  PerceptionConfig c = exactConfig();
  c.miss_rate = 0.3;
  const auto exact = detector(exactConfig());
  const auto lossy = detector(c);
  double truth_count = 0, found = 0;
  for (std::uint64_t key = 0; key < 600; ++key) {
    const RgbdImage& image = (*images_)[key % images_->size()];
    truth_count += exact->detect(image, key).size();
    found += lossy->detect(image, key).size();
  }
  ASSERT_GT(truth_count, 1500);
  const double miss = 1.0 - found / truth_count;
  EXPECT_NEAR(miss, 0.3, 0.04) << "measured " << miss;  // sigma ~0.012 at n > 1500
}

TEST_F(LabelsOnSynthScan, ConfusionGoesToSiblingsAtItsRate) {
  const auto t = truth();
  PerceptionConfig c = exactConfig();
  c.confusion_rate = 0.4;
  const auto det = detector(c);
  double with_sibling = 0, confused = 0;
  for (std::uint64_t key = 0; key < 200; ++key) {
    const RgbdImage& image = (*images_)[key % images_->size()];
    for (const Instance& inst : det->detect(image, key)) {
      int id = 0;
      for (std::size_t k = 0; k < inst.mask.size() && !id; ++k)
        if (inst.mask[k]) id = image.instance_ids[k];
      const std::string& true_label = t.at(id).first;
      const auto& siblings = labelSiblings(true_label);
      if (siblings.empty()) {
        EXPECT_EQ(inst.label, true_label);
        continue;
      }
      ++with_sibling;
      if (inst.label != true_label) {
        ++confused;
        EXPECT_NE(std::find(siblings.begin(), siblings.end(), inst.label), siblings.end())
            << true_label << " -> " << inst.label;
        EXPECT_EQ(inst.embedding, LexicalEncoder().encode(inst.label)) << "the embedding follows the label";
      }
    }
  }
  ASSERT_GT(with_sibling, 500);
  EXPECT_NEAR(confused / with_sibling, 0.4, 0.06);
}

// The instance id under the first pixel of an exact (unjittered) mask.
int firstId(const Instance& exact, const RgbdImage& image) {
  for (std::size_t k = 0; k < exact.mask.size(); ++k)
    if (exact.mask[k]) return image.instance_ids[k];
  return 0;
}

// Which object a jittered mask is: the largest exact mask that the jittered one contains
// (dilated) or lies inside (eroded).
int trueId(const Instance& jittered, const std::vector<Instance>& exact, const RgbdImage& image) {
  int best = 0;
  std::size_t best_area = 0;
  for (const Instance& e : exact) {
    bool inside = true, covers = true;
    std::size_t area = 0;
    for (std::size_t k = 0; k < e.mask.size(); ++k) {
      area += e.mask[k];
      if (e.mask[k] && !jittered.mask[k]) covers = false;
      if (jittered.mask[k] && !e.mask[k]) inside = false;
    }
    if ((inside || covers) && area > best_area) best = firstId(e, image), best_area = area;
  }
  return best;
}

TEST_F(LabelsOnSynthScan, ScoreAndMaskJitterStayInTheirBounds) {
  PerceptionConfig c = exactConfig();
  c.score_jitter = 0.2;
  c.mask_jitter_px = 2;
  const auto exact = detector(exactConfig());
  const auto det = detector(c);
  std::map<int, int> growth_histogram;  // change of the box width in depth pixels / 2
  double score_sum = 0, n_scores = 0;
  for (std::uint64_t key = 0; key < 80; ++key) {
    const RgbdImage& image = (*images_)[key % images_->size()];
    const int w = image.depthWidth(), h = image.depthHeight();
    const auto truth_instances = exact->detect(image, key);
    const auto jittered = det->detect(image, key);
    std::map<int, float> true_width;  // id -> width of its exact box
    for (const Instance& t : truth_instances) true_width[firstId(t, image)] = t.box.width();
    for (const Instance& inst : jittered) {
      EXPECT_GT(inst.score, 0.8f - 1e-6f);
      EXPECT_LE(inst.score, 1.0f);
      score_sum += inst.score;
      ++n_scores;
      // The mask's pixels lie within 2 px (Chebyshev) of the object's true pixels, and the true
      // pixels at least 2 px inside the object are all kept.
      const int id = trueId(inst, truth_instances, image);
      ASSERT_GT(id, 0);
      auto isId = [&](int x, int y) {
        return x >= 0 && y >= 0 && x < w && y < h && image.instance_ids[static_cast<std::size_t>(y) * w + x] == id;
      };
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          bool near = false, deep = true;
          for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx) {
              const int xx = std::clamp(x + dx, 0, w - 1), yy = std::clamp(y + dy, 0, h - 1);
              near = near || isId(xx, yy);
              deep = deep && isId(xx, yy);
            }
          const std::uint8_t m = inst.mask[static_cast<std::size_t>(y) * w + x];
          if (m) {
            ASSERT_TRUE(near) << "mask pixel " << x << "," << y << " too far from object " << id;
          }
          if (deep) {
            ASSERT_EQ(m, 1) << "interior pixel " << x << "," << y << " of object " << id << " lost";
          }
        }
      ASSERT_TRUE(true_width.count(id));
      ++growth_histogram[static_cast<int>(std::lround((inst.box.width() - true_width[id]) / 1.875f))];
    }
  }
  ASSERT_GT(n_scores, 150);
  EXPECT_NEAR(score_sum / n_scores, 0.9, 0.02) << "uniform on (0.8, 1]";
  int unchanged = growth_histogram[0], changed = 0;
  for (const auto& [dw, count] : growth_histogram)
    if (dw != 0) changed += count;
  EXPECT_GT(changed, unchanged) << "radius 0 is one draw in three; the rest move the border";
  EXPECT_GT(growth_histogram[4] + growth_histogram[2], 0) << "some masks dilate";
  EXPECT_GT(growth_histogram[-4] + growth_histogram[-2], 0) << "some masks erode";
}

TEST_F(LabelsOnSynthScan, DeterministicWhateverTheOrderOrThread) {
  const PerceptionConfig c;  // defaults: realism on
  const auto a = detector(c, 7);
  const auto b = detector(c, 7);
  std::vector<std::vector<Instance>> forward(images_->size()), backward(images_->size()), threaded(images_->size());
  for (std::size_t n = 0; n < images_->size(); ++n) forward[n] = a->detect((*images_)[n], n);
  for (std::size_t n = images_->size(); n-- > 0;) backward[n] = b->detect((*images_)[n], n);
  {
    std::vector<std::thread> threads;
    for (std::size_t n = 0; n < images_->size(); ++n)
      threads.emplace_back([&, n] { threaded[n] = a->detect((*images_)[n], n); });
    for (auto& t : threads) t.join();
  }
  bool any_differs_with_seed = false;
  const auto other = detector(c, 8);
  for (std::size_t n = 0; n < images_->size(); ++n) {
    EXPECT_TRUE(sameInstances(forward[n], backward[n])) << "frame " << n;
    EXPECT_TRUE(sameInstances(forward[n], threaded[n])) << "frame " << n;
    any_differs_with_seed = any_differs_with_seed || !sameInstances(forward[n], other->detect((*images_)[n], n));
  }
  EXPECT_TRUE(any_differs_with_seed) << "another seed, other detections";
}

TEST_F(LabelsOnSynthScan, StopTokenCancels) {
  const auto det = detector(exactConfig());
  StopToken stop;
  stop.requestStop();
  try {
    det->detect(images_->front(), 0, stop);
    FAIL() << "expected canceled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::canceled);
  }
}

TEST_F(LabelsOnSynthScan, ScanWithoutGroundTruthIsRefused) {
  // No scene.json (a real scan): the backend refuses and names what would work.
  try {
    LabelsBackend(PerceptionConfig{}).makeDetector(DetectorContext{});
    FAIL() << "expected perception_unavailable";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::perception_unavailable);
    const std::string what = e.what();
    EXPECT_NE(what.find("torch"), std::string::npos) << what;
    EXPECT_NE(what.find("none"), std::string::npos) << what;
  }
  // A scan written without instance ids: frames carry none.
  const auto scan = scan::openScan(*dir_ / "no_ids.r3d");
  scan::FrameParts parts;
  parts.instance_ids = true;
  const RgbdImage image = scan::toRgbdImage(scan->frame(0, parts));
  ASSERT_TRUE(image.instance_ids.empty());
  try {
    detector(exactConfig())->detect(image, 0);
    FAIL() << "expected perception_unavailable";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::perception_unavailable);
  }
}

// Per-frame time of the labels detector with its realism on (defaults), 192 x 256 depth: printed
// for the README; mapping's budget for perception is a fraction of a frame's decode (~2.7 ms).
TEST_F(LabelsOnSynthScan, PerFrameTime) {
  for (const bool realism : {false, true}) {
    const auto det = detector(realism ? PerceptionConfig{} : exactConfig());
    std::size_t instances = 0;
    const int rounds = 20;
    const std::clock_t c0 = std::clock();
    const auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < rounds; ++r)
      for (std::size_t n = 0; n < images_->size(); ++n) instances += det->detect((*images_)[n], r * 100 + n).size();
    const double frames = static_cast<double>(rounds * images_->size());
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / frames;
    const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / frames;
    std::printf("[ perf     ] labels backend, 192x256 ids, %.1f instances/frame, realism %s: %.3f ms/frame CPU (%.3f wall)\n",
                instances / frames, realism ? "on " : "off", cpu_ms, wall_ms);
    EXPECT_LT(cpu_ms, 50.0);
  }
}

TEST(SceneLabels, ParsesIdsLabelsKindsAndRejectsBadJson) {
  const auto labels = parseSceneLabels(
      R"({"objects":[{"id":1,"label":"floor","kind":"structure"},{"id":7,"label":"mug","kind":"graspable","color":"red"}]})");
  ASSERT_EQ(labels.size(), 2u);
  EXPECT_EQ(labels.at(7).label, "mug");
  EXPECT_TRUE(labels.at(7).detectable());
  EXPECT_FALSE(labels.at(1).detectable());
  for (const char* bad : {"", "{", R"({"rooms":[]})", R"({"objects":[{"id":0,"label":"x"}]})",
                          R"({"objects":[{"id":2}]})", R"({"objects":[{"id":2,"label":"a"},{"id":2,"label":"b"}]})"}) {
    try {
      parseSceneLabels(bad);
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::corrupt_input) << bad;
      EXPECT_EQ(e.field(), "okrobot/scene.json");
    }
  }
  EXPECT_EQ(labelSiblings("mug"), (std::vector<std::string>{"cup"}));
  EXPECT_TRUE(labelSiblings("sink").empty());
}

TEST(LabelsDetector, UnknownIdIsCorruptInput) {
  SceneLabels scene;
  scene[5] = {5, "mug", "graspable"};
  const LabelsDetector det(scene, {}, LabelsRealism::exact(), 1);
  RgbdImage image;
  image.intrinsics = {10, 10, 2, 2, 4, 4};
  image.instance_ids.assign(16, 0);
  image.instance_ids[5] = 5;
  ASSERT_EQ(det.detect(image, 0).size(), 1u);
  image.instance_ids[6] = 9;
  try {
    det.detect(image, 0);
    FAIL() << "expected corrupt_input";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
  }
}

// Dilation and erosion by hand on a 7x7 image: a 3x3 square grows to 5x5 (radius 1) or shrinks
// to its centre pixel; at the image border nothing is eroded from the outside.
TEST(LabelsDetector, MaskJitterByHand) {
  SceneLabels scene;
  scene[1] = {1, "mug", "graspable"};
  RgbdImage image;
  image.intrinsics = {10, 10, 3, 3, 7, 7};
  image.instance_ids.assign(49, 0);
  for (int y = 2; y <= 4; ++y)
    for (int x = 2; x <= 4; ++x) image.instance_ids[y * 7 + x] = 1;
  LabelsRealism r = LabelsRealism::exact();
  r.mask_jitter_px = 1;
  std::set<int> areas;
  for (std::uint64_t seed = 1; seed < 40; ++seed) {
    const auto found = LabelsDetector(scene, {}, r, seed).detect(image, 0);
    ASSERT_EQ(found.size(), 1u);
    int area = 0;
    for (auto m : found[0].mask) area += m;
    areas.insert(area);
    if (area == 25) {
      EXPECT_FLOAT_EQ(found[0].box.x0, 1.0f);
    }
    if (area == 1) {
      EXPECT_EQ(found[0].mask[3 * 7 + 3], 1);
      EXPECT_FLOAT_EQ(found[0].box.width(), 1.0f);
    }
  }
  EXPECT_EQ(areas, (std::set<int>{1, 9, 25}));
  // An object filling the left column: erosion by 1 keeps the column's inner pixels only along y.
  std::fill(image.instance_ids.begin(), image.instance_ids.end(), 0);
  for (int y = 0; y < 7; ++y) {
    image.instance_ids[y * 7] = 1;
    image.instance_ids[y * 7 + 1] = 1;
  }
  bool saw_eroded = false;
  for (std::uint64_t seed = 1; seed < 40 && !saw_eroded; ++seed) {
    const auto found = LabelsDetector(scene, {}, r, seed).detect(image, 0);
    int area = 0;
    for (auto m : found.at(0).mask) area += m;
    if (area < 14) {
      saw_eroded = true;
      // Columns 0-1, rows 0-6: the window is clamped at the border, so only column 1's right
      // side erodes it: column 0 stays (7 pixels), column 1 goes.
      EXPECT_EQ(area, 7);
      for (int y = 0; y < 7; ++y) EXPECT_EQ(found[0].mask[y * 7], 1);
    }
  }
  EXPECT_TRUE(saw_eroded);
}

}  // namespace
}  // namespace okrobot::perception
