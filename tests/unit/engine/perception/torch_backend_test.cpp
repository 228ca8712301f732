// The torch backend end to end on tiny TorchScript models that make_tiny_models.py writes at test
// time with Debian's python3-torch (same file names, tensor signatures and preprocess.json as
// scripts/export_models.py), checked against what Python computed. Skipped when /usr/bin/python3
// has no torch.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/perception/clip_tokenizer.h"
#include "engine/perception/detection_decoder.h"
#include "engine/perception/image_preprocess.h"
#include "engine/perception/model_files.h"
#include "engine/perception/perception.h"

namespace okrobot::perception {
namespace {

namespace fs = std::filesystem;

// The tiny model folder, made once for a given generator script and shared by test processes
// (ctest runs each test in its own process): written to a private folder, then renamed into place.
const fs::path& tinyModels() {
  static const fs::path dir = []() -> fs::path {
    if (std::system("/usr/bin/python3 -c 'import torch' >/dev/null 2>&1") != 0) return {};
    const std::string script = std::string(OKROBOT_SOURCE_DIR) + "/tests/unit/engine/perception/make_tiny_models.py";
    std::ifstream in(script, std::ios::binary);
    const std::string text{std::istreambuf_iterator<char>(in), {}};
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (const char c : text) h = (h ^ static_cast<std::uint8_t>(c)) * 0x100000001b3ull;
    const fs::path out = fs::temp_directory_path() / ("okrobot_tiny_models_" + std::to_string(h));
    if (fs::exists(out / "expected.json")) return out;
    const fs::path tmp = out.string() + ".tmp" + std::to_string(::getpid());
    if (std::system(("/usr/bin/python3 " + script + " " + tmp.string()).c_str()) != 0) return {};
    std::error_code ec;
    fs::rename(tmp, out, ec);
    if (ec) fs::remove_all(tmp, ec);  // another process won the race: use its folder
    return fs::exists(out / "expected.json") ? out : fs::path();
  }();
  return dir;
}

// A scratch copy of the tiny models, private to this process.
fs::path scratchCopy(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("okrobot_tiny_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const auto& f : fs::directory_iterator(tinyModels())) fs::copy_file(f.path(), dir / f.path().filename());
  return dir;
}

#define REQUIRE_TINY_MODELS()                                                                       \
  if (tinyModels().empty())                                                                         \
    GTEST_SKIP() << "/usr/bin/python3 has no torch (Debian python3-torch): tiny models not made"

nlohmann::json expected() {
  std::ifstream in(tinyModels() / "expected.json");
  return nlohmann::json::parse(in);
}

std::vector<std::uint8_t> readBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

std::vector<float> readF32(const fs::path& p) {
  const auto bytes = readBytes(p);
  std::vector<float> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), v.size() * 4);
  return v;
}

PerceptionConfig torchConfig(double threshold = 0.3) {
  PerceptionConfig c;
  c.backend = "torch";
  c.model_dir = tinyModels().string();
  c.score_threshold = threshold;
  return c;
}

// The test image at RGB 96 x 72 with a 48 x 36 depth grid.
RgbdImage testImage() {
  const auto e = expected();
  RgbdImage image;
  image.rgb_width = e["image"]["width"];
  image.rgb_height = e["image"]["height"];
  image.rgb = readBytes(tinyModels() / "image.rgb");
  image.intrinsics = {40, 40, 24, 18, image.rgb_width / 2, image.rgb_height / 2};
  image.depth.assign(image.depthPixels(), 1.0f);
  return image;
}

// Depth pixels whose centre (in RGB pixels) lies in the box.
std::vector<std::uint8_t> boxRaster(const RgbdImage& image, const BoxPx& b) {
  std::vector<std::uint8_t> m(image.depthPixels(), 0);
  const int w = image.depthWidth(), h = image.depthHeight();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = (x + 0.5) * image.rgb_width / w, v = (y + 0.5) * image.rgb_height / h;
      m[static_cast<std::size_t>(y) * w + x] = u >= b.x0 && u < b.x1 && v >= b.y0 && v < b.y1;
    }
  return m;
}

TEST(TorchBackend, LoadsTheExportedFolder) {
  REQUIRE_TINY_MODELS();
  const auto backend = makeBackend(torchConfig());
  const BackendInfo info = backend->info();
  EXPECT_EQ(info.backend, "torch");
  EXPECT_EQ(info.model_id, "tiny-owlvit-test");
  EXPECT_EQ(info.embedding_dim, 24);
  EXPECT_TRUE(info.semantic);
  ASSERT_NE(backend->textEncoder(), nullptr);
  const auto det = backend->makeDetector({});
  EXPECT_EQ(det->prompts(), (std::vector<std::string>{"mug", "tv", "photo"})) << "default_prompts of preprocess.json";
}

TEST(TorchBackend, PreprocessingMatchesPython) {
  REQUIRE_TINY_MODELS();
  const ModelFiles files = loadModelFiles(tinyModels());
  const RgbdImage image = testImage();
  const PixelValues pv = preprocessImage(image.rgb.data(), image.rgb_width, image.rgb_height, files.detector_image);
  ASSERT_EQ(pv.width, 64);
  ASSERT_EQ(pv.height, 64);
  const std::vector<float> python = readF32(tinyModels() / "pixel_values.f32");
  ASSERT_EQ(python.size(), pv.chw.size());
  // Python resized with torch's antialiased bicubic (PIL's kernel) in floating point, one axis at a
  // time, rounding to 8 bits in between as PIL does; PIL (and this code) use 22-bit fixed-point
  // weights, which may flip a rounding by one grey level now and then.
  const double level = 1.0 / 255 / 0.26130258;  // one grey level in the most sensitive channel
  double worst = 0;
  std::size_t same = 0;
  for (std::size_t i = 0; i < python.size(); ++i) {
    const double d = std::abs(python[i] - pv.chw[i]);
    worst = std::max(worst, d);
    same += d < 1e-4;
  }
  EXPECT_LT(worst, 1.01 * level) << "max |difference| " << worst / level << " grey levels";
  EXPECT_GT(static_cast<double>(same) / python.size(), 0.98) << same << " of " << python.size() << " identical";
}

TEST(TorchBackend, TokensAndTextEmbeddingsMatchPython) {
  REQUIRE_TINY_MODELS();
  const ModelFiles files = loadModelFiles(tinyModels());
  EXPECT_EQ(files.prompt("mug"), "a photo of mug");
  const ClipTokenizer tok(files.vocab, files.merges, files.tokenizer);
  const auto e = expected();
  for (const auto& [text, ids] : e["tokens"].items())
    EXPECT_EQ(tok.encode({text}).input_ids, ids.get<std::vector<std::int64_t>>()) << text;
  const auto backend = makeBackend(torchConfig());
  for (const auto& [label, embed] : e["text_embeds"].items()) {
    const auto mine = backend->textEncoder()->encode(label);
    const auto theirs = embed.get<std::vector<float>>();
    ASSERT_EQ(mine.size(), theirs.size());
    for (std::size_t i = 0; i < mine.size(); ++i) EXPECT_NEAR(mine[i], theirs[i], 1e-5) << label << " " << i;
  }
}

TEST(TorchBackend, DecodingPythonsRawOutputsGivesPythonsDetections) {
  REQUIRE_TINY_MODELS();
  const auto e = expected();
  const auto logits = readF32(tinyModels() / "logits.f32");
  const auto boxes = readF32(tinyModels() / "pred_boxes.f32");
  const int n = e["boxes"], q = static_cast<int>(e["prompts"].size());
  ASSERT_EQ(logits.size(), static_cast<std::size_t>(n * q));
  DecodeOptions o;
  o.score_threshold = e["score_threshold"];
  o.nms_iou = loadModelFiles(tinyModels()).nms_iou;
  o.image_width = e["image"]["width"];
  o.image_height = e["image"]["height"];
  const auto mine = decodeDetections(logits.data(), boxes.data(), n, q, o);
  const auto& theirs = e["detections"];
  ASSERT_EQ(mine.size(), theirs.size());
  ASSERT_GE(mine.size(), 2u) << "the tiny model should give a few boxes above the threshold";
  for (std::size_t i = 0; i < mine.size(); ++i) {
    EXPECT_EQ(mine[i].index, theirs[i]["index"].get<int>());
    EXPECT_EQ(mine[i].label, theirs[i]["label"].get<int>());
    EXPECT_NEAR(mine[i].score, theirs[i]["score"].get<float>(), 1e-6);
    const auto b = theirs[i]["box"].get<std::vector<float>>();
    EXPECT_NEAR(mine[i].box.x0, b[0], 1e-4);
    EXPECT_NEAR(mine[i].box.y0, b[1], 1e-4);
    EXPECT_NEAR(mine[i].box.x1, b[2], 1e-4);
    EXPECT_NEAR(mine[i].box.y1, b[3], 1e-4);
  }
  // Python's scores above the threshold outnumber the kept boxes: NMS did remove some.
  int above = 0;
  for (const auto& s : e["scores"]) above += s.get<float>() > o.score_threshold;
  EXPECT_GT(above, static_cast<int>(mine.size()));
}

TEST(TorchBackend, DetectsWhatPythonDetects) {
  REQUIRE_TINY_MODELS();
  const auto e = expected();
  const RgbdImage image = testImage();
  const auto backend = makeBackend(torchConfig(e["score_threshold"].get<double>()));
  const auto det = backend->makeDetector({});
  const auto found = det->detect(image, 0);
  const auto& theirs = e["detections"];
  ASSERT_EQ(found.size(), theirs.size());
  const auto class_embeds = readF32(tinyModels() / "class_embeds.f32");
  const int dim = e["dim"];
  for (std::size_t i = 0; i < found.size(); ++i) {
    const int label = theirs[i]["label"];
    EXPECT_EQ(found[i].label_index, label);
    EXPECT_EQ(found[i].label, det->prompts()[label]);
    // Python ran on its own (float) resize: outputs agree to the preprocessing's rounding.
    EXPECT_NEAR(found[i].score, theirs[i]["score"].get<float>(), 0.01);
    const auto b = theirs[i]["box"].get<std::vector<float>>();
    EXPECT_NEAR(found[i].box.x0, std::clamp(b[0], 0.0f, 96.0f), 0.5);
    EXPECT_NEAR(found[i].box.y1, std::clamp(b[3], 0.0f, 72.0f), 0.5);
    // Embedding: the class embedding of that box, L2-normalised.
    const int index = theirs[i]["index"];
    std::vector<float> ref(class_embeds.begin() + index * dim, class_embeds.begin() + (index + 1) * dim);
    double norm = 0;
    for (float v : ref) norm += v * v;
    for (float& v : ref) v = static_cast<float>(v / std::sqrt(norm));
    ASSERT_EQ(found[i].embedding.size(), static_cast<std::size_t>(dim));
    EXPECT_GT(similarity(found[i].embedding, ref), 0.999f);
    EXPECT_NEAR(similarity(found[i].embedding, found[i].embedding), 1.0f, 1e-5);
    // SAM (the tiny one: positive inside the box) gives about the box, rasterised at depth resolution.
    const auto raster = boxRaster(image, found[i].box);
    int both = 0, either = 0;
    for (std::size_t k = 0; k < raster.size(); ++k) {
      both += raster[k] && found[i].mask[k];
      either += raster[k] || found[i].mask[k];
    }
    ASSERT_GT(either, 0);
    EXPECT_GT(static_cast<double>(both) / either, 0.8) << "mask " << i << " vs its box";
  }
  // Determinism: the same frame twice gives the same detections.
  const auto again = det->detect(image, 1);
  ASSERT_EQ(again.size(), found.size());
  for (std::size_t i = 0; i < found.size(); ++i) {
    EXPECT_EQ(again[i].score, found[i].score);
    EXPECT_EQ(again[i].mask, found[i].mask);
  }
}

TEST(TorchBackend, ThresholdsAndPromptsAndBoxMasksWithoutSam) {
  REQUIRE_TINY_MODELS();
  const auto e = expected();
  const RgbdImage image = testImage();
  // Threshold 0.56 keeps exactly Python's detections scoring above 0.56 (none lies near it).
  std::size_t above = 0;
  for (const auto& d : e["detections"]) above += d["score"].get<float>() > 0.56f;
  for (const auto& d : e["detections"]) ASSERT_GT(std::abs(d["score"].get<float>() - 0.56f), 0.008f);
  EXPECT_EQ(makeBackend(torchConfig(0.56))->makeDetector({})->detect(image, 0).size(), above);
  EXPECT_TRUE(makeBackend(torchConfig(0.99))->makeDetector({})->detect(image, 0).empty());
  // Prompts from the context replace the defaults.
  DetectorContext context;
  context.prompts = {"tv"};
  const auto tv = makeBackend(torchConfig(0.0))->makeDetector(context);
  EXPECT_EQ(tv->prompts(), (std::vector<std::string>{"tv"}));
  for (const auto& inst : tv->detect(image, 0)) EXPECT_EQ(inst.label_index, 0);

  // Without SAM the mask is the box rasterised at depth resolution, exactly.
  const fs::path no_sam = scratchCopy("nosam");
  nlohmann::json manifest = nlohmann::json::parse(std::ifstream(no_sam / "preprocess.json"));
  manifest["sam"] = nullptr;
  std::ofstream(no_sam / "preprocess.json") << manifest.dump();
  PerceptionConfig c = torchConfig(e["score_threshold"].get<double>());
  c.model_dir = no_sam.string();
  const auto found = makeBackend(c)->makeDetector({})->detect(image, 0);
  ASSERT_FALSE(found.empty());
  for (const auto& inst : found) EXPECT_EQ(inst.mask, boxRaster(image, inst.box));
  fs::remove_all(no_sam);

  // No RGB: unavailable.
  RgbdImage depth_only = image;
  depth_only.rgb.clear();
  try {
    makeBackend(torchConfig())->makeDetector({})->detect(depth_only, 0);
    FAIL() << "expected perception_unavailable";
  } catch (const Error& err) {
    EXPECT_EQ(err.code(), Code::perception_unavailable);
  }
}

TEST(TorchBackend, BadModelFoldersAreInvalidConfigNamingTheProblem) {
  REQUIRE_TINY_MODELS();
  auto expectBad = [](const PerceptionConfig& c, const std::string& field, const std::string& needle) {
    try {
      makeBackend(c);
      ADD_FAILURE() << "accepted, expected an error mentioning " << needle;
    } catch (const Error& err) {
      EXPECT_EQ(err.code(), Code::invalid_config) << err.what();
      EXPECT_EQ(err.field(), field) << err.what();
      EXPECT_NE(std::string(err.what()).find(needle), std::string::npos) << err.what();
    }
  };
  PerceptionConfig c = torchConfig();
  c.model_dir = "";
  expectBad(c, "perception.model_dir", "not set");
  c.model_dir = "/nonexistent/models";
  expectBad(c, "perception.model_dir", "not a folder");
  c = torchConfig();
  c.device = "cuda";
  expectBad(c, "perception.device", "CUDA");  // Debian's LibTorch is CPU-only

  const fs::path bad = scratchCopy("bad");
  auto fresh = [&] {
    scratchCopy("bad");
    return nlohmann::json::parse(std::ifstream(bad / "preprocess.json"));
  };
  c.device = "cpu";
  c.model_dir = bad.string();
  auto m = fresh();
  m["detector"].erase("image");
  std::ofstream(bad / "preprocess.json") << m.dump();
  expectBad(c, "perception.model_dir", "detector.image");
  m = fresh();
  m["text"]["max_length"] = "sixteen";
  std::ofstream(bad / "preprocess.json") << m.dump();
  expectBad(c, "perception.model_dir", "text.max_length");
  m = fresh();
  m["detector"]["image"]["resample"] = "lanczos";
  std::ofstream(bad / "preprocess.json") << m.dump();
  expectBad(c, "perception.model_dir", "lanczos");
  fresh();
  fs::remove(bad / "owlvit_text.pt");
  expectBad(c, "perception.model_dir", "owlvit_text.pt");
  fresh();
  std::ofstream(bad / "owlvit_detector.pt") << "not a zip";
  expectBad(c, "perception.model_dir", "owlvit_detector.pt");
  m = fresh();
  m["embedding_dim"] = 25;  // the models say 24
  std::ofstream(bad / "preprocess.json") << m.dump();
  expectBad(c, "perception.model_dir", "owlvit_text.pt");
  fresh();
  std::ofstream(bad / "preprocess.json") << "{";
  expectBad(c, "perception.model_dir", "not JSON");
  fs::remove_all(bad);
}

// Detectors and the text encoder are used from many engine threads at once.
TEST(TorchBackend, ConcurrentCallsGiveTheSequentialResults) {
  REQUIRE_TINY_MODELS();
  const auto backend = makeBackend(torchConfig(0.0));
  const auto det = backend->makeDetector({});
  RgbdImage a = testImage(), b = testImage();
  for (std::size_t i = 0; i < b.rgb.size(); ++i) b.rgb[i] = static_cast<std::uint8_t>(255 - b.rgb[i]);
  const auto ref_a = det->detect(a, 0), ref_b = det->detect(b, 1);
  const auto ref_text = backend->textEncoder()->encode("mug");
  std::vector<std::thread> threads;
  std::atomic<int> mismatches{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 10; ++i) {
        const auto& img = (t + i) % 2 ? b : a;
        const auto& ref = (t + i) % 2 ? ref_b : ref_a;
        const auto got = det->detect(img, static_cast<std::uint64_t>(i));
        bool same = got.size() == ref.size();
        for (std::size_t k = 0; same && k < got.size(); ++k)
          same = got[k].score == ref[k].score && got[k].label_index == ref[k].label_index && got[k].mask == ref[k].mask;
        if (!same || backend->textEncoder()->encode("mug") != ref_text) ++mismatches;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(mismatches.load(), 0);
  EXPECT_GT(ref_a.size(), 5u) << "threshold 0: only NMS removes boxes";
}

// Per-frame CPU time of the whole torch path (preprocess, detector, decode, SAM, masks) on the
// tiny models; printed for the README (the tiny models make this mostly overhead, not compute).
TEST(TorchBackend, PerFrameCpuTime) {
  REQUIRE_TINY_MODELS();
  const auto det = makeBackend(torchConfig())->makeDetector({});
  const RgbdImage image = testImage();
  det->detect(image, 0);  // warm up (first run optimises the TorchScript graphs)
  const int frames = 50;
  const std::clock_t c0 = std::clock();
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) det->detect(image, static_cast<std::uint64_t>(i));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / frames;
  const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / frames;
  std::printf("[ perf     ] torch backend, tiny models, 96x72 RGB -> 64x64 input, 16 boxes, 3 prompts, SAM: "
              "%.3f ms/frame CPU, all threads (%.3f wall)\n", cpu_ms, ms);
  EXPECT_LT(ms, 1000.0);
}

// Optional: the same timing on an OWL-ViT-B/32-sized stand-in (make_b32_sized_models.py writes
// one: 768x768 input, ViT-B, 576 boxes, random weights) at a phone scan's 720x960 RGB, when
// OKROBOT_TORCH_BENCH_DIR names its folder. Not run by default (the files are ~500 MB).
TEST(TorchBackend, PerFrameCpuTimeB32Sized) {
  const char* dir = std::getenv("OKROBOT_TORCH_BENCH_DIR");
  if (!dir || !*dir) GTEST_SKIP() << "set OKROBOT_TORCH_BENCH_DIR to a make_b32_sized_models.py folder";
  PerceptionConfig c;
  c.backend = "torch";
  c.model_dir = dir;
  const auto backend = makeBackend(c);
  const auto det = backend->makeDetector({});
  RgbdImage image;
  image.rgb_width = 720;
  image.rgb_height = 960;
  image.rgb.resize(720u * 960u * 3u);
  for (std::size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = static_cast<std::uint8_t>((i * 2654435761u) >> 24);
  image.intrinsics = {200, 200, 96, 128, 192, 256};
  image.depth.assign(image.depthPixels(), 1.0f);
  det->detect(image, 0);
  const int frames = 3;
  const std::clock_t c0 = std::clock();
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) det->detect(image, static_cast<std::uint64_t>(i));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / frames;
  const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / frames;
  std::printf("[ perf     ] torch backend, B/32-sized stand-in, 720x960 RGB -> 768x768, 576 boxes, 3 prompts, no SAM: "
              "%.1f ms/frame CPU, all threads (%.1f wall)\n", cpu_ms, ms);
}

}  // namespace
}  // namespace okrobot::perception
