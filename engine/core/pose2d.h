#pragma once
/// Planar poses and angle helpers, defined once for the whole engine (robot links, the
/// simulator, base control and planning all use these).

#include <cmath>

namespace okrobot {

/// A planar pose: position in metres, yaw in radians (counter-clockwise from +x). The frame is
/// the caller's (odom for the robot link, world for the simulator); name variables after it.
struct Pose2D {
  double x = 0;
  double y = 0;
  double yaw = 0;
};

/// `angle` wrapped into [-pi, pi] (radians).
inline double wrapAngle(double angle) {
  if (!std::isfinite(angle)) return angle;
  angle = std::remainder(angle, 2 * M_PI);  // in [-pi, pi]
  return angle;
}

/// The signed smallest rotation from `from` to `to`, radians in [-pi, pi].
inline double angleDiff(double to, double from) { return wrapAngle(to - from); }

/// Distance between the positions of two poses, metres.
inline double distance(const Pose2D& a, const Pose2D& b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace okrobot
