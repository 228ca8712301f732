#pragma once
/// Ground truth of synthetic scans as perception needs it: which instance id (the ids of
/// `okrobot/instances/N.ids`, RgbdImage::instance_ids and the simulator's instance images) is
/// which labelled object. Read from the text of `okrobot/scene.json` (written by
/// sim::sceneToJson, format "okrobot-synth-scene/1"). Also used for the simulator's head camera.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace okrobot::perception {

/// One object of a synthetic scene, as far as perception is concerned.
struct SceneInstance {
  std::uint16_t id = 0;  ///< instance id (>= 1; 0 is "nothing" in instance images)
  std::string label;     ///< class name, e.g. "mug", "kitchen counter", "wall"
  std::string kind;      ///< structure | furniture | receptacle | graspable
  /// False for structure (floor, walls, ceiling): what an object detector is not asked about.
  bool detectable() const { return kind != "structure"; }
};

/// Instance id -> object, for every object of the scene (structure included). A plain value.
using SceneLabels = std::map<std::uint16_t, SceneInstance>;

/// Parses the objects of a scene.json text (only `objects[].id`, `label`, `kind` are read; colours,
/// poses and parts are ignored). Throws Error(Code::corrupt_input, field "okrobot/scene.json") for
/// text that is not JSON, has no `objects` array, an object without an integer id in 1..65535 or a
/// string label, or a duplicate id.
SceneLabels parseSceneLabels(std::string_view scene_json);

/// Labels a detector plausibly mistakes `label` for (mug -> cup, bowl -> plate, sofa -> armchair,
/// ...): the labels backend's confusion table. Empty for labels with no plausible sibling.
const std::vector<std::string>& labelSiblings(std::string_view label);

}  // namespace okrobot::perception
