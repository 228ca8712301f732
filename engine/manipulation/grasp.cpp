#include "engine/manipulation/grasp.h"

#include <algorithm>
#include <cmath>

namespace okrobot::manipulation {

const char* graspSourceName(GraspSource source) {
  switch (source) {
    case GraspSource::antipodal: return "antipodal";
    case GraspSource::top_down: return "top_down";
    case GraspSource::top_tilted: return "top_tilted";
  }
  return "unknown";
}

double approachTheta(const Eigen::Vector3d& approach) {
  const double n = approach.norm();
  if (n <= 0) return 0.0;
  // asin of |z| of the unit vector: 0 for a horizontal approach, pi/2 for straight down or up.
  return std::asin(std::clamp(std::abs(approach.z()) / n, 0.0, 1.0));
}

double rescore(double score, const Eigen::Vector3d& approach) {
  const double theta = approachTheta(approach);
  return score - std::pow(theta, 4) / 10.0;
}

void finishGrasp(Grasp& grasp) {
  grasp.theta = approachTheta(grasp.approach);
  grasp.rescored = rescore(grasp.score, grasp.approach);
  const Eigen::Vector3d& p = grasp.center;
  const Eigen::Vector3d& a = grasp.approach;
  grasp.waypoints = {p - 0.20 * a, p - 0.08 * a, p - 0.04 * a, p};
}

}  // namespace okrobot::manipulation
