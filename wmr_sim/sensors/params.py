"""
Parameters of the simulated robot's sensors (DESIGN 15): ``plant.sensors.*``.

Pure data, no rclpy. :data:`SENSOR_SPECS` is the parameter table (relative names, put under
``sensors.`` in the plant's table); :func:`sensor_params` builds the frozen
:class:`SensorParams` from the validated values and checks every active sensor's rate against
the plant's step rate: a sensor is sampled at the plant's step times, so it cannot be faster.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Tuple

from wmr_sim.paramspec import ConfigError, ParamSpec

__all__ = ['SENSOR_SPECS', 'OdomSensorParams', 'EncoderParams', 'ImuParams',
           'WheelOdometryParams', 'FixParams', 'SensorParams', 'sensor_params']

MAX_SIGMA = 1e3         # any larger standard deviation is a typo
MAX_RATE_HZ = 1e4       # the plant's own step rate limit (publish_rate_hz)
MAX_LATENCY_S = 10.0

SENSOR_SPECS = (
    ParamSpec('seed', 0, 'seed of the sensor noise (each sensor draws from its own stream)',
              0, 2**31 - 1),
    ParamSpec('noise_scale', 0.0,
              'multiplies every noise and bias-walk sigma (0: perfect sensors, the true state)',
              0.0, 100.0),
    ParamSpec('odom.publish', True, "publish 'odom', the fused-odometry stand-in (true pose "
              'and body twist of M plus noise)'),
    ParamSpec('odom.position_sigma', 0.002, 'odom: noise of x and y, odom frame [m]',
              0.0, MAX_SIGMA),
    ParamSpec('odom.yaw_sigma', 0.002, 'odom: noise of the heading [rad]', 0.0, MAX_SIGMA),
    ParamSpec('odom.forward_sigma', 0.01, 'odom: noise of the forward speed chi [m/s]',
              0.0, MAX_SIGMA),
    ParamSpec('odom.lateral_sigma', 0.01, 'odom: noise of the lateral speed eta_dot [m/s]',
              0.0, MAX_SIGMA),
    ParamSpec('odom.yaw_rate_sigma', 0.01, 'odom: noise of the yaw rate omega [rad/s]',
              0.0, MAX_SIGMA),
    ParamSpec('odom.rate_hz', 100.0, 'odom: sample rate, at most the plant step rate [Hz]',
              1e-3, MAX_RATE_HZ),
    ParamSpec('odom.latency_s', 0.0, 'odom: delay from measurement to publication [s]',
              0.0, MAX_LATENCY_S),
    ParamSpec('encoders.speed_sigma', 0.05, 'encoders: noise of each wheel speed [rad/s]',
              0.0, MAX_SIGMA),
    ParamSpec('encoders.ticks_per_rev', 0,
              'encoders: ticks per wheel revolution; positions are whole ticks (0: exact)',
              0, 2**31 - 1),
    ParamSpec('encoders.rate_hz', 100.0,
              'encoders (joint_states, wheel odometry): sample rate, at most the step rate [Hz]',
              1e-3, MAX_RATE_HZ),
    ParamSpec('encoders.latency_s', 0.0, 'encoders: delay from measurement to publication [s]',
              0.0, MAX_LATENCY_S),
    ParamSpec('imu.enabled', False, "publish 'imu/data': yaw rate and planar specific force"),
    ParamSpec('imu.rate_hz', 100.0, 'imu: sample rate, at most the plant step rate [Hz]',
              1e-3, MAX_RATE_HZ),
    ParamSpec('imu.latency_s', 0.0, 'imu: delay from measurement to publication [s]',
              0.0, MAX_LATENCY_S),
    ParamSpec('imu.gyro_sigma', 0.005, 'imu: white noise of the yaw rate [rad/s]',
              0.0, MAX_SIGMA),
    ParamSpec('imu.accel_sigma', 0.05, 'imu: white noise of each acceleration [m/s^2]',
              0.0, MAX_SIGMA),
    ParamSpec('imu.gyro_bias_walk', 1e-4,
              'imu: random-walk intensity of the gyro bias [rad/s/sqrt(s)], bias starts at 0',
              0.0, MAX_SIGMA),
    ParamSpec('imu.accel_bias_walk', 1e-3,
              'imu: random-walk intensity of each accelerometer bias [m/s^2/sqrt(s)]',
              0.0, MAX_SIGMA),
    ParamSpec('wheel_odometry.enabled', False,
              "publish 'wheel/odometry': diff_drive_controller's odometry of the encoders"),
    ParamSpec('wheel_odometry.pose_sigma', [0.01, 0.01, 0.01],
              'wheel odometry: published pose standard deviations [x m, y m, yaw rad] '
              '(configured, not scaled by noise_scale)', 0.0, MAX_SIGMA, length=3),
    ParamSpec('wheel_odometry.twist_sigma', [0.02, 0.02],
              'wheel odometry: published twist standard deviations [forward m/s, yaw rate '
              'rad/s] (configured; the lateral one is the forward one)', 0.0, MAX_SIGMA,
              length=2),
    ParamSpec('wheel_odometry.velocity_rolling_window_size', 10,
              "wheel odometry: samples of the twist's rolling mean (diff_drive_controller's)",
              1, 10000),
    ParamSpec('fix.enabled', False,
              "publish 'localization/pose': an absolute pose of M (AMCL, motion capture)"),
    ParamSpec('fix.rate_hz', 10.0, 'fix: sample rate, at most the plant step rate [Hz]',
              1e-3, MAX_RATE_HZ),
    ParamSpec('fix.latency_s', 0.05, 'fix: delay from measurement to publication [s]',
              0.0, MAX_LATENCY_S),
    ParamSpec('fix.position_sigma', 0.01, 'fix: noise of x and y, odom frame [m]',
              0.0, MAX_SIGMA),
    ParamSpec('fix.yaw_sigma', 0.01, 'fix: noise of the heading [rad]', 0.0, MAX_SIGMA),
)


@dataclass(frozen=True)
class OdomSensorParams:
    """The fused-odometry stand-in: true pose and body twist of M plus white noise."""

    publish: bool = True
    position_sigma: float = 0.002
    yaw_sigma: float = 0.002
    forward_sigma: float = 0.01
    lateral_sigma: float = 0.01
    yaw_rate_sigma: float = 0.01
    rate_hz: float = 100.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class EncoderParams:
    """Wheel encoders: whole-tick positions (``ticks_per_rev`` 0: exact), noisy speeds."""

    speed_sigma: float = 0.05
    ticks_per_rev: int = 0
    rate_hz: float = 100.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class ImuParams:
    """Planar IMU at M: white noise plus a random-walk bias on each axis."""

    enabled: bool = False
    rate_hz: float = 100.0
    latency_s: float = 0.0
    gyro_sigma: float = 0.005
    accel_sigma: float = 0.05
    gyro_bias_walk: float = 1e-4
    accel_bias_walk: float = 1e-3


@dataclass(frozen=True)
class WheelOdometryParams:
    """diff_drive_controller's odometry of the encoders, with its configured covariances."""

    enabled: bool = False
    pose_sigma: Tuple[float, float, float] = (0.01, 0.01, 0.01)
    twist_sigma: Tuple[float, float] = (0.02, 0.02)
    velocity_rolling_window_size: int = 10


@dataclass(frozen=True)
class FixParams:
    """Absolute pose of M in the odom frame, delayed (localisation, motion capture)."""

    enabled: bool = False
    rate_hz: float = 10.0
    latency_s: float = 0.05
    position_sigma: float = 0.01
    yaw_sigma: float = 0.01


@dataclass(frozen=True)
class SensorParams:
    """
    Every sensor of the robot.

    ``noise_scale`` multiplies every noise sigma and bias-walk intensity (not the wheel
    odometry's configured covariances); 0 gives the true values exactly.
    """

    seed: int = 0
    noise_scale: float = 0.0
    odom: OdomSensorParams = field(default_factory=OdomSensorParams)
    encoders: EncoderParams = field(default_factory=EncoderParams)
    imu: ImuParams = field(default_factory=ImuParams)
    wheel_odometry: WheelOdometryParams = field(default_factory=WheelOdometryParams)
    fix: FixParams = field(default_factory=FixParams)

    def check_rates(self, step_rate_hz: float, where: str = 'plant.sensors') -> None:
        """
        Refuse an active sensor faster than the plant's step rate.

        Parameters
        ----------
        step_rate_hz : float
            Steps per second of the plant [Hz] (``1 / control_period_s`` in lockstep,
            ``publish_rate_hz`` in real time).
        where : str
            Prefix of the parameter names in the message.

        Raises
        ------
        ConfigError
            Naming the sensor's ``rate_hz``.

        """
        active = (('odom', self.odom.publish, self.odom.rate_hz),
                  ('encoders', True, self.encoders.rate_hz),
                  ('imu', self.imu.enabled, self.imu.rate_hz),
                  ('fix', self.fix.enabled, self.fix.rate_hz))
        for name, on, rate in active:
            if on and rate > step_rate_hz * (1.0 + 1e-9):
                raise ConfigError(
                    f'{where}.{name}.rate_hz: {rate:g} Hz is above the plant step rate '
                    f'{step_rate_hz:g} Hz (1/control_period_s in lockstep, publish_rate_hz in '
                    'real time); sensors are sampled at the plant steps')


def sensor_params(v: Mapping[str, Any], prefix: str = 'sensors') -> SensorParams:
    """
    Build :class:`SensorParams` from validated ``prefix.*`` values (see :data:`SENSOR_SPECS`).

    The rates are checked by :meth:`SensorParams.check_rates`, which needs the step rate.
    """
    def g(name):
        return v[f'{prefix}.{name}']

    return SensorParams(
        seed=g('seed'), noise_scale=g('noise_scale'),
        odom=OdomSensorParams(
            publish=g('odom.publish'), position_sigma=g('odom.position_sigma'),
            yaw_sigma=g('odom.yaw_sigma'), forward_sigma=g('odom.forward_sigma'),
            lateral_sigma=g('odom.lateral_sigma'), yaw_rate_sigma=g('odom.yaw_rate_sigma'),
            rate_hz=g('odom.rate_hz'), latency_s=g('odom.latency_s')),
        encoders=EncoderParams(
            speed_sigma=g('encoders.speed_sigma'), ticks_per_rev=g('encoders.ticks_per_rev'),
            rate_hz=g('encoders.rate_hz'), latency_s=g('encoders.latency_s')),
        imu=ImuParams(
            enabled=g('imu.enabled'), rate_hz=g('imu.rate_hz'), latency_s=g('imu.latency_s'),
            gyro_sigma=g('imu.gyro_sigma'), accel_sigma=g('imu.accel_sigma'),
            gyro_bias_walk=g('imu.gyro_bias_walk'), accel_bias_walk=g('imu.accel_bias_walk')),
        wheel_odometry=WheelOdometryParams(
            enabled=g('wheel_odometry.enabled'), pose_sigma=tuple(g('wheel_odometry.pose_sigma')),
            twist_sigma=tuple(g('wheel_odometry.twist_sigma')),
            velocity_rolling_window_size=g('wheel_odometry.velocity_rolling_window_size')),
        fix=FixParams(
            enabled=g('fix.enabled'), rate_hz=g('fix.rate_hz'), latency_s=g('fix.latency_s'),
            position_sigma=g('fix.position_sigma'), yaw_sigma=g('fix.yaw_sigma')))
