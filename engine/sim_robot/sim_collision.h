#pragma once
/// Contacts between the simulated Stretch's collision shapes (the StretchModel's primitive
/// <collision> shapes of config/stretch.urdf, posed by FK at the current joint values) and the
/// parts of a Scene. Used by SimStretch to count contacts and to stop motions that would push a
/// link into furniture, walls or receptacles.
///
/// Method: every shape is sampled on its surface (points at most 2.5 cm apart, the shape shrunk
/// by 5 mm so that grazing is not a contact); a link touches an object when one of its points
/// lies in the solid material of one of the object's parts (the hollow of a tube / open box is
/// free: lowering the gripper into a sink is no contact). The depth of a contact is the number of
/// points inside, a cheap monotone measure of penetration.
///
/// Frames: world (the scene's, z up). Thread-safety: not thread-safe; SimStretch calls it under
/// its state lock.

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "engine/model/stretch_model.h"
#include "engine/sim/scene.h"

namespace okrobot::sim {

/// How a contact is judged.
enum class ContactKind {
  grasp,  ///< a gripper link (wrist, gripper body, fingers) touching a graspable object: no collision
  light,  ///< another link touching a graspable object: counted, does not stop the motion
  hard,   ///< any link touching furniture, a wall or a receptacle: counted, stops the motion
};

/// One touching (robot link, scene object) pair.
struct Contact {
  std::size_t link = 0;                  ///< index into RobotCollider::linkNames()
  std::uint16_t object = kNoInstance;    ///< scene object id
  ContactKind kind = ContactKind::light;
  int depth = 0;                         ///< sample points of the link inside the object
};

/// The contacts of one robot configuration, keyed by (link index, object id).
using ContactSet = std::map<std::pair<std::size_t, std::uint16_t>, Contact>;

/// The first hard contact of `next` that is new or deeper than in `now`, or nullptr: a motion
/// from `now` to `next` pushes into an obstacle exactly when this is non-null (backing out of a
/// contact that already exists is allowed).
const Contact* deeperHardContact(const ContactSet& next, const ContactSet& now);

class RobotCollider {
 public:
  /// Samples the model's collision shapes, except the drive wheels and the laser (they touch
  /// the floor by design).
  explicit RobotCollider(const okrobot::model::StretchModel& model);

  /// (Re)reads the scene's geometry; call again after objects moved. `ignore_id` (the carried
  /// object) is skipped. Floors, ceilings and parts lower than 2 cm (rugs) never count. The
  /// scene is copied into the collider's own tables: it need not outlive this call.
  void setScene(const Scene& scene, std::uint16_t ignore_id);

  /// Contacts of the robot at base pose `T_world_base` and joints `q` (StretchModel names;
  /// `joint_arm` is split over the arm segments; the finger joints follow the gripper).
  ContactSet contacts(const Eigen::Isometry3d& T_world_base, const okrobot::model::JointValues& q) const;

  /// The links with shapes, in index order.
  const std::vector<std::string>& linkNames() const noexcept { return links_; }
  /// Label of a scene object as last set, "" when unknown.
  std::string objectLabel(std::uint16_t id) const;

 private:
  struct SampledShape {
    std::size_t link = 0;
    Eigen::Isometry3d T_link_shape = Eigen::Isometry3d::Identity();
    Eigen::Vector3d half = Eigen::Vector3d::Zero();     ///< half extents of the shape's box
    std::vector<Eigen::Vector3d> points;                ///< in the shape frame
  };
  struct SolidPart {
    std::uint16_t object = kNoInstance;
    ContactKind kind_for_gripper = ContactKind::hard;
    ContactKind kind_for_other = ContactKind::hard;
    Eigen::Isometry3d T_part_world = Eigen::Isometry3d::Identity();
    Eigen::Vector3d half = Eigen::Vector3d::Zero();
    Shape shape = Shape::box;
    double wall = 0;
    Aabb box;
  };
  const okrobot::model::StretchModel& model_;
  std::vector<std::string> links_;
  std::vector<bool> gripper_link_;
  std::vector<SampledShape> shapes_;
  std::vector<SolidPart> parts_;
  std::map<std::uint16_t, std::string> labels_;
};

}  // namespace okrobot::sim
