"""
The robot's ROS interface (DESIGN 8.1): the names a robot driver and a controller share.

Pure data, no rclpy. Topic names are relative, so namespaces and remapping work; ``~/`` names
are private to their node. The command topic and type are those of ros2_control's
JointGroupEffortController, the state topics those of joint_state_broadcaster and of a fused
odometry, so a real robot takes the simulated plant's place by remapping. The labelled
Float64MultiArray topics carry one layout dimension whose label lists the field names.
"""
from __future__ import annotations

from typing import Tuple

__all__ = ['PLANT_NODE', 'COMMAND_TOPIC', 'ODOM_TOPIC', 'JOINT_STATES_TOPIC', 'IMU_TOPIC',
           'WHEEL_ODOM_TOPIC', 'FIX_TOPIC', 'GROUND_TRUTH_TOPIC', 'CLOCK_TOPIC',
           'DIAGNOSTICS_TOPIC', 'ODOM_FRAME', 'BASE_FRAME',
           'WHEEL_JOINTS', 'COMMAND_FIELDS', 'COMMAND_STAMP_LABEL', 'GROUND_TRUTH_FIELDS',
           'layout_label', 'fields_from_label', 'private_topic']

PLANT_NODE = 'plant'

# std_msgs/Float64MultiArray [tau_R, tau_L] N m, controller -> robot.
COMMAND_TOPIC = 'wheel_effort_controller/commands'
# nav_msgs/Odometry of the axle midpoint M: pose in ODOM_FRAME, twist in BASE_FRAME.
ODOM_TOPIC = 'odom'
# sensor_msgs/JointState of the two wheels (WHEEL_JOINTS).
JOINT_STATES_TOPIC = 'joint_states'
# The simulated sensors (DESIGN 15), each off by default, named so that robot_localization's
# ekf_node takes them as they are: ``imu0`` = IMU_TOPIC (sensor_msgs/Imu: yaw rate, planar
# specific force, no orientation), ``odom0`` = WHEEL_ODOM_TOPIC (nav_msgs/Odometry of the wheel
# encoders, as diff_drive_controller's ``~/odom`` remapped), ``pose0`` = FIX_TOPIC
# (geometry_msgs/PoseWithCovarianceStamped, an absolute pose in ODOM_FRAME). The filter's
# output (``odometry/filtered``) remapped to ODOM_TOPIC then replaces the plant's fused-odometry
# stand-in (``plant.sensors.odom.publish: false``). Stamps are the measurement times.
IMU_TOPIC = 'imu/data'
WHEEL_ODOM_TOPIC = 'wheel/odometry'
FIX_TOPIC = 'localization/pose'
# The simulator's truth, for evaluation only (never for control).
GROUND_TRUTH_TOPIC = '~/ground_truth'
CLOCK_TOPIC = '/clock'
DIAGNOSTICS_TOPIC = '/diagnostics'

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
WHEEL_JOINTS: Tuple[str, str] = ('right_wheel_joint', 'left_wheel_joint')

COMMAND_FIELDS = ('tau_R', 'tau_L')
# Second layout dimension of a lockstep command: ``for_stamp_ns=<ns>``, the stamp of the state
# it answers (DESIGN 8.3). ros2_control ignores the layout.
COMMAND_STAMP_LABEL = 'for_stamp_ns='

GROUND_TRUTH_FIELDS = ('t', 'x', 'y', 'psi', 'w_R', 'w_L', 'delta_dot_R', 'delta_dot_L',
                       'eta_dot', 'tau_d_R', 'tau_d_L', 'tau_R', 'tau_L', 'chi', 'omega',
                       'chi_dot', 'eta_ddot', 'omega_dot')


def layout_label(fields: Tuple[str, ...]) -> str:
    """Return the ``layout.dim[0].label`` text of a field list."""
    return ','.join(fields)


def fields_from_label(label: str) -> Tuple[str, ...]:
    """Inverse of :func:`layout_label`."""
    return tuple(f for f in label.split(',') if f)


def private_topic(node: str, topic: str) -> str:
    """Return the root-namespace name of ``node``'s ``~/`` topic (``plant/ground_truth``)."""
    return f'{node}/{topic[2:]}' if topic.startswith('~/') else topic
