#include "engine/sim/scene_mesh.h"

#include <algorithm>
#include <cmath>

namespace okrobot::sim {

namespace {

using Eigen::Vector2f;
using Eigen::Vector3d;
using Eigen::Vector3f;

class MeshBuilder {
 public:
  MeshBuilder(const Scene& scene, const MeshOptions& options, SceneMesh& mesh)
      : scene_(scene), options_(options), mesh_(mesh) {}

  void addObject(const Object& object) {
    for (const auto& part : object.parts) {
      T_ = object.T_world_object * yawPose(part.center, part.yaw);
      part_ = &part;
      id_ = object.id;
      const Vector3d h = 0.5 * part.size;
      switch (part.shape) {
        case Shape::box: addBox(Vector3d::Zero(), h, true); break;
        case Shape::cylinder: addCylinder(std::max(h.x(), h.y()), -h.z(), h.z(), false, true, true); break;
        case Shape::sphere: addSphere(h); break;
        case Shape::tube: addTube(h); break;
        case Shape::open_box: addOpenBox(h); break;
      }
    }
  }

 private:
  // Light arriving at world point p with world normal n; 1.0 = fully lit albedo.
  float light(const Vector3d& p, const Vector3d& n) const {
    if (!options_.lighting) return 1.0f;
    const Vector3d probe = p + 0.05 * n;
    const Room* room = scene_.roomAt(probe.head<2>());
    if (!room && !scene_.rooms.empty()) {
      double best = 1e30;
      for (const auto& r : scene_.rooms) {
        const double d = (r.light.head<2>() - probe.head<2>()).squaredNorm();
        if (d < best) {
          best = d;
          room = &r;
        }
      }
    }
    double value = 0.42;
    if (room) {
      const Vector3d to = room->light - p;
      const double d = to.norm();
      const double lambert = std::max(0.0, n.dot(to / std::max(d, 1e-6)));
      value += 0.85 * lambert / (1.0 + 0.09 * d * d);
      // Darker towards the walls' feet and the room's corners (cheap ambient occlusion).
      const double wall_dist = std::min({p.x() - room->min.x(), room->max.x() - p.x(), p.y() - room->min.y(),
                                         room->max.y() - p.y()});
      value *= 0.8 + 0.2 * std::clamp(wall_dist / 0.5, 0.0, 1.0);
    }
    const Vector3d fill = Vector3d(0.3, -0.5, 0.8).normalized();
    value += 0.12 * std::max(0.0, n.dot(fill));
    if (std::abs(n.z()) < 0.7) value *= 0.75 + 0.25 * std::clamp(p.z() / 0.35, 0.0, 1.0);
    return static_cast<float>(value);
  }

  std::uint32_t vertex(const Vector3d& p_local, const Vector3d& n_local, const Vector3d& u_axis,
                       const Vector3d& v_axis) {
    const Vector3d p = T_ * p_local;
    const Vector3d n = (T_.linear() * n_local).normalized();
    const float l = light(p, n);
    const Rgb& c = part_->color;
    mesh_.positions.push_back(p.cast<float>());
    mesh_.colors.push_back(Vector3f(c.r, c.g, c.b) * l);
    const Vector3d uw = T_.linear() * u_axis, vw = T_.linear() * v_axis;
    mesh_.uvs.push_back(Vector2f(static_cast<float>(p.dot(uw)), static_cast<float>(p.dot(vw))));
    return static_cast<std::uint32_t>(mesh_.positions.size() - 1);
  }

  void tri(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    SceneMesh::Triangle t;
    t.v[0] = a;
    t.v[1] = b;
    t.v[2] = c;
    t.instance_id = id_;
    t.material = part_->material;
    t.texture = part_->texture;
    mesh_.triangles.push_back(t);
  }

  // Planar face origin + s*U + t*V (s, t in 0..1), facing along U x V, split into a grid.
  void addFace(const Vector3d& origin, const Vector3d& U, const Vector3d& V) {
    const Vector3d n = U.cross(V).normalized();
    const int nu = std::max(1, static_cast<int>(std::ceil(U.norm() / options_.max_edge)));
    const int nv = std::max(1, static_cast<int>(std::ceil(V.norm() / options_.max_edge)));
    const Vector3d ua = U.normalized(), va = V.normalized();
    const std::uint32_t base = static_cast<std::uint32_t>(mesh_.positions.size());
    for (int j = 0; j <= nv; ++j)
      for (int i = 0; i <= nu; ++i)
        vertex(origin + (double(i) / nu) * U + (double(j) / nv) * V, n, ua, va);
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i) {
        const std::uint32_t a = base + j * (nu + 1) + i;
        tri(a, a + 1, a + nu + 2);
        tri(a, a + nu + 2, a + nu + 1);
      }
  }

  // Axis-aligned box (part frame) centred at c with half extents h. outward=false flips the faces
  // (unused), top=false leaves the top face out.
  void addBox(const Vector3d& c, const Vector3d& h, bool top) {
    const double x0 = c.x() - h.x(), x1 = c.x() + h.x(), y0 = c.y() - h.y(), y1 = c.y() + h.y();
    const double z0 = c.z() - h.z(), z1 = c.z() + h.z();
    const double dx = x1 - x0, dy = y1 - y0, dz = z1 - z0;
    addFace({x0, y0, z0}, {dx, 0, 0}, {0, 0, dz});   // -y
    addFace({x1, y1, z0}, {-dx, 0, 0}, {0, 0, dz});  // +y
    addFace({x0, y1, z0}, {0, -dy, 0}, {0, 0, dz});  // -x
    addFace({x1, y0, z0}, {0, dy, 0}, {0, 0, dz});   // +x
    if (top) addFace({x0, y0, z1}, {dx, 0, 0}, {0, dy, 0});  // +z
    addFace({x0, y1, z0}, {dx, 0, 0}, {0, -dy, 0});           // -z
  }

  // Vertical cylinder of radius r from z0 to z1. inward: the side faces point to the axis.
  void addCylinder(double r, double z0, double z1, bool inward, bool top, bool bottom) {
    const double rx = r * (part_->size.x() / std::max(part_->size.x(), part_->size.y()));
    const double ry = r * (part_->size.y() / std::max(part_->size.x(), part_->size.y()));
    const int n = options_.round_segments;
    const int rows = std::max(1, static_cast<int>(std::ceil((z1 - z0) / options_.max_edge)));
    const std::uint32_t base = static_cast<std::uint32_t>(mesh_.positions.size());
    for (int j = 0; j <= rows; ++j)
      for (int i = 0; i <= n; ++i) {
        const double a = 2.0 * M_PI * i / n;
        const Vector3d normal(std::cos(a), std::sin(a), 0.0);
        const double z = z0 + (z1 - z0) * j / rows;
        vertex(Vector3d(rx * std::cos(a), ry * std::sin(a), z), inward ? -normal : normal,
               Vector3d(-std::sin(a), std::cos(a), 0), Vector3d::UnitZ());
      }
    for (int j = 0; j < rows; ++j)
      for (int i = 0; i < n; ++i) {
        const std::uint32_t a = base + j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
        if (inward) {
          tri(a, c, b);
          tri(a, d, c);
        } else {
          tri(a, b, c);
          tri(a, c, d);
        }
      }
    if (top) addDisc(rx, ry, z1, true);
    if (bottom) addDisc(rx, ry, z0, false);
  }

  void addDisc(double rx, double ry, double z, bool up) {
    const int n = options_.round_segments;
    const Vector3d normal(0, 0, up ? 1 : -1);
    const std::uint32_t centre = vertex(Vector3d(0, 0, z), normal, Vector3d::UnitX(), Vector3d::UnitY());
    const std::uint32_t base = static_cast<std::uint32_t>(mesh_.positions.size());
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * i / n;
      vertex(Vector3d(rx * std::cos(a), ry * std::sin(a), z), normal, Vector3d::UnitX(), Vector3d::UnitY());
    }
    for (int i = 0; i < n; ++i) {
      const std::uint32_t a = base + i, b = base + (i + 1) % n;
      if (up)
        tri(centre, a, b);
      else
        tri(centre, b, a);
    }
  }

  void addRing(double r_out, double r_in, double z) {
    const int n = options_.round_segments;
    const std::uint32_t base = static_cast<std::uint32_t>(mesh_.positions.size());
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * i / n;
      vertex(Vector3d(r_out * std::cos(a), r_out * std::sin(a), z), Vector3d::UnitZ(), Vector3d::UnitX(), Vector3d::UnitY());
      vertex(Vector3d(r_in * std::cos(a), r_in * std::sin(a), z), Vector3d::UnitZ(), Vector3d::UnitX(), Vector3d::UnitY());
    }
    for (int i = 0; i < n; ++i) {
      const std::uint32_t o0 = base + 2 * i, i0 = o0 + 1, o1 = base + 2 * ((i + 1) % n), i1 = o1 + 1;
      tri(o0, o1, i1);
      tri(o0, i1, i0);
    }
  }

  void addTube(const Vector3d& h) {
    const double r = std::max(h.x(), h.y()), w = std::min(part_->wall, 0.45 * r);
    addCylinder(r, -h.z(), h.z(), false, false, true);
    addCylinder(r - w, -h.z() + w, h.z(), true, false, false);
    addRing(r, r - w, h.z());
    addDisc(r - w, r - w, -h.z() + w, true);
  }

  void addOpenBox(const Vector3d& h) {
    const double w = std::min({part_->wall, 0.45 * h.x(), 0.45 * h.y()});
    // Outer shell without top, inner shell facing in, the rim as four thin strips.
    addBox(Vector3d::Zero(), h, false);
    const double x0 = -h.x() + w, x1 = h.x() - w, y0 = -h.y() + w, y1 = h.y() - w;
    const double z0 = -h.z() + w, z1 = h.z();
    const double dx = x1 - x0, dy = y1 - y0, dz = z1 - z0;
    addFace({x1, y0, z0}, {-dx, 0, 0}, {0, 0, dz});  // inner wall at y0, facing +y
    addFace({x0, y1, z0}, {dx, 0, 0}, {0, 0, dz});   // inner wall at y1, facing -y
    addFace({x0, y0, z0}, {0, dy, 0}, {0, 0, dz});   // inner wall at x0, facing +x
    addFace({x1, y1, z0}, {0, -dy, 0}, {0, 0, dz});  // inner wall at x1, facing -x
    addFace({x0, y0, z0}, {dx, 0, 0}, {0, dy, 0});   // inner bottom, up
    const double X0 = -h.x(), X1 = h.x(), Y0 = -h.y();
    addFace({X0, Y0, z1}, {X1 - X0, 0, 0}, {0, w, 0});
    addFace({X0, y1, z1}, {X1 - X0, 0, 0}, {0, w, 0});
    addFace({X0, y0, z1}, {w, 0, 0}, {0, dy, 0});
    addFace({x1, y0, z1}, {w, 0, 0}, {0, dy, 0});
  }

  void addSphere(const Vector3d& h) {
    const int rings = 8, segs = 14;
    const std::uint32_t base = static_cast<std::uint32_t>(mesh_.positions.size());
    for (int j = 0; j <= rings; ++j) {
      const double phi = M_PI * j / rings;  // 0 at the top
      for (int i = 0; i <= segs; ++i) {
        const double a = 2.0 * M_PI * i / segs;
        const Vector3d unit(std::sin(phi) * std::cos(a), std::sin(phi) * std::sin(a), std::cos(phi));
        const Vector3d p = unit.cwiseProduct(h);
        const Vector3d n = unit.cwiseQuotient(h).normalized();
        vertex(p, n, Vector3d(-std::sin(a), std::cos(a), 0), Vector3d::UnitZ());
      }
    }
    for (int j = 0; j < rings; ++j)
      for (int i = 0; i < segs; ++i) {
        const std::uint32_t a = base + j * (segs + 1) + i, b = a + 1, c = a + segs + 2, d = a + segs + 1;
        // Rows go from the top down: (a, d, c) is counter-clockwise seen from outside.
        tri(a, d, c);
        tri(a, c, b);
      }
  }

  const Scene& scene_;
  const MeshOptions& options_;
  SceneMesh& mesh_;
  Eigen::Isometry3d T_ = Eigen::Isometry3d::Identity();
  const Part* part_ = nullptr;
  std::uint16_t id_ = 0;
};

}  // namespace

SceneMesh buildSceneMesh(const Scene& scene, const MeshOptions& options) {
  SceneMesh mesh;
  MeshBuilder builder(scene, options, mesh);
  for (const auto& object : scene.objects) builder.addObject(object);
  return mesh;
}

}  // namespace okrobot::sim
