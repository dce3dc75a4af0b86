"""
Oracles for the scenario configuration (DESIGN 8: one ROS-style YAML per scenario).

config/wmr.yaml loads into the documented defaults; every invalid configuration raises
ConfigError whose message names the offending parameter; `--set section.key=value`
overrides (config.apply_overrides / load_scenario(overrides=...)) take effect.
"""

import math
import textwrap

import pytest

from wmr_adp_control.config import apply_overrides, load_scenario, SECTIONS
from wmr_sim.paramspec import ConfigError, load_ros_yaml

import yaml


@pytest.fixture(scope='module')
def default_yaml(source_root):
    return str(source_root / 'config' / 'wmr.yaml')


def test_default_scenario_loads(default_yaml):
    sc = load_scenario(default_yaml)
    rb = sc.plant.params.robot
    assert ((rb.m_G, rb.m_W, rb.I_G, rb.I_W, rb.I_D, rb.a, rb.b, rb.r)
            == (10.0, 2.0, 4.0, 0.1, 0.05, 0.2, 0.3, 0.15))
    assert sc.plant.integration_rate_hz == 500.0 and sc.plant.initial_pose == (0.0, -2.1, 0.0)
    assert sc.plant.initial_state() == (0.0, -2.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert sc.plant.substeps(0.01) == 5
    slip = sc.plant.params.slip
    assert slip.patch_enabled and slip.patch_x == (1.0, 3.0) and slip.patch_y == (-1.0, 1.0)
    assert (slip.patch_ratio, slip.patch_lateral_gain) == (0.3, 0.2)
    assert slip.patch_active_from_s == -1.0e9 and isinstance(slip.patch_active_until_s, float)
    dist = sc.plant.params.disturbance
    assert dist.sine_amplitude == (1.0, -1.0) and dist.sine_frequency_hz == 0.2
    tr = sc.trajectory.params
    assert (tr.kind, tr.speed, tr.circle.radius) == ('circle', 0.5, 2.0)
    assert tr.circle.start_angle == pytest.approx(-math.pi / 2)
    cp = sc.controller.params
    assert ((cp.method, cp.rate_hz, cp.torque_limit, cp.observer_gain)
            == ('dob_adp', 100.0, 20.0, 50.0))
    assert (cp.tracking.lookahead, cp.tracking.lam, cp.tracking.e1_min) == (0.2, 1.0, 0.05)
    assert cp.tracking.nominal == rb
    assert cp.critic.Q == (40.0, 0, 0, 0, 0, 40.0, 0, 0, 0, 0, 4.0, 0, 0, 0, 0, 4.0)
    assert cp.critic.R == (1.0, 0.0, 0.0, 1.0) and cp.critic.update_law == 'concurrent'
    assert cp.learn is True and cp.probing.amplitude == 0.0
    assert sc.plant.params.traction is None                  # the paper's kinematic slip
    guard = cp.traction
    assert guard.enabled
    assert (guard.slip_threshold, guard.slip_ratio, guard.hold_s) == (0.1, 0.6, 0.1)
    assert (guard.target_slip, guard.target_ratio, guard.slip_gain) == (0.04, 0.0, 8.0)
    assert (guard.onset_accel, guard.onset_slip) == (2.5, 0.05)
    assert (sc.simulation.duration_s, sc.simulation.eval_window_s) == (120.0, (60.0, 120.0))
    assert set(sc.sections) == set(SECTIONS)


def test_dataclass_defaults_are_the_parameter_table_defaults():
    """The algorithm dataclasses and the YAML parameter tables must not drift apart."""
    from wmr_adp_control.config import controller_config, trajectory_config
    from wmr_adp_control.controllers.params import ControllerParams
    from wmr_adp_control.trajectories import TrajectoryParams
    from wmr_sim.plant_config import plant_config
    from wmr_sim.robot import RobotParams

    assert controller_config({}).params == ControllerParams()
    assert trajectory_config({}).params == TrajectoryParams()
    assert plant_config({}).params.robot == RobotParams()


def test_no_file_gives_the_defaults():
    sc = load_scenario(None)
    assert sc.controller.params.method == 'dob_adp' and sc.trajectory.params.kind == 'circle'
    assert sc.plant.params.slip.patch_enabled is False


@pytest.mark.parametrize('override, match', [
    # unknown keys
    ('controller.lookahed=0.3', r'controller\.lookahed: unknown parameter'),
    ('plant.robot.mass=3.0', r'plant\.robot\.mass: unknown parameter'),
    ('trajectory.circle.diameter=4.0', r'trajectory\.circle\.diameter'),
    # wrong types
    ('controller.lookahead=abc', r'controller\.lookahead: expected a number'),
    ('controller.lookahead=true', r'controller\.lookahead: expected a number'),
    ('plant.slip.patch.enabled=1', r'plant\.slip\.patch\.enabled: expected true or false'),
    ('plant.disturbance.noise.components=2.5',
     r'plant\.disturbance\.noise\.components: expected an integer'),
    ('controller.critic.Q=[1, 2, 3]', r'controller\.critic\.Q: expected 16 numbers'),
    ('controller.critic.R=[1, 0, x, 1]', r'controller\.critic\.R: expected a list of numbers'),
    ('controller.method=3', r'controller\.method: expected a string'),
    ('controller.method=mpc', r'controller\.method: must be one of'),
    ('trajectory.type=spiral', r'trajectory\.type'),
    # out of range / non-finite
    ('controller.lookahead=-0.1', r'controller\.lookahead: .* out of range'),
    ('plant.robot.m_G=0', r'plant\.robot\.m_G: .* out of range'),
    ('controller.observer.gain=0', r'controller\.observer\.gain'),
    ('controller.torque_limit=0', r'controller\.torque_limit'),
    ('plant.slip.ratio=[0.5, 1.5]', r'plant\.slip\.ratio'),
    ('controller.lambda=.nan', r'controller\.lambda: must be finite'),
    ('plant.integration_rate_hz=.inf', r'plant\.integration_rate_hz: must be finite'),
    # consistency
    ('controller.e1_min=0.3', r'controller\.e1_min'),
    ('controller.critic.Q=[40,0,0,0, 0,-40,0,0, 0,0,4,0, 0,0,0,4]', r'controller\.critic\.Q'),
    ('controller.critic.Q=[40,1,0,0, 0,40,0,0, 0,0,4,0, 0,0,0,4]', r'controller\.critic\.Q'),
    ('controller.critic.R=[1, 2, 2, 1]', r'controller\.critic\.R'),
    # + patch ratio 0.3 > 1: beyond full slip
    ('plant.slip.ratio=[0.8, 0.8]', r'plant\.slip'),
    ('simulation.eval_window_s=[100.0, 50.0]', r'simulation\.eval_window_s'),
    # wheels (DESIGN 17.1): the command lists the two wheel joints, signs are +-1
    ('plant.wheels.command_joints=[right_wheel_joint, caster]', r'plant\.wheels\.command_joints'),
    ('controller.wheels.command_joints=[left_wheel_joint, left_wheel_joint]',
     r'controller\.wheels\.command_joints'),
    ('controller.wheels.left_joint=right_wheel_joint', r'controller\.wheels\.left_joint'),
    ('controller.wheels.right_sign=0.5', r'controller\.wheels\.right_sign: must be 1\.0 or -1\.0'),
    ('plant.wheels.left_sign=-2.0', r'plant\.wheels\.left_sign: .* out of range'),
    ('plant.wheels.left_sign=-1.0', r'controller\.wheels: must equal plant\.wheels'),
    # traction: the default floor's kinematic patch must be off with the tyre model
    ('plant.traction.enabled=true',
     r'plant\.traction\.enabled: the kinematic slip models \(slip\.patch\.enabled\)'),
    ('plant.traction.curve.C=2.0', r'plant\.traction\.curve\.C: .* out of range'),
    ('controller.traction.release_fraction=1.0', r'controller\.traction\.release_fraction'),
    # the slip target must lie below the release threshold (DESIGN 13)
    ('controller.traction.target_slip=0.05', r'controller\.traction\.target_slip'),
    ('controller.traction.target_ratio=0.3', r'controller\.traction\.target_ratio'),
    ('controller.traction.slip_gain=0.0', r'controller\.traction\.slip_gain'),
    ('controller.traction.enabled=1', r'controller\.traction\.enabled: expected true or false'),
    # the concurrent law's stored states must span the 10 basis functions
    ('controller.critic.concurrent.samples=9', r'controller\.critic\.concurrent\.samples: 9'),
])
def test_invalid_configuration_names_the_key(default_yaml, override, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario(default_yaml, [override])


def test_the_gradient_law_stores_no_states(default_yaml):
    """Only the concurrent law needs 10 stored states; a gradient-law config with fewer loads."""
    sc = load_scenario(default_yaml, ['controller.critic.update_law=gradient',
                                      'controller.critic.concurrent.samples=5',
                                      'controller.critic.concurrent.samples_per_step=1'])
    assert sc.controller.params.critic.samples == 5


def test_e1_min_may_equal_the_lookahead(default_yaml):
    sc = load_scenario(default_yaml, ['controller.e1_min=0.2',
                                      'controller.supervisor.leave.lead=0.2',
                                      'controller.supervisor.enter.lead=0.2'])
    assert sc.controller.params.tracking.e1_min == 0.2


def write(tmp_path, text, name='scenario.yaml'):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


@pytest.mark.parametrize('text, match', [
    ('controller:\n  ros__parameters:\n    lookahead: [0.2\n', 'malformed YAML'),
    ('controller:\n  ros__parameters:\n\tlookahead: 0.2\n', 'malformed YAML'),
    ('- just\n- a list\n', 'expected sections'),
    ('controller:\n  lookahead: 0.2\n', "section 'controller' must contain 'ros__parameters:'"),
    ('controller:\n  ros__parameters: {lookahead: 0.2}\n  extra: 1\n', 'besides ros__parameters'),
    ('planner:\n  ros__parameters: {a: 1}\n', 'unknown section'),
    ('plant:\n  ros__parameters:\n    robot: {m_G: 10.0, mass: 3.0}\n',
     r'plant\.robot\.mass: unknown parameter'),
    ('controller:\n  ros__parameters:\n    critic:\n      R: [1.0, 0.0, 0.0, -1.0]\n',
     r'controller\.critic\.R'),
])
def test_invalid_files(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario(write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match='cannot read'):
        load_scenario(str(tmp_path / 'nope.yaml'))


def test_ros_builtin_keys_and_partial_files(tmp_path):
    path = write(tmp_path, """
        controller:
          ros__parameters:
            use_sim_time: true
            lookahead: 0.3
            critic:
              R: [2.0, 0.0, 0.0, 2.0]
        """)
    sc = load_scenario(path)
    assert sc.controller.params.tracking.lookahead == 0.3
    assert sc.controller.params.critic.R == (2.0, 0.0, 0.0, 2.0)
    assert load_ros_yaml(path) == {'controller': {'use_sim_time': True, 'lookahead': 0.3,
                                                  'critic.R': [2.0, 0.0, 0.0, 2.0]}}


def test_overrides_take_effect(default_yaml):
    sc = load_scenario(default_yaml, [
        'controller.method=adp', 'plant.robot.m_G=12', 'controller.critic.R=[2.0, 0.0, 0.0, 2.0]',
        'plant.slip.patch.enabled=false', 'simulation.duration_s=5',
        'trajectory.type=figure_eight', 'plant.slip.patch.active_until_s=1e9',
        'controller.lambda=2.5'])
    assert sc.controller.params.method == 'adp'
    assert sc.plant.params.robot.m_G == 12.0 and isinstance(sc.plant.params.robot.m_G, float)
    assert sc.controller.params.tracking.nominal.m_G == 10.0      # plant and model are separate
    assert sc.controller.params.critic.R == (2.0, 0.0, 0.0, 2.0)
    assert sc.plant.params.slip.patch_enabled is False
    assert sc.simulation.duration_s == 5.0 and sc.trajectory.params.kind == 'figure_eight'
    assert sc.plant.params.slip.patch_active_until_s == 1e9
    assert sc.controller.params.tracking.lam == 2.5
    assert sc.sections['controller']['method'] == 'adp'            # kept for reproduction


def test_later_override_wins_and_apply_overrides_in_place():
    sections = {'controller': {'lookahead': 0.2}}
    apply_overrides(sections, ['controller.lookahead=0.3', 'controller.lookahead=0.4',
                               'plant.payload.mass=2.0'])
    assert sections == {'controller': {'lookahead': 0.4}, 'plant': {'payload.mass': 2.0}}


@pytest.mark.parametrize('item, match', [
    ('controller.lookahead', 'expected section.key=value'),
    ('lookahead=0.2', 'expected section.key=value'),
    ('controller.=0.2', 'expected section.key=value'),
    ('planner.x=1', "unknown section 'planner'"),
])
def test_malformed_override(item, match):
    with pytest.raises(ConfigError, match=match):
        apply_overrides({}, [item])


@pytest.mark.parametrize('item', ['controller.critic.Q=[1, 2', 'controller.method={a: [}'])
def test_malformed_override_value_is_a_config_error(item):
    with pytest.raises(ConfigError, match=r'--set .*malformed value'):
        apply_overrides({}, [item])


def test_malformed_override_value_is_refused_by_the_yaml_parser():
    """The precondition of the test above: these values really are YAML errors."""
    for text in ('[1, 2', '{a: [}'):
        with pytest.raises(yaml.YAMLError):
            yaml.safe_load(text)


SENSORS_SCENARIO = 'config/scenarios/eight_slippery_patch_sensors.yaml'


def test_the_estimator_graph_needs_one_odom_publisher_and_wheel_odometry(source_root):
    """simulation.estimator: the plant must leave odom to it and publish its trigger."""
    path = str(source_root / SENSORS_SCENARIO)
    assert load_scenario(path).simulation.estimator
    with pytest.raises(ConfigError, match=r'^plant\.sensors\.odom\.publish: must be false'):
        load_scenario(path, ['plant.sensors.odom.publish=true'])
    with pytest.raises(ConfigError, match=r'^plant\.sensors\.wheel_odometry\.enabled: must be'):
        load_scenario(path, ['plant.sensors.wheel_odometry.enabled=false'])
    # Without the estimator the same plant settings are the plant's own business.
    sc = load_scenario(path, ['simulation.estimator=false', 'plant.sensors.odom.publish=true'])
    assert not sc.simulation.estimator and sc.plant.sensors.odom.publish


def test_the_estimator_section_takes_the_node_keys(source_root):
    """The node's lockstep and frames sit next to the filter's keys and are validated too."""
    from wmr_adp_control.config import estimator_config, estimator_node_config

    cfg = estimator_node_config({'odom_frame': 'map', 'lockstep': False, 'timeout_s': 0.2})
    assert (cfg.odom_frame, cfg.base_frame, cfg.lockstep) == ('map', 'base_link', False)
    assert cfg.params.timeout_s == 0.2
    assert estimator_config({'odom_frame': 'map'}).timeout_s == 0.5
    with pytest.raises(ConfigError, match=r'^estimator\.lockstep:'):
        estimator_node_config({'lockstep': 'yes'})
    with pytest.raises(ConfigError, match=r'^estimator\.frame: unknown parameter'):
        estimator_node_config({'frame': 'map'})


def test_the_paper_q_scenario_is_the_default_one_with_the_papers_q(source_root, default_yaml):
    """circle_paper_q: the upper-left 4x4 block of the paper's printed 5x5 Q, nothing else."""
    import dataclasses

    import numpy as np

    q5 = np.array([[40, 2, -4, 4, 8], [2, 40, 4, -6, 0], [-4, 4, 4, 0, -4],
                   [4, -6, 0, 4, 2], [8, 0, -4, 2, 8]], dtype=float)    # paper, section IV
    sc = load_scenario(str(source_root / 'config' / 'scenarios' / 'circle_paper_q.yaml'))
    Q = np.array(sc.controller.params.critic.Q).reshape(4, 4)
    assert np.array_equal(Q, q5[:4, :4])
    assert np.linalg.eigvalsh(Q).min() > 1.7     # positive definite (1.71)
    assert sc.controller.params.critic.R == (1.0, 0.0, 0.0, 1.0)
    d = load_scenario(default_yaml)
    assert (sc.plant, sc.trajectory, sc.simulation) == (d.plant, d.trajectory, d.simulation)
    cp = d.controller.params
    cp = dataclasses.replace(cp, critic=dataclasses.replace(cp.critic, Q=tuple(Q.ravel())))
    assert sc.controller == dataclasses.replace(d.controller, params=cp)
