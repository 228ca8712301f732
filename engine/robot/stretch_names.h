#pragma once
/// stretch_driver's ROS 2 interface as DDS names (REFERENCE.md section 4): topic /a/b is DDS topic
/// rt/a/b; services and action services are given without the rq/ rr/ prefix and the
/// Request/Reply suffix (ServiceClient / ServiceServer add them). Shared by DdsLink and the sim.

namespace okrobot::robot::names {

// topics the robot reads
inline constexpr const char* kCmdVel = "rt/stretch/cmd_vel";
// topics the robot publishes
inline constexpr const char* kJointStates = "rt/stretch/joint_states";
inline constexpr const char* kOdom = "rt/odom";
inline constexpr const char* kMode = "rt/mode";
inline constexpr const char* kBattery = "rt/battery";
inline constexpr const char* kIsHomed = "rt/is_homed";
inline constexpr const char* kIsRunstopped = "rt/is_runstopped";
inline constexpr const char* kColorImage = "rt/camera/color/image_raw";
inline constexpr const char* kColorInfo = "rt/camera/color/camera_info";
inline constexpr const char* kDepthImage = "rt/camera/aligned_depth_to_color/image_raw";
inline constexpr const char* kDepthInfo = "rt/camera/aligned_depth_to_color/camera_info";
// the simulator's own topics (never published by a real robot)
inline constexpr const char* kSimInstances = "rt/okrobot_sim/camera/instances";
inline constexpr const char* kSimGroundTruth = "rt/okrobot_sim/ground_truth";
// ROS 2's simulation clock (/clock, rosgraph_msgs/Clock): published by the simulator, which may
// run faster than real time; a real robot (use_sim_time false) publishes none.
inline constexpr const char* kClock = "rt/clock";

// std_srvs/Trigger services
inline constexpr const char* kSwitchToNavigation = "switch_to_navigation_mode";
inline constexpr const char* kSwitchToPosition = "switch_to_position_mode";
inline constexpr const char* kSwitchToTrajectory = "switch_to_trajectory_mode";
inline constexpr const char* kHome = "home_the_robot";
inline constexpr const char* kStow = "stow_the_robot";
inline constexpr const char* kStop = "stop_the_robot";
// std_srvs/SetBool
inline constexpr const char* kRunstop = "runstop";

// control_msgs/FollowJointTrajectory action
inline constexpr const char* kTrajectoryAction = "stretch_controller/follow_joint_trajectory";
inline constexpr const char* kSendGoal = "stretch_controller/follow_joint_trajectory/_action/send_goal";
inline constexpr const char* kGetResult = "stretch_controller/follow_joint_trajectory/_action/get_result";
inline constexpr const char* kCancelGoal = "stretch_controller/follow_joint_trajectory/_action/cancel_goal";
inline constexpr const char* kFeedback = "rt/stretch_controller/follow_joint_trajectory/_action/feedback";
inline constexpr const char* kStatus = "rt/stretch_controller/follow_joint_trajectory/_action/status";

// camera optical frame in the URDF
inline constexpr const char* kHeadCameraFrame = "camera_color_optical_frame";

}  // namespace okrobot::robot::names
