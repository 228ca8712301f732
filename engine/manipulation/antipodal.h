#pragma once
/// Antipodal pair search for a parallel-jaw gripper: pairs of object points whose normals both lie
/// along the line joining them (within a friction cone), across a width the jaws can span.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace okrobot::manipulation {

/// How pairs are searched.
struct AntipodalOptions {
  int seeds = 240;               ///< seed points, spread evenly over the cloud
  double min_width = 0.01;       ///< narrower pairs are ignored (neighbours on one surface), metres
  double max_width = 0.11;       ///< wider pairs do not fit between the open jaws, metres
  double max_angle = 0.45;       ///< friction-cone half angle: normals within this of the line, radians
  int max_pairs = -1;            ///< keep at most this many best pairs (-1: all; the collision check dominates the time)
};

/// One antipodal pair (indices into the cloud it was found in).
struct AntipodalPair {
  int first = -1;                                     ///< seed point index
  int second = -1;                                    ///< opposing point index
  Eigen::Vector3d center = Eigen::Vector3d::Zero();   ///< midpoint of the two points
  Eigen::Vector3d closing = Eigen::Vector3d::UnitY(); ///< unit, from first to second
  double width = 0.0;                                 ///< distance between the points, metres
  double antipodality = 0.0;                          ///< in [0, 1], 1 = both normals along the line
};

/// Antipodality of contacts at p (normal n) and q (normal m): min(|n.e|, |m.e|) with e the unit
/// line from p to q. Normals are taken unoriented (a single view cannot orient a silhouette's
/// normal reliably). 0 when p == q.
double antipodality(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& q,
                    const Eigen::Vector3d& m);

/// For each seed point the best opposing point, kept when its antipodality is at least
/// cos(max_angle) and the width lies in [min_width, max_width]. Sorted by antipodality, best first,
/// at most max_pairs.
/// `normals` holds one unit normal per point (zero vectors are skipped).
std::vector<AntipodalPair> findAntipodalPairs(const std::vector<Eigen::Vector3d>& points,
                                              const std::vector<Eigen::Vector3d>& normals,
                                              const AntipodalOptions& options = {});

}  // namespace okrobot::manipulation
