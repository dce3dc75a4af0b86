"""
Parameters of the state estimator and their YAML table, section ``estimator`` (DESIGN 16).

One :class:`~wmr_sim.paramspec.ParamSpec` per field of :class:`EstimatorParams`: the table
declares the ROS parameters and validates the YAML, and the dataclass checks the same ranges
when it is built in code, so both refuse a value with the same message.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Any, Dict, Mapping

from wmr_sim.paramspec import ParamSpec, validate

__all__ = ['EstimatorParams', 'ESTIMATOR_SPECS', 'FIELD_OF', 'params_from']

ESTIMATOR_SPECS = (
    ParamSpec('history_s', 1.0,
              'readings and states kept for late readings; older ones are dropped [s]',
              1e-3, 60.0),
    ParamSpec('timeout_s', 0.5,
              'age after which a prediction source (IMU, wheel odometry) counts as gone [s]',
              1e-3, 60.0),
    ParamSpec('max_future_s', 0.5,
              'a stamp this far ahead of the clock (or of the newest reading) is rejected [s]',
              0.0, 1e6),
    ParamSpec('variance_floor', 1e-12,
              'smallest variance a reading is taken with (zero variance is floored) [unit^2]',
              1e-30, 1.0),
    ParamSpec('imu.rate_hz', 100.0,
              'nominal IMU rate: white noise of variance s^2 per sample has density s^2/rate '
              '[Hz]', 1e-3, 1e5),
    ParamSpec('process.angular_accel_psd', 0.5,
              'density of the yaw acceleration driving omega (random walk) [rad^2/s^3]',
              1e-12, 1e6),
    ParamSpec('process.twist_accel_psd', 1.0,
              'density of the body acceleration when no IMU drives chi and eta_dot [m^2/s^3]',
              1e-12, 1e6),
    ParamSpec('process.gyro_bias_psd', 1e-6,
              'density of the gyro bias random walk [rad^2/s^3]', 1e-16, 1.0),
    ParamSpec('process.accel_bias_psd', 1e-5,
              'density of the accelerometer bias random walk, each axis [m^2/s^5]', 1e-16, 1.0),
    ParamSpec('wheel_odom.slip_speed', 0.03,
              'slip allowance: std of the forward-speed error of wheel odometry [m/s]',
              1e-6, 10.0),
    ParamSpec('wheel_odom.slip_yaw_rate', 0.03,
              'slip allowance: std of the yaw-rate error of wheel odometry [rad/s]',
              1e-6, 10.0),
    ParamSpec('wheel_odom.slip_time_s', 0.5,
              'correlation time of the wheel-odometry slip errors (Gauss-Markov) [s]',
              1e-3, 1e4),
    ParamSpec('initial.position_std', 1.0, 'prior std of x and y [m]', 1e-6, 1e6),
    ParamSpec('initial.heading_std', 1.0, 'prior std of psi [rad]', 1e-6, 10.0),
    ParamSpec('initial.speed_std', 1.0, 'prior std of chi and eta_dot [m/s]', 1e-6, 1e3),
    ParamSpec('initial.yaw_rate_std', 1.0, 'prior std of omega [rad/s]', 1e-6, 1e3),
    ParamSpec('initial.gyro_bias_std', 0.02, 'prior std of the gyro bias [rad/s]', 1e-9, 10.0),
    ParamSpec('initial.accel_bias_std', 0.1, 'prior std of each accelerometer bias [m/s^2]',
              1e-9, 100.0),
)

# dataclass field: YAML name
FIELD_OF: Dict[str, str] = {s.name.replace('.', '_'): s.name for s in ESTIMATOR_SPECS}
_SPEC = {s.name: s for s in ESTIMATOR_SPECS}


@dataclass(frozen=True)
class EstimatorParams:
    """
    Tuning of the estimator; the fields are the YAML names with ``_`` for ``.``.

    Units and ranges as in :data:`ESTIMATOR_SPECS`. A ``*_psd`` is a one-sided power spectral
    density of a continuous white noise: its variance grows by ``psd * dt`` over ``dt``.

    Raises
    ------
    ValueError
        (a :class:`~wmr_sim.paramspec.ConfigError`) naming ``estimator.<key>``.

    """

    history_s: float = 1.0
    timeout_s: float = 0.5
    max_future_s: float = 0.5
    variance_floor: float = 1e-12
    imu_rate_hz: float = 100.0
    process_angular_accel_psd: float = 0.5
    process_twist_accel_psd: float = 1.0
    process_gyro_bias_psd: float = 1e-6
    process_accel_bias_psd: float = 1e-5
    wheel_odom_slip_speed: float = 0.03
    wheel_odom_slip_yaw_rate: float = 0.03
    wheel_odom_slip_time_s: float = 0.5
    initial_position_std: float = 1.0
    initial_heading_std: float = 1.0
    initial_speed_std: float = 1.0
    initial_yaw_rate_std: float = 1.0
    initial_gyro_bias_std: float = 0.02
    initial_accel_bias_std: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            spec = _SPEC[FIELD_OF[f.name]]
            checked = spec.check(value, 'estimator')
            if not math.isfinite(checked):
                raise ValueError(f'estimator.{spec.name}: must be finite, got {value!r}')
            object.__setattr__(self, f.name, checked)


def params_from(values: Mapping[str, Any]) -> EstimatorParams:
    """
    Validate the ``estimator`` section (YAML names) and build the parameters.

    Missing keys take the defaults of :data:`ESTIMATOR_SPECS`.
    """
    v = validate(values, ESTIMATOR_SPECS, 'estimator')
    return EstimatorParams(**{f: v[name] for f, name in FIELD_OF.items()})
