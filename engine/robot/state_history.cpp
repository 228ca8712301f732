#include "engine/robot/state_history.h"

#include <algorithm>

namespace okrobot::robot {
namespace {

/// Appends in stamp order and drops what has aged out of the span.
template <typename T>
void keep(std::deque<std::pair<double, T>>& samples, double stamp_s, T value, double span_s, std::size_t max_samples) {
  if (!samples.empty() && stamp_s < samples.back().first) return;
  samples.emplace_back(stamp_s, std::move(value));
  while (samples.size() > max_samples || (samples.size() > 1 && samples.front().first < stamp_s - span_s))
    samples.pop_front();
}

/// Indices of the samples around `stamp_s` and the fraction of the way from the first to the second.
template <typename T>
std::pair<std::pair<std::size_t, std::size_t>, double> around(const std::deque<std::pair<double, T>>& samples,
                                                              double stamp_s) {
  const auto after = std::lower_bound(samples.begin(), samples.end(), stamp_s,
                                      [](const auto& s, double t) { return s.first < t; });
  if (after == samples.begin()) return {{0, 0}, 0.0};
  if (after == samples.end()) return {{samples.size() - 1, samples.size() - 1}, 0.0};
  const std::size_t j = static_cast<std::size_t>(after - samples.begin()), i = j - 1;
  const double span = samples[j].first - samples[i].first;
  return {{i, j}, span > 0 ? (stamp_s - samples[i].first) / span : 0.0};
}

}  // namespace

void StateHistory::addJoints(double stamp_s, std::map<std::string, double> positions) {
  keep(joints_, stamp_s, std::move(positions), span_s_, max_samples_);
}

void StateHistory::addOdom(double stamp_s, const Pose2D& pose) { keep(odom_, stamp_s, pose, span_s_, max_samples_); }

std::map<std::string, double> StateHistory::jointsAt(double stamp_s) const {
  if (joints_.empty()) return {};
  const auto [ij, f] = around(joints_, stamp_s);
  const auto& a = joints_[ij.first].second;
  const auto& b = joints_[ij.second].second;
  std::map<std::string, double> out = b;
  for (const auto& [name, value] : a) {
    const auto it = b.find(name);
    out[name] = it == b.end() ? value : value + f * (it->second - value);
  }
  return out;
}

std::optional<Pose2D> StateHistory::odomAt(double stamp_s) const {
  if (odom_.empty()) return std::nullopt;
  const auto [ij, f] = around(odom_, stamp_s);
  const Pose2D& a = odom_[ij.first].second;
  const Pose2D& b = odom_[ij.second].second;
  return Pose2D{a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrapAngle(a.yaw + f * angleDiff(b.yaw, a.yaw))};
}

std::optional<double> StateHistory::newestJoints() const {
  if (joints_.empty()) return std::nullopt;
  return joints_.back().first;
}

std::optional<double> StateHistory::newestOdom() const {
  if (odom_.empty()) return std::nullopt;
  return odom_.back().first;
}

}  // namespace okrobot::robot
