#include "engine/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

namespace okrobot::sim {

namespace {

Eigen::Isometry3d partPose(const Object& object, const Part& part) {
  return object.T_world_object * yawPose(part.center, part.yaw);
}

bool isRound(Shape s) { return s == Shape::cylinder || s == Shape::sphere || s == Shape::tube; }

// Distance from a 2-D point to the part's footprint in the part frame (0 inside).
double footprintDistance(const Part& part, const Eigen::Vector2d& q) {
  if (isRound(part.shape)) {
    const double r = 0.5 * std::max(part.size.x(), part.size.y());
    return std::max(0.0, q.norm() - r);
  }
  const double dx = std::max(0.0, std::abs(q.x()) - 0.5 * part.size.x());
  const double dy = std::max(0.0, std::abs(q.y()) - 0.5 * part.size.y());
  return std::hypot(dx, dy);
}

bool upright(const Eigen::Isometry3d& T) { return T.linear()(2, 2) > 0.999; }

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json poseJson(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  return {{"t", vec(T.translation())}, {"q_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
}

const char* shapeName(Shape s) {
  switch (s) {
    case Shape::box: return "box";
    case Shape::cylinder: return "cylinder";
    case Shape::sphere: return "sphere";
    case Shape::tube: return "tube";
    case Shape::open_box: return "open_box";
  }
  return "box";
}

const char* kindName(ObjectKind k) {
  switch (k) {
    case ObjectKind::structure: return "structure";
    case ObjectKind::furniture: return "furniture";
    case ObjectKind::receptacle: return "receptacle";
    case ObjectKind::graspable: return "graspable";
  }
  return "furniture";
}

}  // namespace

Eigen::Isometry3d yawPose(const Eigen::Vector3d& xyz, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = xyz;
  return T;
}

const Object* Scene::find(std::uint16_t id) const {
  for (const auto& o : objects)
    if (o.id == id) return &o;
  return nullptr;
}

Object* Scene::find(std::uint16_t id) {
  for (auto& o : objects)
    if (o.id == id) return &o;
  return nullptr;
}

const Room* Scene::roomAt(const Eigen::Vector2d& xy) const {
  for (const auto& r : rooms)
    if (xy.x() >= r.min.x() && xy.x() <= r.max.x() && xy.y() >= r.min.y() && xy.y() <= r.max.y()) return &r;
  return nullptr;
}

Aabb Scene::bounds() const {
  Aabb b;
  for (const auto& r : rooms) {
    b.extend(Eigen::Vector3d(r.min.x() - wall_thickness, r.min.y() - wall_thickness, 0.0));
    b.extend(Eigen::Vector3d(r.max.x() + wall_thickness, r.max.y() + wall_thickness, wall_height));
  }
  return b;
}

Aabb partBounds(const Object& object, const Part& part) {
  const Eigen::Isometry3d T = partPose(object, part);
  Aabb b;
  const Eigen::Vector3d h = 0.5 * part.size;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
    b.extend(T * c);
  }
  return b;
}

Aabb objectBounds(const Object& object) {
  Aabb b;
  for (const auto& p : object.parts) b.extend(partBounds(object, p));
  return b;
}

bool isDiscFree(const Scene& scene, const Eigen::Vector2d& xy, double radius, const FreeSpaceQuery& query) {
  // On the floor: inside some room's interior grown by half a wall (floors meet under the walls, so
  // doorways count; the walls themselves are objects and are tested below).
  const double grow = 0.5 * scene.wall_thickness;
  bool on_floor = false;
  for (const auto& r : scene.rooms) {
    if (xy.x() >= r.min.x() - grow && xy.x() <= r.max.x() + grow && xy.y() >= r.min.y() - grow &&
        xy.y() <= r.max.y() + grow) {
      on_floor = true;
      break;
    }
  }
  if (!on_floor) return false;
  for (const auto& o : scene.objects) {
    if (o.id == query.ignore_id || o.label == "floor" || o.label == "ceiling") continue;
    for (const auto& p : o.parts) {
      const Aabb b = partBounds(o, p);
      if (b.max.z() < query.z_min || b.min.z() > query.z_max) continue;
      if (xy.x() + radius < b.min.x() || xy.x() - radius > b.max.x() || xy.y() + radius < b.min.y() ||
          xy.y() - radius > b.max.y())
        continue;
      const Eigen::Isometry3d T = partPose(o, p);
      if (!upright(T)) return false;  // tilted part: its box overlaps, be conservative
      const Eigen::Vector3d q = T.inverse() * Eigen::Vector3d(xy.x(), xy.y(), T.translation().z());
      if (footprintDistance(p, q.head<2>()) < radius) return false;
    }
  }
  return true;
}

std::optional<SurfaceHit> surfaceBelow(const Scene& scene, const Eigen::Vector3d& p, std::uint16_t ignore_id) {
  std::optional<SurfaceHit> best;
  constexpr double kEps = 1e-6;
  for (const auto& o : scene.objects) {
    if (o.id == ignore_id || o.label == "ceiling") continue;
    for (const auto& part : o.parts) {
      const Eigen::Isometry3d T = partPose(o, part);
      if (!upright(T)) continue;
      const Eigen::Vector3d q = T.inverse() * p;
      if (footprintDistance(part, q.head<2>()) > 0.0) continue;
      const double bottom = T.translation().z() - 0.5 * part.size.z();
      double top = T.translation().z() + 0.5 * part.size.z();
      bool inside = false;
      if (part.shape == Shape::tube) {
        const double r_in = 0.5 * std::max(part.size.x(), part.size.y()) - part.wall;
        if (q.head<2>().norm() < r_in) {
          top = bottom + part.wall;
          inside = true;
        }
      } else if (part.shape == Shape::open_box) {
        if (std::abs(q.x()) < 0.5 * part.size.x() - part.wall && std::abs(q.y()) < 0.5 * part.size.y() - part.wall) {
          top = bottom + part.wall;
          inside = true;
        }
      }
      if (top > p.z() + kEps) continue;
      if (!best || top > best->z) best = SurfaceHit{top, o.id, inside};
    }
  }
  return best;
}

std::vector<std::uint16_t> objectsOverlapping(const Scene& scene, const Aabb& box, bool include_structure) {
  std::vector<std::uint16_t> ids;
  for (const auto& o : scene.objects) {
    if (!include_structure && o.kind == ObjectKind::structure) continue;
    const Aabb b = objectBounds(o);
    if ((b.max.array() < box.min.array()).any() || (b.min.array() > box.max.array()).any()) continue;
    ids.push_back(o.id);
  }
  return ids;
}

bool pointInSolid(const Scene& scene, const Eigen::Vector3d& p, std::uint16_t ignore_id) {
  for (const auto& o : scene.objects) {
    if (o.id == ignore_id) continue;
    for (const auto& part : o.parts) {
      const Eigen::Vector3d q = partPose(o, part).inverse() * p;
      const Eigen::Vector3d h = 0.5 * part.size;
      if ((q.cwiseAbs().array() > h.array()).any()) continue;
      switch (part.shape) {
        case Shape::box: return true;
        case Shape::cylinder:
          if (std::pow(q.x() / h.x(), 2) + std::pow(q.y() / h.y(), 2) <= 1.0) return true;
          break;
        case Shape::sphere:
          if ((q.array() / h.array()).matrix().squaredNorm() <= 1.0) return true;
          break;
        case Shape::tube: {
          const double r = q.head<2>().norm();
          const double r_out = std::max(h.x(), h.y());
          if (r <= r_out && (r >= r_out - part.wall || q.z() <= -h.z() + part.wall)) return true;
          break;
        }
        case Shape::open_box:
          if (std::abs(q.x()) >= h.x() - part.wall || std::abs(q.y()) >= h.y() - part.wall ||
              q.z() <= -h.z() + part.wall)
            return true;
          break;
      }
    }
  }
  return false;
}

std::string sceneToJson(const Scene& scene, const Eigen::Isometry3d& T_world_file) {
  using nlohmann::json;
  json rooms = json::array();
  for (const auto& r : scene.rooms)
    rooms.push_back({{"name", r.name}, {"min", {r.min.x(), r.min.y()}}, {"max", {r.max.x(), r.max.y()}}});
  json doors = json::array();
  for (const auto& d : scene.doors)
    doors.push_back({{"center", {d.center.x(), d.center.y()}}, {"wall_along_x", d.wall_along_x}, {"width", d.width}});
  json objects = json::array();
  for (const auto& o : scene.objects) {
    const Aabb b = objectBounds(o);
    json parts = json::array();
    for (const auto& p : o.parts)
      parts.push_back({{"shape", shapeName(p.shape)},
                       {"center", vec(p.center)},
                       {"yaw", p.yaw},
                       {"size", vec(p.size)},
                       {"wall", p.wall},
                       {"color", {p.color.r, p.color.g, p.color.b}},
                       {"material", static_cast<int>(p.material)}});
    json surfaces = json::array();
    for (const auto& s : o.surfaces)
      surfaces.push_back({{"center", {s.center.x(), s.center.y()}},
                          {"size", {s.size.x(), s.size.y()}},
                          {"z", s.z},
                          {"inside", s.inside}});
    objects.push_back({{"id", o.id},
                       {"label", o.label},
                       {"color", o.color_name},
                       {"kind", kindName(o.kind)},
                       {"room", o.room},
                       {"support_id", o.support_id},
                       {"pose_world", poseJson(o.T_world_object)},
                       {"pose_file", poseJson(T_world_file.inverse() * o.T_world_object)},
                       {"aabb_world", {{"min", vec(b.min)}, {"max", vec(b.max)}}},
                       {"parts", parts},
                       {"surfaces", surfaces}});
  }
  json j = {{"format", "okrobot-synth-scene/1"},
            {"seed", scene.seed},
            {"frame", "world: z up, floor at z=0, metres; pose_file: in the scan file's frame (first camera, OpenGL axes)"},
            {"T_world_file", poseJson(T_world_file)},
            {"wall_height", scene.wall_height},
            {"wall_thickness", scene.wall_thickness},
            {"rooms", rooms},
            {"doors", doors},
            {"objects", objects}};
  return j.dump(1);
}

}  // namespace okrobot::sim
