#include "engine/robot/robot_link.h"

#include <map>
#include <algorithm>
#include <chrono>
#include <mutex>
#include <thread>

#include "engine/core/error.h"
#include "engine/robot/dds_link.h"

namespace okrobot::robot {

std::optional<double> RobotState::joint(const std::string& name) const {
  for (const auto& j : joints)
    if (j.name == name) return j.position;
  return std::nullopt;
}

JointTrajectory JointTrajectory::to(const std::vector<std::pair<std::string, double>>& targets, double duration_s) {
  JointTrajectory t;
  TrajectoryPoint p;
  p.time_from_start_s = duration_s;
  for (const auto& [name, value] : targets) {
    t.joint_names.push_back(name);
    p.positions.push_back(value);
  }
  t.points.push_back(std::move(p));
  return t;
}

const char* goalStatusName(GoalStatus status) {
  switch (status) {
    case GoalStatus::accepted: return "accepted";
    case GoalStatus::executing: return "executing";
    case GoalStatus::canceling: return "canceling";
    case GoalStatus::succeeded: return "succeeded";
    case GoalStatus::canceled: return "canceled";
    case GoalStatus::aborted: return "aborted";
    case GoalStatus::rejected: return "rejected";
    case GoalStatus::unknown: break;
  }
  return "unknown";
}

DriveResult RobotLink::followPath(const std::vector<Pose2D>& waypoints_odom, const DriveOptions& options,
                                  const StopToken& stop,
                                  const std::function<void(const FollowProgress&)>& on_progress) {
  DriveResult result;
  result.reached = true;
  result.final_pose = state().odom_pose;
  for (std::size_t k = 0; k < waypoints_odom.size(); ++k) {
    DriveOptions leg = options;
    const bool last = k + 1 == waypoints_odom.size();
    leg.final_yaw = last && options.final_yaw;
    if (!last) leg.position_tolerance_m = std::max(options.position_tolerance_m, options.waypoint_tolerance_m);
    if (on_progress) {
      double remaining = 0;
      Pose2D from = state().odom_pose;
      for (std::size_t m = k; m < waypoints_odom.size(); ++m) {
        remaining += distance(from, waypoints_odom[m]);
        from = waypoints_odom[m];
      }
      on_progress({k, remaining, state().odom_pose});
    }
    result = driveTo(waypoints_odom[k], leg, stop);
    if (!result.reached) return result;
  }
  return result;
}

double RobotLink::clockNow() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void RobotLink::sleepFor(double seconds, const StopToken& stop) const {
  const double end = clockNow() + seconds;
  while (clockNow() < end) {
    if (stop.stopRequested()) throw Error(Code::canceled, "stopped while waiting");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

namespace {

/// robot.link: none. Reports a disconnected robot; every command fails with Code::unavailable.
class NoRobotLink final : public RobotLink {
 public:
  RobotState state() const override { return {}; }
  int subscribe(std::function<void(const RobotState&)> callback) override {
    std::lock_guard lock(mutex_);
    callbacks_[next_] = std::move(callback);
    return next_++;
  }
  void unsubscribe(int id) override {
    std::lock_guard lock(mutex_);
    callbacks_.erase(id);
  }
  void setMode(const std::string&) override { fail(); }
  void stop() override {}  // nothing moves
  void home() override { fail(); }
  void stow() override { fail(); }
  void setRunstop(bool) override { fail(); }
  void setBaseVelocity(double, double) override { fail(); }
  DriveResult driveTo(const Pose2D&, const DriveOptions&, const StopToken&) override { fail(); }
  TrajectoryResult runTrajectory(const JointTrajectory&, const std::function<void(const TrajectoryFeedback&)>&,
                                 const StopToken&, double) override {
    fail();
  }
  CameraFrame cameraFrame(double) override { fail(); }

 private:
  [[noreturn]] static void fail() {
    throw Error(Code::unavailable, "no robot configured (robot.link: none)", "robot.link");
  }
  std::mutex mutex_;
  std::map<int, std::function<void(const RobotState&)>> callbacks_;
  int next_ = 1;
};

}  // namespace

RgbdImage toRgbdImage(const CameraFrame& frame) {
  RgbdImage image;
  image.timestamp_s = frame.stamp_s;
  image.rgb_width = frame.width;
  image.rgb_height = frame.height;
  image.rgb = frame.rgb;
  image.intrinsics = {frame.fx, frame.fy, frame.cx, frame.cy, frame.width, frame.height};
  image.depth.resize(frame.depth_mm.size());
  for (std::size_t i = 0; i < frame.depth_mm.size(); ++i) image.depth[i] = static_cast<float>(frame.depth_mm[i] * 1e-3);
  image.instance_ids = frame.instance_ids;
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  T_odom_base.linear() = Eigen::AngleAxisd(frame.odom_pose.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_odom_base.translation() = Eigen::Vector3d(frame.odom_pose.x, frame.odom_pose.y, 0.0);
  image.T_world_camera = T_odom_base * frame.T_base_camera;
  return image;
}

const LinkRegistry& linkRegistry() {
  static const LinkRegistry registry = [] {
    LinkRegistry r("robot.link");
    r.add({"none", "no robot: state says connected=false, commands fail with unavailable", {},
           [](const RobotLinkOptions&) -> std::unique_ptr<RobotLink> { return std::make_unique<NoRobotLink>(); }});
    r.add({"dds", "stretch_driver's ROS 2 interface over Cyclone DDS (a Stretch or `okrobot sim`)",
           {"robot.dds_domain", "robot.link_timeout_s"},
           [](const RobotLinkOptions& o) -> std::unique_ptr<RobotLink> { return std::make_unique<DdsLink>(o); }});
    return r;
  }();
  return registry;
}

std::unique_ptr<RobotLink> makeRobotLink(const RobotLinkOptions& options) {
  return linkRegistry().create(options.link, options);
}

}  // namespace okrobot::robot
