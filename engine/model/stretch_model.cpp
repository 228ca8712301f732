#include "engine/model/stretch_model.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <urdf_parser/urdf_parser.h>

#include "engine/core/error.h"

namespace okrobot::model {

namespace {

Eigen::Isometry3d toEigen(const urdf::Pose& pose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return T;
}

JointInfo::Type toType(int urdf_type) {
  switch (urdf_type) {
    case urdf::Joint::FIXED: return JointInfo::Type::fixed;
    case urdf::Joint::REVOLUTE: return JointInfo::Type::revolute;
    case urdf::Joint::CONTINUOUS: return JointInfo::Type::continuous;
    case urdf::Joint::PRISMATIC: return JointInfo::Type::prismatic;
    default: return JointInfo::Type::other;
  }
}

bool isAggregateArm(const std::string& name) { return name == "joint_arm" || name == "wrist_extension"; }

// The driver's names that are not URDF joints and have no fixed limits.
bool isDriverOnly(const std::string& name) {
  return name == "translate_mobile_base" || name == "rotate_mobile_base" || name == "gripper_aperture" ||
         name == "joint_gripper_finger_left" || name == "joint_gripper_finger_right";
}

}  // namespace

StretchModel StretchModel::load(const std::string& urdf_path) {
  std::ifstream in(urdf_path, std::ios::binary);
  if (!in) throw Error(Code::io_error, "cannot read URDF " + urdf_path, urdf_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), urdf_path);
}

StretchModel StretchModel::parse(const std::string& urdf_xml, const std::string& source) {
  urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(urdf_xml);
  if (!urdf_model) throw Error(Code::corrupt_input, "urdfdom could not parse " + source, source);
  StretchModel model;
  model.name_ = urdf_model->getName();
  if (!urdf_model->getRoot()) throw Error(Code::corrupt_input, "URDF has no root link: " + source, source);
  model.root_link_ = urdf_model->getRoot()->name;
  // urdfdom keeps joints in a map; order by name for a stable table.
  for (const auto& [name, j] : urdf_model->joints_) {
    JointInfo info;
    info.name = name;
    info.type = toType(j->type);
    info.parent_link = j->parent_link_name;
    info.child_link = j->child_link_name;
    info.T_parent_joint = toEigen(j->parent_to_joint_origin_transform);
    Eigen::Vector3d axis(j->axis.x, j->axis.y, j->axis.z);
    info.axis = axis.norm() > 0 ? axis.normalized() : Eigen::Vector3d::UnitZ();
    if (j->limits) {
      info.lower = j->limits->lower;
      info.upper = j->limits->upper;
      info.velocity = j->limits->velocity;
    }
    model.joint_by_name_[name] = model.joints_.size();
    model.joint_by_child_[info.child_link] = model.joints_.size();
    model.joints_.push_back(std::move(info));
  }
  for (const auto& [name, link] : urdf_model->links_) {
    model.links_.push_back(name);
    std::vector<urdf::CollisionSharedPtr> collisions = link->collision_array;
    if (collisions.empty() && link->collision) collisions.push_back(link->collision);
    for (const auto& c : collisions) {
      if (!c || !c->geometry) continue;
      CollisionShape shape;
      shape.link = name;
      shape.T_link_shape = toEigen(c->origin);
      switch (c->geometry->type) {
        case urdf::Geometry::BOX: {
          const auto& box = static_cast<const urdf::Box&>(*c->geometry);
          shape.type = CollisionShape::Type::box;
          shape.size = Eigen::Vector3d(box.dim.x, box.dim.y, box.dim.z);
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& cyl = static_cast<const urdf::Cylinder&>(*c->geometry);
          shape.type = CollisionShape::Type::cylinder;
          shape.size = Eigen::Vector3d(cyl.radius, cyl.radius, cyl.length);
          break;
        }
        case urdf::Geometry::SPHERE: {
          const auto& sphere = static_cast<const urdf::Sphere&>(*c->geometry);
          shape.type = CollisionShape::Type::sphere;
          shape.size = Eigen::Vector3d::Constant(sphere.radius);
          break;
        }
        default:
          continue;  // meshes: not loaded
      }
      model.shapes_.push_back(std::move(shape));
    }
  }
  for (const char* seg : {"joint_arm_l0", "joint_arm_l1", "joint_arm_l2", "joint_arm_l3"})
    if (model.joint(seg)) model.arm_segments_.push_back(seg);
  return model;
}

std::string StretchModel::defaultUrdfPath() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("OKROBOT_URDF"); env && *env) return env;
  std::vector<fs::path> starts{fs::current_path()};
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) starts.push_back(exe.parent_path());
  for (fs::path dir : starts) {
    for (int up = 0; up < 6 && !dir.empty(); ++up) {
      fs::path candidate = dir / "config" / "stretch.urdf";
      if (fs::exists(candidate, ec)) return candidate.string();
      if (dir == dir.parent_path()) break;
      dir = dir.parent_path();
    }
  }
  if (fs::exists("/usr/share/okrobot/stretch.urdf", ec)) return "/usr/share/okrobot/stretch.urdf";
  throw Error(Code::not_found, "config/stretch.urdf not found (set OKROBOT_URDF)", "robot.urdf");
}

const JointInfo* StretchModel::joint(const std::string& name) const {
  auto it = joint_by_name_.find(name);
  return it == joint_by_name_.end() ? nullptr : &joints_[it->second];
}

bool StretchModel::hasLink(const std::string& link) const {
  return std::find(links_.begin(), links_.end(), link) != links_.end();
}

JointValues StretchModel::expand(const JointValues& q) const {
  JointValues out;
  for (const auto& [name, value] : q) {
    if (isAggregateArm(name) && !arm_segments_.empty()) {
      for (const auto& seg : arm_segments_) out[seg] = value / static_cast<double>(arm_segments_.size());
    } else {
      out[name] = value;
    }
  }
  return out;
}

Eigen::Isometry3d StretchModel::linkPose(const std::string& link, const JointValues& q_in) const {
  if (!hasLink(link)) throw Error(Code::not_found, "URDF has no link " + link, link);
  const JointValues q = expand(q_in);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  std::string current = link;
  for (std::size_t guard = 0; current != root_link_ && guard <= joints_.size(); ++guard) {
    auto it = joint_by_child_.find(current);
    if (it == joint_by_child_.end()) break;  // a disconnected link: its own frame is the root
    const JointInfo& j = joints_[it->second];
    double value = 0;
    if (auto v = q.find(j.name); v != q.end()) value = v->second;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    switch (j.type) {
      case JointInfo::Type::revolute:
      case JointInfo::Type::continuous:
        motion.linear() = Eigen::AngleAxisd(value, j.axis).toRotationMatrix();
        break;
      case JointInfo::Type::prismatic:
        motion.translation() = j.axis * value;
        break;
      default:
        break;
    }
    T = j.T_parent_joint * motion * T;
    current = j.parent_link;
  }
  return T;
}

std::vector<Eigen::Isometry3d> StretchModel::linkPoses(const std::vector<std::string>& links,
                                                      const JointValues& q_in) const {
  const JointValues q = expand(q_in);
  std::unordered_map<std::string, Eigen::Isometry3d> memo;
  memo.emplace(root_link_, Eigen::Isometry3d::Identity());
  std::vector<Eigen::Isometry3d> out;
  out.reserve(links.size());
  std::vector<const JointInfo*> chain;
  for (const std::string& link : links) {
    if (!hasLink(link)) throw Error(Code::not_found, "URDF has no link " + link, link);
    // Walk up to the first link already known, then come back down composing.
    chain.clear();
    std::string current = link;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (std::size_t guard = 0; guard <= joints_.size(); ++guard) {
      if (auto known = memo.find(current); known != memo.end()) {
        T = known->second;
        break;
      }
      auto it = joint_by_child_.find(current);
      if (it == joint_by_child_.end()) break;  // a disconnected link: its own frame is the root
      chain.push_back(&joints_[it->second]);
      current = joints_[it->second].parent_link;
    }
    for (auto j = chain.rbegin(); j != chain.rend(); ++j) {
      double value = 0;
      if (auto v = q.find((*j)->name); v != q.end()) value = v->second;
      Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
      switch ((*j)->type) {
        case JointInfo::Type::revolute:
        case JointInfo::Type::continuous:
          motion.linear() = Eigen::AngleAxisd(value, (*j)->axis).toRotationMatrix();
          break;
        case JointInfo::Type::prismatic:
          motion.translation() = (*j)->axis * value;
          break;
        default:
          break;
      }
      T = T * (*j)->T_parent_joint * motion;
      memo.emplace((*j)->child_link, T);
    }
    out.push_back(T);
  }
  return out;
}

Eigen::Isometry3d StretchModel::relativePose(const std::string& parent, const std::string& child,
                                             const JointValues& q) const {
  return linkPose(parent, q).inverse() * linkPose(child, q);
}

std::vector<std::string> StretchModel::linksBelow(const std::string& joint_name) const {
  const JointInfo* j = joint(joint_name);
  if (!j) return {};
  std::vector<std::string> out{j->child_link};
  for (std::size_t k = 0; k < out.size(); ++k)
    for (const JointInfo& child : joints_)
      if (child.parent_link == out[k]) out.push_back(child.child_link);
  return out;
}

std::optional<std::pair<double, double>> StretchModel::limits(const std::string& name) const {
  if (isAggregateArm(name)) {
    if (arm_segments_.empty()) return std::nullopt;
    double lo = 0, hi = 0;
    for (const auto& seg : arm_segments_) {
      lo += joint(seg)->lower;
      hi += joint(seg)->upper;
    }
    return std::make_pair(lo, hi);
  }
  const JointInfo* j = joint(name);
  if (!j || !j->limited()) return std::nullopt;
  return std::make_pair(j->lower, j->upper);
}

std::optional<std::string> StretchModel::checkLimits(const JointValues& q, double tolerance) const {
  for (const auto& [name, value] : q) {
    if (isDriverOnly(name)) continue;
    if (!isAggregateArm(name) && !joint(name)) return "unknown joint " + name;
    auto lim = limits(name);
    if (!lim) continue;
    if (!(value >= lim->first - tolerance && value <= lim->second + tolerance)) {
      std::ostringstream msg;
      msg << name << " = " << value << " is outside [" << lim->first << ", " << lim->second << "]";
      return msg.str();
    }
  }
  return std::nullopt;
}

JointValues withFingersAtAperture(JointValues q) {
  if (const auto g = q.find("gripper_aperture"); g != q.end()) {
    const double aperture = g->second;
    q["joint_gripper_finger_left"] = aperture;
    q["joint_gripper_finger_right"] = aperture;
  }
  return q;
}

Eigen::AlignedBox3d StretchModel::linkBox(const std::string& link) const {
  Eigen::AlignedBox3d box;
  for (const auto& shape : shapes_)
    if (shape.link == link && shape.type == CollisionShape::Type::box)
      box.extend(shape.T_link_shape.translation() - shape.size / 2).extend(shape.T_link_shape.translation() + shape.size / 2);
  return box;
}

}  // namespace okrobot::model
