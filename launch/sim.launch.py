"""
Launch the simulated graph: plant, trajectory and controller with one params file.

    ros2 launch wmr_adp_control sim.launch.py [params_file:=/path/to/scenario.yaml]
        [estimator:=true] [namespace:=sim1] [description:=true] [rviz:=true]

The default params file is the installed config/wmr.yaml (lockstep: the plant owns
/clock; trajectory and controller use sim time). There is no ``use_sim_time`` argument: the
scenario sets it per node (the plant never follows /clock, it publishes it). ``estimator:=true``
also starts the estimator (DESIGN 16.5), for the scenarios with ``simulation.estimator: true``
(their plant publishes the sensors, not odom). ``namespace`` puts the nodes and their relative
topics under it (/clock and /diagnostics stay global); the params file's node sections are
handed over with keys that match in any namespace. ``description:=true`` starts
robot_state_publisher with description/urdf/wmr.urdf, ``rviz:=true`` starts rviz2 with
rviz/wmr.rviz (DESIGN 18), both on sim time. Needs launch / launch_ros (an apt install of
ROS 2); on the PyPI route start the executables directly (README).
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

PACKAGE = 'wmr_adp_control'
NODES = ('plant', 'trajectory', 'controller')
OPTIONAL_NODES = ('estimator',)     # each started when its launch argument is true
URDF = os.path.join('description', 'urdf', 'wmr.urdf')
RVIZ = os.path.join('rviz', 'wmr.rviz')


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    with open(os.path.join(share, URDF), 'r', encoding='utf-8') as fh:
        description = resolve_description(fh.read(), share)
    namespace = LaunchConfiguration('namespace')
    params = AnyNamespaceParams(LaunchConfiguration('params_file'))
    return LaunchDescription(
        [DeclareLaunchArgument('params_file',
                               default_value=os.path.join(share, 'config', 'wmr.yaml'),
                               description='ROS 2 parameter file with plant:, trajectory:, '
                                           'controller: (and estimator:) sections'),
         DeclareLaunchArgument('estimator', default_value='false',
                               description='also start the estimator: odom from the sensors '
                                           '(scenarios with simulation.estimator: true)'),
         DeclareLaunchArgument('namespace', default_value='',
                               description='namespace of the nodes and their relative topics'),
         DeclareLaunchArgument('description', default_value='false',
                               description='also start robot_state_publisher with the URDF'),
         DeclareLaunchArgument('rviz', default_value='false',
                               description='also start rviz2 with rviz/wmr.rviz')]
        + [Node(package=PACKAGE, executable=name, name=name, namespace=namespace,
                output='screen', parameters=[params], emulate_tty=True)
           for name in NODES]
        + [Node(package=PACKAGE, executable=name, name=name, namespace=namespace,
                output='screen', parameters=[params], emulate_tty=True,
                condition=IfCondition(LaunchConfiguration(name)))
           for name in OPTIONAL_NODES]
        + [Node(package='robot_state_publisher', executable='robot_state_publisher',
                name='robot_state_publisher', namespace=namespace, output='screen',
                parameters=[{'robot_description': ParameterValue(description, value_type=str),
                             'use_sim_time': True}],
                condition=IfCondition(LaunchConfiguration('description'))),
           Node(package='rviz2', executable='rviz2', name='rviz2', namespace=namespace,
                output='screen', arguments=['-d', os.path.join(share, RVIZ)],
                parameters=[{'use_sim_time': True}],
                condition=IfCondition(LaunchConfiguration('rviz')))])
