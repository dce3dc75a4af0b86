<?xml version="1.0"?>
<!--
  The paper's Table 1 robot (DESIGN 2.1) as plain URDF: no xacro, so every tool reads it as it
  is (DESIGN 18). Numbers: config/wmr.yaml plant.robot, m_G 10 kg, m_W 2 kg, I_G 4 kg m^2,
  I_W 0.1 kg m^2, I_D 0.05 kg m^2, a 0.2 m, b 0.3 m, r 0.15 m.

  base_link is M, the midpoint of the axle (at axle height, REP-103 axes: x forward, y left).
  The body's centre of mass G is a = 0.2 m ahead of M; the right wheel is at y = -b, the left
  at y = +b. The planar model sees m = m_G + 2 m_W = 14 kg and, about the vertical through M,
  I = I_G + m_G a^2 + 2 (I_D + m_W b^2) = 4.86 kg m^2: exactly what these links lump to, plus
  the 10 g front caster (0.07 % of m, 0.11 % of I; the model's caster is massless).

  Roll and pitch inertias are not in Table 1 (the model is planar): the body's are chosen
  to make a valid tensor (triangle inequality); each wheel's is a thin disc (I_W = 2 I_D).
  test/unit/test_robot_description.py checks all of it against config/wmr.yaml.
-->
<robot name="wmr">

  <material name="body_grey">
    <color rgba="0.6 0.6 0.65 1.0"/>
  </material>
  <material name="tyre_black">
    <color rgba="0.1 0.1 0.1 1.0"/>
  </material>

  <!-- M: the frame of odom's child_frame_id (DESIGN 8.1). Massless; the body is a child. -->
  <link name="base_link"/>

  <!-- The floor under M (REP-120 style), for tools that want the ground plane. -->
  <link name="base_footprint"/>
  <joint name="base_footprint_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base_footprint"/>
    <origin xyz="0 0 -0.15" rpy="0 0 0"/>
  </joint>

  <!-- The body: frame at G, a = 0.2 m ahead of M. -->
  <link name="chassis_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="2.0" ixy="0.0" ixz="0.0" iyy="2.5" iyz="0.0" izz="4.0"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0.05" rpy="0 0 0"/>
      <geometry>
        <box size="0.95 0.45 0.1"/>
      </geometry>
      <material name="body_grey"/>
    </visual>
    <collision>
      <origin xyz="0.125 0 0.05" rpy="0 0 0"/>
      <geometry>
        <box size="0.95 0.45 0.1"/>
      </geometry>
    </collision>
  </link>
  <joint name="chassis_joint" type="fixed">
    <parent link="base_link"/>
    <child link="chassis_link"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>

  <!--
    Driven wheels: continuous, axis +y (positive speed rolls forward, as w_R, w_L), effort
    limit = plant.max_effort (the actuator, 40 N m). No joint damping or friction: the model
    has none.
  -->
  <link name="right_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.05" ixy="0.0" ixz="0.0" iyy="0.1" iyz="0.0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.15" length="0.05"/>
      </geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.15" length="0.05"/>
      </geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel_link"/>
    <origin xyz="0 -0.3 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="40.0" velocity="30.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="left_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.05" ixy="0.0" ixz="0.0" iyy="0.1" iyz="0.0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.15" length="0.05"/>
      </geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.15" length="0.05"/>
      </geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel_link"/>
    <origin xyz="0 0.3 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="40.0" velocity="30.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!--
    Front caster: a frictionless ball (Gazebo mu = 0 below), fixed, so it carries weight and
    no horizontal force, as the model's caster. Placed 0.715 m ahead of M so that it carries
    1 - plant.traction.drive_load_fraction = 20 % of the weight (m_G g a / x_c, DESIGN 2.6).
    10 g so that every simulator accepts the link; the planar model ignores it.
  -->
  <link name="caster_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.0e-5" ixy="0.0" ixz="0.0" iyy="1.0e-5" iyz="0.0" izz="1.0e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="tyre_black"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.01" length="0.1"/>
      </geometry>
      <material name="body_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_link"/>
    <origin xyz="0.715 0 -0.1" rpy="0 0 0"/>
  </joint>

  <!--
    ros2_control: effort commands only (what wheel_effort_controller writes), position and
    velocity states (what joint_state_broadcaster publishes on joint_states). Under Gazebo the
    system is gz_ros2_control's; on the real robot the driver's own hardware plugin replaces it.
  -->
  <ros2_control name="wmr_wheels" type="system">
    <hardware>
      <plugin>gz_ros2_control/GazeboSimSystem</plugin>
    </hardware>
    <joint name="right_wheel_joint">
      <command_interface name="effort">
        <param name="min">-40.0</param>
        <param name="max">40.0</param>
      </command_interface>
      <state_interface name="position"/>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_wheel_joint">
      <command_interface name="effort">
        <param name="min">-40.0</param>
        <param name="max">40.0</param>
      </command_interface>
      <state_interface name="position"/>
      <state_interface name="velocity"/>
    </joint>
  </ros2_control>

  <!--
    Gazebo (gz sim): the controller manager with the controllers file. The path is the only
    substitution in this file: launch/robot.launch.py replaces $(find wmr_adp_control) by the
    package's share directory (as xacro would), gz_ros2_control needs an absolute path.
  -->
  <gazebo>
    <plugin filename="gz_ros2_control-system" name="gz_ros2_control::GazeboSimROS2ControlPlugin">
      <parameters>$(find wmr_adp_control)/description/config/ros2_control.yaml</parameters>
    </plugin>
  </gazebo>

  <!-- odom for the controller: pose of M and its body twist, lateral slip included. -->
  <gazebo>
    <plugin filename="gz-sim-odometry-publisher-system" name="gz::sim::systems::OdometryPublisher">
      <odom_frame>odom</odom_frame>
      <robot_base_frame>base_link</robot_base_frame>
      <odom_topic>odom</odom_topic>
      <dimensions>2</dimensions>
      <odom_publish_frequency>100</odom_publish_frequency>
    </plugin>
  </gazebo>

  <!-- Tyre friction = plant.traction.mu; the caster slides freely. -->
  <gazebo reference="right_wheel_link">
    <mu1>0.8</mu1>
    <mu2>0.8</mu2>
  </gazebo>
  <gazebo reference="left_wheel_link">
    <mu1>0.8</mu1>
    <mu2>0.8</mu2>
  </gazebo>
  <gazebo reference="caster_link">
    <mu1>0.0</mu1>
    <mu2>0.0</mu2>
  </gazebo>

</robot>
