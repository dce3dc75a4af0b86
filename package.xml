<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_adp_control</name>
  <version>0.1.0</version>
  <description>
    Trajectory tracking of a differential-drive wheeled mobile robot with wheel slip:
    a nonlinear disturbance observer combined with a single-critic online adaptive dynamic
    programming controller, a simulated plant (wmr_sim), a reference trajectory node, a
    recorder, and offline simulation, reporting and benchmark tools.
  </description>
  <maintainer email="dev@wmr-adp-control.org">wmr_adp_control developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 client library and interfaces used by the nodes -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <!-- launch/*.launch.py (apt route): launch, launch_ros, and robot_state_publisher for
       description:=true; all three are part of ros-jazzy-ros-base. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <!--
    Deliberately not declared, so that `rosdep install` on a robot computer pulls in neither a
    GUI nor a simulator: rviz2 (rviz:=true; ros-jazzy-rviz2, on the viewing machine), the
    ros2_control side of the bring-up (controller_manager, joint_state_broadcaster,
    effort_controllers: the robot's driver runs them) and gz_ros2_control (gz sim only). The
    README's "Bring-up on a real robot" lists the apt packages.
  -->

  <!-- Python libraries (rosdep keys) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!--
    rosbags (pure-Python rosbag2 reader/writer, used by the recorder and report tools) has no
    standard rosdep key: install it with pip (`pip install "rosbags==0.11.9"`, as pinned in
    requirements.txt). It is deliberately not declared here, so that `rosdep install` does not
    fail on an unknown key.
    foxglove-sdk (the viewer node's Foxglove WebSocket server, DESIGN 19) likewise has no rosdep
    key: `pip install "foxglove-sdk==0.30.3"`; websockets (its test client) `pip install
    "websockets==17.4"`. Neither is declared here, for the same reason.
    numba (the compiled plant, DESIGN 20) and dask + distributed (sweep's cluster executor,
    DESIGN 21) are installed with pip at the versions pinned in requirements.txt
    (`pip install "numba==0.68.1" "dask==2026.11.0" "distributed==2026.11.0"`): the
    distributions' packages lag the numpy these are built against.
    mujoco (the physics-engine plant `plant_mujoco`, DESIGN 24) likewise: `pip install
    "mujoco==4.0.0"`.
  -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
