<?xml version="1.0"?>
<!-- okrobot's own simplified model of a Hello Robot Stretch 3 (DexWrist 3, SG3 gripper).
     Joint names, axes, origins and limits are the numbers of Hello Robot's
     stretch_description_SE3_eoa_wrist_dw3_tool_sg3.urdf (Clear BSD); geometry is primitive shapes
     (boxes, cylinders) so nothing outside this file is needed. Frames: base_link x forward, y left,
     z up, at floor level between the drive wheels. The telescoping arm extends along -y of base_link. -->
<robot name="stretch_okrobot">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>

  <link name="base_link">
    <visual><origin xyz="-0.11 0 0.09"/><geometry><cylinder radius="0.17" length="0.18"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="-0.11 0 0.09"/><geometry><box size="0.34 0.33 0.18"/></geometry></collision>
    <inertial><origin xyz="-0.11 0 0.09"/><mass value="18"/><inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial>
  </link>

  <link name="link_right_wheel">
    <collision><geometry><cylinder radius="0.0508" length="0.04"/></geometry></collision>
  </link>
  <joint name="joint_right_wheel" type="continuous">
    <origin rpy="-1.5708 0 0" xyz="0 -0.17035 0.0508"/>
    <parent link="base_link"/><child link="link_right_wheel"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link_left_wheel">
    <collision><geometry><cylinder radius="0.0508" length="0.04"/></geometry></collision>
  </link>
  <joint name="joint_left_wheel" type="continuous">
    <origin rpy="-1.5708 0 0" xyz="0 0.17035 0.0508"/>
    <parent link="base_link"/><child link="link_left_wheel"/><axis xyz="0 0 1"/>
  </joint>

  <link name="laser">
    <collision><geometry><cylinder radius="0.035" length="0.04"/></geometry></collision>
  </link>
  <joint name="joint_laser" type="fixed">
    <origin rpy="0 0 3.1416" xyz="0.004 0 0.1664"/>
    <parent link="base_link"/><child link="laser"/>
  </joint>

  <!-- mast: frame y up along the mast -->
  <link name="link_mast">
    <visual><origin xyz="0 0.7 0"/><geometry><box size="0.06 1.4 0.04"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0.7 0"/><geometry><box size="0.06 1.4 0.04"/></geometry></collision>
  </link>
  <joint name="joint_mast" type="fixed">
    <origin rpy="1.5708 0 0" xyz="-0.067 0.135 0.0284"/>
    <parent link="base_link"/><child link="link_mast"/>
  </joint>

  <link name="link_lift">
    <collision><origin xyz="-0.1 0 0.02"/><geometry><box size="0.22 0.1 0.12"/></geometry></collision>
  </link>
  <joint name="joint_lift" type="prismatic">
    <origin rpy="-1.5708 1.5708 0" xyz="-0.037385 0.1666 0"/>
    <parent link="link_mast"/><child link="link_lift"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="0.0" upper="1.1" velocity="1.0"/>
  </joint>

  <!-- telescoping arm: four 0.13 m segments, each along its own +z -->
  <link name="link_arm_l4">
    <collision><origin xyz="0 0 -0.12"/><geometry><box size="0.06 0.04 0.26"/></geometry></collision>
  </link>
  <joint name="joint_arm_l4" type="fixed">
    <origin rpy="1.5708 0 -1.5708" xyz="-0.2547 0 0"/>
    <parent link="link_lift"/><child link="link_arm_l4"/>
  </joint>
  <link name="link_arm_l3">
    <collision><origin xyz="0 0 -0.12"/><geometry><box size="0.055 0.035 0.26"/></geometry></collision>
  </link>
  <joint name="joint_arm_l3" type="prismatic">
    <origin rpy="0 0 0" xyz="0 0 0.013"/>
    <parent link="link_arm_l4"/><child link="link_arm_l3"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="0.0" upper="0.13" velocity="1.0"/>
  </joint>
  <link name="link_arm_l2">
    <collision><origin xyz="0 0 -0.12"/><geometry><box size="0.05 0.03 0.26"/></geometry></collision>
  </link>
  <joint name="joint_arm_l2" type="prismatic">
    <origin rpy="0 0 0" xyz="0 0 0.013"/>
    <parent link="link_arm_l3"/><child link="link_arm_l2"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="0.0" upper="0.13" velocity="1.0"/>
  </joint>
  <link name="link_arm_l1">
    <collision><origin xyz="0 0 -0.12"/><geometry><box size="0.045 0.025 0.26"/></geometry></collision>
  </link>
  <joint name="joint_arm_l1" type="prismatic">
    <origin rpy="0 0 0" xyz="0 0 0.013"/>
    <parent link="link_arm_l2"/><child link="link_arm_l1"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="0.0" upper="0.13" velocity="1.0"/>
  </joint>
  <link name="link_arm_l0">
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.04 0.02 0.24"/></geometry></collision>
  </link>
  <joint name="joint_arm_l0" type="prismatic">
    <origin rpy="0 0 0" xyz="0 0 -0.01375"/>
    <parent link="link_arm_l1"/><child link="link_arm_l0"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="0.0" upper="0.13" velocity="1.0"/>
  </joint>

  <!-- DexWrist 3 -->
  <link name="link_wrist_yaw">
    <collision><origin xyz="0 0 -0.015"/><geometry><cylinder radius="0.02" length="0.03"/></geometry></collision>
  </link>
  <joint name="joint_wrist_yaw" type="revolute">
    <origin rpy="-1.5707963267949 0 3.14159265358978" xyz="0.083 -0.03075 0"/>
    <parent link="link_arm_l0"/><child link="link_wrist_yaw"/><axis xyz="0 0 -1"/>
    <limit effort="100" lower="-1.75" upper="4.0" velocity="1.0"/>
  </joint>
  <link name="link_wrist_yaw_bottom"/>
  <joint name="joint_wrist_yaw_bottom" type="fixed">
    <origin rpy="-3.14159265358979 0 -1.5707963267949" xyz="0 0 0"/>
    <parent link="link_wrist_yaw"/><child link="link_wrist_yaw_bottom"/>
  </joint>
  <link name="link_wrist_pitch">
    <collision><geometry><box size="0.04 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="joint_wrist_pitch" type="revolute">
    <origin rpy="1.5708 0 3.1416" xyz="0 -0.019455 -0.0305"/>
    <parent link="link_wrist_yaw_bottom"/><child link="link_wrist_pitch"/><axis xyz="0 0 -1"/>
    <limit effort="100" lower="-1.57" upper="0.56" velocity="1.0"/>
  </joint>
  <link name="link_wrist_roll">
    <collision><geometry><cylinder radius="0.02" length="0.02"/></geometry></collision>
  </link>
  <joint name="joint_wrist_roll" type="revolute">
    <origin rpy="3.1416 1.5708 0" xyz="-0.018859 -0.024 0.01955"/>
    <parent link="link_wrist_pitch"/><child link="link_wrist_roll"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="-3.14" upper="3.14" velocity="1.0"/>
  </joint>

  <!-- SG3 gripper -->
  <link name="link_gripper_s3_body">
    <collision><origin xyz="0 0 0.06"/><geometry><box size="0.08 0.05 0.12"/></geometry></collision>
  </link>
  <joint name="joint_gripper_s3_body" type="fixed">
    <origin rpy="0 0 -3.14159265358975" xyz="0 0 0.021"/>
    <parent link="link_wrist_roll"/><child link="link_gripper_s3_body"/>
  </joint>
  <link name="link_gripper_finger_right">
    <collision><origin xyz="-0.09 0 0"/><geometry><box size="0.18 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="joint_gripper_finger_right" type="revolute">
    <origin rpy="-1.57079632679513 1.48789318732515 3.14159265358956" xyz="-0.0246929393014972 0 0.0371909405167257"/>
    <parent link="link_gripper_s3_body"/><child link="link_gripper_finger_right"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="-0.6" upper="0.6" velocity="1.0"/>
  </joint>
  <link name="link_gripper_finger_left">
    <collision><origin xyz="0.09 0 0"/><geometry><box size="0.18 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="joint_gripper_finger_left" type="revolute">
    <origin rpy="-1.57079632679523 -1.48789318734672 -3.14159265358946" xyz="0.0245029393015013 0 0.0371909405167127"/>
    <parent link="link_gripper_s3_body"/><child link="link_gripper_finger_left"/><axis xyz="0 0 -1"/>
    <limit effort="100" lower="-0.6" upper="0.6" velocity="1.0"/>
  </joint>
  <link name="link_grasp_center"/>
  <joint name="joint_grasp_center" type="fixed">
    <origin rpy="-1.5707963267949 -1.5707963267948 0" xyz="0 0 0.23"/>
    <parent link="link_gripper_s3_body"/><child link="link_grasp_center"/>
  </joint>

  <!-- head with the RealSense D435i -->
  <link name="link_head">
    <collision><origin xyz="0.06 0.03 0"/><geometry><box size="0.2 0.08 0.16"/></geometry></collision>
  </link>
  <joint name="joint_head" type="fixed">
    <origin rpy="1.5707963267949 -1.5707963267949 3.1416" xyz="0 1.33 0"/>
    <parent link="link_mast"/><child link="link_head"/>
  </joint>
  <link name="link_head_pan">
    <collision><origin xyz="0 0.02 -0.03"/><geometry><box size="0.05 0.05 0.06"/></geometry></collision>
  </link>
  <joint name="joint_head_pan" type="revolute">
    <origin rpy="0 0 1.5707963267949" xyz="0.135 0.0731 -0.00319621125547975"/>
    <parent link="link_head"/><child link="link_head_pan"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="-3.9" upper="1.5" velocity="1.0"/>
  </joint>
  <link name="link_head_tilt">
    <collision><origin xyz="0.03 0 0.02"/><geometry><box size="0.03 0.1 0.03"/></geometry></collision>
  </link>
  <joint name="joint_head_tilt" type="revolute">
    <origin rpy="1.5707963267949 0 0" xyz="-0.0013 0.0277624999926072 -0.0533107920897029"/>
    <parent link="link_head_pan"/><child link="link_head_tilt"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="-1.53" upper="0.79" velocity="1.0"/>
  </joint>
  <link name="camera_bottom_screw_frame"/>
  <joint name="camera_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0.03 -0.0122 0.0182"/>
    <parent link="link_head_tilt"/><child link="camera_bottom_screw_frame"/>
  </joint>
  <link name="camera_link">
    <collision><origin xyz="0 -0.0175 0"/><geometry><box size="0.025 0.09 0.025"/></geometry></collision>
  </link>
  <joint name="camera_link_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0.0106 0.0175 0.0125"/>
    <parent link="camera_bottom_screw_frame"/><child link="camera_link"/>
  </joint>
  <link name="camera_color_frame"/>
  <joint name="camera_color_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0.015 0"/>
    <parent link="camera_link"/><child link="camera_color_frame"/>
  </joint>
  <link name="camera_color_optical_frame"/>
  <joint name="camera_color_optical_joint" type="fixed">
    <origin rpy="-1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0"/>
    <parent link="camera_color_frame"/><child link="camera_color_optical_frame"/>
  </joint>
  <link name="camera_depth_frame"/>
  <joint name="camera_depth_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="camera_link"/><child link="camera_depth_frame"/>
  </joint>
  <link name="camera_depth_optical_frame"/>
  <joint name="camera_depth_optical_joint" type="fixed">
    <origin rpy="-1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0"/>
    <parent link="camera_depth_frame"/><child link="camera_depth_optical_frame"/>
  </joint>
</robot>
