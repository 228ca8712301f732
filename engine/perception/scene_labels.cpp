#include "engine/perception/scene_labels.h"

#include <nlohmann/json.hpp>
#include <unordered_map>

#include "engine/core/error.h"

namespace okrobot::perception {

namespace {

constexpr const char* kEntry = "okrobot/scene.json";

[[noreturn]] void corrupt(const std::string& why) {
  throw Error(Code::corrupt_input, std::string(kEntry) + ": " + why, kEntry);
}

}  // namespace

SceneLabels parseSceneLabels(std::string_view scene_json) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(scene_json.begin(), scene_json.end());
  } catch (const nlohmann::json::exception& e) {
    corrupt(std::string("not JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("objects") || !j["objects"].is_array()) corrupt("no 'objects' array");
  SceneLabels labels;
  for (const auto& o : j["objects"]) {
    if (!o.is_object() || !o.contains("id") || !o["id"].is_number_integer()) corrupt("an object without an integer 'id'");
    const auto id = o["id"].get<std::int64_t>();
    if (id < 1 || id > 65535) corrupt("object id " + std::to_string(id) + " is outside 1..65535");
    if (!o.contains("label") || !o["label"].is_string()) corrupt("object " + std::to_string(id) + " has no string 'label'");
    SceneInstance inst;
    inst.id = static_cast<std::uint16_t>(id);
    inst.label = o["label"].get<std::string>();
    if (o.contains("kind") && o["kind"].is_string()) inst.kind = o["kind"].get<std::string>();
    if (!labels.emplace(inst.id, std::move(inst)).second) corrupt("object id " + std::to_string(id) + " appears twice");
  }
  return labels;
}

const std::vector<std::string>& labelSiblings(std::string_view label) {
  // Confusions an open-vocabulary detector really makes between household classes: similar shape
  // and size, same place in a home. Only pairs a person would also hesitate over.
  static const std::unordered_map<std::string, std::vector<std::string>> table = {
      {"mug", {"cup"}},
      {"cup", {"mug", "glass"}},
      {"bowl", {"plate"}},
      {"plate", {"bowl"}},
      {"bottle", {"can", "vase"}},
      {"can", {"bottle", "cup"}},
      {"basket", {"box", "bin"}},
      {"box", {"basket"}},
      {"small box", {"box"}},
      {"trash can", {"bin", "bucket"}},
      {"tray", {"plate"}},
      {"apple", {"orange", "ball"}},
      {"banana", {"plantain"}},
      {"book", {"notebook"}},
      {"remote", {"phone"}},
      {"sponge", {"towel"}},
      {"toy", {"ball", "stuffed animal"}},
      {"chair", {"stool", "armchair"}},
      {"sofa", {"couch", "armchair"}},
      {"bed", {"sofa"}},
      {"table", {"desk"}},
      {"coffee table", {"table"}},
      {"dining table", {"table", "desk"}},
      {"desk", {"table"}},
      {"nightstand", {"cabinet", "dresser"}},
      {"dresser", {"cabinet"}},
      {"cabinet", {"dresser"}},
      {"tv stand", {"cabinet"}},
      {"shelf", {"bookshelf"}},
      {"kitchen counter", {"cabinet"}},
      {"refrigerator", {"cabinet"}},
      {"tv", {"monitor"}},
  };
  static const std::vector<std::string> none;
  const auto it = table.find(std::string(label));
  return it == table.end() ? none : it->second;
}

}  // namespace okrobot::perception
