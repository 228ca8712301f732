#include "engine/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/core/error.h"

namespace okrobot::sim {

namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;

struct ClipVertex {
  Vector3f p;   // camera frame (OpenCV axes)
  Vector3f c;   // colour
  Vector2f uv;  // texture coordinates
};

inline float hash01(int i, int j) {
  std::uint32_t h = static_cast<std::uint32_t>(i) * 73856093u ^ static_cast<std::uint32_t>(j) * 19349663u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return static_cast<float>(h & 0xffffu) * (1.0f / 65535.0f);
}

inline int ifloor(float x) { return static_cast<int>(std::floor(x)); }

// Brightness factor of a procedural texture at face coordinates (u, v) in metres.
inline float textureFactor(Texture t, float u, float v) {
  switch (t) {
    case Texture::none: return 1.0f;
    case Texture::wood: {
      const float w = 0.14f;  // plank width along u, planks 1.2 m long, staggered
      const int plank = ifloor(u / w);
      const float fu = u / w - static_cast<float>(plank);
      const float vv = v + 0.37f * static_cast<float>(plank);
      const int seg = ifloor(vv / 1.2f);
      const float fv = vv / 1.2f - static_cast<float>(seg);
      float f = 0.86f + 0.2f * hash01(plank, seg);
      f *= 0.95f + 0.05f * hash01(plank * 7 + 3, ifloor(vv / 0.04f));
      if (fu < 0.04f || fv < 0.006f) f *= 0.72f;
      return f;
    }
    case Texture::tiles: {
      const float s = 0.3f;
      const int i = ifloor(u / s), j = ifloor(v / s);
      const float fu = u / s - static_cast<float>(i), fv = v / s - static_cast<float>(j);
      if (fu < 0.025f || fv < 0.025f) return 0.7f;
      return 0.95f + 0.08f * hash01(i, j);
    }
    case Texture::fabric: return 0.93f + 0.12f * hash01(ifloor(u / 0.006f), ifloor(v / 0.006f));
    case Texture::plaster: return 0.97f + 0.05f * hash01(ifloor(u / 0.03f), ifloor(v / 0.03f));
    case Texture::carpet: return 0.88f + 0.2f * hash01(ifloor(u / 0.01f), ifloor(v / 0.01f));
    case Texture::pages: return (ifloor(v / 0.0025f) & 1) ? 0.9f : 1.0f;
  }
  return 1.0f;
}

// Per-triangle set-up, shared by the raster pass and the resolve pass (deferred shading: the
// raster pass only finds the nearest triangle per pixel; colour, texture and the other outputs are
// computed once per pixel afterwards, so overdraw costs a depth test, not a shading).
struct Setup {
  float za, zb, zc;        // 1/z as a plane over pixel coordinates
  float attr[5][3];        // r/z, g/z, b/z, u/z, v/z planes
  Vector3f normal;         // unit normal, camera frame
  std::uint16_t instance_id;
  Material material;
  Texture texture;
};

class Rasterizer {
 public:
  Rasterizer(const Camera& cam, bool attributes, std::vector<float>& inv_z, std::vector<std::uint32_t>& owner,
             std::vector<Setup>& setups)
      : cam_(cam), attributes_(attributes), iz_(inv_z), owner_(owner), setups_(setups), W_(cam.width), H_(cam.height) {}

  void triangle(const ClipVertex v[3], const SceneMesh::Triangle& t, const Vector3f& normal) {
    double x[3], y[3], iz[3];
    for (int k = 0; k < 3; ++k) {
      iz[k] = 1.0 / v[k].p.z();
      x[k] = cam_.fx * v[k].p.x() * iz[k] + cam_.cx;
      y[k] = cam_.fy * v[k].p.y() * iz[k] + cam_.cy;
    }
    const double area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
    if (std::abs(area) < 1e-12) return;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({x[0], x[1], x[2]}))));
    const int x1 = std::min(W_ - 1, static_cast<int>(std::floor(std::max({x[0], x[1], x[2]}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({y[0], y[1], y[2]}))));
    const int y1 = std::min(H_ - 1, static_cast<int>(std::floor(std::max({y[0], y[1], y[2]}))));
    if (x0 > x1 || y0 > y1) return;
    // Barycentric coordinates as planes l_k(px, py) = A_k px + B_k py + C_k.
    const double inv = 1.0 / area;
    double A[3], B[3], C[3];
    for (int k = 0; k < 3; ++k) {
      const int a = (k + 1) % 3, b = (k + 2) % 3;
      A[k] = -(y[b] - y[a]) * inv;
      B[k] = (x[b] - x[a]) * inv;
      C[k] = ((y[b] - y[a]) * x[a] - (x[b] - x[a]) * y[a]) * inv;
    }
    Setup s{};
    auto plane = [&](double q0, double q1, double q2, float& a, float& b, float& c) {
      a = static_cast<float>(q0 * A[0] + q1 * A[1] + q2 * A[2]);
      b = static_cast<float>(q0 * B[0] + q1 * B[1] + q2 * B[2]);
      c = static_cast<float>(q0 * C[0] + q1 * C[1] + q2 * C[2]);
    };
    const double za = iz[0] * A[0] + iz[1] * A[1] + iz[2] * A[2];
    const double zb = iz[0] * B[0] + iz[1] * B[1] + iz[2] * B[2];
    const double zc = iz[0] * C[0] + iz[1] * C[1] + iz[2] * C[2];
    s.za = static_cast<float>(za);
    s.zb = static_cast<float>(zb);
    s.zc = static_cast<float>(zc);
    if (attributes_) {
      for (int ch = 0; ch < 3; ++ch)
        plane(v[0].c[ch] * iz[0], v[1].c[ch] * iz[1], v[2].c[ch] * iz[2], s.attr[ch][0], s.attr[ch][1], s.attr[ch][2]);
      for (int ch = 0; ch < 2; ++ch)
        plane(v[0].uv[ch] * iz[0], v[1].uv[ch] * iz[1], v[2].uv[ch] * iz[2], s.attr[3 + ch][0], s.attr[3 + ch][1],
              s.attr[3 + ch][2]);
    }
    s.normal = normal.normalized();
    s.instance_id = t.instance_id;
    s.material = t.material;
    s.texture = t.texture;
    const auto index = static_cast<std::uint32_t>(setups_.size());
    bool drew = false;
    constexpr double kEps = 1e-6;  // pixels; a centre exactly on a shared edge goes to both triangles
    for (int py = y0; py <= y1; ++py) {
      // The row's covered span, solved from the three edge planes (no per-pixel inside tests).
      double lo = x0, hi = x1;
      bool empty = false;
      for (int k = 0; k < 3; ++k) {
        const double r = B[k] * py + C[k];
        if (A[k] > 0.0) lo = std::max(lo, std::ceil(-r / A[k] - kEps));
        else if (A[k] < 0.0) hi = std::min(hi, std::floor(-r / A[k] + kEps));
        else if (r < 0.0) empty = true;
      }
      if (empty || lo > hi) continue;
      const int xa = static_cast<int>(lo), xb = static_cast<int>(hi);
      double izv = za * xa + zb * py + zc;
      std::size_t idx = static_cast<std::size_t>(py) * W_ + xa;
      for (int px = xa; px <= xb; ++px, ++idx, izv += za) {
        const float z = static_cast<float>(izv);
        if (z > iz_[idx]) {
          iz_[idx] = z;
          owner_[idx] = index;
          drew = true;
        }
      }
    }
    if (drew) setups_.push_back(s);
  }

 private:
  const Camera& cam_;
  bool attributes_;
  std::vector<float>& iz_;
  std::vector<std::uint32_t>& owner_;
  std::vector<Setup>& setups_;
  int W_, H_;
};

struct Scratch {
  std::vector<float> inv_z;
  std::vector<std::uint32_t> owner;
  std::vector<Setup> setups;
  std::vector<Vector3f> cam;
};

ClipVertex lerp(const ClipVertex& a, const ClipVertex& b, float t) {
  return {a.p + t * (b.p - a.p), a.c + t * (b.c - a.c), a.uv + t * (b.uv - a.uv)};
}

}  // namespace

Camera centredCamera(int width, int height, double focal_px, const Eigen::Isometry3d& T_world_camera) {
  Camera c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = focal_px;
  c.cx = 0.5 * (width - 1);
  c.cy = 0.5 * (height - 1);
  c.T_world_camera = T_world_camera;
  return c;
}

Camera Camera::scaledTo(int new_width, int new_height) const {
  Camera c = *this;
  const double sx = static_cast<double>(new_width) / width, sy = static_cast<double>(new_height) / height;
  c.width = new_width;
  c.height = new_height;
  c.fx *= sx;
  c.cx *= sx;
  c.fy *= sy;
  c.cy *= sy;
  return c;
}

RgbdImage toRgbdImage(const RenderResult& result, const Camera& camera, double timestamp_s) {
  RgbdImage image;
  image.timestamp_s = timestamp_s;
  image.rgb_width = result.rgb.empty() ? 0 : result.width;
  image.rgb_height = result.rgb.empty() ? 0 : result.height;
  image.rgb = result.rgb;
  image.depth = result.depth_m;
  image.instance_ids = result.instance_id;
  image.intrinsics = {camera.fx, camera.fy, camera.cx, camera.cy, result.width, result.height};
  image.T_world_camera = camera.T_world_camera;
  return image;
}

RenderResult render(const SceneMesh& mesh, const Camera& camera, const RenderRequest& request) {
  if (camera.width <= 0 || camera.height <= 0 || camera.width > 16384 || camera.height > 16384)
    throw Error(Code::invalid_argument, "camera size must be 1..16384 pixels", "camera");
  if (!(camera.fx > 0.0) || !(camera.fy > 0.0) || !(camera.near_m > 0.0) || !(camera.far_m > camera.near_m))
    throw Error(Code::invalid_argument, "camera needs fx, fy > 0 and 0 < near < far", "camera");
  RenderResult out;
  out.width = camera.width;
  out.height = camera.height;
  const std::size_t n = static_cast<std::size_t>(camera.width) * camera.height;
  if (request.rgb) out.rgb.assign(n * 3, 0);
  if (request.instance_ids) out.instance_id.assign(n, kNoInstance);
  if (request.incidence) out.cos_incidence.assign(n, 0.0f);
  if (request.material) out.material.assign(n, 0);
  // 1/z per pixel (larger = nearer) and the set-up that owns the pixel. Per-thread scratch, reused
  // across calls: fresh multi-megabyte buffers per frame cost more in page faults than the drawing.
  thread_local Scratch scratch;
  std::vector<float>& inv_z = scratch.inv_z;
  std::vector<std::uint32_t>& owner = scratch.owner;
  std::vector<Setup>& setups = scratch.setups;
  constexpr std::uint32_t kNone = 0xffffffffu;
  inv_z.assign(n, static_cast<float>(1.0 / camera.far_m));
  owner.assign(n, kNone);
  setups.clear();
  std::vector<Vector3f>& cam = scratch.cam;

  const Eigen::Isometry3d T_cw = camera.T_world_camera.inverse();
  const Eigen::Matrix3f R = T_cw.linear().cast<float>();
  const Vector3f tr = T_cw.translation().cast<float>();
  cam.resize(mesh.positions.size());
  for (std::size_t i = 0; i < cam.size(); ++i) cam[i] = R * mesh.positions[i] + tr;

  const float near = static_cast<float>(camera.near_m), far = static_cast<float>(camera.far_m);
  // Frustum side planes through the camera centre (a small guard band of one pixel).
  const float kl = static_cast<float>(-(camera.cx + 1.0) / camera.fx);
  const float kr = static_cast<float>((camera.width - camera.cx + 1.0) / camera.fx);
  const float kt = static_cast<float>(-(camera.cy + 1.0) / camera.fy);
  const float kb = static_cast<float>((camera.height - camera.cy + 1.0) / camera.fy);
  auto outcode = [&](const Vector3f& p) {
    int c = 0;
    if (p.z() < near) c |= 1;
    if (p.z() > far) c |= 2;
    if (p.x() < kl * p.z()) c |= 4;
    if (p.x() > kr * p.z()) c |= 8;
    if (p.y() < kt * p.z()) c |= 16;
    if (p.y() > kb * p.z()) c |= 32;
    return c;
  };

  Rasterizer raster(camera, request.rgb, inv_z, owner, setups);
  const Vector3f white(255, 255, 255);
  for (const auto& t : mesh.triangles) {
    const Vector3f& a = cam[t.v[0]];
    const Vector3f& b = cam[t.v[1]];
    const Vector3f& c = cam[t.v[2]];
    const Vector3f normal = (b - a).cross(c - a);
    if (normal.dot(a) >= 0.0f) continue;  // back-facing or edge-on
    const int ca = outcode(a), cb = outcode(b), cc = outcode(c);
    if (ca & cb & cc) continue;
    ClipVertex v[3];
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t vi = t.v[k];
      v[k] = {cam[vi], request.rgb ? mesh.colors[vi] : white, request.rgb ? mesh.uvs[vi] : Vector2f::Zero()};
    }
    if (!((ca | cb | cc) & 1)) {
      raster.triangle(v, t, normal);
      continue;
    }
    // Clip against the near plane (Sutherland-Hodgman, one plane): up to four vertices.
    ClipVertex poly[4];
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      const ClipVertex& p = v[k];
      const ClipVertex& q = v[(k + 1) % 3];
      const bool p_in = p.p.z() >= near, q_in = q.p.z() >= near;
      if (p_in) poly[count++] = p;
      if (p_in != q_in) poly[count++] = lerp(p, q, (near - p.p.z()) / (q.p.z() - p.p.z()));
    }
    for (int k = 1; k + 1 < count; ++k) {
      const ClipVertex tri[3] = {poly[0], poly[k], poly[k + 1]};
      raster.triangle(tri, t, normal);
    }
  }
  // Resolve: one shading per pixel.
  if (request.depth) out.depth_m.assign(n, 0.0f);
  const float inv_fx = static_cast<float>(1.0 / camera.fx), inv_fy = static_cast<float>(1.0 / camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  for (int py = 0; py < camera.height; ++py) {
    std::size_t idx = static_cast<std::size_t>(py) * camera.width;
    const float fy = static_cast<float>(py);
    for (int px = 0; px < camera.width; ++px, ++idx) {
      const std::uint32_t o = owner[idx];
      if (o == kNone) continue;
      const Setup& s = setups[o];
      const float fx = static_cast<float>(px);
      const float z = 1.0f / inv_z[idx];
      if (request.depth) out.depth_m[idx] = z;
      if (request.instance_ids) out.instance_id[idx] = s.instance_id;
      if (request.material) out.material[idx] = static_cast<std::uint8_t>(s.material);
      if (request.incidence) {
        const Vector3f ray((fx - cx) * inv_fx, (fy - cy) * inv_fy, 1.0f);
        out.cos_incidence[idx] = std::abs(s.normal.dot(ray)) / ray.norm();
      }
      if (request.rgb) {
        const float tu = (s.attr[3][0] * fx + s.attr[3][1] * fy + s.attr[3][2]) * z;
        const float tv = (s.attr[4][0] * fx + s.attr[4][1] * fy + s.attr[4][2]) * z;
        const float f = textureFactor(s.texture, tu, tv) * z;
        std::uint8_t* dst = &out.rgb[idx * 3];
        for (int ch = 0; ch < 3; ++ch) {
          const float value = (s.attr[ch][0] * fx + s.attr[ch][1] * fy + s.attr[ch][2]) * f;
          dst[ch] = static_cast<std::uint8_t>(std::clamp(value, 0.0f, 255.0f));
        }
      }
    }
  }
  return out;
}

RenderResult render(const Scene& scene, const Camera& camera, const RenderRequest& request) {
  return render(buildSceneMesh(scene), camera, request);
}

}  // namespace okrobot::sim
