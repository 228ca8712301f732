#include "engine/sim/sensor_model.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "engine/core/error.h"
#include "engine/sim/rng.h"

namespace okrobot::sim {

SensorOptions SensorOptions::preset(const std::string& name) {
  SensorOptions o;
  if (name == "none") o.noise_scale = 0.0;
  else if (name == "low") o.noise_scale = 0.5;
  else if (name == "default") o.noise_scale = 1.0;
  else if (name == "high") o.noise_scale = 2.0;
  else
    throw Error(Code::invalid_argument, "noise must be none, low, default or high, got '" + name + "'", "noise");
  return o;
}

DepthFrame applySensorModel(const RenderResult& r, const SensorOptions& o, std::uint64_t seed) {
  const std::size_t n = static_cast<std::size_t>(r.width) * r.height;
  if (r.depth_m.size() != n)
    throw Error(Code::invalid_argument, "applySensorModel needs a depth render", "depth_m");
  const bool have_cos = r.cos_incidence.size() == n, have_mat = r.material.size() == n;
  DepthFrame out;
  out.depth_m.resize(n);
  out.confidence.resize(n);
  Rng rng(seed);
  const double s = o.noise_scale;
  for (std::size_t i = 0; i < n; ++i) {
    double d = r.depth_m[i];
    const double c = have_cos ? r.cos_incidence[i] : 1.0;
    if (d <= 0.0 || d > o.max_range_m) {
      out.depth_m[i] = 0.0f;
      out.confidence[i] = 0;
      continue;
    }
    if (s > 0.0) {
      double drop = 0.0;
      if (have_mat) {
        const auto m = static_cast<Material>(r.material[i]);
        if (m == Material::dark) drop = o.dark_dropout;
        if (m == Material::shiny) drop = o.shiny_dropout;
      }
      if (c < o.grazing_cos) drop = std::max(drop, o.grazing_dropout);
      if (rng.chance(std::min(1.0, drop * s))) {
        out.depth_m[i] = 0.0f;
        out.confidence[i] = 0;
        continue;
      }
      d += s * (o.depth_sigma_base_m + o.depth_sigma_per_m2 * d * d) * rng.normal();
    }
    out.depth_m[i] = static_cast<float>(std::max(0.0, d));
    std::uint8_t conf = 0;
    if (d < o.conf_high_depth_m && c > o.conf_high_cos) conf = 2;
    else if (d < o.conf_medium_depth_m && c > o.conf_medium_cos) conf = 1;
    out.confidence[i] = conf;
  }
  return out;
}

std::vector<Eigen::Isometry3d> applyPoseDrift(const std::vector<Eigen::Isometry3d>& T_file_camera,
                                              const std::vector<double>& timestamps, const SensorOptions& o,
                                              std::uint64_t seed) {
  std::vector<Eigen::Isometry3d> out = T_file_camera;
  if (o.noise_scale <= 0.0 || out.empty()) return out;
  Rng rng(seed);
  // The drift lives in the file frame; gravity there is the first camera's -y (OpenGL y up) only
  // roughly, so the yaw walk turns about the first camera's up axis, close enough for a small error.
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  Eigen::Vector3d dt = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  for (std::size_t k = 1; k < out.size(); ++k) {
    const double step = std::max(0.0, (k < timestamps.size() ? timestamps[k] - timestamps[k - 1] : 1.0 / 30));
    const double sq = std::sqrt(step) * o.noise_scale;
    dt += o.drift_translation_m_per_sqrt_s * sq * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    yaw += o.drift_yaw_rad_per_sqrt_s * sq * rng.normal();
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    D.linear() = Eigen::AngleAxisd(yaw, up).toRotationMatrix();
    D.translation() = dt;
    out[k] = D * T_file_camera[k];
  }
  return out;
}

}  // namespace okrobot::sim
