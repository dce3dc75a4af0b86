"""ParamSpec tables as ROS parameters (wmr_sim.ros.params): descriptors, overrides, refusals."""
from __future__ import annotations

import pytest

pytest.importorskip('rcl_interfaces.msg', reason='ROS packages not importable')

from wmr_adp_control.config import (controller_config, CONTROLLER_SPECS,  # noqa: E402
                                    trajectory_config, TRAJECTORY_SPECS)
from wmr_sim.paramspec import ConfigError, ParamSpec  # noqa: E402
from wmr_sim.plant_config import plant_config, PLANT_SPECS  # noqa: E402
from wmr_sim.ros.node_runner import explain_init_failure  # noqa: E402
from wmr_sim.ros.params import (declare_and_build, descriptor, ros_default,  # noqa: E402
                                unknown_keys, values_with)


def test_descriptors_carry_description_and_ranges():
    from rcl_interfaces.msg import ParameterDescriptor

    d = descriptor(ParamSpec('radius', 2.0, 'circle radius [m]', 1e-3, 1e6))
    assert isinstance(d, ParameterDescriptor)
    assert d.description == 'circle radius [m]'
    assert d.dynamic_typing
    assert ((d.floating_point_range[0].from_value, d.floating_point_range[0].to_value)
            == (1e-3, 1e6))
    assert 'in [0.001, 1000000.0]' in d.additional_constraints
    d = descriptor(ParamSpec('n', 16, 'count', 1, 1000))
    assert not d.dynamic_typing and not d.floating_point_range
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 1000)
    d = descriptor(ParamSpec('v', [0.0, 0.0], 'pair', -1.0, 1.0, length=2))
    assert d.dynamic_typing and 'each element' in d.additional_constraints
    assert '2 numbers' in d.additional_constraints
    d = descriptor(ParamSpec('kind', 'a', 'choice', choices=('a', 'b')), read_only=True)
    assert d.read_only and 'one of a, b' in d.additional_constraints
    assert ros_default(ParamSpec('q', [1.0, 0, 0, 1.0], 'mixed ints', length=4)) == [1.0, 0.0,
                                                                                     0.0, 1.0]


@pytest.mark.parametrize('specs', [PLANT_SPECS, TRAJECTORY_SPECS, CONTROLLER_SPECS],
                         ids=['plant', 'trajectory', 'controller'])
def test_every_spec_has_a_description_and_numbers_have_ranges(specs):
    for s in specs:
        d = descriptor(s)
        assert d.description, s.name
        if s.kind in ('float', 'float_list'):
            assert d.floating_point_range, s.name
        if s.kind == 'int':
            assert d.integer_range, s.name


def test_unknown_keys_skip_ros_builtins():
    assert unknown_keys(['use_sim_time', 'qos_overrides./odom.publisher.depth', 'speed', 'sped'],
                        TRAJECTORY_SPECS) == ['sped']


@pytest.fixture
def make_node(not_available):
    try:
        import rclpy
        from rclpy.parameter import Parameter
    except ImportError as exc:
        not_available(f'rclpy not importable ({exc})')
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []

    def make(name, **overrides):
        node = rclpy.create_node(name, context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])
        nodes.append(node)
        return node

    yield make
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.mark.integration
def test_declare_and_build_applies_overrides_and_converts_ints(make_node):
    node = make_node('trajectory', **{'circle.radius': 2, 'speed': 0.75, 'use_sim_time': True,
                                      'circle.center': [1, 2]})
    cfg, values = declare_and_build(node, TRAJECTORY_SPECS, 'trajectory', trajectory_config)
    assert cfg.params.circle.radius == 2.0 and isinstance(cfg.params.circle.radius, float)
    assert cfg.params.speed == 0.75
    assert cfg.params.circle.center == (1.0, 2.0)
    assert values['type'] == 'circle'
    desc = node.describe_parameter('circle.radius')
    assert desc.description and desc.floating_point_range
    assert node.get_parameter('path.samples').value == 600


@pytest.mark.integration
@pytest.mark.parametrize('name, overrides, message', [
    ('plant', {'robot.m_G': -1.0}, 'plant.robot.m_G: -1.0 is out of range'),
    ('plant', {'max_effort': 'high'}, 'plant.max_effort: expected a number'),
    ('plant', {'disturbance.noise.components': 2.5}, 'expected an integer'),
    ('plant', {'slip.ratio': [0.1]}, 'plant.slip.ratio: expected 2 numbers'),
    ('plant', {'mass': 3.0}, 'plant.mass: unknown parameter'),
    ('trajectory', {'type': 'square'}, 'trajectory.type: must be one of'),
    ('controller', {'e1_min': 0.5}, 'controller.e1_min'),
    ('controller', {'critic.Q': [1.0] * 16}, 'critic.Q'),
])
def test_declare_and_build_refuses_naming_the_parameter(make_node, name, overrides, message):
    specs, builder = {'plant': (PLANT_SPECS, plant_config),
                      'trajectory': (TRAJECTORY_SPECS, trajectory_config),
                      'controller': (CONTROLLER_SPECS, controller_config)}[name]
    node = make_node(name, **overrides)
    with pytest.raises(ConfigError, match=message.replace('[', r'\[')):
        declare_and_build(node, specs, name, builder)


@pytest.mark.integration
def test_values_with_overlays_only_known_parameters(make_node):
    from rclpy.parameter import Parameter

    node = make_node('controller')
    _, values = declare_and_build(node, CONTROLLER_SPECS, 'controller', controller_config)
    assert values_with(values, [Parameter('use_sim_time', value=True)], CONTROLLER_SPECS) is None
    default = values['observer.gain']
    new = values_with(values, [Parameter('observer.gain', value=20)], CONTROLLER_SPECS)
    assert new['observer.gain'] == 20 and values['observer.gain'] == default != 20
    assert controller_config(new).params.observer_gain == 20.0


def test_explain_init_failure_names_file_and_key(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant:\n  ros__parameters:\n    x: [1,\n')
    text = explain_init_failure(RuntimeError('rcl says no'), ['plant', '--ros-args',
                                                              '--params-file', str(bad)])
    assert 'bad.yaml' in text and 'malformed YAML' in text and 'rcl says no' in text
    mixed = tmp_path / 'mixed.yaml'
    mixed.write_text('plant:\n  ros__parameters:\n    slip:\n      ratio: [0, 0.5]\n')
    text = explain_init_failure(RuntimeError('rcl'), ['--params-file', str(mixed)])
    assert 'plant.slip.ratio' in text and 'mix types' in text
