#pragma once
/// Checks the arm's motions for a grasp before the robot makes them: each move the task sends
/// (lift, then wrist, then arm out, then the approach) is a straight line in joint space (the
/// joint trajectories move every joint linearly in time), sampled and tested with the
/// planning stage's ArmCollisionChecker against what the robot knows is there: the map's voxels
/// near the base and the head camera's last cloud, without the target object itself. A move that
/// would hit is caught here, and the task orders the moves another way, plans round the obstacle
/// with OMPL or takes the next grasp, instead of finding out by pushing the arm into furniture.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/model/stretch_model.h"
#include "engine/planning/arm_collision.h"

namespace okrobot::task {

/// One move: joint targets (a subset of the joints; the others hold) and what it does, in words.
struct ArmMove {
  std::vector<std::pair<std::string, double>> targets;
  std::string what;
  bool near_object = false;  ///< checked with the near margin (the approach's last centimetres)
};

/// Margins of the check.
struct ArmMotionOptions {
  double margin_m = 0.02;       ///< shapes grown by this (sensor noise, control error)
  /// Along the approach, for the gripper's body and fingers (they end round the object, beside its
  /// support); the wrist and arm keep margin_m.
  double near_margin_m = 0.004;
  double step = 0.01;           ///< joint-space sampling step (metres and radians)
  /// Points closer than this to the robot's links at the start pose are the robot itself (the
  /// head camera sees the arm) and are dropped.
  double self_margin_m = 0.04;
};

/// The outcome of a check.
struct ArmMotionResult {
  bool clear = true;
  std::size_t move = 0;  ///< index of the first move that hits (when not clear)
  std::string why;       ///< "unfold the wrist: link_wrist_yaw hits a point at (x, y, z)"
};

/// Immutable once built; it holds a reference to the model, which must outlive it.
class ArmMotionCheck {
 public:
  /// `points_base`: obstacle points in base_link of the pose the arm moves from (metres);
  /// `start`: the arm's joints there.
  ArmMotionCheck(const model::StretchModel& model, std::vector<Eigen::Vector3d> points_base,
                 const model::JointValues& start, const ArmMotionOptions& options = {});

  /// Checks `moves` in order, from the start joints.
  ArmMotionResult check(const std::vector<ArmMove>& moves) const;
  /// Checks one straight move between two full configurations.
  std::string checkSegment(const model::JointValues& from, const model::JointValues& to, bool near_object) const;

  /// The same check after the base moved by `offset` (metres, in this base_link: a slide along
  /// x): the obstacle points move by -offset; the robot's own points stay dropped.
  ArmMotionCheck movedBase(const Eigen::Vector3d& offset) const;
  /// The same points (the robot's own already dropped) checked with the shapes grown by `margin_m`.
  ArmMotionCheck withMargin(double margin_m) const;

  const model::JointValues& start() const noexcept { return start_; }
  /// The checker with the full margin (for OMPL plans round what a move would hit).
  const planning::ArmCollisionChecker& checker() const noexcept { return *wide_; }
  std::size_t pointCount() const noexcept { return wide_->pointCount(); }
  /// The obstacle points checked (base_link): those given without the robot's own.
  const std::vector<Eigen::Vector3d>& obstaclePoints() const noexcept { return kept_; }

 private:
  // Builds the checkers over `kept` (the robot's own points already dropped).
  ArmMotionCheck(const model::StretchModel& model, std::vector<Eigen::Vector3d> kept, const model::JointValues& start,
                 const ArmMotionOptions& options, bool /*already_filtered*/);
  void buildCheckers();

  const model::StretchModel* model_ = nullptr;
  ArmMotionOptions options_;
  model::JointValues start_;
  std::vector<Eigen::Vector3d> kept_;
  std::unique_ptr<planning::ArmCollisionChecker> wide_;
  std::unique_ptr<planning::ArmCollisionChecker> near_;
};

/// The gap between the fingertips' inner faces (metres) at gripper `aperture`, from the model's
/// finger boxes posed as model::withFingersAtAperture does; 0 when the model has no fingers.
double fingerGap(const model::StretchModel& model, double aperture);

/// The smallest aperture in [0, widest] whose fingerGap is at least `width`; `widest` when
/// none is (the gripper opens as far as it may).
double apertureForWidth(const model::StretchModel& model, double width, double widest);

/// `base` with `targets` applied.
model::JointValues applyTargets(model::JointValues base, const std::vector<std::pair<std::string, double>>& targets);

}  // namespace okrobot::task
