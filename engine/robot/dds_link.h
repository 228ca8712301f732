#pragma once
/// DdsLink: RobotLink over Cyclone DDS speaking stretch_driver's ROS 2 interface (topics, Trigger /
/// SetBool services, the FollowJointTrajectory action), names in stretch_names.h. Works against a
/// real Stretch running ROS 2 Humble with RMW_IMPLEMENTATION=rmw_cyclonedds_cpp on the same
/// domain, and against `okrobot sim`. One background thread polls the readers (every 10 ms of wall
/// time, faster when the robot clock runs faster), keeps the heartbeat (wall time) and re-sends
/// cmd_vel every 50 ms of robot time; public methods are thread-safe.
///
/// Robot clock: when something publishes rt/clock (the simulator, which may run up to 50x real
/// time), clockNow() follows it; base control loops, driveTo/followPath timeouts and trajectory
/// result timeouts count robot seconds. Service-call timeouts, the camera-frame timeout and the
/// link heartbeat count wall seconds.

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
  /// planning::PathFollower stepped at 20 Hz of robot time (cmd_vel out, odometry in); progress
  /// goes to `on_progress` at that rate (on the calling thread). Ends reached, or not reached with
  /// reason "blocked" when the base has not moved for 1.5 robot seconds while commanded (a stall
  /// or a hard collision: re-plan), or "runstopped"; throws like driveTo (timeout after
  /// options.timeout_s robot seconds, canceled on `stop` or stop(), robot_link_lost). The base is
  /// sent zero velocity whenever it ends.
  DriveResult followPath(const std::vector<Pose2D>& waypoints_odom, const DriveOptions& options,
                         const StopToken& stop,
                         const std::function<void(const FollowProgress&)>& on_progress) override;
  /// Robot seconds: the newest rt/clock sample extrapolated with the wall clock at the observed
  /// clock rate (for at most 50 ms of wall time past the sample); a steady clock (continuing from the last
  /// robot time) when no sample arrived in the last second. Never goes backwards by less than a
  /// second (a larger jump means a new clock: a restarted simulator).
  double clockNow() const override;
  /// Waits `seconds` of robot time, sleeping in wall-time slices scaled by the clock rate.
  void sleepFor(double seconds, const StopToken& stop) const override;
  /// Observed rate of the robot clock against the wall clock (1 without rt/clock).
  double clockRate() const;
  TrajectoryResult runTrajectory(const JointTrajectory& trajectory,
                                 const std::function<void(const TrajectoryFeedback&)>& on_feedback,
                                 const StopToken& stop, double extra_timeout_s) override;
  CameraFrame cameraFrame(double timeout_s) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace okrobot::robot
