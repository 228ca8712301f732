#include "engine/sim_robot/sim_collision.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace okrobot::sim {

namespace {

constexpr double kSpacing = 0.025;  // metres between surface samples
constexpr double kMargin = 0.005;   // shapes shrunk by this: grazing is no contact
constexpr double kRugHeight = 0.02; // parts whose top is below this never count (as FreeSpaceQuery::z_min)

bool isGripperLink(const std::string& link) {
  return link == "link_wrist_yaw" || link == "link_wrist_pitch" || link == "link_wrist_roll" ||
         link == "link_gripper_s3_body" || link == "link_gripper_finger_left" || link == "link_gripper_finger_right";
}

// Points on the surface of a box of half extents `h` (and its centre), at most kSpacing apart.
std::vector<Eigen::Vector3d> surfaceSamples(const Eigen::Vector3d& h) {
  std::array<int, 3> n{};
  for (int a = 0; a < 3; ++a) n[a] = std::max(2, static_cast<int>(std::ceil(2 * h[a] / kSpacing)) + 1);
  std::vector<Eigen::Vector3d> out;
  out.emplace_back(Eigen::Vector3d::Zero());
  for (int i = 0; i < n[0]; ++i)
    for (int j = 0; j < n[1]; ++j)
      for (int k = 0; k < n[2]; ++k) {
        const bool on_surface = i == 0 || j == 0 || k == 0 || i == n[0] - 1 || j == n[1] - 1 || k == n[2] - 1;
        if (!on_surface) continue;
        out.emplace_back(-h.x() + 2 * h.x() * i / (n[0] - 1), -h.y() + 2 * h.y() * j / (n[1] - 1),
                         -h.z() + 2 * h.z() * k / (n[2] - 1));
      }
  return out;
}

bool insideSolid(const Eigen::Vector3d& q, const Eigen::Vector3d& h, Shape shape, double wall) {
  if (std::abs(q.x()) > h.x() || std::abs(q.y()) > h.y() || std::abs(q.z()) > h.z()) return false;
  switch (shape) {
    case Shape::box: return true;
    case Shape::cylinder: return std::pow(q.x() / h.x(), 2) + std::pow(q.y() / h.y(), 2) <= 1.0;
    case Shape::sphere: return (q.array() / h.array()).matrix().squaredNorm() <= 1.0;
    case Shape::tube: {
      const double r = q.head<2>().norm(), r_out = std::max(h.x(), h.y());
      return r <= r_out && (r >= r_out - wall || q.z() <= -h.z() + wall);
    }
    case Shape::open_box:
      return std::abs(q.x()) >= h.x() - wall || std::abs(q.y()) >= h.y() - wall || q.z() <= -h.z() + wall;
  }
  return false;
}

Aabb worldBox(const Eigen::Isometry3d& T, const Eigen::Vector3d& h) {
  const Eigen::Vector3d c = T.translation();
  const Eigen::Vector3d e = T.linear().cwiseAbs() * h;
  Aabb b;
  b.min = c - e;
  b.max = c + e;
  return b;
}

bool overlaps(const Aabb& a, const Aabb& b) {
  return !((a.max.array() < b.min.array()).any() || (a.min.array() > b.max.array()).any());
}

}  // namespace

const Contact* deeperHardContact(const ContactSet& next, const ContactSet& now) {
  for (const auto& [key, c] : next) {
    if (c.kind != ContactKind::hard) continue;
    const auto it = now.find(key);
    if (it == now.end() || c.depth > it->second.depth) return &c;
  }
  return nullptr;
}

RobotCollider::RobotCollider(const okrobot::model::StretchModel& model) : model_(model) {
  std::map<std::string, std::size_t> index;
  for (const auto& s : model.collisionShapes()) {
    if (s.link == "link_left_wheel" || s.link == "link_right_wheel" || s.link == "laser") continue;
    auto [it, added] = index.emplace(s.link, links_.size());
    if (added) {
      links_.push_back(s.link);
      gripper_link_.push_back(isGripperLink(s.link));
    }
    SampledShape shape;
    shape.link = it->second;
    shape.T_link_shape = s.T_link_shape;
    // Cylinders and spheres are sampled as their bounding boxes (conservative by a few mm).
    Eigen::Vector3d h = 0.5 * s.size;
    if (s.type != okrobot::model::CollisionShape::Type::box) h = Eigen::Vector3d(s.size.x(), s.size.y(), 0.5 * s.size.z());
    if (s.type == okrobot::model::CollisionShape::Type::sphere) h = s.size;
    for (int a = 0; a < 3; ++a) h[a] = std::max(h[a] - kMargin, 0.5 * h[a]);
    shape.half = h;
    shape.points = surfaceSamples(h);
    shapes_.push_back(std::move(shape));
  }
}

void RobotCollider::setScene(const Scene& scene, std::uint16_t ignore_id) {
  parts_.clear();
  labels_.clear();
  for (const auto& o : scene.objects) {
    labels_[o.id] = o.label;
    if (o.id == ignore_id || o.label == "floor" || o.label == "ceiling") continue;
    for (const auto& part : o.parts) {
      SolidPart p;
      p.object = o.id;
      const bool graspable = o.kind == ObjectKind::graspable;
      p.kind_for_gripper = graspable ? ContactKind::grasp : ContactKind::hard;
      p.kind_for_other = graspable ? ContactKind::light : ContactKind::hard;
      const Eigen::Isometry3d T_world_part = o.T_world_object * yawPose(part.center, part.yaw);
      p.T_part_world = T_world_part.inverse();
      p.half = 0.5 * part.size;
      p.shape = part.shape;
      p.wall = part.wall;
      p.box = worldBox(T_world_part, p.half);
      if (p.box.max.z() < kRugHeight) continue;
      parts_.push_back(p);
    }
  }
}

ContactSet RobotCollider::contacts(const Eigen::Isometry3d& T_world_base, const okrobot::model::JointValues& q) const {
  // The driver reports the fingers at the gripper's aperture (joint_states); pose them so.
  const std::vector<Eigen::Isometry3d> T_base_links = model_.linkPoses(links_, okrobot::model::withFingersAtAperture(q));
  ContactSet out;
  std::vector<const SolidPart*> near;
  for (const auto& shape : shapes_) {
    const Eigen::Isometry3d T = T_world_base * T_base_links[shape.link] * shape.T_link_shape;
    const Aabb box = worldBox(T, shape.half);
    near.clear();
    for (const auto& p : parts_)
      if (overlaps(box, p.box)) near.push_back(&p);
    if (near.empty()) continue;
    for (const auto* p : near) {
      const Eigen::Isometry3d T_part_shape = p->T_part_world * T;
      int inside = 0;
      for (const auto& pt : shape.points)
        if (insideSolid(T_part_shape * pt, p->half, p->shape, p->wall)) ++inside;
      if (inside == 0) continue;
      Contact& c = out[{shape.link, p->object}];
      c.link = shape.link;
      c.object = p->object;
      c.kind = gripper_link_[shape.link] ? p->kind_for_gripper : p->kind_for_other;
      c.depth += inside;
    }
  }
  return out;
}

std::string RobotCollider::objectLabel(std::uint16_t id) const {
  const auto it = labels_.find(id);
  return it == labels_.end() ? std::string() : it->second;
}

}  // namespace okrobot::sim
