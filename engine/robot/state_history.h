#pragma once
/// The last few seconds of joint positions and odometry poses by robot time, so that a camera
/// frame is posed where the head and the base were when it was taken, not when it arrived.
/// (A frame rendered or exposed while the head still turned, delivered after the turn ended and
/// posed with the joints then, puts every point a few degrees round: the start localisation of
/// seed 1 tasks 5 and 6 came out 2.8 degrees off on a loaded machine, and the base met a door frame.)

#include <deque>
#include <map>
#include <optional>
#include <string>
#include <utility>

#include "engine/core/pose2d.h"

namespace okrobot::robot {

class StateHistory {
 public:
  /// Keeps samples no older than `span_s` robot seconds before the newest (and at most `max_samples`).
  explicit StateHistory(double span_s = 5.0, std::size_t max_samples = 512)
      : span_s_(span_s), max_samples_(max_samples) {}

  /// A sample older than the newest one kept is dropped (out-of-order delivery).
  void addJoints(double stamp_s, std::map<std::string, double> positions);
  void addOdom(double stamp_s, const Pose2D& pose);

  /// Positions at `stamp_s`: linear between the two samples around it, the nearest end's outside
  /// the kept span; empty when nothing was kept. A joint missing from either sample takes the other's.
  std::map<std::string, double> jointsAt(double stamp_s) const;
  /// The base pose at `stamp_s` (yaw along the shorter way round); nullopt when nothing was kept.
  std::optional<Pose2D> odomAt(double stamp_s) const;

  /// Stamp of the newest joint (odometry) sample; nullopt when none.
  std::optional<double> newestJoints() const;
  std::optional<double> newestOdom() const;

 private:
  double span_s_;
  std::size_t max_samples_;
  std::deque<std::pair<double, std::map<std::string, double>>> joints_;
  std::deque<std::pair<double, Pose2D>> odom_;
};

}  // namespace okrobot::robot
