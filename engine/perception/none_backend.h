#pragma once
/// perception.backend: none. Geometry only: maps get an obstacle grid and no semantic features.

#include "engine/perception/perception.h"

namespace okrobot::perception {

/// The geometry-only backend: no text encoder, no detector, BackendInfo{"none", "", 0, false}.
/// Works on any scan. Stateless and thread-safe.
class NoneBackend final : public Backend {
 public:
  /// {"none", "", 0, false}.
  BackendInfo info() const override;
  /// Always nullptr.
  const TextEncoder* textEncoder() const override { return nullptr; }
  /// Always nullptr (there is nothing to detect with); never throws.
  std::unique_ptr<Detector> makeDetector(const DetectorContext& context) const override;
};

}  // namespace okrobot::perception
