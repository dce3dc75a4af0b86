"""
launch/*.launch.py describe the graphs (needs launch_ros: an apt ROS install), DESIGN 18.

The parameter files they hand over (``/**/<node>`` keys, any namespace) are checked here with
rclpy itself, which every route has.
"""
import importlib.util
import os
import pathlib

import xml.etree.ElementTree as ET

import pytest

from wmr_adp_control.tools.launch_params import any_namespace, any_namespace_params
from wmr_sim.paramspec import YamlLoader
import yaml

PACKAGE = 'wmr_adp_control'
LAUNCH_FILES = ('sim.launch.py', 'robot.launch.py')
NO_LAUNCH = ('launch_ros is not importable (PyPI route has no ros2 launch); start the '
             'executables directly')


def _load(source_root, name):
    pytest.importorskip('launch_ros', reason=NO_LAUNCH)
    spec = importlib.util.spec_from_file_location(name.replace('.', '_'),
                                                  source_root / 'launch' / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _context(ld, **values):
    """Return a LaunchContext with the arguments' defaults, then ``values``."""
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import perform_substitutions

    context = LaunchContext()
    for arg in (e for e in ld.entities if isinstance(e, DeclareLaunchArgument)):
        context.launch_configurations[arg.name] = perform_substitutions(context,
                                                                        arg.default_value)
    context.launch_configurations.update(values)
    return context


def _parameters(context, node):
    """Return the node's parameters as launch_ros evaluates them: files and dicts."""
    from launch_ros.utilities import evaluate_parameters

    return evaluate_parameters(context, _attribute(node, 'parameters'))


def _attribute(node, name):
    """Return a launch_ros Node's normalized ``parameters`` or ``remappings``."""
    # Jazzy's Node has no accessor for them (later releases have properties).
    value = getattr(node, name, None)
    return getattr(node, f'_Node__{name}') if value is None else value


def _nodes(ld):
    from launch_ros.actions import Node

    return {n.node_executable: n for n in ld.entities if isinstance(n, Node)}


def _args(ld):
    from launch.actions import DeclareLaunchArgument

    return [e for e in ld.entities if isinstance(e, DeclareLaunchArgument)]


# --- sim.launch.py ----------------------------------------------------------------------------

def test_sim_launch_file_describes_the_graph(source_root):
    ld = _load(source_root, 'sim.launch.py')
    from launch import LaunchDescription

    assert isinstance(ld, LaunchDescription)
    # No use_sim_time: the scenario sets it per node, the plant publishes /clock.
    assert [a.name for a in _args(ld)] == ['params_file', 'estimator', 'namespace',
                                           'description', 'rviz']
    nodes = _nodes(ld)
    assert sorted(nodes) == ['controller', 'estimator', 'plant', 'robot_state_publisher',
                             'rviz2', 'trajectory']
    # The estimator, the description and RViz only on request, the others always.
    assert sorted(e for e, n in nodes.items() if n.condition is not None) == [
        'estimator', 'robot_state_publisher', 'rviz2']
    assert {nodes[e].node_package for e in ('plant', 'trajectory', 'controller',
                                            'estimator')} == {'wmr_adp_control'}


def test_sim_launch_hands_every_node_the_scenario_in_its_namespace(source_root):
    ld = _load(source_root, 'sim.launch.py')
    context = _context(ld, namespace='sim1')
    default = pathlib.Path(context.launch_configurations['params_file'])
    assert default.parts[-2:] == ('config', 'wmr.yaml') and default.is_file()
    for name in ('plant', 'trajectory', 'controller', 'estimator'):
        (path,) = _parameters(context, _nodes(ld)[name])
        with open(path, encoding='utf-8') as fh:
            doc = yaml.load(fh, Loader=YamlLoader)
        with open(default, encoding='utf-8') as fh:
            assert doc == any_namespace(yaml.load(fh, Loader=YamlLoader))
        os.unlink(path)


# --- robot.launch.py --------------------------------------------------------------------------

def test_robot_launch_file_starts_the_controller_side_only(source_root):
    ld = _load(source_root, 'robot.launch.py')
    args = {a.name: a for a in _args(ld)}
    assert list(args) == ['params_file', 'namespace', 'use_sim_time', 'autostart',
                          'odom_topic', 'description']
    context = _context(ld)
    defaults = {name: context.launch_configurations[name] for name in args}
    assert pathlib.Path(defaults.pop('params_file')).parts[-2:] == ('config', 'wmr.yaml')
    assert defaults == {'namespace': '', 'use_sim_time': 'false', 'autostart': 'true',
                        'odom_topic': 'odom', 'description': 'false'}
    nodes = _nodes(ld)
    # The robot's driver replaces the plant (and publishes odom, joint_states).
    assert sorted(nodes) == ['controller', 'robot_state_publisher', 'trajectory']
    assert [e for e, n in nodes.items() if n.condition is not None] == ['robot_state_publisher']
    assert nodes['controller'].node_package == nodes['trajectory'].node_package == PACKAGE


@pytest.mark.parametrize('sim_time', ['false', 'true'])
def test_robot_launch_runs_the_controller_in_real_time_with_autostart(source_root, sim_time):
    ld = _load(source_root, 'robot.launch.py')
    context = _context(ld, namespace='robot1', use_sim_time=sim_time, autostart='false')
    nodes = _nodes(ld)
    expected = {'controller': {'use_sim_time': sim_time == 'true', 'lockstep': False,
                               'autostart': False},
                'trajectory': {'use_sim_time': sim_time == 'true'}}
    for name, overrides in expected.items():
        path, last = _parameters(context, nodes[name])
        # The file first, then what the launch file imposes (the later one wins).
        assert last == overrides
        with open(path, encoding='utf-8') as fh:
            assert f'/**/{name}' in yaml.load(fh, Loader=YamlLoader)
        os.unlink(path)


def test_robot_launch_remaps_the_controllers_odom_only(source_root):
    ld = _load(source_root, 'robot.launch.py')
    from launch.utilities import perform_substitutions

    context = _context(ld, odom_topic='odometry/filtered')
    nodes = _nodes(ld)
    remaps = [(perform_substitutions(context, src), perform_substitutions(context, dst))
              for src, dst in _attribute(nodes['controller'], 'remappings')]
    assert remaps == [('odom', 'odometry/filtered')]
    assert list(_attribute(nodes['trajectory'], 'remappings')) == []


def test_robot_launch_publishes_the_resolved_urdf(source_root):
    from ament_index_python.packages import get_package_share_directory

    ld = _load(source_root, 'robot.launch.py')
    context = _context(ld, use_sim_time='true')
    (params,) = _parameters(context, _nodes(ld)['robot_state_publisher'])
    assert params['use_sim_time'] is True
    robot = ET.fromstring(params['robot_description'])
    assert robot.get('name') == 'wmr'
    # gz_ros2_control gets an absolute path, the installed controllers file.
    (path,) = [p.text for p in robot.iter('parameters')]
    share = pathlib.Path(get_package_share_directory(PACKAGE))
    assert pathlib.Path(path) == share / 'description' / 'config' / 'ros2_control.yaml'
    assert pathlib.Path(path).is_file()


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file_is_valid_python(source_root, name):
    compile((source_root / 'launch' / name).read_text(), name, 'exec')


# --- the params files the launch files hand over, as rcl reads them -------------------------

def _overrides(path, queries):
    """Return rcl's parameter overrides from the file ``path`` for each ``(node, namespace)``."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', path], context=context)
    found = []
    try:
        for node, namespace in queries:
            n = Node(node, namespace=namespace, context=context)
            found.append({k: p.value for k, p in n._parameter_overrides.items()})
            n.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return found


@pytest.mark.parametrize('scenario', ['wmr.yaml', 'scenarios/eight_combined.yaml'])
def test_any_namespace_params_give_a_namespaced_node_the_sections_values(source_root, tmp_path,
                                                                         scenario):
    original = str(source_root / 'config' / scenario)
    copy = any_namespace_params(original, str(tmp_path))
    with open(original, encoding='utf-8') as fh:
        nodes = list(yaml.load(fh, Loader=YamlLoader))
    # What rcl gives /<node> from the original file, and nothing to /robot1/<node> ...
    plain = _overrides(original, [(n, '') for n in nodes])
    assert all(plain)
    assert _overrides(original, [(n, 'robot1') for n in nodes]) == [{}] * len(nodes)
    # ... it gives /robot1/<node> and /<node> from the copy.
    assert _overrides(copy, [(n, 'robot1') for n in nodes]) == plain
    assert _overrides(copy, [(n, '') for n in nodes]) == plain
