#pragma once
/// A box model of the Stretch SG3 gripper (two fingers and the palm) for collision checks of a
/// grasp against a point cloud. Sizes from config/stretch.urdf: palm 0.08 x 0.05 x 0.12 m behind
/// the fingers, fingers 0.18 m long with a 0.02 m square section; simplified to straight fingers
/// parallel to the approach, opened to the grasp width plus a margin on each side.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/manipulation/grasp.h"

namespace okrobot::manipulation {

/// Gripper sizes, metres, in the gripper frame (approach, closing, approach x closing). Approach
/// coordinates are relative to the grasp centre (0 = centre, negative = toward the wrist).
struct GripperModel {
  double max_opening = 0.13;      ///< widest inner gap between the finger pads (command ~0.6)
  double open_margin = 0.015;     ///< gap left on each side of the object when approaching
  double finger_thickness = 0.02; ///< along the closing axis
  double finger_breadth = 0.02;   ///< along approach x closing
  double finger_tip = 0.01;       ///< fingertips reach this far past the centre along the approach
  double finger_length = 0.16;    ///< from the tips back to the palm
  double palm_closing = 0.08;     ///< palm extent along the closing axis
  double palm_breadth = 0.05;     ///< palm extent along approach x closing
  double palm_length = 0.12;      ///< palm extent along the approach, starting where the fingers end
  /// How far behind the final pose the swept volume reaches (the first waypoint, p - 0.20a).
  double sweep = 0.20;
};

/// One oriented box in the gripper frame: `min`/`max` corners in (approach, closing, breadth).
struct GripperBox {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

/// The inner gap the fingers open to before the approach: width + 2 * open_margin, at most max_opening.
double openingFor(const GripperModel& model, double width);

/// The boxes swept by the gripper from p - sweep*a to p when opened for `width`: two fingers and
/// the palm, in the gripper frame.
std::vector<GripperBox> sweptBoxes(const GripperModel& model, double width);

/// Smallest distance from the swept gripper boxes of `grasp` to `points` (world), metres; 0 when
/// a point lies inside a box. Points farther than `horizon` are skipped; returns `horizon` when none
/// is closer.
double gripperClearance(const GripperModel& model, const Grasp& grasp,
                        const std::vector<Eigen::Vector3d>& points, double horizon = 0.05);

/// World points on the surface of the fingers at the final pose and along the sweep (every `step`
/// metres): what a ground-truth check tests against solid geometry.
std::vector<Eigen::Vector3d> fingerSamplePoints(const GripperModel& model, const Grasp& grasp, double step = 0.01);

}  // namespace okrobot::manipulation
