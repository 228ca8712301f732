#pragma once
/// Inverse kinematics of the Stretch for a grasp: where to put link_grasp_center, using a small
/// base motion (translate along the base's x, then rotate about z), the lift, the telescoping arm
/// and the wrist's yaw, pitch and roll. Numbers come from the StretchModel (config/stretch.urdf);
/// nothing is hard-coded about the chain except which joints move.
///
/// Method: a closed-form seed for the base rotation, lift and arm with the wrist held (the lift
/// moves the grasp centre along base z, the arm along the arm's -y, the base rotation swings
/// both about base z), then box-constrained Levenberg-Marquardt on position (and orientation
/// when asked) with a numeric Jacobian of the model's forward kinematics, from a few wrist
/// seeds. When no seed converges, the best attempt says why: the lift or the arm is at a limit
/// and the target lies beyond it (too high / too low / too far / too close), or the position is
/// reached but not the orientation.

#include <array>
#include <optional>
#include <string>

#include <Eigen/Geometry>

#include "engine/model/stretch_model.h"

namespace okrobot::model {

/// The outcome of an IK request. Only `ok` is a solution.
enum class IkStatus {
  ok,
  too_high,                  ///< above what the lift (and wrist) can reach
  too_low,                   ///< below it
  too_far,                   ///< beyond the fully extended arm (with the allowed base translation)
  too_close,                 ///< closer to the mast than the retracted arm reaches
  orientation_unreachable,   ///< the position is reachable, the requested orientation is not
  no_solution,               ///< none of the above; the solver did not converge
};

/// Stable name ("ok", "too_high", ...).
std::string toString(IkStatus status);

/// Where the grasp centre should be, in the base_link frame of the base's current pose.
struct IkRequest {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  /// Desired rotation of link_grasp_center in base_link; position-only when absent.
  std::optional<Eigen::Matrix3d> orientation = std::nullopt;
  /// Wrist angles (yaw, pitch, roll) of a solution nearby, tried before the solver's own seeds:
  /// the waypoints of an approach share one orientation, which the wrist alone sets.
  std::optional<std::array<double, 3>> wrist_seed = std::nullopt;
};

/// Solver limits and tolerances.
struct IkOptions {
  double max_base_translation_m = 0.1;   ///< |translate_mobile_base| allowed
  double max_base_rotation_rad = M_PI;   ///< |rotate_mobile_base| allowed
  double position_tolerance_m = 0.005;
  double orientation_tolerance_rad = 0.05;
  /// Orientation residuals are weighted as this many metres per radian against position.
  double orientation_weight_m_per_rad = 0.1;
  int max_iterations = 100;  ///< per seed
};

/// A solution (or the best attempt, with the reason it falls short).
struct IkSolution {
  IkStatus status = IkStatus::no_solution;
  double base_translation_m = 0;  ///< along the base's x, applied first
  double base_rotation_rad = 0;   ///< about z, applied after the translation
  /// joint_lift, joint_arm (total extension), joint_wrist_yaw, joint_wrist_pitch, joint_wrist_roll.
  JointValues joints;
  double position_error_m = 0;
  double orientation_error_rad = 0;  ///< 0 for position-only requests
  double beyond_m = 0;               ///< too_far: how far the target lies beyond the arm's reach
  std::string message;               ///< why it is not ok, with the numbers (empty when ok)
  int iterations = 0;
  bool ok() const noexcept { return status == IkStatus::ok; }
};

/// Conservative reach bounds, computed once from the model: a target outside them is reported
/// at once without running the solver (a target inside may still be unreachable).
struct IkReach {
  double wrist_z_min = 0;    ///< z of the wrist yaw axis origin at the lowest lift (base_link)
  double wrist_z_max = 0;    ///< ... at the highest lift
  double wrist_radius_max = 0;  ///< largest horizontal distance of that origin from base z (arm out)
  double gripper_reach = 0;  ///< largest distance from that origin to the grasp centre (+1 cm)
};

/// IK solver for one model. Holds a reference to the model, which must outlive it. Const and
/// thread-safe.
class StretchIk {
 public:
  /// Throws Error(Code::invalid_argument) when the model lacks joint_lift, the arm segments,
  /// the three wrist joints or link_grasp_center.
  explicit StretchIk(const StretchModel& model, const IkOptions& options = {});

  IkSolution solve(const IkRequest& request) const;

  /// Forward kinematics the solver uses: link_grasp_center in the *current* base_link frame after
  /// translating by `base_translation_m` and rotating by `base_rotation_rad`.
  Eigen::Isometry3d graspPose(double base_translation_m, double base_rotation_rad, const JointValues& joints) const;

  const IkOptions& options() const noexcept { return options_; }
  const IkReach& reach() const noexcept { return reach_; }

 private:
  const StretchModel& model_;
  IkOptions options_;
  IkReach reach_;
};

}  // namespace okrobot::model
