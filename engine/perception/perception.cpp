#include "engine/perception/perception.h"

#include "engine/perception/labels_backend.h"
#include "engine/perception/none_backend.h"
#include "engine/perception/torch_backend.h"

namespace okrobot::perception {

const BackendRegistry& backendRegistry() {
  static const BackendRegistry registry = [] {
    BackendRegistry r("perception.backend");
    r.add({"labels",
           "synthetic homes only: ground-truth instances with seeded misses, label confusions, mask and score "
           "jitter; lexical n-gram text encoder",
           {"perception.miss_rate", "perception.confusion_rate", "perception.mask_jitter_px", "perception.score_jitter"},
           [](const PerceptionConfig& c) -> std::unique_ptr<Backend> { return std::make_unique<LabelsBackend>(c); }});
    r.add({"torch", "TorchScript OWL-ViT (+ optional SAM) exported by scripts/export_models.py, via LibTorch",
           {"perception.model_dir", "perception.device", "perception.score_threshold"},
           [](const PerceptionConfig& c) { return makeTorchBackend(c); }});
    r.add({"none", "geometry only: obstacle grid, no semantic queries", {},
           [](const PerceptionConfig&) -> std::unique_ptr<Backend> { return std::make_unique<NoneBackend>(); }});
    return r;
  }();
  return registry;
}

std::unique_ptr<Backend> makeBackend(const PerceptionConfig& config) {
  return backendRegistry().create(config.backend, config);
}

float similarity(const std::vector<float>& a, const std::vector<float>& b) noexcept {
  if (a.size() != b.size()) return 0.0f;
  double dot = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) dot += static_cast<double>(a[i]) * b[i];
  return static_cast<float>(dot);
}

}  // namespace okrobot::perception
