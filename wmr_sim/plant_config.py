"""Parameter table of the plant and the builder of its frozen parameters."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, Tuple

from wmr_sim.disturbance import DisturbanceParams
from wmr_sim.interfaces import BASE_FRAME, ODOM_FRAME
from wmr_sim.model import PlantParams
from wmr_sim.mujoco_scene import mujoco_params, MUJOCO_SPECS, MujocoParams
from wmr_sim.paramspec import AUTOSTART, ConfigError, ParamSpec, prefixed, validate
from wmr_sim.robot import RobotParams
from wmr_sim.sensors.params import sensor_params, SENSOR_SPECS, SensorParams
from wmr_sim.slip import SlipParams
from wmr_sim.traction_model import required_rate_hz
from wmr_sim.tyre import ContactParams
from wmr_sim.wheels import wheel_map, WHEEL_SPECS, WheelMap

__all__ = ['ROBOT_SPECS', 'PLANT_SPECS', 'PlantConfig', 'plant_config', 'robot_from']

INF = float('inf')

ROBOT_SPECS = (
    ParamSpec('m_G', 10.0, 'body mass [kg]', 1e-3, 1e4),
    ParamSpec('m_W', 2.0, 'mass of each wheel [kg]', 0.0, 1e3),
    ParamSpec('I_G', 4.0, 'body inertia about the vertical through G [kg m^2]', 1e-6, 1e4),
    ParamSpec('I_W', 0.1, 'wheel inertia about its spin axis [kg m^2]', 1e-6, 1e2),
    ParamSpec('I_D', 0.05, 'wheel inertia about its vertical axis [kg m^2]', 0.0, 1e2),
    ParamSpec('a', 0.2, 'distance from M forward to G [m]', 0.0, 10.0),
    ParamSpec('b', 0.3, 'half axle length [m]', 1e-3, 10.0),
    ParamSpec('r', 0.15, 'wheel radius [m]', 1e-3, 10.0),
)


PLANT_SPECS = prefixed('robot', ROBOT_SPECS) + (
    ParamSpec('integration_rate_hz', 500.0, 'RK4 rate of the plant integrator [Hz]', 10.0, 1e5),
    ParamSpec('lockstep', True, 'own simulated time: publish state, wait for the command, step'),
    ParamSpec('control_period_s', 0.01, 'lockstep: simulated time advanced per command [s]',
              1e-4, 1.0),
    ParamSpec('lockstep_timeout_s', 2.0, 'lockstep: longest wall-clock wait for a command [s]',
              1e-3, 60.0),
    ParamSpec('publish_rate_hz', 100.0, 'real-time mode: odom/joint_states rate [Hz]', 1.0, 1e4),
    ParamSpec('command_timeout_s', 0.1, 'apply zero torque when the last command is older [s]',
              1e-3, 60.0),
    ParamSpec('max_effort', 40.0, 'actuator limit: commands are clamped to +-max_effort [N m]',
              1e-3, 1e4),
    ParamSpec('initial_pose', [0.0, -2.0, 0.0], 'initial pose of M [x m, y m, psi rad]',
              -1e6, 1e6, length=3),
    ParamSpec('initial_velocity', [0.0, 0.0],
              'initial body twist of M [forward m/s, yaw rate rad/s], wheels rolling',
              -100.0, 100.0, length=2),
    ParamSpec('odom_frame', ODOM_FRAME, 'frame of the odometry pose'),
    ParamSpec('base_frame', BASE_FRAME, 'child frame of the odometry'),
    ParamSpec('payload.mass', 0.0, 'extra body mass carried at G, plant only [kg]', 0.0, 1e4),
    ParamSpec('payload.inertia', 0.0, 'extra body inertia at G, plant only [kg m^2]', 0.0, 1e4),
    ParamSpec('slip.ratio', [0.0, 0.0], 'uniform slip ratio [right, left]', 0.0, 1.0, length=2),
    ParamSpec('slip.lateral_gain', 0.0, 'uniform lateral skid eta_dot = -c chi omega [s]',
              0.0, 10.0),
    ParamSpec('slip.patch.enabled', False, 'a rectangular slippery floor patch'),
    ParamSpec('slip.patch.x', [-1.0, 1.0], 'patch x extent [min, max] [m]', -1e6, 1e6, length=2),
    ParamSpec('slip.patch.y', [-1.0, 1.0], 'patch y extent [min, max] [m]', -1e6, 1e6, length=2),
    ParamSpec('slip.patch.edge_width', 0.05, 'logistic edge width [m]', 1e-4, 100.0),
    ParamSpec('slip.patch.ratio', 0.3, 'extra slip ratio inside the patch', 0.0, 1.0),
    ParamSpec('slip.patch.lateral_gain', 0.0, 'extra lateral skid gain inside the patch [s]',
              0.0, 10.0),
    ParamSpec('slip.patch.active_from_s', -1.0e9, 'patch slippery from this time [s]', -1e9, 1e9),
    ParamSpec('slip.patch.active_until_s', 1.0e9, 'patch slippery until this time [s]', -1e9, 1e9),
    ParamSpec('slip.patch.time_ramp_s', 0.1, 'logistic ramp of the time window [s]', 1e-4, 1e3),
    ParamSpec('slip.exogenous.delta_amplitude', [0.0, 0.0],
              'sinusoidal longitudinal slip velocity [right, left] [m/s]', -10.0, 10.0, length=2),
    ParamSpec('slip.exogenous.delta_frequency_hz', 0.0, 'its frequency [Hz]', 0.0, 100.0),
    ParamSpec('slip.exogenous.delta_phase', [0.0, 0.0], 'its phase [right, left] [rad]',
              -10.0, 10.0, length=2),
    ParamSpec('slip.exogenous.eta_amplitude', 0.0, 'sinusoidal lateral slip velocity [m/s]',
              -10.0, 10.0),
    ParamSpec('slip.exogenous.eta_frequency_hz', 0.0, 'its frequency [Hz]', 0.0, 100.0),
    ParamSpec('slip.exogenous.eta_phase', 0.0, 'its phase [rad]', -10.0, 10.0),
    ParamSpec('disturbance.constant', [0.0, 0.0], 'constant torque [right, left] [N m]',
              -1e3, 1e3, length=2),
    ParamSpec('disturbance.step.time_s', 0.0, 'step switch-on time [s]', 0.0, 1e9),
    ParamSpec('disturbance.step.value', [0.0, 0.0], 'step torque [right, left] [N m]',
              -1e3, 1e3, length=2),
    ParamSpec('disturbance.sinusoid.amplitude',
              [0.0, 0.0], 'sinusoid amplitude [right, left] [N m]',
              -1e3, 1e3, length=2),
    ParamSpec('disturbance.sinusoid.frequency_hz', 0.0, 'sinusoid frequency [Hz]', 0.0, 100.0),
    ParamSpec('disturbance.sinusoid.phase', [0.0, 0.0], 'sinusoid phase [right, left] [rad]',
              -10.0, 10.0, length=2),
    ParamSpec('disturbance.noise.rms', 0.0, 'band-limited noise RMS per wheel [N m]', 0.0, 1e3),
    ParamSpec('disturbance.noise.bandwidth_hz', 1.0, 'highest noise frequency [Hz]', 1e-3, 100.0),
    ParamSpec('disturbance.noise.components', 16, 'sinusoids per wheel in the noise', 1, 1000),
    ParamSpec('disturbance.noise.seed', 0, 'seed of the noise', 0, 2**31 - 1),
    ParamSpec('traction.enabled', False,
              'friction-limited tyres (10-entry state) instead of the kinematic slip models'),
    ParamSpec('traction.mu', 0.8, 'floor friction coefficient outside the patch', 1e-3, 5.0),
    ParamSpec('traction.drive_load_fraction', 0.8,
              'share of the weight on the driven wheels (the caster carries the rest)',
              1e-3, 1.0),
    ParamSpec('traction.regularisation_speed', 0.4,
              'v0: least denominator of the slip ratio [m/s] (sets the stiffness at rest)',
              1e-3, 10.0),
    ParamSpec('traction.curve.B', 10.0, 'magic formula stiffness factor B', 0.1, 1e4),
    ParamSpec('traction.curve.C', 1.9, 'magic formula shape factor C (< 2)', 1.0, 1.999),
    ParamSpec('traction.curve.E', 0.97, 'magic formula curvature factor E', 0.0, 1.0),
    ParamSpec('traction.patch.enabled', False, 'a rectangular low-friction floor patch'),
    ParamSpec('traction.patch.x', [-1.0, 1.0], 'patch x extent [min, max] [m]', -1e6, 1e6,
              length=2),
    ParamSpec('traction.patch.y', [-1.0, 1.0], 'patch y extent [min, max] [m]', -1e6, 1e6,
              length=2),
    ParamSpec('traction.patch.edge_width', 0.05, 'logistic edge width of the patch [m]',
              1e-4, 100.0),
    ParamSpec('traction.patch.mu', 0.03, 'friction coefficient inside the patch', 1e-3, 5.0),
) + WHEEL_SPECS + (AUTOSTART,) + prefixed('sensors', SENSOR_SPECS) + prefixed(
    'mujoco', MUJOCO_SPECS)


@dataclass(frozen=True)
class PlantConfig:
    """Validated plant parameters: the dynamics, the sensors and how the node runs them."""

    params: PlantParams
    integration_rate_hz: float
    lockstep: bool
    control_period_s: float
    lockstep_timeout_s: float
    publish_rate_hz: float
    command_timeout_s: float
    max_effort: float
    initial_pose: Tuple[float, float, float]
    initial_velocity: Tuple[float, float]
    odom_frame: str
    base_frame: str
    wheels: WheelMap = WheelMap()
    sensors: SensorParams = SensorParams()
    mujoco: MujocoParams = MujocoParams()     # the physics-engine plant only (DESIGN 24)

    def initial_state(self) -> Tuple[float, ...]:
        """
        Plant state at ``initial_pose`` moving with ``initial_velocity``.

        The wheels roll without slip at the twist ``(chi, omega)``: ``w_R, w_L = (chi +- b
        omega) / r``; the floor's slip model then acts from the first instant. With traction
        the twist ``(chi, 0, omega)`` follows as the last three entries (DESIGN 2.6).
        """
        x, y, psi = self.initial_pose
        chi, omega = self.initial_velocity
        rb = self.params.robot
        wheels = (x, y, psi, 0.0, 0.0, (chi + rb.b * omega) / rb.r, (chi - rb.b * omega) / rb.r)
        return wheels if self.params.traction is None else wheels + (chi, 0.0, omega)

    def substeps(self, period: float) -> int:
        """RK4 steps per ``period`` so that the step is at most ``1/integration_rate_hz``."""
        n = period * self.integration_rate_hz
        return max(1, int(round(n)) if abs(n - round(n)) < 1e-9 else int(n) + 1)


def robot_from(v: Mapping[str, Any], prefix: str) -> RobotParams:
    """Build the RobotParams of validated ``prefix.m_G`` ... entries."""
    return RobotParams(**{s.name: v[f'{prefix}.{s.name}'] for s in ROBOT_SPECS})


def plant_config(values: Mapping[str, Any]) -> PlantConfig:
    """
    Validate the ``plant`` section (dotted keys) and build the plant's parameters.

    Raises
    ------
    ConfigError
        Naming the offending parameter.

    """
    v = validate(values, PLANT_SPECS, 'plant')
    wheels = wheel_map(v, 'plant')
    try:
        robot = robot_from(v, 'robot').with_payload(v['payload.mass'], v['payload.inertia'])
        slip = SlipParams(
            ratio_R=v['slip.ratio'][0], ratio_L=v['slip.ratio'][1],
            patch_enabled=v['slip.patch.enabled'], patch_x=v['slip.patch.x'],
            patch_y=v['slip.patch.y'],
            patch_edge_width=v['slip.patch.edge_width'], patch_ratio=v['slip.patch.ratio'],
            patch_lateral_gain=v['slip.patch.lateral_gain'],
            patch_active_from_s=v['slip.patch.active_from_s'],
            patch_active_until_s=v['slip.patch.active_until_s'],
            patch_time_ramp_s=v['slip.patch.time_ramp_s'], lateral_gain=v['slip.lateral_gain'],
            exo_delta_amplitude=v['slip.exogenous.delta_amplitude'],
            exo_delta_frequency_hz=v['slip.exogenous.delta_frequency_hz'],
            exo_delta_phase=v['slip.exogenous.delta_phase'],
            exo_eta_amplitude=v['slip.exogenous.eta_amplitude'],
            exo_eta_frequency_hz=v['slip.exogenous.eta_frequency_hz'],
            exo_eta_phase=v['slip.exogenous.eta_phase'])
        dist = DisturbanceParams(
            constant=v['disturbance.constant'], step_time_s=v['disturbance.step.time_s'],
            step_value=v['disturbance.step.value'],
            sine_amplitude=v['disturbance.sinusoid.amplitude'],
            sine_frequency_hz=v['disturbance.sinusoid.frequency_hz'],
            sine_phase=v['disturbance.sinusoid.phase'], noise_rms=v['disturbance.noise.rms'],
            noise_bandwidth_hz=v['disturbance.noise.bandwidth_hz'],
            noise_components=v['disturbance.noise.components'],
            noise_seed=v['disturbance.noise.seed'])
        traction = _traction(v, robot) if v['traction.enabled'] else None
        sensors = sensor_params(v, 'sensors')
    except ValueError as exc:
        msg = str(exc)
        raise ConfigError(f'plant.{msg}' if msg.startswith(('slip.', 'robot.', 'disturbance.',
                                                            'traction.', 'integration_rate_hz'))
                          else f'plant: {msg}') from exc
    # Sensors are sampled at the plant's steps (DESIGN 15): none can be faster.
    sensors.check_rates(1.0 / v['control_period_s'] if v['lockstep'] else v['publish_rate_hz'])
    return PlantConfig(
        params=PlantParams(robot=robot, slip=slip, disturbance=dist, traction=traction),
        integration_rate_hz=v['integration_rate_hz'], lockstep=v['lockstep'],
        control_period_s=v['control_period_s'], lockstep_timeout_s=v['lockstep_timeout_s'],
        publish_rate_hz=v['publish_rate_hz'], command_timeout_s=v['command_timeout_s'],
        max_effort=v['max_effort'], initial_pose=v['initial_pose'],
        initial_velocity=v['initial_velocity'], odom_frame=v['odom_frame'],
        base_frame=v['base_frame'], wheels=wheels, sensors=sensors,
        mujoco=_mujoco(v))


def _mujoco(v: Mapping[str, Any]) -> MujocoParams:
    """
    Build the MuJoCo plant's parameters, the payload's inertia included (DESIGN 24.1).

    ``payload.inertia`` is a vertical moment added to ``robot.I_G``; the MuJoCo chassis needs
    its roll and pitch moments too: the payload is taken as flat, its vertical moment the sum
    of two equal horizontal ones, so each of ``mujoco.body_inertia`` grows by half of it.
    """
    mp = mujoco_params(v)
    half = 0.5 * v['payload.inertia']
    return dataclasses.replace(mp, body_inertia=(mp.body_inertia[0] + half,
                                                 mp.body_inertia[1] + half))


def _traction(v: Mapping[str, Any], robot: RobotParams) -> ContactParams:
    """
    Build the contact of the traction model and check it against the rest (DESIGN 2.6).

    The kinematic slip models prescribe the contact speeds that the tyres compute, so with
    traction every one of them must be off; the integration rate must resolve the stiffest
    contact mode.
    """
    kinematic = [name for name, on in (
        ('slip.ratio', any(v['slip.ratio'])), ('slip.lateral_gain', v['slip.lateral_gain']),
        ('slip.patch.enabled', v['slip.patch.enabled']),
        ('slip.exogenous.delta_amplitude', any(v['slip.exogenous.delta_amplitude'])),
        ('slip.exogenous.eta_amplitude', v['slip.exogenous.eta_amplitude'])) if on]
    if kinematic:
        raise ValueError(f"traction.enabled: the kinematic slip models ({', '.join(kinematic)}) "
                         'must be off with the traction model (the tyres give the slip)')
    contact = ContactParams(
        mu=v['traction.mu'], drive_load_fraction=v['traction.drive_load_fraction'],
        regularisation_speed=v['traction.regularisation_speed'], shape_B=v['traction.curve.B'],
        shape_C=v['traction.curve.C'], shape_E=v['traction.curve.E'],
        patch_enabled=v['traction.patch.enabled'], patch_x=v['traction.patch.x'],
        patch_y=v['traction.patch.y'], patch_edge_width=v['traction.patch.edge_width'],
        patch_mu=v['traction.patch.mu'])
    needed = required_rate_hz(robot, contact)
    if v['integration_rate_hz'] < needed:
        raise ValueError(f"integration_rate_hz: {v['integration_rate_hz']:g} Hz is too low for "
                         f'the tyre stiffness: RK4 needs at least {needed:.0f} Hz (raise it, or '
                         'raise traction.regularisation_speed, lower traction.curve.B)')
    return contact
