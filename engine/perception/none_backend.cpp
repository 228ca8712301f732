#include "engine/perception/none_backend.h"

namespace okrobot::perception {

BackendInfo NoneBackend::info() const { return {"none", "", 0, false}; }

std::unique_ptr<Detector> NoneBackend::makeDetector(const DetectorContext&) const { return nullptr; }

}  // namespace okrobot::perception
