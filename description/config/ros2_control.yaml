# ros2_control controllers of the Table 1 robot (DESIGN 18): what description/urdf/wmr.urdf's
# gz_ros2_control plugin loads, and the template for a real robot's controller_manager.
#
# The controller node publishes [tau_R, tau_L] on wheel_effort_controller/commands (DESIGN
# 8.1); JointGroupEffortController takes the array in the order of `joints`, so the order
# below is part of the contract. joint_state_broadcaster publishes joint_states.
# Not a scenario file: it is not under config/, and no node of this package reads it.

controller_manager:
  ros__parameters:
    update_rate: 100             # Hz: the controller's rate_hz, one command per update
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    wheel_effort_controller:
      type: effort_controllers/JointGroupEffortController

wheel_effort_controller:
  ros__parameters:
    joints:
      - right_wheel_joint
      - left_wheel_joint
