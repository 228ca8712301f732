#pragma once
/// Validity of an arm configuration for planning: joint limits plus collision of the moving
/// links' primitive collision shapes (from the StretchModel) against a point set (map voxels and
/// the head-camera cloud, in base_link). What OMPL's StateValidityChecker calls; no OMPL here.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "engine/model/stretch_model.h"

namespace okrobot::planning {

/// Options of the checker.
struct ArmCollisionOptions {
  /// Shapes are grown by this much (metres) in every direction: sensor noise and control error.
  double margin_m = 0.02;
  /// Links grown by another margin instead (the fingers, which must come close to the object and
  /// its support, while the wrist and arm keep margin_m).
  std::map<std::string, double> link_margin_m;
  /// Joint whose child and descendants are checked (the base, mast and head do not move while
  /// the arm does, and points on them are the robot itself).
  std::string first_moving_joint = "joint_lift";
  /// The fingers are posed at a configuration's `gripper_aperture` (as the driver reports them,
  /// model::withFingersAtAperture); for configurations without one (OMPL's states), at this
  /// aperture when set, else at their joints' values (0 when absent: nearly closed).
  std::optional<double> gripper_aperture;
};

/// Checks arm configurations against a fixed point set. Immutable after construction; const
/// methods are thread-safe. Holds a reference to the model, which must outlive it.
class ArmCollisionChecker {
 public:
  /// `points_base`: obstacle points in base_link (metres). Throws Error(Code::invalid_argument)
  /// for a negative margin or a non-finite point.
  ArmCollisionChecker(const model::StretchModel& model, std::vector<Eigen::Vector3d> points_base,
                      const ArmCollisionOptions& options = {});

  /// True when `q` is within the model's limits and no checked shape (grown by the margin)
  /// contains a point.
  bool valid(const model::JointValues& q) const;
  /// Why `q` is invalid ("joint_lift = 1.2 is outside ...", "link_arm_l0 hits a point at
  /// (x, y, z)"), or empty when valid.
  std::string whyInvalid(const model::JointValues& q) const;
  /// The contact part of whyInvalid alone (limits not checked): empty when no shape holds a point.
  std::string contact(const model::JointValues& q) const;
  /// Indices of the held points inside any checked shape (grown by the margin) at `q`: the points
  /// a camera saw on the robot itself, to drop before checking motions from `q`.
  std::vector<std::size_t> pointsInside(const model::JointValues& q) const;

  /// Number of shapes checked and points held.
  std::size_t shapeCount() const noexcept { return shapes_.size(); }
  std::size_t pointCount() const noexcept { return points_.size(); }

 private:
  // The first shape/point pair in collision: shape index and point index, or -1.
  std::pair<int, std::int64_t> firstHit(const model::JointValues& q) const;
  // Calls visit(shape index, point index) for every point inside a shape until it returns false.
  template <typename Visit>
  void forEachHit(const model::JointValues& q, Visit&& visit) const;
  const model::StretchModel& model_;
  ArmCollisionOptions options_;
  std::vector<model::CollisionShape> shapes_;
  std::vector<double> shape_margin_;      ///< margin of shapes_[k]
  std::vector<std::string> shape_links_;  ///< distinct links of shapes_, for one linkPoses() call
  std::vector<int> shape_link_index_;     ///< shapes_[k]'s link in shape_links_
  std::vector<Eigen::Vector3d> points_;
  // Points bucketed in cubes of bucket_m_ for box queries.
  double bucket_m_ = 0.05;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets_;
};

}  // namespace okrobot::planning
