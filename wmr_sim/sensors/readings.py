"""
What the robot's sensors report, as plain numbers (DESIGN 15).

Pure data, no rclpy. Every reading carries ``stamp``, the time [s] at which it was measured (a
sensor with latency delivers it later), and the diagonal of its covariance in the units of
its values squared. The message each one maps to (and the topic) is in
:mod:`wmr_sim.interfaces`; the order of the variance tuples is the order of the values.
"""
from __future__ import annotations

from typing import NamedTuple, Tuple, Union

__all__ = ['OdomReading', 'WheelReading', 'ImuReading', 'WheelOdomReading', 'FixReading',
           'Reading']

Var3 = Tuple[float, float, float]


class OdomReading(NamedTuple):
    """
    Pose and body twist of M (nav_msgs/Odometry on ``odom``): a fused odometry.

    ``pose_var``: (x, y, psi) [m^2, m^2, rad^2]; ``twist_var``: (chi, eta_dot, omega)
    [m^2/s^2, m^2/s^2, rad^2/s^2]. Zero variance: a perfect measurement.
    """

    stamp: float
    x: float
    y: float
    psi: float
    chi: float
    eta_dot: float
    omega: float
    pose_var: Var3 = (0.0, 0.0, 0.0)
    twist_var: Var3 = (0.0, 0.0, 0.0)


class WheelReading(NamedTuple):
    """
    Wheel encoders (sensor_msgs/JointState on ``joint_states``), right then left.

    Positions [rad] (quantised to the encoder's ticks), speeds [rad/s]; ``speed_var``
    [rad^2/s^2] of each speed.
    """

    stamp: float
    phi_R: float
    phi_L: float
    w_R: float
    w_L: float
    speed_var: float = 0.0


class ImuReading(NamedTuple):
    """
    Planar IMU at M (sensor_msgs/Imu on ``imu/data``), in the base frame.

    ``omega``: yaw rate [rad/s]; ``ax``, ``ay``: specific force (forward, left) [m/s^2],
    ``ax = chi_dot - omega eta_dot``, ``ay = eta_ddot + omega chi``; both include the
    sensor's bias. ``omega_var`` [rad^2/s^2], ``accel_var`` [m^2/s^4] of the white noise.
    """

    stamp: float
    omega: float
    ax: float
    ay: float
    omega_var: float = 0.0
    accel_var: float = 0.0


class WheelOdomReading(NamedTuple):
    """
    Odometry from the wheel encoders alone (nav_msgs/Odometry on ``wheel/odometry``).

    Computed as ros2_controllers' diff_drive_controller does: blind to slip, its twist has
    no lateral component and its pose drifts. ``pose_var``, ``twist_var`` as in
    :class:`OdomReading` (the configured diagonals, as that controller publishes them).
    """

    stamp: float
    x: float
    y: float
    psi: float
    chi: float
    omega: float
    pose_var: Var3 = (0.0, 0.0, 0.0)
    twist_var: Var3 = (0.0, 0.0, 0.0)


class FixReading(NamedTuple):
    """
    An absolute pose of M (geometry_msgs/PoseWithCovarianceStamped on ``localization/pose``).

    What AMCL or a motion-capture system gives, in the odom frame; ``var``: (x, y, psi)
    [m^2, m^2, rad^2].
    """

    stamp: float
    x: float
    y: float
    psi: float
    var: Var3 = (0.0, 0.0, 0.0)


Reading = Union[OdomReading, WheelReading, ImuReading, WheelOdomReading, FixReading]
