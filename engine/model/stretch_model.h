#pragma once
/// The Stretch kinematic model: a URDF (the project's config/stretch.urdf, or Hello Robot's own)
/// loaded with urdfdom into a plain joint table; forward kinematics with Eigen; joint limits.
/// Meshes are never loaded. Immutable after load: all const methods are thread-safe.

#include <map>
#include <unordered_map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace okrobot::model {

/// Joint positions by URDF joint name (metres / radians). Missing joints count as 0.
/// The driver's aggregate names are accepted too: `joint_arm` / `wrist_extension` (total
/// telescoping extension, split evenly over joint_arm_l0..l3) and `gripper_aperture` (ignored).
using JointValues = std::map<std::string, double>;

/// One URDF joint, in the model's own representation.
struct JointInfo {
  enum class Type { fixed, revolute, continuous, prismatic, other };
  std::string name;
  Type type = Type::fixed;
  std::string parent_link;
  std::string child_link;
  Eigen::Isometry3d T_parent_joint = Eigen::Isometry3d::Identity(); ///< joint frame at q=0 in the parent link frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();                   ///< unit axis in the joint frame
  double lower = 0;      ///< limit, metres or radians (revolute/prismatic only)
  double upper = 0;
  double velocity = 0;   ///< velocity limit, per second (0 when not given)
  bool limited() const { return type == Type::revolute || type == Type::prismatic; }
};

/// One primitive collision shape of a link, from the URDF's <collision> elements (meshes are
/// skipped: the project's URDF uses primitives only).
struct CollisionShape {
  enum class Type { box, cylinder, sphere };
  std::string link;
  Type type = Type::box;
  Eigen::Isometry3d T_link_shape = Eigen::Isometry3d::Identity();  ///< shape centre in the link frame
  /// box: full edge lengths x, y, z; cylinder: (radius, radius, length along the shape's z);
  /// sphere: (radius, radius, radius). Metres.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
};

class StretchModel {
 public:
  /// Loads a URDF file. Throws Error(Code::io_error) when unreadable and Error(Code::corrupt_input)
  /// when urdfdom rejects it.
  static StretchModel load(const std::string& urdf_path);
  /// Parses URDF text (same errors as load, `source` names it in messages).
  static StretchModel parse(const std::string& urdf_xml, const std::string& source = "urdf");
  /// The project's model: $OKROBOT_URDF, else config/stretch.urdf found from the working
  /// directory or from the executable's location upward. Throws Error(Code::not_found).
  static std::string defaultUrdfPath();

  const std::string& name() const { return name_; }
  const std::string& rootLink() const { return root_link_; }
  /// All joints, in file order.
  const std::vector<JointInfo>& joints() const { return joints_; }
  /// A joint by name, nullptr when absent.
  const JointInfo* joint(const std::string& name) const;
  /// True if the model has this link.
  bool hasLink(const std::string& link) const;

  /// Pose of `link` in the root (base_link) frame at joint positions `q`: T_base_link.
  /// Throws Error(Code::not_found) for an unknown link.
  Eigen::Isometry3d linkPose(const std::string& link, const JointValues& q) const;
  /// Poses of several links in the root frame at `q`, in the order of `links`: one pass that
  /// shares the chain between links (cheaper than one linkPose per link). Throws like linkPose.
  std::vector<Eigen::Isometry3d> linkPoses(const std::vector<std::string>& links, const JointValues& q) const;
  /// Pose of `child` in `parent`'s frame: T_parent_child.
  Eigen::Isometry3d relativePose(const std::string& parent, const std::string& child,
                                 const JointValues& q) const;

  /// Checks every named joint against its limits (with `tolerance`); returns a message naming the
  /// first offending joint and value, or nullopt when all are within. Aggregate names are checked
  /// against the sum of their parts (joint_arm: 0..4*0.13). Unknown names are reported too, except
  /// the driver's base joints translate_mobile_base / rotate_mobile_base and gripper_aperture.
  std::optional<std::string> checkLimits(const JointValues& q, double tolerance = 1e-6) const;
  /// [lower, upper] of a joint or aggregate (joint_arm, wrist_extension); nullopt when unknown
  /// or unlimited.
  std::optional<std::pair<double, double>> limits(const std::string& joint) const;

  /// Expands aggregate names into URDF joints (joint_arm -> joint_arm_l0..l3 each a quarter).
  JointValues expand(const JointValues& q) const;

  /// Every primitive collision shape, ordered by link name then file order.
  const std::vector<CollisionShape>& collisionShapes() const { return shapes_; }
  /// The bounds of `link`'s box collision shapes in its own frame (empty when it has none).
  Eigen::AlignedBox3d linkBox(const std::string& link) const;
  /// Links moved by `joint` (its child and everything below it), e.g. joint_lift -> the lift,
  /// arm, wrist and gripper links. Empty for an unknown joint.
  std::vector<std::string> linksBelow(const std::string& joint) const;

 private:
  std::string name_;
  std::string root_link_;
  std::vector<JointInfo> joints_;
  std::map<std::string, std::size_t> joint_by_name_;
  std::map<std::string, std::size_t> joint_by_child_;  ///< child link -> the joint that moves it
  std::vector<std::string> links_;
  std::vector<std::string> arm_segments_;              ///< joint_arm_l* present in the model
  std::vector<CollisionShape> shapes_;
};

/// `q` with the two finger joints at its `gripper_aperture` (as stretch_driver reports them in
/// joint_states), so that FK poses the fingers as open as the gripper is; `q` itself when it has
/// no aperture.
JointValues withFingersAtAperture(JointValues q);

}  // namespace okrobot::model
