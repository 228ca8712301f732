#include "engine/perception/labels_backend.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "engine/core/error.h"

namespace okrobot::perception {

namespace {

// splitmix64: a well-mixed 64-bit hash step; chaining it over (seed, frame, id) gives every
// instance of every frame its own independent stream.
std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

class Draws {
 public:
  Draws(std::uint64_t seed, std::uint64_t frame_key, std::uint16_t id)
      : state_(splitmix(splitmix(splitmix(seed) ^ frame_key) ^ id)) {}
  /// Uniform in [0, 1).
  double next() {
    state_ = splitmix(state_);
    return static_cast<double>(state_ >> 11) * (1.0 / 9007199254740992.0);
  }

 private:
  std::uint64_t state_;
};

void checkRange(double value, double lo, double hi, const char* key) {
  if (!(value >= lo && value <= hi))
    throw Error(Code::invalid_config,
                std::string(key) + " = " + std::to_string(value) + " is outside " + std::to_string(lo) + ".." +
                    std::to_string(hi),
                key);
}

struct Extent {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;  // inclusive pixel bounds
  void add(int x, int y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
};

// Square (Chebyshev) erosion or dilation by `r` pixels of the 0/1 `mask` (w x h), confined to the
// rectangle `e` grown by r (nothing outside it can change). Windows are clamped at the image
// border, so an object cut by the border is not eroded from the border side. Separable: a
// horizontal pass into `tmp`, a vertical one back; each window stops at the first pixel that
// decides it (a 1 for dilation, a 0 for erosion).
void morph(std::vector<std::uint8_t>& mask, int w, int h, Extent e, int r, bool dilate) {
  const int x0 = std::max(0, e.x0 - r), x1 = std::min(w - 1, e.x1 + r);
  const int y0 = std::max(0, e.y0 - r), y1 = std::min(h - 1, e.y1 + r);
  const int rw = x1 - x0 + 1;
  const std::uint8_t decisive = dilate ? 1 : 0;
  std::vector<std::uint8_t> tmp(static_cast<std::size_t>(rw) * (y1 - y0 + 1));
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = mask.data() + static_cast<std::size_t>(y) * w;
    std::uint8_t* out = tmp.data() + static_cast<std::size_t>(y - y0) * rw;
    for (int x = x0; x <= x1; ++x) {
      const int b = std::min(w - 1, x + r);
      std::uint8_t v = 1 - decisive;
      for (int k = std::max(0, x - r); k <= b; ++k)
        if (row[k] == decisive) {
          v = decisive;
          break;
        }
      out[x - x0] = v;
    }
  }
  // Rows of the window outside [y0, y1] lie beyond e grown by r and hold only zeros (or the window
  // is clamped at the image border there).
  for (int y = y0; y <= y1; ++y) {
    const int a = std::max(0, y - r), b = std::min(h - 1, y + r);
    std::uint8_t* out = mask.data() + static_cast<std::size_t>(y) * w;
    for (int x = x0; x <= x1; ++x) {
      std::uint8_t v = 1 - decisive;
      for (int k = a; k <= b; ++k) {
        const std::uint8_t m = (k >= y0 && k <= y1) ? tmp[static_cast<std::size_t>(k - y0) * rw + (x - x0)] : 0;
        if (m == decisive) {
          v = decisive;
          break;
        }
      }
      out[x] = v;
    }
  }
}

}  // namespace

LabelsRealism LabelsRealism::fromConfig(const PerceptionConfig& c) {
  checkRange(c.miss_rate, 0, 1, "perception.miss_rate");
  checkRange(c.confusion_rate, 0, 1, "perception.confusion_rate");
  checkRange(c.mask_jitter_px, 0, 8, "perception.mask_jitter_px");
  checkRange(c.score_jitter, 0, 0.9, "perception.score_jitter");
  return {c.miss_rate, c.confusion_rate, c.mask_jitter_px, c.score_jitter};
}

LabelsDetector::LabelsDetector(SceneLabels scene, std::vector<std::string> prompts, LabelsRealism realism,
                               std::uint64_t seed)
    : scene_(std::move(scene)), realism_(realism), seed_(seed) {
  if (prompts.empty()) {
    std::set<std::string> all;
    for (const auto& [id, inst] : scene_) {
      if (!inst.detectable()) continue;
      all.insert(inst.label);
      for (const auto& s : labelSiblings(inst.label)) all.insert(s);
    }
    prompts.assign(all.begin(), all.end());
  }
  prompts_ = std::move(prompts);
  const LexicalEncoder encoder;
  for (std::size_t i = 0; i < prompts_.size(); ++i) {
    prompt_index_.emplace(prompts_[i], static_cast<int>(i));  // a duplicate keeps its first index
    prompt_embeddings_.push_back(encoder.encode(prompts_[i]));
  }
}

std::vector<Instance> LabelsDetector::detect(const RgbdImage& image, std::uint64_t frame_key,
                                             const StopToken& stop) const {
  stop.throwIfStopped();
  if (image.instance_ids.empty())
    throw Error(Code::perception_unavailable,
                "the labels backend needs ground-truth instance ids, and this image has none "
                "(use perception.backend torch or none for real images)",
                "perception.backend");
  const int w = image.depthWidth(), h = image.depthHeight();
  if (w <= 0 || h <= 0 || image.instance_ids.size() != image.depthPixels())
    throw Error(Code::invalid_argument, "instance ids: " + std::to_string(image.instance_ids.size()) +
                                            " values for a " + std::to_string(w) + "x" + std::to_string(h) +
                                            " depth image");

  // Extent of every id present (ids are few per frame; a sorted map keeps the output ordered),
  // a run of one id along a row at a time: per pixel, only the comparison that ends the run.
  std::map<std::uint16_t, Extent> extents;
  std::uint16_t last_id = 0;
  Extent* last = nullptr;
  for (int y = 0; y < h; ++y) {
    const std::uint16_t* row = image.instance_ids.data() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w;) {
      const std::uint16_t id = row[x];
      const int start = x;
      while (++x < w && row[x] == id) {
      }
      if (id == 0) continue;
      if (!last || id != last_id) {
        last = &extents[id];
        last_id = id;
      }
      last->add(start, y);
      last->add(x - 1, y);
    }
  }

  const double sx = image.rgb_width > 0 ? static_cast<double>(image.rgb_width) / w : 1.0;
  const double sy = image.rgb_height > 0 ? static_cast<double>(image.rgb_height) / h : 1.0;
  std::vector<Instance> out;
  for (const auto& [id, extent] : extents) {
    const auto it = scene_.find(id);
    if (it == scene_.end())
      throw Error(Code::corrupt_input, "instance id " + std::to_string(id) + " is not an object of okrobot/scene.json",
                  "okrobot/scene.json");
    const SceneInstance& truth = it->second;
    if (!truth.detectable()) continue;

    // Always the same draws in the same order, whatever the knobs, so that changing one knob
    // does not reshuffle the others' outcomes.
    Draws draws(seed_, frame_key, id);
    const double u_miss = draws.next(), u_confuse = draws.next(), u_sibling = draws.next();
    const double u_radius = draws.next(), u_dilate = draws.next(), u_score = draws.next();
    if (u_miss < realism_.miss_rate) continue;

    std::string label = truth.label;
    if (u_confuse < realism_.confusion_rate) {
      std::vector<const std::string*> candidates;
      for (const auto& s : labelSiblings(truth.label))
        if (prompt_index_.count(s)) candidates.push_back(&s);
      if (!candidates.empty())
        label = *candidates[std::min(candidates.size() - 1, static_cast<std::size_t>(u_sibling * candidates.size()))];
    }
    const auto p = prompt_index_.find(label);
    if (p == prompt_index_.end()) continue;

    Instance inst;
    inst.mask.assign(image.depthPixels(), 0);
    for (int y = extent.y0; y <= extent.y1; ++y)
      for (int x = extent.x0; x <= extent.x1; ++x) {
        const std::size_t k = static_cast<std::size_t>(y) * w + x;
        inst.mask[k] = image.instance_ids[k] == id ? 1 : 0;
      }
    const int radius =
        std::min(realism_.mask_jitter_px, static_cast<int>(u_radius * (realism_.mask_jitter_px + 1)));
    Extent final_extent = extent;
    if (radius > 0) {
      morph(inst.mask, w, h, extent, radius, u_dilate < 0.5);
      final_extent = {};
      const int x0 = std::max(0, extent.x0 - radius), x1 = std::min(w - 1, extent.x1 + radius);
      const int y0 = std::max(0, extent.y0 - radius), y1 = std::min(h - 1, extent.y1 + radius);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x)
          if (inst.mask[static_cast<std::size_t>(y) * w + x]) final_extent.add(x, y);
      if (final_extent.x1 < 0) continue;  // eroded away
    }
    inst.label = std::move(label);
    inst.label_index = p->second;
    inst.score = static_cast<float>(1.0 - realism_.score_jitter * u_score);
    inst.box = {static_cast<float>(final_extent.x0 * sx), static_cast<float>(final_extent.y0 * sy),
                static_cast<float>((final_extent.x1 + 1) * sx), static_cast<float>((final_extent.y1 + 1) * sy)};
    inst.embedding = prompt_embeddings_[static_cast<std::size_t>(p->second)];
    out.push_back(std::move(inst));
  }
  return out;
}

LabelsBackend::LabelsBackend(const PerceptionConfig& config) : realism_(LabelsRealism::fromConfig(config)) {}

std::unique_ptr<Detector> LabelsBackend::makeDetector(const DetectorContext& context) const {
  if (context.scene_json.empty())
    throw Error(Code::perception_unavailable,
                "perception backend 'labels' reads the ground truth of synthetic scans (okrobot/scene.json, "
                "written by `okrobot synth`) and this scan has none; backends that work on it: torch "
                "(TorchScript OWL-ViT, perception.model_dir), none (geometry only)",
                "perception.backend");
  return std::make_unique<LabelsDetector>(parseSceneLabels(context.scene_json), context.prompts, realism_,
                                          context.seed);
}

}  // namespace okrobot::perception
