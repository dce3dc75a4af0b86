"""
Parameter tables of the trajectory and controller nodes and of the offline run (DESIGN 8.6).

Also the loader of a scenario file: one ROS-style YAML per scenario.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

from wmr_adp_control.controllers.params import (BaselineGains, ControllerParams, METHODS,
                                                ProbingParams)
from wmr_adp_control.critic import CriticParams, PAIRS
from wmr_adp_control.estimation.params import (ESTIMATOR_SPECS, EstimatorParams,
                                               params_from as estimator_params_from)
from wmr_adp_control.kalman_observer import KalmanParams
from wmr_adp_control.recovery import RecoveryParams
from wmr_adp_control.supervisor import Region, SupervisorParams
from wmr_adp_control.tracking import TrackingParams
from wmr_adp_control.traction import TractionParams
from wmr_adp_control.trajectories import (CircleParams, FigureEightParams, LineTurnParams,
                                          TrajectoryParams)
from wmr_sim.interfaces import BASE_FRAME, ODOM_FRAME
from wmr_sim.paramspec import (AUTOSTART, ConfigError, load_ros_yaml, ParamSpec,
                               parse_yaml_value, prefixed, validate)
from wmr_sim.plant_config import plant_config, PlantConfig, robot_from, ROBOT_SPECS
from wmr_sim.wheels import wheel_map, WHEEL_SPECS, WheelMap

from yaml import YAMLError

__all__ = ['TRAJECTORY_SPECS', 'CONTROLLER_SPECS', 'SIMULATION_SPECS', 'TrajectoryConfig',
           'ControllerConfig', 'SimulationConfig', 'Scenario', 'trajectory_config',
           'controller_config', 'simulation_config', 'load_scenario', 'apply_overrides',
           'SECTIONS', 'ESTIMATOR_SPECS', 'estimator_config', 'ESTIMATOR_NODE_SPECS',
           'EstimatorNodeConfig', 'estimator_node_config']

SECTIONS = ('plant', 'trajectory', 'controller', 'estimator', 'simulation')
REGION_KEYS = ('radius', 'speed', 'heading', 'lead')

# Largest per-state Euler step of the concurrent law's value iteration. Measured on the default
# scenario: 0.8 converges, 0.96 diverges.
MAX_VALUE_ITERATION_STEP = 0.8

TRAJECTORY_SPECS = (
    ParamSpec('type', 'circle', 'reference path', choices=('circle', 'figure_eight', 'line_turn')),
    ParamSpec('speed', 0.5, 'path speed after the ramp [m/s] (figure_eight: at the crossing)',
              1e-3, 10.0),
    ParamSpec('ramp_time_s', 2.0, 'smooth start from rest [s]', 0.0, 1e3),
    ParamSpec('rate_hz', 100.0, "publish rate of 'reference' [Hz]", 1.0, 1e4),
    ParamSpec('frame_id', ODOM_FRAME, 'frame of the reference'),
    ParamSpec('path.duration_s', 60.0, "time span drawn in 'reference_path' [s]", 0.1, 1e5),
    ParamSpec('path.samples', 600, "poses in 'reference_path'", 2, 100000),
    ParamSpec('circle.center', [0.0, 0.0], 'circle centre [m]', -1e6, 1e6, length=2),
    ParamSpec('circle.radius', 2.0, 'circle radius [m]', 1e-3, 1e6),
    ParamSpec('circle.start_angle', -math.pi / 2.0, 'polar angle of the start point [rad]',
              -10.0, 10.0),
    ParamSpec('figure_eight.center', [0.0, 0.0], 'figure-eight centre [m]', -1e6, 1e6, length=2),
    ParamSpec('figure_eight.half_length', 2.0, 'half length along x [m]', 1e-3, 1e6),
    ParamSpec('figure_eight.half_width', 1.5, 'lobe size along y [m]', 1e-3, 1e6),
    ParamSpec('line_turn.start', [0.0, 0.0], 'start point [m]', -1e6, 1e6, length=2),
    ParamSpec('line_turn.heading', 0.0, 'initial heading [rad]', -10.0, 10.0),
    ParamSpec('line_turn.first_length', 3.0, 'length of the first straight [m]', 0.0, 1e6),
    ParamSpec('line_turn.turn_radius', 1.0, 'radius of the turn [m]', 1e-3, 1e6),
    ParamSpec('line_turn.turn_angle', math.pi / 2.0, 'signed turn angle (left > 0) [rad]',
              -10.0, 10.0),
)

CONTROLLER_SPECS = prefixed('nominal', ROBOT_SPECS) + (
    ParamSpec('method', 'dob_adp', 'control law', choices=METHODS),
    ParamSpec('rate_hz', 100.0, 'control rate [Hz]', 1.0, 1e4),
    ParamSpec('torque_limit', 20.0, 'saturation of each wheel torque [N m]', 1e-3, 1e4),
    ParamSpec('lookahead', 0.2, 'L: control point ahead of M [m]', 1e-3, 10.0),
    ParamSpec('lambda', 1.0, 'lambda of x2 = e_dot + lambda x1 [1/s]', 1e-3, 1e3),
    ParamSpec('e1_min', 0.05, 'lower clamp of e1 in kappa [m] (<= lookahead)', 1e-4, 10.0),
    ParamSpec('state_timeout_s', 0.1, 'zero torque when state or reference is older [s]',
              1e-3, 60.0),
    ParamSpec('lockstep', True, 'stamp-matched steps; false: real time, a step per new state'),
    ParamSpec('odom_frame', ODOM_FRAME, 'frame the odometry pose and the reference must name'),
    ParamSpec('base_frame', BASE_FRAME, 'child frame the odometry must name'),
    ParamSpec('weights_file', '',
              "critic weights file (load at start, save periodically); '' = none"),
    ParamSpec('weights_save_period_s', 5.0, 'period of the weight checkpoints [s]', 0.01, 1e5),
    ParamSpec('observer.gain', 50.0, 'DOB gain l_d [1/s]; time constant 1/l_d', 1e-3, 1e4),
    ParamSpec('observer.kalman.enabled', True,
              'filter noisy states (odometry covariance > 0) with the Kalman form (DESIGN 4.4)'),
    ParamSpec('observer.kalman.accel_psd', 1e-5,
              'noisy odometry: white acceleration of x2 besides d, q_a [m^2/s^3]', 0.0, 1e6),
    ParamSpec('observer.kalman.disturbance_psd', 1.0,
              'noisy odometry: white rate of change of d, q_d [m^2/s^5]', 1e-12, 1e9),
    ParamSpec('observer.kalman.disturbance_rate_psd', 0.0,
              "noisy odometry: white rate of change of d's slope, q_r [m^2/s^7]", 0.0, 1e12),
    ParamSpec('observer.kalman.initial_std', 1.0,
              'noisy odometry: initial std of d [m/s^2] and its slope [m/s^3]', 1e-9, 1e6),
    ParamSpec('encoder_speed_sigma', 0.0,
              'white noise of the wheel speeds [rad/s] (JointState has no covariance)',
              0.0, 1e3),
    ParamSpec('critic.Q', [40.0, 0, 0, 0, 0, 40.0, 0, 0, 0, 0, 4.0, 0, 0, 0, 0, 4.0],
              'state cost Q (4x4 row-major, SPD)', -1e6, 1e6, length=16),
    ParamSpec('critic.R', [1.0, 0.0, 0.0, 1.0], 'control cost R (2x2 row-major, SPD)',
              -1e6, 1e6, length=4),
    ParamSpec('critic.alpha_c', 20.0, 'critic learning rate', 0.0, 1e6),
    ParamSpec('critic.alpha_s', 0.5, 'gain of the stabilising term', 0.0, 1e6),
    ParamSpec('critic.update_law', 'concurrent', 'weight law', choices=('gradient', 'concurrent')),
    ParamSpec('critic.initial_weights',
              [0.0] * 10, 'initial critic weights (basis order of DESIGN 5)',
              -1e6, 1e6, length=10),
    ParamSpec('critic.weight_bound', 1.0e4, 'projection radius of ||W||', 1e-6, 1e9),
    ParamSpec('critic.learn', True, 'adapt the critic weights'),
    ParamSpec('critic.safety_check_period_s', 0.1,
              'period of the Lyapunov check that restores the last safe weights (0 = off) [s]',
              0.0, 1e3),
    ParamSpec('critic.concurrent.samples', 32,
              'stored extrapolation states (concurrent law: at least 10, to span the basis)', 1,
              100000),
    ParamSpec('critic.concurrent.samples_per_step', 2, 'stored states visited per step', 1, 1000),
    ParamSpec('critic.concurrent.sample_scale', [0.1, 0.1, 0.1, 0.1],
              'half-widths of the sampling box [x1 m, x1 m, x2 m/s, x2 m/s]', 1e-9, 1e6, length=4),
    ParamSpec('critic.concurrent.alpha', 4.0, 'rate of the value-iteration term [1/s]', 0.0, 1e6),
    ParamSpec('critic.concurrent.seed', 1, 'seed of the stored states', 0, 2**31 - 1),
    ParamSpec('baseline.pid.kp',
              [60.0, 60.0], 'PID: proportional gains [longitudinal, lateral] [N m/m]',
              0.0, 1e6, length=2),
    ParamSpec('baseline.pid.ki', [10.0, 10.0], 'PID: integral gains [N m/(m s)]',
              0.0, 1e6, length=2),
    ParamSpec('baseline.pid.kd', [20.0, 20.0], 'PID: derivative gains [N m s/m]',
              0.0, 1e6, length=2),
    ParamSpec('baseline.backstepping.kx', 2.0, 'Kanayama k_x [1/s]', 0.0, 1e3),
    ParamSpec('baseline.backstepping.ky', 8.0, 'Kanayama k_y [1/m^2]', 0.0, 1e3),
    ParamSpec('baseline.backstepping.ktheta', 4.0, 'Kanayama k_theta [1/m]', 0.0, 1e3),
    ParamSpec('baseline.backstepping.wheel_kp', 3.0, 'wheel-speed PI: kp [N m s/rad]', 0.0, 1e4),
    ParamSpec('baseline.backstepping.wheel_ki', 20.0, 'wheel-speed PI: ki [N m/rad]', 0.0, 1e4),
    ParamSpec('baseline.pd.k1', 6.0, 'feedback-linearising PD: k1 [1/s^2]', 0.0, 1e4),
    ParamSpec('baseline.pd.k2', 5.0, 'feedback-linearising PD: k2 [1/s]', 0.0, 1e4),
    ParamSpec('supervisor.enabled', True,
              'start anywhere: recovery law outside the local region, hand-over inside it'),
    ParamSpec('supervisor.enter.radius', 0.2, 'hand-over region R_in: largest |x1| [m]',
              1e-6, 100.0),
    ParamSpec('supervisor.enter.speed', 0.3, 'R_in: largest |x2| [m/s]', 1e-6, 100.0),
    ParamSpec('supervisor.enter.heading', 0.5, 'R_in: largest heading error [rad]', 1e-6, 1.5),
    ParamSpec('supervisor.enter.lead', 0.1, 'R_in: smallest e1, the target ahead of M [m]',
              0.0, 100.0),
    ParamSpec('supervisor.leave.radius', 0.3, 'local region R_out: largest |x1| [m]',
              1e-6, 100.0),
    ParamSpec('supervisor.leave.speed', 0.6, 'R_out: largest |x2| [m/s]', 1e-6, 100.0),
    ParamSpec('supervisor.leave.heading', 1.0, 'R_out: largest heading error [rad] (< pi/2)',
              1e-6, 1.57),
    ParamSpec('supervisor.leave.lead', 0.07, 'R_out: smallest e1 [m] (>= e1_min)', 0.0, 100.0),
    ParamSpec('supervisor.dwell_s', 0.2, 'time in R_in before the hand-over [s]', 0.0, 100.0),
    ParamSpec('supervisor.blend_s', 0.5, 'torque blend at the hand-over [s]', 0.0, 100.0),
    ParamSpec('supervisor.recovery.gain', 2.0, 'recovery law: approach rate k [1/s]',
              1e-3, 1e3),
    ParamSpec('supervisor.recovery.speed', 1.5,
              'recovery law: largest approach speed beyond the reference [m/s]', 1e-3, 100.0),
    ParamSpec('supervisor.recovery.lookahead', 0.4, 'recovery law: its look-ahead l [m]',
              1e-3, 10.0),
    ParamSpec('supervisor.recovery.wheel_kp', 3.0, 'recovery twist loop: kp [N m s/rad]',
              1e-6, 1e4),
    ParamSpec('supervisor.recovery.wheel_ki', 20.0, 'recovery twist loop: ki [N m/rad]',
              0.0, 1e4),
    ParamSpec('probing.amplitude', 0.0, 'probing torque amplitude [N m]', 0.0, 1e3),
    ParamSpec('probing.until_s', 0.0, 'probing switched off at [s]', 0.0, 1e9),
    ParamSpec('probing.decay_s', 1.0e9, 'exponential decay time of the probing [s]', 1e-3, 1e9),
    ParamSpec('traction.enabled', True, 'wheel-spin guard: limit the torque of a spinning wheel'),
    ParamSpec('traction.slip_threshold', 0.1,
              's0: slip speed r w - v that counts as a spin at standstill [m/s]', 1e-3, 100.0),
    ParamSpec('traction.slip_ratio', 0.6,
              'k_ratio: spin threshold added per unit contact speed |v| (0.6 admits S < 0.375)',
              0.0, 100.0),
    ParamSpec('traction.release_fraction', 0.5,
              'release below this fraction of the spin threshold (hysteresis)', 0.01, 0.99),
    ParamSpec('traction.hold_s', 0.1, 'time below the release threshold before a release [s]',
              0.0, 60.0),
    ParamSpec('traction.target_slip', 0.04,
              's_t: slip held while limited, at standstill [m/s] (< release_fraction s0)',
              1e-4, 100.0),
    ParamSpec('traction.target_ratio', 0.0,
              'k_t: target slip added per unit contact speed (< release_fraction slip_ratio)',
              0.0, 100.0),
    ParamSpec('traction.slip_gain', 8.0,
              'k_s: torque off the transmissible estimate per unit slip above target [N m s/m]',
              1e-3, 1e4),
    ParamSpec('traction.onset_accel', 2.5,
              'a_on: slip growing faster than this is a spin setting in: hold learning [m/s^2]',
              1e-3, 1e6),
    ParamSpec('traction.onset_slip', 0.05, 'slip below which no spin onset is reported [m/s]',
              0.0, 100.0),
    ParamSpec('traction.noise_sigmas', 4.5,
              "thresholds raised by this many std of the slip's measurement noise", 0.0, 100.0),
    ParamSpec('traction.slip_damping', 10.0, 'k_d: dob_adp_traction takes k_d times the slip '
              'off a wheel while its slip rises [N m s/m] (0: off)', 0.0, 1e4),
    ParamSpec('traction.damping_hold_s', 1.0, 'damping on after a rising slip [s]', 0.0, 60.0),
    ParamSpec('traction.damping_onset_accel', 0.3, 'a_d: slip growth that damps [m/s^2]', 1e-3,
              1e6),
    ParamSpec('traction.damping_onset_slip', 0.02, 'no damping below this slip [m/s]', 0.0, 100.0),
) + WHEEL_SPECS + (AUTOSTART,)

SIMULATION_SPECS = (
    ParamSpec('duration_s', 120.0, 'simulated time of a run [s]', 0.01, 1e6),
    ParamSpec('eval_window_s', [60.0, 120.0], 'metrics window [start, end] [s]',
              0.0, 1e6, length=2),
    ParamSpec('convergence_tolerance', 0.05, 'relative band that defines critic convergence',
              1e-6, 1.0),
    ParamSpec('estimator', False,
              'the controller reads the estimator (DESIGN 16) fed by the plant sensors, not odom'),
)

# The estimator node's parameters (section ``estimator``): the filter's table and the node's.
ESTIMATOR_NODE_SPECS = ESTIMATOR_SPECS + (
    ParamSpec('lockstep', True, 'lockstep graph: reliable inputs, deep odom history (DESIGN 8.2)'),
    ParamSpec('odom_frame', ODOM_FRAME,
              'frame of the published odom pose; wheel odometry and fixes must name it'),
    ParamSpec('base_frame', BASE_FRAME,
              'child frame of the published odom; wheel odometry and IMU must name it'),
)
_NODE_ONLY = tuple(s.name for s in ESTIMATOR_NODE_SPECS[len(ESTIMATOR_SPECS):])


@dataclass(frozen=True)
class TrajectoryConfig:
    params: TrajectoryParams
    rate_hz: float
    frame_id: str
    path_duration_s: float
    path_samples: int


@dataclass(frozen=True)
class ControllerConfig:
    params: ControllerParams
    state_timeout_s: float
    lockstep: bool
    weights_file: str
    weights_save_period_s: float
    odom_frame: str = ODOM_FRAME
    base_frame: str = BASE_FRAME
    wheels: WheelMap = WheelMap()


@dataclass(frozen=True)
class SimulationConfig:
    duration_s: float
    eval_window_s: Tuple[float, float]
    convergence_tolerance: float
    estimator: bool = False


@dataclass(frozen=True)
class EstimatorNodeConfig:
    params: EstimatorParams
    lockstep: bool = True
    odom_frame: str = ODOM_FRAME
    base_frame: str = BASE_FRAME


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file, validated: the raw sections are kept for reproduction."""

    plant: PlantConfig
    trajectory: TrajectoryConfig
    controller: ControllerConfig
    simulation: SimulationConfig
    sections: Dict[str, Dict[str, Any]]
    estimator: EstimatorParams = EstimatorParams()


def _built(section: str, build):
    try:
        return build()
    except ConfigError:
        raise
    except ValueError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(section + '.') else f'{section}: {msg}') from exc


def trajectory_config(values: Mapping[str, Any]) -> TrajectoryConfig:
    """Validate the ``trajectory`` section."""
    v = validate(values, TRAJECTORY_SPECS, 'trajectory')
    params = _built('trajectory', lambda: TrajectoryParams(
        kind=v['type'], speed=v['speed'], ramp_time_s=v['ramp_time_s'],
        circle=CircleParams(center=v['circle.center'], radius=v['circle.radius'],
                            start_angle=v['circle.start_angle']),
        figure_eight=FigureEightParams(center=v['figure_eight.center'],
                                       half_length=v['figure_eight.half_length'],
                                       half_width=v['figure_eight.half_width']),
        line_turn=LineTurnParams(start=v['line_turn.start'], heading=v['line_turn.heading'],
                                 first_length=v['line_turn.first_length'],
                                 turn_radius=v['line_turn.turn_radius'],
                                 turn_angle=v['line_turn.turn_angle'])))
    return TrajectoryConfig(params, v['rate_hz'], v['frame_id'], v['path.duration_s'],
                            v['path.samples'])


def controller_config(values: Mapping[str, Any]) -> ControllerConfig:
    """Validate the ``controller`` section (consistency included: SPD Q and R, e1_min <= L)."""
    v = validate(values, CONTROLLER_SPECS, 'controller')
    vi_step = (v['critic.concurrent.alpha'] * v['critic.concurrent.samples']
               / (v['critic.concurrent.samples_per_step'] * v['rate_hz']))
    if v['critic.update_law'] == 'concurrent' and v['critic.concurrent.samples'] < len(PAIRS):
        raise ConfigError(f"controller.critic.concurrent.samples: {v['critic.concurrent.samples']}"
                          f' stored states cannot span the {len(PAIRS)} basis functions; use at '
                          f'least {len(PAIRS)}')
    if v['critic.update_law'] == 'concurrent' and vi_step > MAX_VALUE_ITERATION_STEP:
        raise ConfigError(
            f'controller.critic.concurrent.alpha: the value-iteration step alpha*samples/'
            f'(samples_per_step*rate_hz) = {vi_step:.3g} exceeds {MAX_VALUE_ITERATION_STEP} '
            '(the Euler step of the Riccati flow diverges); lower alpha or raise samples_per_step')
    if v['e1_min'] > v['lookahead']:
        raise ConfigError(f"controller.e1_min: {v['e1_min']} must not exceed lookahead "
                          f"{v['lookahead']}")

    def build() -> ControllerParams:
        critic = CriticParams(
            Q=v['critic.Q'], R=v['critic.R'], alpha_c=v['critic.alpha_c'],
            alpha_s=v['critic.alpha_s'],
            update_law=v['critic.update_law'], initial_weights=v['critic.initial_weights'],
            weight_bound=v['critic.weight_bound'], samples=v['critic.concurrent.samples'],
            samples_per_step=v['critic.concurrent.samples_per_step'],
            sample_scale=v['critic.concurrent.sample_scale'],
            alpha_cl=v['critic.concurrent.alpha'],
            seed=v['critic.concurrent.seed'])
        tracking = TrackingParams(lookahead=v['lookahead'], lam=v['lambda'], e1_min=v['e1_min'],
                                  nominal=robot_from(v, 'nominal'))
        return ControllerParams(
            method=v['method'], rate_hz=v['rate_hz'], torque_limit=v['torque_limit'],
            tracking=tracking,
            observer_gain=v['observer.gain'], critic=critic,
            kalman=KalmanParams(enabled=v['observer.kalman.enabled'],
                                accel_psd=v['observer.kalman.accel_psd'],
                                disturbance_psd=v['observer.kalman.disturbance_psd'],
                                disturbance_rate_psd=v['observer.kalman.disturbance_rate_psd'],
                                initial_std=v['observer.kalman.initial_std']),
            encoder_speed_sigma=v['encoder_speed_sigma'],
            probing=ProbingParams(amplitude=v['probing.amplitude'], until_s=v['probing.until_s'],
                                  decay_s=v['probing.decay_s']),
            learn=v['critic.learn'], safety_check_period_s=v['critic.safety_check_period_s'],
            traction=TractionParams(**{f.name: v['traction.' + f.name]
                                       for f in fields(TractionParams)}),
            baseline=BaselineGains(
                pid_kp=v['baseline.pid.kp'], pid_ki=v['baseline.pid.ki'],
                pid_kd=v['baseline.pid.kd'],
                bs_kx=v['baseline.backstepping.kx'], bs_ky=v['baseline.backstepping.ky'],
                bs_ktheta=v['baseline.backstepping.ktheta'],
                wheel_kp=v['baseline.backstepping.wheel_kp'],
                wheel_ki=v['baseline.backstepping.wheel_ki'],
                pd_k1=v['baseline.pd.k1'], pd_k2=v['baseline.pd.k2']),
            supervisor=SupervisorParams(
                enabled=v['supervisor.enabled'],
                enter=Region(*(v[f'supervisor.enter.{k}'] for k in REGION_KEYS)),
                leave=Region(*(v[f'supervisor.leave.{k}'] for k in REGION_KEYS)),
                dwell_s=v['supervisor.dwell_s'], blend_s=v['supervisor.blend_s'],
                recovery=RecoveryParams(**{k: v[f'supervisor.recovery.{k}'] for k in (
                    'gain', 'speed', 'lookahead', 'wheel_kp', 'wheel_ki')})))

    params = _built('controller', build)
    return ControllerConfig(params, v['state_timeout_s'], v['lockstep'], v['weights_file'],
                            v['weights_save_period_s'], v['odom_frame'], v['base_frame'],
                            wheel_map(v, 'controller'))


def simulation_config(values: Mapping[str, Any]) -> SimulationConfig:
    """Validate the ``simulation`` section (used by simulate and demo only)."""
    v = validate(values, SIMULATION_SPECS, 'simulation')
    lo, hi = v['eval_window_s']
    if not lo < hi:
        raise ConfigError('simulation.eval_window_s: expected [start, end] with start < end')
    return SimulationConfig(v['duration_s'], (lo, hi), v['convergence_tolerance'],
                            v['estimator'])


def estimator_node_config(values: Mapping[str, Any]) -> EstimatorNodeConfig:
    """Validate the ``estimator`` section: the filter's and the node's parameters (DESIGN 16)."""
    v = validate(values, ESTIMATOR_NODE_SPECS, 'estimator')
    params = _built('estimator', lambda: estimator_params_from(
        {k: x for k, x in v.items() if k not in _NODE_ONLY}))
    return EstimatorNodeConfig(params, v['lockstep'], v['odom_frame'], v['base_frame'])


def estimator_config(values: Mapping[str, Any]) -> EstimatorParams:
    """Validate the ``estimator`` section (the state estimator, DESIGN 16); the filter's part."""
    return estimator_node_config(values).params


def _check_estimator_graph(plant: PlantConfig, simulation: SimulationConfig) -> None:
    """Refuse ``simulation.estimator`` with a second odom publisher or no wheel odometry."""
    if not simulation.estimator:
        if not plant.sensors.odom.publish:
            raise ConfigError('plant.sensors.odom.publish: false needs simulation.estimator: '
                              'true (nothing else gives the controller odom)')
        return
    if plant.sensors.odom.publish:
        raise ConfigError('plant.sensors.odom.publish: must be false with simulation.estimator: '
                          'true (the estimator publishes odom; two publishers would clash)')
    if not plant.sensors.wheel_odometry.enabled:
        raise ConfigError('plant.sensors.wheel_odometry.enabled: must be true with '
                          'simulation.estimator: true (the estimator publishes odom on each '
                          'wheel-odometry message)')


def apply_overrides(sections: Dict[str, Dict[str, Any]], overrides: Sequence[str]) -> None:
    """Apply ``section.key=value`` strings (value parsed as YAML) in place."""
    for item in overrides:
        key, sep, text = item.partition('=')
        section, dot, name = key.strip().partition('.')
        if not sep or not dot or not name:
            raise ConfigError(f'--set {item!r}: expected section.key=value')
        if section not in SECTIONS:
            raise ConfigError(f'--set {item!r}: unknown section {section!r} '
                              f"(one of {', '.join(SECTIONS)})")
        try:
            value = parse_yaml_value(text)
        except YAMLError as exc:
            raise ConfigError(f'--set {item!r}: malformed value: {exc}') from exc
        sections.setdefault(section, {})[name] = value


def load_scenario(path: Optional[str], overrides: Sequence[str] = ()) -> Scenario:
    """
    Read and validate a scenario file (missing sections take the defaults).

    Raises
    ------
    ConfigError
        With a message that names the offending parameter.

    """
    sections: Dict[str, Dict[str, Any]] = load_ros_yaml(path) if path else {}
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise ConfigError(f'{path}: unknown section(s) {sorted(unknown)}; '
                          f"expected {', '.join(SECTIONS)}")
    sections = {k: dict(v) for k, v in sections.items()}
    apply_overrides(sections, overrides)
    plant = plant_config(sections.get('plant', {}))
    simulation = simulation_config(sections.get('simulation', {}))
    _check_estimator_graph(plant, simulation)
    controller = controller_config(sections.get('controller', {}))
    if controller.wheels != plant.wheels:
        raise ConfigError('controller.wheels: must equal plant.wheels (in a scenario the '
                          f'simulated plant is the driver): {controller.wheels} against '
                          f'{plant.wheels}')
    return Scenario(
        plant=plant,
        trajectory=trajectory_config(sections.get('trajectory', {})),
        controller=controller,
        simulation=simulation,
        sections=sections,
        estimator=estimator_config(sections.get('estimator', {})))
