#pragma once
/// DdsLink: RobotLink over Cyclone DDS speaking stretch_driver's ROS 2 interface (topics, Trigger /
/// SetBool services, the FollowJointTrajectory action), names in stretch_names.h. Works against a
/// real Stretch running ROS 2 Humble with RMW_IMPLEMENTATION=rmw_cyclonedds_cpp on the same
/// domain, and against `okrobot sim`. One background thread polls the readers at 100 Hz, keeps the
/// heartbeat and re-sends cmd_vel; public methods are thread-safe.

#include <memory>

#include "engine/robot/robot_link.h"

namespace okrobot::robot {

class DdsLink final : public RobotLink {
 public:
  /// Joins DDS domain `options.domain` and starts the link thread. Throws Error(Code::unavailable)
  /// if Cyclone cannot start, Error(Code::not_found / corrupt_input) if the URDF cannot be loaded.
  explicit DdsLink(const RobotLinkOptions& options);
  ~DdsLink() override;

  RobotState state() const override;
  int subscribe(std::function<void(const RobotState&)> callback) override;
  void unsubscribe(int id) override;
  void setMode(const std::string& mode) override;
  void stop() override;
  void home() override;
  void stow() override;
  void setRunstop(bool engaged) override;
  void setBaseVelocity(double linear_mps, double angular_radps) override;
  DriveResult driveTo(const Pose2D& goal, const DriveOptions& options, const StopToken& stop) override;
  TrajectoryResult runTrajectory(const JointTrajectory& trajectory,
                                 const std::function<void(const TrajectoryFeedback&)>& on_feedback,
                                 const StopToken& stop, double extra_timeout_s) override;
  CameraFrame cameraFrame(double timeout_s) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace okrobot::robot
