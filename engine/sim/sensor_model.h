#pragma once
/// Realism knobs for synthetic LiDAR scans: depth noise growing with distance, missing depth on
/// dark / shiny surfaces and at grazing angles, confidence 0/1/2 from angle and distance, and a
/// slight drift of the reported camera poses. All seeded; defaults resemble an iPhone LiDAR scan.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/sim/renderer.h"

namespace okrobot::sim {

/// Parameters of the sensor model. scale() multiplies every noise term (0 = perfect data).
struct SensorOptions {
  double depth_sigma_base_m = 0.002;    ///< depth noise sigma at 0 m
  double depth_sigma_per_m2 = 0.0025;   ///< + this times depth^2 (about 1 cm at 2 m, 4 cm at 4 m)
  double dark_dropout = 0.55;           ///< probability that a dark-material pixel has no depth
  double shiny_dropout = 0.3;           ///< same for shiny surfaces
  double grazing_cos = 0.12;            ///< below this |cos| of incidence, depth is often missing
  double grazing_dropout = 0.6;
  double max_range_m = 5.0;             ///< no depth farther than this
  double conf_high_depth_m = 2.5;       ///< confidence 2 needs depth below this ...
  double conf_high_cos = 0.45;          ///< ... and |cos| of incidence above this
  double conf_medium_depth_m = 4.0;     ///< confidence 1 needs depth below this ...
  double conf_medium_cos = 0.2;         ///< ... and |cos| above this; else 0
  double drift_translation_m_per_sqrt_s = 0.0015;  ///< pose drift random walk (position)
  double drift_yaw_rad_per_sqrt_s = 0.0006;        ///< pose drift random walk (yaw about gravity)
  double noise_scale = 1.0;  ///< multiplies sigmas, dropouts and drift; 0 turns the model off

  /// Preset by name: "none" (0), "low" (0.5), "default" (1), "high" (2). Throws
  /// Error(invalid_argument) for another name.
  static SensorOptions preset(const std::string& name);
};

/// LiDAR depth and confidence of one frame.
struct DepthFrame {
  std::vector<float> depth_m;             ///< 0 where missing
  std::vector<std::uint8_t> confidence;   ///< 0 low, 1 medium, 2 high
};

/// Apply the model to a depth render (which needs depth_m, cos_incidence and material filled).
/// `seed` should differ per frame (e.g. mixSeed(scene seed, frame index)). Thread-safe.
DepthFrame applySensorModel(const RenderResult& depth_render, const SensorOptions& options, std::uint64_t seed);

/// Poses as the phone would report them: `T_file_camera` (true poses in the file frame) with a
/// slowly growing random-walk error; the first pose is unchanged (so it stays identity). Thread-safe.
std::vector<Eigen::Isometry3d> applyPoseDrift(const std::vector<Eigen::Isometry3d>& T_file_camera,
                                              const std::vector<double>& timestamps,
                                              const SensorOptions& options, std::uint64_t seed);

}  // namespace okrobot::sim
