#include "engine/perception/model_files.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/core/error.h"

namespace okrobot::perception {

namespace {

using nlohmann::json;

constexpr const char* kField = "perception.model_dir";
constexpr const char* kFormat = "okrobot-perception-models/1";

[[noreturn]] void bad(const std::filesystem::path& dir, const std::string& why) {
  throw Error(Code::invalid_config,
              "perception.model_dir '" + dir.string() + "': " + why +
                  " (write the folder with scripts/export_models.py)",
              kField);
}

class Reader {
 public:
  explicit Reader(std::filesystem::path dir) : dir_(std::move(dir)) {}

  const json& member(const json& obj, const std::string& key, const std::string& where) const {
    if (!obj.is_object() || !obj.contains(key)) bad(dir_, std::string(kPreprocessJson) + ": missing '" + where + key + "'");
    return obj.at(key);
  }
  std::string text(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = member(obj, key, where);
    if (!v.is_string() || v.get<std::string>().empty()) bad(dir_, std::string(kPreprocessJson) + ": '" + where + key + "' must be a non-empty string");
    return v.get<std::string>();
  }
  std::int64_t integer(const json& obj, const std::string& key, const std::string& where, std::int64_t lo,
                       std::int64_t hi) const {
    const json& v = member(obj, key, where);
    if (!v.is_number_integer() || v.get<std::int64_t>() < lo || v.get<std::int64_t>() > hi)
      bad(dir_, std::string(kPreprocessJson) + ": '" + where + key + "' must be an integer in " + std::to_string(lo) +
                    ".." + std::to_string(hi));
    return v.get<std::int64_t>();
  }
  double number(const json& obj, const std::string& key, const std::string& where, double lo, double hi) const {
    const json& v = member(obj, key, where);
    if (!v.is_number() || !(v.get<double>() >= lo && v.get<double>() <= hi))
      bad(dir_, std::string(kPreprocessJson) + ": '" + where + key + "' must be a number in " + std::to_string(lo) + ".." +
                    std::to_string(hi));
    return v.get<double>();
  }
  std::filesystem::path file(const json& obj, const std::string& key, const std::string& where) const {
    const std::string name = text(obj, key, where);
    const std::filesystem::path p = dir_ / name;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec)) bad(dir_, "file '" + name + "' (" + where + key + ") is missing");
    return p;
  }
  std::array<double, 3> triple(const json& obj, const std::string& key, const std::string& where, double lo, double hi) const {
    const json& v = member(obj, key, where);
    if (!v.is_array() || v.size() != 3) bad(dir_, std::string(kPreprocessJson) + ": '" + where + key + "' must be 3 numbers");
    std::array<double, 3> out{};
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !(v[i].get<double>() >= lo && v[i].get<double>() <= hi))
        bad(dir_, std::string(kPreprocessJson) + ": '" + where + key + "' values must be numbers in " +
                      std::to_string(lo) + ".." + std::to_string(hi));
      out[i] = v[i].get<double>();
    }
    return out;
  }
  void size(const json& obj, const std::string& where, int& width, int& height) const {
    height = static_cast<int>(integer(obj, "height", where, 1, 8192));
    width = static_cast<int>(integer(obj, "width", where, 1, 8192));
  }

  ImagePreprocessing image(const json& obj, const std::string& where) const {
    ImagePreprocessing p;
    const json& resize = member(obj, "resize", where);
    if (resize.is_object() && resize.contains("longest_edge")) {
      p.longest_edge = static_cast<int>(integer(resize, "longest_edge", where + "resize.", 1, 8192));
    } else {
      size(resize, where + "resize.", p.resize_width, p.resize_height);
    }
    p.filter = resampleFilterNamed(text(obj, "resample", where));
    const json& crop = member(obj, "center_crop", where);
    if (!crop.is_null()) {
      size(crop, where + "center_crop.", p.crop_width, p.crop_height);
      if (p.longest_edge > 0 || p.crop_width > p.resize_width || p.crop_height > p.resize_height)
        bad(dir_, std::string(kPreprocessJson) + ": '" + where + "center_crop' must fit inside a fixed 'resize'");
    }
    if (!member(obj, "rescale_factor", where).is_null()) p.rescale_factor = number(obj, "rescale_factor", where, 1e-6, 1.0);
    if (!member(obj, "mean", where).is_null()) p.mean = triple(obj, "mean", where, -1e3, 1e3);
    if (!member(obj, "std", where).is_null()) p.std = triple(obj, "std", where, 1e-6, 1e3);
    const json& pad = member(obj, "pad", where);
    if (!pad.is_null()) size(pad, where + "pad.", p.pad_width, p.pad_height);
    return p;
  }

 private:
  std::filesystem::path dir_;
};

}  // namespace

std::string ModelFiles::prompt(const std::string& label) const {
  std::string out = prompt_template;
  const auto at = out.find("{}");
  out.replace(at, 2, label);
  return out;
}

ModelFiles loadModelFiles(const std::filesystem::path& dir) {
  if (dir.empty()) bad(dir, "not set: the torch backend needs exported models");
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) bad(dir, "is not a folder");
  const std::filesystem::path manifest = dir / kPreprocessJson;
  std::ifstream in(manifest, std::ios::binary);
  if (!in) bad(dir, std::string("has no ") + kPreprocessJson);
  std::ostringstream text;
  text << in.rdbuf();
  json j;
  try {
    j = json::parse(text.str());
  } catch (const json::exception& e) {
    bad(dir, std::string(kPreprocessJson) + " is not JSON: " + e.what());
  }
  const Reader r(dir);
  if (!j.is_object() || r.text(j, "format", "") != kFormat)
    bad(dir, std::string(kPreprocessJson) + ": 'format' is not " + kFormat);

  ModelFiles m;
  m.dir = dir;
  m.model_id = r.text(j, "model_id", "");
  m.embedding_dim = static_cast<int>(r.integer(j, "embedding_dim", "", 1, 65536));
  m.prompt_template = r.text(j, "prompt_template", "");
  if (m.prompt_template.find("{}") == std::string::npos)
    bad(dir, std::string(kPreprocessJson) + ": 'prompt_template' must contain {}");
  if (j.contains("default_prompts") && !j["default_prompts"].is_null()) {
    const json& d = j["default_prompts"];
    if (!d.is_array()) bad(dir, std::string(kPreprocessJson) + ": 'default_prompts' must be an array of strings");
    for (const auto& p : d) {
      if (!p.is_string() || p.get<std::string>().empty())
        bad(dir, std::string(kPreprocessJson) + ": 'default_prompts' must be an array of strings");
      m.default_prompts.push_back(p.get<std::string>());
    }
  }

  const json& det = r.member(j, "detector", "");
  m.detector = r.file(det, "file", "detector.");
  m.nms_iou = static_cast<float>(r.number(det, "nms_iou", "detector.", 0.0, 1.0));
  m.detector_image = r.image(r.member(det, "image", "detector."), "detector.image.");

  const json& txt = r.member(j, "text", "");
  m.text = r.file(txt, "file", "text.");
  m.vocab = r.file(txt, "vocab", "text.");
  m.merges = r.file(txt, "merges", "text.");
  m.tokenizer.max_length = static_cast<int>(r.integer(txt, "max_length", "text.", 2, 4096));
  m.tokenizer.pad_token_id = r.integer(txt, "pad_token_id", "text.", 0, 1 << 30);
  m.tokenizer.bos_token = r.text(txt, "bos_token", "text.");
  m.tokenizer.eos_token = r.text(txt, "eos_token", "text.");

  if (j.contains("sam") && !j["sam"].is_null()) {
    const json& sam = j["sam"];
    SamFiles s;
    s.model = r.file(sam, "file", "sam.");
    s.mask_threshold = static_cast<float>(r.number(sam, "mask_threshold", "sam.", -1e3, 1e3));
    s.image = r.image(r.member(sam, "image", "sam."), "sam.image.");
    m.sam = std::move(s);
  }
  return m;
}

}  // namespace okrobot::perception
