// depthMask: the depth pixels a map build uses.
#include <algorithm>
#include <cmath>

#include "engine/mapping/depth_mask.h"

namespace okrobot::mapping {

namespace {

std::uint8_t minConfidence(ConfidenceFilter c) {
  switch (c) {
    case ConfidenceFilter::high: return 2;
    case ConfidenceFilter::medium: return 1;
    case ConfidenceFilter::low: return 0;
  }
  return 2;
}

}  // namespace

// Which depth pixels pass: range, confidence (or, without confidence, no depth edge nearby:
// flying pixels between a foreground edge and the background are the usual artefact).
void depthMask(const scan::Frame& f, const MapOptions& o, std::vector<std::uint8_t>& ok) {
  const int w = f.depth_width, h = f.depth_height;
  ok.assign(static_cast<std::size_t>(w) * h, 0);
  const float lo = static_cast<float>(o.min_depth), hi = static_cast<float>(o.max_depth);
  const bool use_conf = !f.confidence.empty();
  const std::uint8_t need = minConfidence(o.confidence);
  const std::uint8_t need_grid = std::min(need, minConfidence(o.grid_confidence));
  const float edge = static_cast<float>(o.edge_threshold);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      const float d = f.depth[k];
      if (!(d >= lo && d <= hi)) continue;
      if (use_conf) {
        const std::uint8_t c = f.confidence[k];
        if (c < need_grid) continue;
        ok[k] = c >= need ? 2 : 1;
        continue;
      } else {
        bool edge_px = false;
        const int nb[4][2] = {{u - 1, v}, {u + 1, v}, {u, v - 1}, {u, v + 1}};
        for (const auto& q : nb) {
          if (q[0] < 0 || q[1] < 0 || q[0] >= w || q[1] >= h) continue;
          const float e = f.depth[static_cast<std::size_t>(q[1]) * w + q[0]];
          if (!(e > 0) || std::abs(e - d) > edge * d) edge_px = true;
        }
        if (edge_px) continue;
      }
      ok[k] = 2;
    }
  }
}


std::vector<SurfacePoint> surfacePoints(const scan::Frame& f, const std::vector<std::uint8_t>& ok, int step, int r,
                                        double min_cos, double max_step) {
  std::vector<SurfacePoint> out;
  const int w = f.depth_width, h = f.depth_height;
  const double fx = f.K(0, 0), fy = f.K(1, 1), cx = f.K(0, 2), cy = f.K(1, 2);
  auto valid = [&](int u, int v) { return u >= 0 && v >= 0 && u < w && v < h && ok[static_cast<std::size_t>(v) * w + u] == 2; };
  auto point = [&](int u, int v) {
    const double d = f.depth[static_cast<std::size_t>(v) * w + u];
    return Eigen::Vector3d((u - cx) / fx * d, (v - cy) / fy * d, d);
  };
  for (int v = r; v < h - r; v += step) {
    for (int u = r; u < w - r; u += step) {
      if (!valid(u, v) || !valid(u - r, v) || !valid(u + r, v) || !valid(u, v - r) || !valid(u, v + r)) continue;
      const Eigen::Vector3d p = point(u, v);
      const Eigen::Vector3d du = point(u + r, v) - point(u - r, v);
      const Eigen::Vector3d dv = point(u, v + r) - point(u, v - r);
      if (max_step > 0 && (du.norm() > max_step * p.z() || dv.norm() > max_step * p.z())) continue;
      Eigen::Vector3d n = du.cross(dv);
      const double len = n.norm();
      if (len < 1e-12) continue;
      n /= len;
      if (n.dot(p) > 0) n = -n;  // face the camera
      if (-n.dot(p.normalized()) < min_cos) continue;
      out.push_back({p, n});
    }
  }
  return out;
}

}  // namespace okrobot::mapping
