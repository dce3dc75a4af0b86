"""
The controller side of the ROS interface (DESIGN 8.1), and the whole topic table.

Pure data, no rclpy. The robot's own names (command, odometry, joint states, ground truth,
clock, diagnostics) are :mod:`wmr_sim.interfaces`; this module adds the trajectory's and the
controller's. The labelled Float64MultiArray topics carry one layout dimension whose label
is the comma-separated field list below, so a bag is self-describing.
"""
from __future__ import annotations

from typing import Dict, Tuple

from wmr_sim.interfaces import (BASE_FRAME, CLOCK_TOPIC, COMMAND_TOPIC, DIAGNOSTICS_TOPIC,
                                FIX_TOPIC, GROUND_TRUTH_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC,
                                ODOM_TOPIC, PLANT_NODE, private_topic, WHEEL_ODOM_TOPIC)

__all__ = ['CONTROLLER_NODE', 'TRAJECTORY_NODE', 'RECORDER_NODE', 'ESTIMATOR_NODE',
           'REFERENCE_TOPIC', 'REFERENCE_PATH_TOPIC', 'REFERENCE_JOINT', 'CRITIC_WEIGHTS_TOPIC',
           'DISTURBANCE_TOPIC', 'TRACKING_ERROR_TOPIC', 'TRACKING_ERROR_FIELDS',
           'DISTURBANCE_FIELDS', 'CRITIC_WEIGHT_FIELDS', 'TOPICS', 'DEFAULT_RECORD_TOPICS']

CONTROLLER_NODE = 'controller'
TRAJECTORY_NODE = 'trajectory'
RECORDER_NODE = 'recorder'
# The state estimator (DESIGN 16): imu/data, wheel/odometry, localization/pose -> odom.
ESTIMATOR_NODE = 'estimator'

# trajectory_msgs/MultiDOFJointTrajectory: one point, the desired motion of M at its stamp.
REFERENCE_TOPIC = 'reference'
# nav_msgs/Path of the reference, once, transient local (for RViz).
REFERENCE_PATH_TOPIC = 'reference_path'
# The single "joint" of the reference trajectory: the robot base, by its REP-105 name (fixed:
# not the configurable base_frame of a driver's odometry).
REFERENCE_JOINT = BASE_FRAME

CRITIC_WEIGHTS_TOPIC = '~/critic_weights'
DISTURBANCE_TOPIC = '~/disturbance_estimate'
TRACKING_ERROR_TOPIC = '~/tracking_error'

# controller/tracking_error: error coordinates of DESIGN 3 at the state stamp t.
TRACKING_ERROR_FIELDS = ('t', 'x1_1', 'x1_2', 'x2_1', 'x2_2', 'e1', 'e2', 'position_error',
                         'heading_error')
# controller/disturbance_estimate: d_hat of DESIGN 4 at the state stamp t.
DISTURBANCE_FIELDS = ('t', 'd_hat_1', 'd_hat_2')
# controller/critic_weights: W in the basis order of DESIGN 5.1 (data holds exactly these 10).
CRITIC_WEIGHT_FIELDS = ('X0X0', 'X0X1', 'X0X2', 'X0X3', 'X1X1', 'X1X2', 'X1X3', 'X2X2', 'X2X3',
                        'X3X3')

# Every topic of the graph as named from the root namespace with the default node names ->
# its message type.
TOPICS: Dict[str, str] = {
    COMMAND_TOPIC: 'std_msgs/msg/Float64MultiArray',
    ODOM_TOPIC: 'nav_msgs/msg/Odometry',
    JOINT_STATES_TOPIC: 'sensor_msgs/msg/JointState',
    # The optional sensors (DESIGN 15): recorded when the plant publishes them.
    IMU_TOPIC: 'sensor_msgs/msg/Imu',
    WHEEL_ODOM_TOPIC: 'nav_msgs/msg/Odometry',
    FIX_TOPIC: 'geometry_msgs/msg/PoseWithCovarianceStamped',
    private_topic(PLANT_NODE, GROUND_TRUTH_TOPIC): 'std_msgs/msg/Float64MultiArray',
    REFERENCE_TOPIC: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    REFERENCE_PATH_TOPIC: 'nav_msgs/msg/Path',
    private_topic(CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC): 'std_msgs/msg/Float64MultiArray',
    private_topic(CONTROLLER_NODE, DISTURBANCE_TOPIC): 'std_msgs/msg/Float64MultiArray',
    private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC): 'std_msgs/msg/Float64MultiArray',
    DIAGNOSTICS_TOPIC.lstrip('/'): 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK_TOPIC.lstrip('/'): 'rosgraph_msgs/msg/Clock',
}

DEFAULT_RECORD_TOPICS: Tuple[str, ...] = tuple('/' + t for t in TOPICS)
