"""
Bring up the tracking controller on a real robot: trajectory and controller only.

    ros2 launch wmr_adp_control robot.launch.py [params_file:=/path/to/robot.yaml]
        [namespace:=robot1] [use_sim_time:=false] [autostart:=true] [odom_topic:=odom]
        [description:=false]

The robot's driver takes the plant's place (DESIGN 8, 18): its ros2_control
joint_state_broadcaster publishes joint_states, its wheel_effort_controller
(effort_controllers/JointGroupEffortController on right_wheel_joint, left_wheel_joint) takes
wheel_effort_controller/commands, and its localization or a state estimator publishes the
odometry of M with its true twist (``odom_topic:=`` names it when it is not ``odom``, e.g.
``odometry/filtered``). The controller runs in real time
(``lockstep: false`` whatever the params file says, DESIGN 8.4); ``use_sim_time:=true`` under
gz sim. ``autostart`` is passed to the controller: false leaves it for ``ros2 lifecycle set``.
``description:=true`` also starts robot_state_publisher with description/urdf/wmr.urdf.

The params file's node sections (``controller:``, ``trajectory:``) are handed over with keys
that match in any namespace (``/**/controller``), so ``namespace:=`` keeps them. Needs launch /
launch_ros (an apt install of ROS 2).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from wmr_adp_control.tools.launch_params import resolve_description
from wmr_adp_control.tools.launch_substitutions import AnyNamespaceParams
from wmr_sim.interfaces import ODOM_TOPIC

PACKAGE = 'wmr_adp_control'
NODES = ('trajectory', 'controller')
URDF = os.path.join('description', 'urdf', 'wmr.urdf')


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    with open(os.path.join(share, URDF), 'r', encoding='utf-8') as fh:
        description = resolve_description(fh.read(), share)
    namespace = LaunchConfiguration('namespace')
    use_sim_time = LaunchConfiguration('use_sim_time')
    params = AnyNamespaceParams(LaunchConfiguration('params_file'))
    overrides = {
        'trajectory': {'use_sim_time': use_sim_time},
        'controller': {'use_sim_time': use_sim_time, 'lockstep': False,
                       'autostart': LaunchConfiguration('autostart')},
    }
    remappings = {'controller': [(ODOM_TOPIC, LaunchConfiguration('odom_topic'))]}
    return LaunchDescription(
        [DeclareLaunchArgument('params_file',
                               default_value=os.path.join(share, 'config', 'wmr.yaml'),
                               description='ROS 2 parameter file with trajectory: and '
                                           'controller: sections (the robot: its nominal model)'),
         DeclareLaunchArgument('namespace', default_value='',
                               description='namespace of the nodes and their relative topics'),
         DeclareLaunchArgument('use_sim_time', default_value='false',
                               description='true under a simulator that publishes /clock '
                                           '(gz sim), false on the robot'),
         DeclareLaunchArgument('autostart', default_value='true',
                               description='controller: configure and activate at start; '
                                           "false: wait for 'ros2 lifecycle set'"),
         DeclareLaunchArgument('odom_topic', default_value=ODOM_TOPIC,
                               description="the controller's odom: the robot's odometry of M "
                                           '(pose and true body twist)'),
         DeclareLaunchArgument('description', default_value='false',
                               description='also start robot_state_publisher with the URDF')]
        + [Node(package=PACKAGE, executable=name, name=name, namespace=namespace,
                output='screen', emulate_tty=True, parameters=[params, overrides[name]],
                remappings=remappings.get(name, []))
           for name in NODES]
        + [Node(package='robot_state_publisher', executable='robot_state_publisher',
                name='robot_state_publisher', namespace=namespace, output='screen',
                parameters=[{'robot_description': ParameterValue(description, value_type=str),
                             'use_sim_time': use_sim_time}],
                condition=IfCondition(LaunchConfiguration('description')))])
