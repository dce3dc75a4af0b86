"""launch/sim.launch.py describes the graph (needs launch_ros: an apt ROS install)."""
import importlib.util

import pytest


def test_launch_file_describes_the_graph(source_root):
    pytest.importorskip('launch_ros', reason='launch_ros is not importable (PyPI route has no '
                                             'ros2 launch); start the executables directly')
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch_ros.actions import Node

    spec = importlib.util.spec_from_file_location('sim_launch',
                                                  source_root / 'launch' / 'sim.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ld = module.generate_launch_description()
    assert isinstance(ld, LaunchDescription)
    args = [e for e in ld.entities if isinstance(e, DeclareLaunchArgument)]
    assert [a.name for a in args] == ['params_file', 'estimator']
    nodes = [e for e in ld.entities if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ['controller', 'estimator', 'plant',
                                                        'trajectory']
    # The estimator only on request (estimator:=true), the others always.
    assert [n.node_executable for n in nodes if n.condition is not None] == ['estimator']
    assert all(n.node_package == 'wmr_adp_control' for n in nodes)


def test_launch_file_is_valid_python(source_root):
    compile((source_root / 'launch' / 'sim.launch.py').read_text(), 'sim.launch.py', 'exec')
