#pragma once
// Head-camera views of synthetic task objects for the manipulation tests and the grasp benchmark:
// a D435i-like camera (scaled to 320 x 240) about 1.2 m high, 0.6-0.9 m from the object, looking
// at it; masks from the render's instance ids. Header-only so tests/bench can include it.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <set>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/core/rgbd_image.h"
#include "engine/manipulation/gripper_model.h"
#include "engine/sim/renderer.h"
#include "engine/sim/scene.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/scene_mesh.h"
#include "engine/sim/tasks.h"

namespace okrobot::manipulation::testing {

/// One rendered view of one object.
struct ObjectView {
  RgbdImage image;
  std::vector<std::uint8_t> mask;  // instance id == object id
  int mask_pixels = 0;
};

/// A camera at `eye` looking at `target` (OpenCV axes), 320 x 240 with D435i-like intrinsics.
inline sim::Camera lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, int width = 320,
                          int height = 240) {
  sim::Camera cam;
  cam.width = width;
  cam.height = height;
  // D435i colour: about 605 px focal length at 640 x 480.
  cam.fx = cam.fy = 605.0 * width / 640.0;
  cam.cx = (width - 1) / 2.0;
  cam.cy = (height - 1) / 2.0;
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  cam.T_world_camera.linear().col(0) = x;
  cam.T_world_camera.linear().col(1) = y;
  cam.T_world_camera.linear().col(2) = z;
  cam.T_world_camera.translation() = eye;
  return cam;
}

/// Render object `id` from the side of `stand_xy`, trying 0.75, 0.6 and 0.9 m; the view with the
/// most mask pixels whose camera is not inside solid geometry. nullopt when none sees the object.
inline std::optional<ObjectView> viewObject(const sim::Scene& scene, const sim::SceneMesh& mesh, std::uint16_t id,
                                            const Eigen::Vector2d& stand_xy, double camera_height = 1.2) {
  const sim::Object* object = scene.find(id);
  if (!object) return std::nullopt;
  const sim::Aabb box = sim::objectBounds(*object);
  const Eigen::Vector3d target = 0.5 * (box.min + box.max);
  Eigen::Vector2d dir = stand_xy - target.head<2>();
  if (dir.norm() < 1e-6) dir = Eigen::Vector2d::UnitX();
  dir.normalize();
  std::optional<ObjectView> best;
  for (double distance : {0.75, 0.6, 0.9}) {
    const Eigen::Vector2d xy = target.head<2>() + distance * dir;
    const Eigen::Vector3d eye(xy.x(), xy.y(), camera_height);
    if (sim::pointInSolid(scene, eye)) continue;
    const sim::Camera cam = lookAt(eye, target);
    sim::RenderRequest request;
    request.rgb = false;
    const sim::RenderResult r = sim::render(mesh, cam, request);
    ObjectView view;
    view.image = sim::toRgbdImage(r, cam);
    view.mask.resize(r.instance_id.size());
    for (std::size_t i = 0; i < r.instance_id.size(); ++i) {
      view.mask[i] = r.instance_id[i] == id ? 1 : 0;
      view.mask_pixels += view.mask[i];
    }
    if (!best || view.mask_pixels > best->mask_pixels) best = std::move(view);
    if (best->mask_pixels >= 150) break;
  }
  if (!best || best->mask_pixels == 0) return std::nullopt;
  return best;
}

/// Extent along the world unit `axis` of `object`'s parts whose height range overlaps
/// [z_lo, z_hi] (where the fingers close), boxes exactly, round parts by their ellipse / ellipsoid
/// support. 0 when no part overlaps.
inline double extentAlong(const sim::Object& object, const Eigen::Vector3d& axis, double z_lo = -1e30,
                          double z_hi = 1e30) {
  double lo = 1e30, hi = -1e30;
  for (const auto& part : object.parts) {
    const sim::Aabb pb = sim::partBounds(object, part);
    if (pb.max.z() < z_lo || pb.min.z() > z_hi) continue;
    const Eigen::Isometry3d T = object.T_world_object * sim::yawPose(part.center, part.yaw);
    const Eigen::Vector3d e = T.linear().transpose() * axis;  // axis in the part frame
    const Eigen::Vector3d h = part.size / 2;
    double half = 0;
    if (part.shape == sim::Shape::box || part.shape == sim::Shape::open_box) {
      half = std::abs(e.x()) * h.x() + std::abs(e.y()) * h.y() + std::abs(e.z()) * h.z();
    } else if (part.shape == sim::Shape::sphere) {
      half = std::sqrt(std::pow(e.x() * h.x(), 2) + std::pow(e.y() * h.y(), 2) + std::pow(e.z() * h.z(), 2));
    } else {  // cylinder, tube
      half = std::sqrt(std::pow(e.x() * h.x(), 2) + std::pow(e.y() * h.y(), 2)) + std::abs(e.z()) * h.z();
    }
    const double c = T.translation().dot(axis);
    lo = std::min(lo, c - half);
    hi = std::max(hi, c + half);
  }
  return hi > lo ? hi - lo : 0.0;
}

/// True when no sample point on the fingers (final pose and the approach sweep) lies in solid geometry.
inline bool fingersCollisionFree(const sim::Scene& scene, const GripperModel& gripper, const Grasp& grasp) {
  for (const auto& p : fingerSamplePoints(gripper, grasp)) {
    if (sim::pointInSolid(scene, p)) return false;
  }
  return true;
}

/// The distinct graspable pick objects of the feasible tasks of `seed`, with a stand spot each.
struct PickTarget {
  std::uint16_t id = 0;
  Eigen::Vector2d stand_xy = Eigen::Vector2d::Zero();
};
inline std::vector<PickTarget> graspableTargets(const sim::Scene& scene, std::uint64_t seed) {
  sim::TaskOptions options;
  options.seed = seed;
  std::vector<PickTarget> out;
  std::set<std::uint16_t> seen;
  for (const auto& task : sim::generateTasks(scene, options)) {
    const sim::Object* o = scene.find(task.pick_id);
    if (!o || o->kind != sim::ObjectKind::graspable || !seen.insert(task.pick_id).second) continue;
    out.push_back({task.pick_id, task.pick_stand_xy});
  }
  return out;
}

}  // namespace okrobot::manipulation::testing
