// The only file that includes LibTorch (see torch_backend.h for the model files' I/O).
#include "engine/perception/torch_backend.h"

#if OKROBOT_WITH_TORCH

#include <torch/cuda.h>
#include <torch/script.h>

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"
#include "engine/perception/clip_tokenizer.h"
#include "engine/perception/detection_decoder.h"
#include "engine/perception/image_preprocess.h"
#include "engine/perception/model_files.h"

namespace okrobot::perception {

namespace {

constexpr const char* kField = "perception.model_dir";

// Household labels in the spirit of ScanNet-200 (the list OK-Robot prompts with), used when a
// map asks for no labels and preprocess.json brings no default_prompts.
const std::vector<std::string>& householdLabels() {
  static const std::vector<std::string> labels = {
      "chair", "table", "door", "couch", "cabinet", "shelf", "desk", "office chair", "bed", "pillow", "sink",
      "picture", "window", "toilet", "bookshelf", "monitor", "curtain", "book", "armchair", "coffee table", "box",
      "refrigerator", "lamp", "kitchen cabinet", "towel", "clothes", "tv", "nightstand", "counter", "dresser",
      "stool", "cushion", "plant", "bathtub", "backpack", "toilet paper", "printer", "tv stand", "whiteboard",
      "blanket", "shower curtain", "trash can", "closet", "stairs", "microwave", "stove", "shoe", "computer tower",
      "bottle", "bin", "ottoman", "bench", "board", "washing machine", "mirror", "copier", "basket", "sofa chair",
      "file cabinet", "fan", "laptop", "shower", "paper", "person", "paper towel dispenser", "oven", "blinds",
      "rack", "plate", "blackboard", "piano", "suitcase", "rail", "radiator", "recycling bin", "container",
      "wardrobe", "soap dispenser", "telephone", "bucket", "clock", "stand", "light", "laundry basket", "pipe",
      "clothes dryer", "guitar", "toilet paper holder", "seat", "speaker", "column", "bicycle", "ladder",
      "bathroom stall", "shower wall", "cup", "jacket", "storage bin", "coffee maker", "dishwasher",
      "paper towel roll", "machine", "mat", "windowsill", "bar", "toaster", "bulletin board", "ironing board",
      "fireplace", "soap dish", "kitchen counter", "doorframe", "toilet paper dispenser", "mini fridge",
      "fire extinguisher", "ball", "hat", "shower curtain rod", "water cooler", "paper cutter", "tray",
      "shower door", "pillar", "ledge", "toaster oven", "mouse", "toilet seat cover dispenser", "furniture",
      "cart", "storage container", "scale", "tissue box", "light switch", "crate", "power outlet", "decoration",
      "sign", "projector", "closet door", "vacuum cleaner", "candle", "plunger", "stuffed animal", "headphones",
      "dish rack", "broom", "guitar case", "range hood", "dustpan", "hair dryer", "water bottle", "handicap bar",
      "purse", "vent", "shower floor", "water pitcher", "mailbox", "bowl", "paper bag", "alarm clock",
      "music stand", "projector screen", "divider", "laundry detergent", "bathroom counter", "object",
      "bathroom vanity", "closet wall", "laundry hamper", "bathroom stall door", "ceiling light", "trash bin",
      "dumbbell", "stair rail", "tube", "bathroom cabinet", "cd case", "closet rod", "coffee kettle", "structure",
      "shower head", "keyboard piano", "case of water bottles", "coat rack", "storage organizer", "folded chair",
      "fire alarm", "power strip", "calendar", "poster", "potted plant", "luggage", "mattress", "mug", "remote",
      "apple", "banana", "sponge", "can", "toy"};
  return labels;
}

[[noreturn]] void badModel(const std::filesystem::path& file, const std::string& why) {
  throw Error(Code::invalid_config, "perception.model_dir: model " + file.string() + ": " + why, kField);
}

std::string torchMessage(const c10::Error& e) { return e.msg(); }

torch::jit::Module loadModule(const std::filesystem::path& file, const torch::Device& device) {
  try {
    torch::jit::Module m = torch::jit::load(file.string(), device);
    m.eval();
    return m;
  } catch (const c10::Error& e) {
    badModel(file, "not a loadable TorchScript file: " + torchMessage(e));
  }
}

// Everything loaded once and shared by the backend, its text encoder and its detectors.
struct Models {
  ModelFiles files;
  ClipTokenizer tokenizer;
  torch::Device device;
  float score_threshold;
  mutable torch::jit::Module detector, text;
  mutable std::optional<torch::jit::Module> sam;

  Models(ModelFiles f, torch::Device dev, float threshold)
      : files(std::move(f)),
        tokenizer(files.vocab, files.merges, files.tokenizer),
        device(dev),
        score_threshold(threshold),
        detector(loadModule(files.detector, dev)),
        text(loadModule(files.text, dev)) {
    if (files.sam) sam = loadModule(files.sam->model, dev);
  }

  // text_embeds [Q, D] on the device for already-templated prompts (not normalised: the detector's
  // class head normalises its queries itself).
  torch::Tensor textEmbeds(const std::vector<std::string>& prompts) const {
    const TokenizedBatch batch = tokenizer.encode(prompts);
    const auto opts = torch::TensorOptions().dtype(torch::kInt64);
    auto ids = torch::from_blob(const_cast<std::int64_t*>(batch.input_ids.data()), {batch.rows, batch.max_length}, opts)
                   .to(device);
    auto mask = torch::from_blob(const_cast<std::int64_t*>(batch.attention_mask.data()),
                                 {batch.rows, batch.max_length}, opts)
                    .to(device);
    torch::Tensor out;
    try {
      out = text.forward({ids, mask}).toTensor();
    } catch (const c10::Error& e) {
      throw Error(Code::internal, "text encoder failed: " + torchMessage(e));
    }
    if (out.dim() != 2 || out.size(0) != batch.rows || out.size(1) != files.embedding_dim)
      throw Error(Code::internal, "text encoder returned shape " + shapeOf(out) + ", expected [" +
                                      std::to_string(batch.rows) + ", " + std::to_string(files.embedding_dim) + "]");
    return out.to(torch::kFloat32);
  }

  static std::string shapeOf(const torch::Tensor& t) {
    std::string s = "[";
    for (std::int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
    return s + "]";
  }
};

std::vector<float> normalised(const float* v, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += static_cast<double>(v[i]) * v[i];
  std::vector<float> out(v, v + n);
  if (s > 0) {
    const double inv = 1.0 / std::sqrt(s);
    for (float& x : out) x = static_cast<float>(x * inv);
  }
  return out;
}

class TorchTextEncoder final : public TextEncoder {
 public:
  explicit TorchTextEncoder(std::shared_ptr<const Models> models) : models_(std::move(models)) {}
  std::vector<float> encode(std::string_view text) const override {
    c10::InferenceMode guard;
    const torch::Tensor e = models_->textEmbeds({models_->files.prompt(std::string(text))}).to(torch::kCPU).contiguous();
    return normalised(e.data_ptr<float>(), models_->files.embedding_dim);
  }
  BackendInfo info() const override { return {"torch", models_->files.model_id, models_->files.embedding_dim, true}; }

 private:
  std::shared_ptr<const Models> models_;
};

class TorchDetector final : public Detector {
 public:
  TorchDetector(std::shared_ptr<const Models> models, std::vector<std::string> prompts)
      : models_(std::move(models)), prompts_(std::move(prompts)) {
    c10::InferenceMode guard;
    std::vector<std::string> texts;
    for (const auto& p : prompts_) texts.push_back(models_->files.prompt(p));
    queries_ = models_->textEmbeds(texts);
  }

  const std::vector<std::string>& prompts() const override { return prompts_; }

  std::vector<Instance> detect(const RgbdImage& image, std::uint64_t, const StopToken& stop) const override {
    stop.throwIfStopped();
    if (image.rgb.empty() || image.rgb_width <= 0 || image.rgb_height <= 0)
      throw Error(Code::perception_unavailable, "the torch backend needs the RGB image, and this frame has none",
                  "perception.backend");
    if (!image.consistent()) throw Error(Code::invalid_argument, "image buffers do not match their sizes");
    c10::InferenceMode guard;
    const ModelFiles& f = models_->files;
    const PixelValues pv = preprocessImage(image.rgb.data(), image.rgb_width, image.rgb_height, f.detector_image);
    const torch::Tensor pixels =
        torch::from_blob(const_cast<float*>(pv.chw.data()), {1, 3, pv.height, pv.width}, torch::kFloat32)
            .to(models_->device);
    std::vector<torch::Tensor> outs;
    try {
      const auto result = models_->detector.forward({pixels, queries_});
      for (const auto& v : result.toTuple()->elements()) outs.push_back(v.toTensor().to(torch::kCPU).to(torch::kFloat32).contiguous());
    } catch (const c10::Error& e) {
      throw Error(Code::internal, "detector failed: " + torchMessage(e));
    }
    const std::int64_t q = static_cast<std::int64_t>(prompts_.size());
    if (outs.size() != 3 || outs[0].dim() != 3 || outs[0].size(2) != q || outs[1].dim() != 3 || outs[1].size(2) != 4 ||
        outs[2].dim() != 3 || outs[2].size(2) != f.embedding_dim || outs[1].size(1) != outs[0].size(1) ||
        outs[2].size(1) != outs[0].size(1))
      throw Error(Code::internal, "detector outputs are not (logits [1,N,Q], pred_boxes [1,N,4], class_embeds [1,N,D])");
    stop.throwIfStopped();

    DecodeOptions decode;
    decode.score_threshold = models_->score_threshold;
    decode.nms_iou = f.nms_iou;
    decode.image_width = image.rgb_width;
    decode.image_height = image.rgb_height;
    const int n = static_cast<int>(outs[0].size(1));
    std::vector<Detection> found =
        decodeDetections(outs[0].data_ptr<float>(), outs[1].data_ptr<float>(), n, static_cast<int>(q), decode);

    std::vector<Instance> instances;
    for (const Detection& d : found) {
      Instance inst;
      inst.label = prompts_[static_cast<std::size_t>(d.label)];
      inst.label_index = d.label;
      inst.score = d.score;
      const float W = static_cast<float>(image.rgb_width), H = static_cast<float>(image.rgb_height);
      inst.box = {std::clamp(d.box.x0, 0.0f, W), std::clamp(d.box.y0, 0.0f, H), std::clamp(d.box.x1, 0.0f, W),
                  std::clamp(d.box.y1, 0.0f, H)};
      if (inst.box.width() <= 0 || inst.box.height() <= 0) continue;
      inst.embedding = normalised(outs[2].data_ptr<float>() + static_cast<std::size_t>(d.index) * f.embedding_dim,
                                  f.embedding_dim);
      instances.push_back(std::move(inst));
    }
    if (models_->sam && !instances.empty())
      samMasks(image, instances);
    else
      for (Instance& inst : instances) inst.mask = boxMask(image, inst.box);
    return instances;
  }

 private:
  // Depth pixels whose centre, in RGB pixels, lies inside the box.
  static std::vector<std::uint8_t> boxMask(const RgbdImage& image, const BoxPx& box) {
    const int w = image.depthWidth(), h = image.depthHeight();
    std::vector<std::uint8_t> mask(image.depthPixels(), 0);
    const double sx = static_cast<double>(image.rgb_width) / w, sy = static_cast<double>(image.rgb_height) / h;
    for (int y = 0; y < h; ++y) {
      const double v = (y + 0.5) * sy;
      if (v < box.y0 || v >= box.y1) continue;
      for (int x = 0; x < w; ++x) {
        const double u = (x + 0.5) * sx;
        if (u >= box.x0 && u < box.x1) mask[static_cast<std::size_t>(y) * w + x] = 1;
      }
    }
    return mask;
  }

  // SAM: one forward for all boxes, then each low-resolution mask sampled (bilinearly) at the
  // depth pixels' centres mapped into the padded model input.
  void samMasks(const RgbdImage& image, std::vector<Instance>& instances) const {
    const SamFiles& s = *models_->files.sam;
    const PixelValues pv = preprocessImage(image.rgb.data(), image.rgb_width, image.rgb_height, s.image);
    const torch::Tensor pixels =
        torch::from_blob(const_cast<float*>(pv.chw.data()), {1, 3, pv.height, pv.width}, torch::kFloat32)
            .to(models_->device);
    std::vector<float> boxes;
    for (const Instance& inst : instances)
      for (float v : {static_cast<float>(inst.box.x0 * pv.scale_x), static_cast<float>(inst.box.y0 * pv.scale_y),
                      static_cast<float>(inst.box.x1 * pv.scale_x), static_cast<float>(inst.box.y1 * pv.scale_y)})
        boxes.push_back(v);
    const auto b = static_cast<std::int64_t>(instances.size());
    const torch::Tensor box_tensor = torch::from_blob(boxes.data(), {1, b, 4}, torch::kFloat32).to(models_->device);
    torch::Tensor logits;
    try {
      logits = models_->sam->forward({pixels, box_tensor}).toTensor().to(torch::kCPU).to(torch::kFloat32).contiguous();
    } catch (const c10::Error& e) {
      throw Error(Code::internal, "box-to-mask model failed: " + torchMessage(e));
    }
    if (logits.dim() != 4 || logits.size(0) != 1 || logits.size(1) != b)
      throw Error(Code::internal, "box-to-mask model returned " + Models::shapeOf(logits) + ", expected [1, B, h, w]");
    const int lh = static_cast<int>(logits.size(2)), lw = static_cast<int>(logits.size(3));
    const float* data = logits.data_ptr<float>();
    const int w = image.depthWidth(), h = image.depthHeight();
    const double sx = static_cast<double>(image.rgb_width) / w * pv.scale_x * lw / pv.width;
    const double sy = static_cast<double>(image.rgb_height) / h * pv.scale_y * lh / pv.height;
    for (std::size_t i = 0; i < instances.size(); ++i) {
      const float* m = data + i * static_cast<std::size_t>(lw) * lh;
      auto at = [&](int x, int y) { return m[static_cast<std::size_t>(std::clamp(y, 0, lh - 1)) * lw + std::clamp(x, 0, lw - 1)]; };
      std::vector<std::uint8_t> mask(image.depthPixels(), 0);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const double fx = (x + 0.5) * sx - 0.5, fy = (y + 0.5) * sy - 0.5;
          const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
          const double ax = fx - x0, ay = fy - y0;
          const double v = (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) +
                           ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
          mask[static_cast<std::size_t>(y) * w + x] = v > s.mask_threshold ? 1 : 0;
        }
      instances[i].mask = std::move(mask);
    }
  }

  std::shared_ptr<const Models> models_;
  std::vector<std::string> prompts_;
  torch::Tensor queries_;  ///< text_embeds of the prompts, on the device
};

class TorchBackend final : public Backend {
 public:
  explicit TorchBackend(std::shared_ptr<const Models> models)
      : models_(std::move(models)), encoder_(models_) {}
  BackendInfo info() const override { return encoder_.info(); }
  const TextEncoder* textEncoder() const override { return &encoder_; }
  std::unique_ptr<Detector> makeDetector(const DetectorContext& context) const override {
    std::vector<std::string> prompts = context.prompts;
    if (prompts.empty()) prompts = models_->files.default_prompts;
    if (prompts.empty()) prompts = householdLabels();
    return std::make_unique<TorchDetector>(models_, std::move(prompts));
  }

 private:
  std::shared_ptr<const Models> models_;
  TorchTextEncoder encoder_;
};

// One forward of each model on dummy input, so that wrong files fail at start-up with the file
// named, not at the first frame of a map build.
void checkModels(const Models& m) {
  c10::InferenceMode guard;
  torch::Tensor q;
  try {
    q = m.textEmbeds({m.files.prompt("object")});
  } catch (const Error& e) {
    badModel(m.files.text, std::string("does not map (input_ids, attention_mask) to text_embeds [Q, D]: ") + e.what());
  }
  const ImagePreprocessing& p = m.files.detector_image;
  const int w = p.crop_width > 0 ? p.crop_width : (p.resize_width > 0 ? p.resize_width : 64);
  const int h = p.crop_height > 0 ? p.crop_height : (p.resize_height > 0 ? p.resize_height : 64);
  const std::vector<std::uint8_t> grey(static_cast<std::size_t>(w) * h * 3, 128);
  const PixelValues pv = preprocessImage(grey.data(), w, h, p);
  try {
    const auto pixels = torch::from_blob(const_cast<float*>(pv.chw.data()), {1, 3, pv.height, pv.width}, torch::kFloat32)
                            .to(m.device);
    const auto result = m.detector.forward({pixels, q});
    const auto& el = result.toTuple()->elements();
    if (el.size() != 3) badModel(m.files.detector, "returns " + std::to_string(el.size()) + " outputs, expected 3");
    const auto logits = el[0].toTensor(), boxes = el[1].toTensor(), embeds = el[2].toTensor();
    if (logits.dim() != 3 || logits.size(2) != 1 || boxes.dim() != 3 || boxes.size(2) != 4 || embeds.dim() != 3 ||
        embeds.size(2) != m.files.embedding_dim || boxes.size(1) != logits.size(1) || embeds.size(1) != logits.size(1))
      badModel(m.files.detector, "outputs " + Models::shapeOf(logits) + ", " + Models::shapeOf(boxes) + ", " +
                                     Models::shapeOf(embeds) + " are not logits [1,N,Q], pred_boxes [1,N,4], class_embeds [1,N," +
                                     std::to_string(m.files.embedding_dim) + "]");
  } catch (const c10::Error& e) {
    badModel(m.files.detector, "does not map (pixel_values, query_embeds) to (logits, pred_boxes, class_embeds): " +
                                   torchMessage(e));
  }
}

}  // namespace

std::unique_ptr<Backend> makeTorchBackend(const PerceptionConfig& config) {
  if (!(config.score_threshold >= 0.0 && config.score_threshold <= 1.0))
    throw Error(Code::invalid_config, "perception.score_threshold must be 0..1", "perception.score_threshold");
  torch::Device device(torch::kCPU);
  if (config.device == "cuda") {
    if (!torch::cuda::is_available())
      throw Error(Code::invalid_config,
                  "perception.device is cuda, but this LibTorch has no usable CUDA device (Debian's libtorch is "
                  "CPU-only; use device: cpu or a CUDA build of LibTorch)",
                  "perception.device");
    device = torch::Device(torch::kCUDA);
  } else if (config.device != "cpu") {
    throw Error(Code::invalid_config, "perception.device must be cpu or cuda", "perception.device");
  }
  ModelFiles files = loadModelFiles(config.model_dir);
  auto models = std::make_shared<const Models>(std::move(files), device, static_cast<float>(config.score_threshold));
  checkModels(*models);
  return std::make_unique<TorchBackend>(std::move(models));
}

}  // namespace okrobot::perception

#else  // built without LibTorch (OKROBOT_WITH_TORCH=OFF, e.g. the clang fuzz build)

#include "engine/core/error.h"

namespace okrobot::perception {

std::unique_ptr<Backend> makeTorchBackend(const PerceptionConfig&) {
  throw Error(Code::invalid_config,
              "this okrobot was built without LibTorch (-DOKROBOT_WITH_TORCH=OFF, as the default container "
              "image is): the torch backend is unavailable; use perception.backend labels or none, or "
              "rebuild with -DOKROBOT_WITH_TORCH=ON (docker: --build-arg OKROBOT_WITH_TORCH=ON)",
              "perception.backend");
}

}  // namespace okrobot::perception

#endif
