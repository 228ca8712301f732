#include "engine/manipulation/gripper_model.h"

#include <algorithm>
#include <cmath>

namespace okrobot::manipulation {

double openingFor(const GripperModel& model, double width) {
  return std::min(model.max_opening, width + 2.0 * model.open_margin);
}

std::vector<GripperBox> sweptBoxes(const GripperModel& m, double width) {
  const double half_gap = openingFor(m, width) / 2.0;
  const double tip = m.finger_tip;
  const double finger_back = tip - m.finger_length;
  const double hb = m.finger_breadth / 2.0;
  std::vector<GripperBox> boxes;
  // Fingers swept from the first waypoint to the final pose: the union is one longer box each.
  boxes.push_back({{finger_back - m.sweep, half_gap, -hb}, {tip, half_gap + m.finger_thickness, hb}});
  boxes.push_back({{finger_back - m.sweep, -half_gap - m.finger_thickness, -hb}, {tip, -half_gap, hb}});
  const double pc = m.palm_closing / 2.0, pb = m.palm_breadth / 2.0;
  boxes.push_back({{finger_back - m.palm_length - m.sweep, -pc, -pb}, {finger_back, pc, pb}});
  return boxes;
}

namespace {

Eigen::Matrix3d gripperAxes(const Grasp& g) {
  Eigen::Matrix3d R;
  R.col(0) = g.approach.normalized();
  R.col(1) = g.closing.normalized();
  R.col(2) = R.col(0).cross(R.col(1)).normalized();
  return R;
}

double boxDistance(const GripperBox& b, const Eigen::Vector3d& q) {
  const Eigen::Vector3d d = (b.min - q).cwiseMax(q - b.max).cwiseMax(Eigen::Vector3d::Zero());
  return d.norm();
}

}  // namespace

double gripperClearance(const GripperModel& model, const Grasp& grasp,
                        const std::vector<Eigen::Vector3d>& points, double horizon) {
  const Eigen::Matrix3d R = gripperAxes(grasp);
  const auto boxes = sweptBoxes(model, grasp.width);
  // A bounding sphere of all boxes skips far points cheaply.
  double reach = 0;
  for (const auto& b : boxes) reach = std::max({reach, b.min.norm(), b.max.norm()});
  const double cull = reach + horizon;
  double best = horizon;
  for (const auto& p : points) {
    const Eigen::Vector3d d = p - grasp.center;
    if (d.squaredNorm() > cull * cull) continue;
    const Eigen::Vector3d q = R.transpose() * d;
    for (const auto& b : boxes) {
      best = std::min(best, boxDistance(b, q));
      if (best <= 0) return 0.0;
    }
  }
  return best;
}

std::vector<Eigen::Vector3d> fingerSamplePoints(const GripperModel& m, const Grasp& grasp, double step) {
  const Eigen::Matrix3d R = gripperAxes(grasp);
  std::vector<Eigen::Vector3d> out;
  const auto boxes = sweptBoxes(m, grasp.width);
  for (std::size_t i = 0; i < 2; ++i) {  // the two fingers: their edges and centre line
    const auto& b = boxes[i];
    for (double s = b.min.x(); s <= b.max.x() + 1e-9; s += step) {
      for (double y : {b.min.y(), b.max.y()}) {
        for (double z : {b.min.z(), 0.0, b.max.z()}) out.push_back(grasp.center + R * Eigen::Vector3d(s, y, z));
      }
    }
  }
  return out;
}

}  // namespace okrobot::manipulation
