#pragma once
/// The grasp value shared by the proposer, its scorers and its callers: a parallel-jaw grasp in the
/// world frame, the method's rescoring S - theta^4/10 and the approach waypoints.

#include <array>
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace okrobot::manipulation {

/// Where a grasp candidate came from.
enum class GraspSource : std::uint8_t {
  antipodal,  ///< a pair of points with opposing normals across the jaws
  top_down,   ///< HomeRobot's heuristic: straight down over the highest points of the object
  top_tilted, ///< the same grasp centre and jaw axis, approach leaning toward the robot
};

/// Stable name of a source ("antipodal", "top_down").
const char* graspSourceName(GraspSource source);

/// One parallel-jaw grasp, world frame (z up), metres. The gripper frame is (approach, closing,
/// approach x closing); `center` is the point midway between the finger pads when closed on the object.
struct Grasp {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();    ///< grasp centre p, world
  Eigen::Vector3d approach = Eigen::Vector3d::UnitX(); ///< unit a: the direction the gripper moves in
  Eigen::Vector3d closing = Eigen::Vector3d::UnitY();  ///< unit, perpendicular to `approach`: jaw axis
  double width = 0.0;          ///< object width between the jaws along `closing`, metres
  double score = 0.0;          ///< S in [0, 1] (antipodality, clearance, fit), before rescoring
  double theta = 0.0;          ///< angle between `approach` and the horizontal plane, radians, [0, pi/2]
  double rescored = 0.0;       ///< S - theta^4 / 10 (the method's preference for horizontal grasps)
  double clearance = 0.0;      ///< smallest distance from the gripper model to a cloud point, metres
  GraspSource source = GraspSource::antipodal;
  /// p - 0.20a, p - 0.08a, p - 0.04a, p (the method's approach, slower near the object).
  std::array<Eigen::Vector3d, 4> waypoints{};
};

/// Angle between unit `approach` and the horizontal plane (z up), radians in [0, pi/2].
double approachTheta(const Eigen::Vector3d& approach);

/// The method's rescoring: `score` - theta^4 / 10, theta = approachTheta(approach).
double rescore(double score, const Eigen::Vector3d& approach);

/// Fills `theta`, `rescored` and `waypoints` of `grasp` from its centre, approach and score.
void finishGrasp(Grasp& grasp);

}  // namespace okrobot::manipulation
