// Generated ROS 2 types: DDS type names, a CDR round trip through Cyclone, the exact XCDR1 bytes
// of a Twist, and delivery to a reader whose descriptor carries no type information (as a ROS 2
// node's rmw_cyclonedds reader has none).
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include <dds/ddsi/ddsi_serdata.h>

#include "api/dds/action_msgs.h"
#include "api/dds/builtin_interfaces.h"
#include "api/dds/control_msgs.h"
#include "api/dds/geometry_msgs.h"
#include "api/dds/nav_msgs.h"
#include "api/dds/okrobot_sim.h"
#include "api/dds/sensor_msgs.h"
#include "api/dds/std_msgs.h"
#include "api/dds/std_srvs.h"
#include "api/dds/trajectory_msgs.h"
#include "api/dds/unique_identifier_msgs.h"
#include "engine/robot/dds_wire.h"
#include "tests/unit/engine/robot/dds_test_env.h"

namespace okrobot::robot {
namespace {

struct NamedType {
  const dds_topic_descriptor_t* desc;
  const char* ros_name;
};

TEST(DdsTypes, GeneratedTypeNamesAreRos2DdsNames) {
  const NamedType types[] = {
      {&builtin_interfaces_msg_dds__Time__desc, "builtin_interfaces::msg::dds_::Time_"},
      {&builtin_interfaces_msg_dds__Duration__desc, "builtin_interfaces::msg::dds_::Duration_"},
      {&unique_identifier_msgs_msg_dds__UUID__desc, "unique_identifier_msgs::msg::dds_::UUID_"},
      {&std_msgs_msg_dds__Header__desc, "std_msgs::msg::dds_::Header_"},
      {&std_msgs_msg_dds__String__desc, "std_msgs::msg::dds_::String_"},
      {&std_msgs_msg_dds__Bool__desc, "std_msgs::msg::dds_::Bool_"},
      {&geometry_msgs_msg_dds__Twist__desc, "geometry_msgs::msg::dds_::Twist_"},
      {&geometry_msgs_msg_dds__Pose__desc, "geometry_msgs::msg::dds_::Pose_"},
      {&nav_msgs_msg_dds__Odometry__desc, "nav_msgs::msg::dds_::Odometry_"},
      {&sensor_msgs_msg_dds__JointState__desc, "sensor_msgs::msg::dds_::JointState_"},
      {&sensor_msgs_msg_dds__Image__desc, "sensor_msgs::msg::dds_::Image_"},
      {&sensor_msgs_msg_dds__CameraInfo__desc, "sensor_msgs::msg::dds_::CameraInfo_"},
      {&sensor_msgs_msg_dds__BatteryState__desc, "sensor_msgs::msg::dds_::BatteryState_"},
      {&std_srvs_srv_dds__Trigger_Request__desc, "std_srvs::srv::dds_::Trigger_Request_"},
      {&std_srvs_srv_dds__Trigger_Response__desc, "std_srvs::srv::dds_::Trigger_Response_"},
      {&std_srvs_srv_dds__SetBool_Request__desc, "std_srvs::srv::dds_::SetBool_Request_"},
      {&std_srvs_srv_dds__SetBool_Response__desc, "std_srvs::srv::dds_::SetBool_Response_"},
      {&trajectory_msgs_msg_dds__JointTrajectory__desc, "trajectory_msgs::msg::dds_::JointTrajectory_"},
      {&control_msgs_action_dds__FollowJointTrajectory_Goal__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_Goal_"},
      {&control_msgs_action_dds__FollowJointTrajectory_Result__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_Result_"},
      {&control_msgs_action_dds__FollowJointTrajectory_Feedback__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_Feedback_"},
      {&control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_Request_"},
      {&control_msgs_action_dds__FollowJointTrajectory_SendGoal_Response__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_Response_"},
      {&control_msgs_action_dds__FollowJointTrajectory_GetResult_Request__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_GetResult_Request_"},
      {&control_msgs_action_dds__FollowJointTrajectory_GetResult_Response__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_GetResult_Response_"},
      {&control_msgs_action_dds__FollowJointTrajectory_FeedbackMessage__desc,
       "control_msgs::action::dds_::FollowJointTrajectory_FeedbackMessage_"},
      {&action_msgs_msg_dds__GoalStatusArray__desc, "action_msgs::msg::dds_::GoalStatusArray_"},
      {&action_msgs_srv_dds__CancelGoal_Request__desc, "action_msgs::srv::dds_::CancelGoal_Request_"},
      {&action_msgs_srv_dds__CancelGoal_Response__desc, "action_msgs::srv::dds_::CancelGoal_Response_"},
      {&okrobot_sim_msg_dds__GroundTruth__desc, "okrobot_sim::msg::dds_::GroundTruth_"},
      {&okrobot_sim_msg_dds__InstanceImage__desc, "okrobot_sim::msg::dds_::InstanceImage_"},
  };
  for (const auto& t : types) EXPECT_STREQ(t.desc->m_typename, t.ros_name);
}

class DdsRoundTrip : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { testing::useLoopbackDds(); }
  int domain_ = testing::uniqueDomain(1);
};

// Waits until `pred` holds (polling), up to `seconds`.
template <class Pred>
bool waitFor(Pred pred, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

TEST_F(DdsRoundTrip, TwistIsClassicCdrOnTheWire) {
  dds::Participant pp(domain_);
  dds::Writer<geometry_msgs_msg_dds__Twist_> writer(pp, geometry_msgs_msg_dds__Twist__desc, "rt/test/twist");
  dds::Reader<geometry_msgs_msg_dds__Twist_> reader(pp, geometry_msgs_msg_dds__Twist__desc, "rt/test/twist");
  ASSERT_TRUE(waitFor([&] { return writer.matched() > 0; }, 5));
  geometry_msgs_msg_dds__Twist_ twist{};
  twist.linear = {0.25, -1.5, 3.0};
  twist.angular = {0.0, 0.5, -0.125};
  writer.write(twist);
  struct ddsi_serdata* sd = nullptr;
  dds_sample_info_t info;
  ASSERT_TRUE(waitFor([&] { return dds_takecdr(reader.handle(), &sd, 1, &info, DDS_ANY_STATE) == 1; }, 5));
  const std::uint32_t size = ddsi_serdata_size(sd);
  std::vector<unsigned char> bytes(size);
  ddsi_serdata_to_ser(sd, 0, size, bytes.data());
  ddsi_serdata_unref(sd);
  // 4-byte encapsulation header CDR_LE (00 01 00 00) then six little-endian doubles, no padding.
  ASSERT_EQ(size, 4u + 6 * 8);
  EXPECT_EQ(bytes[0], 0x00);
  EXPECT_EQ(bytes[1], 0x01);
  const double expected[6] = {0.25, -1.5, 3.0, 0.0, 0.5, -0.125};
  for (int i = 0; i < 6; ++i) {
    double v;
    std::memcpy(&v, bytes.data() + 4 + 8 * i, 8);
    EXPECT_EQ(v, expected[i]) << "field " << i;
  }
}

TEST_F(DdsRoundTrip, JointStateAndGoalSurviveSerialisation) {
  dds::Participant pp(domain_);
  dds::Writer<sensor_msgs_msg_dds__JointState_> w(pp, sensor_msgs_msg_dds__JointState__desc, "rt/test/js");
  dds::Reader<sensor_msgs_msg_dds__JointState_> r(pp, sensor_msgs_msg_dds__JointState__desc, "rt/test/js");
  using Goal = control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request_;
  dds::Writer<Goal> gw(pp, control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request__desc, "rq/test/goal");
  dds::Reader<Goal> gr(pp, control_msgs_action_dds__FollowJointTrajectory_SendGoal_Request__desc, "rq/test/goal");
  ASSERT_TRUE(waitFor([&] { return w.matched() > 0 && gw.matched() > 0; }, 5));

  std::vector<std::string> names{"joint_lift", "joint_arm_l0", "joint_head_pan"};
  dds::StringArray name_ptrs(names);
  std::vector<double> pos{0.8, 0.075, -1.2}, vel{0.1, 0, 0}, eff{};
  sensor_msgs_msg_dds__JointState_ js{};
  js.header.stamp = {12, 345};
  std::string frame = "base_link";
  js.header.frame_id = dds::cstr(frame);
  dds::viewSequence(js.name, name_ptrs.pointers);
  dds::viewSequence(js.position, pos);
  dds::viewSequence(js.velocity, vel);
  dds::viewSequence(js.effort, eff);
  w.write(js);

  Goal goal{};
  goal.client_guid = 0x1122334455667788ull;
  goal.sequence_number = 42;
  for (int i = 0; i < 16; ++i) goal.goal_id.uuid[i] = static_cast<std::uint8_t>(i * 3);
  std::vector<double> p1{0.5, 0.1}, p2{0.8, 0.3};
  std::vector<trajectory_msgs_msg_dds__JointTrajectoryPoint_> pts(2);
  dds::viewSequence(pts[0].positions, p1);
  dds::viewSequence(pts[1].positions, p2);
  pts[1].time_from_start = {3, 500000000};
  std::vector<std::string> gnames{"joint_lift", "joint_arm"};
  dds::StringArray gname_ptrs(gnames);
  std::string empty;
  goal.goal.trajectory.header.frame_id = dds::cstr(empty);
  goal.goal.multi_dof_trajectory.header.frame_id = dds::cstr(empty);
  dds::viewSequence(goal.goal.trajectory.joint_names, gname_ptrs.pointers);
  dds::viewSequence(goal.goal.trajectory.points, pts);
  gw.write(goal);

  bool got_js = false, got_goal = false;
  ASSERT_TRUE(waitFor([&] {
    r.takeEach([&](const sensor_msgs_msg_dds__JointState_& s, const dds_sample_info_t&) {
      got_js = true;
      EXPECT_EQ(s.header.stamp.sec, 12);
      EXPECT_EQ(s.header.stamp.nanosec, 345u);
      EXPECT_STREQ(s.header.frame_id, "base_link");
      EXPECT_EQ(dds::toStrings(s.name), names);
      EXPECT_EQ(dds::toVector<double>(s.position), pos);
      EXPECT_EQ(s.effort._length, 0u);
    });
    gr.takeEach([&](const Goal& g, const dds_sample_info_t&) {
      got_goal = true;
      EXPECT_EQ(g.client_guid, 0x1122334455667788ull);
      EXPECT_EQ(g.sequence_number, 42);
      EXPECT_EQ(g.goal_id.uuid[15], 45);
      ASSERT_EQ(g.goal.trajectory.points._length, 2u);
      EXPECT_EQ(dds::toVector<double>(g.goal.trajectory.points._buffer[1].positions), p2);
      EXPECT_EQ(g.goal.trajectory.points._buffer[1].time_from_start.nanosec, 500000000u);
      EXPECT_EQ(dds::toStrings(g.goal.trajectory.joint_names), gnames);
    });
    return got_js && got_goal;
  }, 5));
}

TEST_F(DdsRoundTrip, ReaderWithoutTypeInformationReceivesSamples) {
  // What a ROS 2 node sees: rmw_cyclonedds registers the type by name with no XTypes info.
  const dds_topic_descriptor_t& full = sensor_msgs_msg_dds__JointState__desc;
  ASSERT_TRUE(full.m_flagset & DDS_TOPIC_XTYPES_METADATA) << "idlc was expected to emit type information";
  const dds_topic_descriptor_t stripped{full.m_size, full.m_align,
                                        full.m_flagset & ~static_cast<std::uint32_t>(DDS_TOPIC_XTYPES_METADATA),
                                        full.m_nkeys, full.m_typename, full.m_keys, full.m_nops, full.m_ops,
                                        full.m_meta, {nullptr, 0}, {nullptr, 0},
                                        full.restrict_data_representation};
  dds::Participant robot_side(domain_);
  dds::Participant ros_side(domain_);
  dds::Writer<sensor_msgs_msg_dds__JointState_> w(robot_side, full, "rt/test/plain_js");
  dds::Reader<sensor_msgs_msg_dds__JointState_> r(ros_side, stripped, "rt/test/plain_js");
  ASSERT_TRUE(waitFor([&] { return w.matched() > 0 && r.matched() > 0; }, 10)) << "no match by type name";
  std::vector<std::string> names{"joint_lift"};
  dds::StringArray ptrs(names);
  std::vector<double> pos{0.42};
  sensor_msgs_msg_dds__JointState_ js{};
  std::string empty;
  js.header.frame_id = dds::cstr(empty);
  dds::viewSequence(js.name, ptrs.pointers);
  dds::viewSequence(js.position, pos);
  w.write(js);
  double got = -1;
  ASSERT_TRUE(waitFor([&] {
    r.takeEach([&](const sensor_msgs_msg_dds__JointState_& s, const dds_sample_info_t&) {
      if (s.position._length == 1) got = s.position._buffer[0];
    });
    return got >= 0;
  }, 5));
  EXPECT_DOUBLE_EQ(got, 0.42);
}

}  // namespace
}  // namespace okrobot::robot
