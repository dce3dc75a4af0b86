"""
Launch the simulated graph: plant, trajectory and controller with one params file.

    ros2 launch wmr_adp_control sim.launch.py [params_file:=/path/to/scenario.yaml]
        [estimator:=true]

The default params file is the installed config/wmr.yaml (lockstep: the plant owns
/clock; trajectory and controller use sim time). ``estimator:=true`` also starts the
estimator (DESIGN 16.5), for the scenarios with ``simulation.estimator: true`` (their plant
publishes the sensors, not odom). Needs launch / launch_ros (an apt install of ROS 2); on the
PyPI route start the executables directly (README).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ('plant', 'trajectory', 'controller')
OPTIONAL_NODES = ('estimator',)     # each started when its launch argument is true


def generate_launch_description():
    default = os.path.join(get_package_share_directory('wmr_adp_control'), 'config', 'wmr.yaml')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription(
        [DeclareLaunchArgument('params_file', default_value=default,
                               description='ROS 2 parameter file with plant:, trajectory:, '
                                           'controller: (and estimator:) sections'),
         DeclareLaunchArgument('estimator', default_value='false',
                               description='also start the estimator: odom from the sensors '
                                           '(scenarios with simulation.estimator: true)')]
        + [Node(package='wmr_adp_control', executable=name, name=name, output='screen',
                parameters=[params_file], emulate_tty=True)
           for name in NODES]
        + [Node(package='wmr_adp_control', executable=name, name=name, output='screen',
                parameters=[params_file], emulate_tty=True,
                condition=IfCondition(LaunchConfiguration(name)))
           for name in OPTIONAL_NODES])
