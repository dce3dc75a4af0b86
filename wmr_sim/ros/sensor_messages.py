"""
Messages of the simulated sensors <-> readings (DESIGN 15, 8.5).

The plant node builds them from the readings of :mod:`wmr_sim.sensors.suite`; an estimator
reads them back into the same readings. Needs the message packages, not a running rclpy
context. Each reading's variances go to the diagonal of the message's covariance (row-major
6x6 over x, y, z, roll, pitch, yaw; 3x3 over x, y, z for the IMU); the entries the planar
model does not measure (z, roll, pitch) stay 0, which robot_localization's ``two_d_mode``
ignores.

The parsers validate as :func:`wmr_sim.ros.messages.pose_twist_from_odometry` does: frames
(when given), every value read finite and at most ``MAX_MAGNITUDE``, a quaternion that is
not (near) zero; variances finite and not negative. A message that fails raises
:class:`wmr_sim.ros.messages.Rejected`.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from wmr_sim.interfaces import BASE_FRAME, ODOM_FRAME
from wmr_sim.ros.messages import (check_magnitudes, odometry_msg, pose_twist_from_odometry,
                                  quaternion_to_yaw, Rejected, wheels_from_joint_state)
from wmr_sim.ros.stamps import stamp_to_seconds
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading, Var3,
                                      WheelOdomReading, WheelReading)
from wmr_sim.tyre import GRAVITY

__all__ = ['POSE_DIAGONAL', 'covariance_diagonal', 'odom_reading_msg', 'odom_reading_from_msg',
           'wheel_odom_msg', 'wheel_odom_reading_from_msg', 'imu_msg', 'imu_reading_from_msg',
           'fix_msg', 'fix_reading_from_msg', 'wheel_reading_from_joint_state']

# Indices of x, y, yaw on the diagonal of a row-major 6x6 covariance.
POSE_DIAGONAL = (0, 7, 35)
# Indices of x, y, z on the diagonal of a row-major 3x3 covariance.
_XYZ = (0, 4, 8)


def _fill(cov, variances: Var3) -> None:
    """Write ``(x, y, yaw)`` variances on the 6x6 diagonal (the other entries are kept)."""
    for i, v in zip(POSE_DIAGONAL, variances):
        cov[i] = v


def covariance_diagonal(cov, what: str) -> Var3:
    """Return the ``(x, y, yaw)`` variances of a 6x6 covariance; Rejected unless finite, >= 0."""
    return _variances(cov, POSE_DIAGONAL, what)


def _variances(cov, indices: Sequence[int], what: str):
    """Return the variances at ``indices`` of ``cov``; Rejected unless finite and >= 0."""
    out = tuple(float(cov[i]) for i in indices)
    for v in out:
        if not math.isfinite(v) or v < 0.0:
            raise Rejected(f'{what} covariance has a variance {v!r} (not finite, or negative)')
    return out


def _check_frames(header_frame: str, expected: Optional[str], what: str) -> None:
    if expected is not None and header_frame != expected:
        raise Rejected(f"{what} frame_id '{header_frame}', expected '{expected}'")


# -- odometry with covariance (odom, wheel/odometry) ---------------------------------------

def odom_reading_msg(stamp: Time, r: OdomReading, frame_id: str = ODOM_FRAME,
                     child_frame_id: str = BASE_FRAME, out: Optional[Odometry] = None) -> Odometry:
    """
    Build nav_msgs/Odometry of an :class:`OdomReading`, variances on the covariance diagonals.

    ``out``: a previous result to refill in place (hot path).
    """
    msg = odometry_msg(stamp, r.x, r.y, r.psi, r.chi, r.eta_dot, r.omega, frame_id,
                       child_frame_id, out)
    _fill(msg.pose.covariance, r.pose_var)
    _fill(msg.twist.covariance, r.twist_var)
    return msg


def odom_reading_from_msg(msg: Odometry, frame_id: Optional[str] = None,
                          child_frame_id: Optional[str] = None) -> OdomReading:
    """
    Read an :class:`OdomReading` (stamp [s] from the header) from nav_msgs/Odometry.

    Raises
    ------
    Rejected
        As :func:`~wmr_sim.ros.messages.pose_twist_from_odometry`, or a variance of the
        (x, y, yaw) diagonals not finite or negative.

    """
    x, y, psi, chi, eta_dot, omega = pose_twist_from_odometry(msg, frame_id, child_frame_id)
    pose_var = _variances(msg.pose.covariance, POSE_DIAGONAL, 'odometry pose')
    twist_var = _variances(msg.twist.covariance, POSE_DIAGONAL, 'odometry twist')
    return OdomReading(stamp_to_seconds(msg.header.stamp), x, y, psi, chi, eta_dot, omega,
                       pose_var, twist_var)


def wheel_odom_msg(stamp: Time, r: WheelOdomReading, frame_id: str = ODOM_FRAME,
                   child_frame_id: str = BASE_FRAME, out: Optional[Odometry] = None) -> Odometry:
    """Build nav_msgs/Odometry of a :class:`WheelOdomReading` (``linear.y`` = 0)."""
    msg = odometry_msg(stamp, r.x, r.y, r.psi, r.chi, 0.0, r.omega, frame_id, child_frame_id,
                       out)
    _fill(msg.pose.covariance, r.pose_var)
    _fill(msg.twist.covariance, r.twist_var)
    return msg


def wheel_odom_reading_from_msg(msg: Odometry, frame_id: Optional[str] = None,
                                child_frame_id: Optional[str] = None) -> WheelOdomReading:
    """
    Read a :class:`WheelOdomReading` from nav_msgs/Odometry (``linear.y`` is checked, not kept).

    Raises
    ------
    Rejected
        As :func:`odom_reading_from_msg`.

    """
    r = odom_reading_from_msg(msg, frame_id, child_frame_id)
    return WheelOdomReading(r.stamp, r.x, r.y, r.psi, r.chi, r.omega, r.pose_var, r.twist_var)


# -- IMU (sensor_msgs/Imu) -----------------------------------------------------------------

def imu_msg(stamp: Time, r: ImuReading, frame_id: str = BASE_FRAME,
            out: Optional[Imu] = None) -> Imu:
    """
    Build sensor_msgs/Imu of an :class:`ImuReading`: a planar IMU at M, axes of ``frame_id``.

    ``angular_velocity.z`` = yaw rate; ``linear_acceleration`` = specific force
    ``(ax, ay, GRAVITY)`` (at rest a real IMU reads +g upwards). No orientation:
    ``orientation_covariance[0] = -1``. The yaw-rate variance is on every gyro axis, the
    acceleration variance on every accelerometer axis. ``out``: refilled in place.
    """
    msg = Imu() if out is None else out
    msg.header.stamp = stamp
    if out is None:
        msg.header.frame_id = frame_id
        msg.orientation.w = 1.0
        msg.orientation_covariance[0] = -1.0
        msg.linear_acceleration.z = GRAVITY
    msg.angular_velocity.z = float(r.omega)
    msg.linear_acceleration.x = float(r.ax)
    msg.linear_acceleration.y = float(r.ay)
    gyro = msg.angular_velocity_covariance
    accel = msg.linear_acceleration_covariance
    for i in _XYZ:
        gyro[i] = r.omega_var
        accel[i] = r.accel_var
    return msg


def imu_reading_from_msg(msg: Imu, frame_id: Optional[str] = None) -> ImuReading:
    """
    Read an :class:`ImuReading` from sensor_msgs/Imu (yaw rate, planar specific force).

    ``accel_var`` is the larger of the x and y variances. Orientation, roll and pitch rates
    and the vertical acceleration are not read.

    Raises
    ------
    Rejected
        Another frame; a yaw rate or x/y acceleration not finite or above MAX_MAGNITUDE;
        angular velocity or acceleration marked as absent (covariance[0] = -1), or a variance
        not finite or negative.

    """
    _check_frames(msg.header.frame_id, frame_id, 'imu')
    w, a = msg.angular_velocity, msg.linear_acceleration
    check_magnitudes((w.z, a.x, a.y), 'imu yaw rate or acceleration')
    if msg.angular_velocity_covariance[0] == -1.0:
        raise Rejected('imu has no angular velocity (angular_velocity_covariance[0] = -1)')
    if msg.linear_acceleration_covariance[0] == -1.0:
        raise Rejected('imu has no acceleration (linear_acceleration_covariance[0] = -1)')
    omega_var = _variances(msg.angular_velocity_covariance, (8,), 'imu angular velocity')[0]
    ax_var, ay_var = _variances(msg.linear_acceleration_covariance, (0, 4), 'imu acceleration')
    return ImuReading(stamp_to_seconds(msg.header.stamp), float(w.z), float(a.x), float(a.y),
                      omega_var, max(ax_var, ay_var))


# -- absolute pose (geometry_msgs/PoseWithCovarianceStamped) --------------------------------

def fix_msg(stamp: Time, r: FixReading, frame_id: str = ODOM_FRAME,
            out: Optional[PoseWithCovarianceStamped] = None) -> PoseWithCovarianceStamped:
    """Build geometry_msgs/PoseWithCovarianceStamped of a :class:`FixReading` in ``frame_id``."""
    msg = PoseWithCovarianceStamped() if out is None else out
    msg.header.stamp = stamp
    if out is None:
        msg.header.frame_id = frame_id
    p = msg.pose.pose
    p.position.x = float(r.x)
    p.position.y = float(r.y)
    h = 0.5 * r.psi
    p.orientation.z = math.sin(h)
    p.orientation.w = math.cos(h)
    _fill(msg.pose.covariance, r.var)
    return msg


def fix_reading_from_msg(msg: PoseWithCovarianceStamped,
                         frame_id: Optional[str] = None) -> FixReading:
    """
    Read a :class:`FixReading` from geometry_msgs/PoseWithCovarianceStamped.

    Raises
    ------
    Rejected
        Another frame; x, y not finite or above MAX_MAGNITUDE; an invalid quaternion; an
        (x, y, yaw) variance not finite or negative.

    """
    _check_frames(msg.header.frame_id, frame_id, 'pose')
    p = msg.pose.pose
    check_magnitudes((p.position.x, p.position.y), 'pose position')
    psi = quaternion_to_yaw(p.orientation)
    var = _variances(msg.pose.covariance, POSE_DIAGONAL, 'pose')
    return FixReading(stamp_to_seconds(msg.header.stamp), float(p.position.x),
                      float(p.position.y), psi, var)


# -- wheel encoders (sensor_msgs/JointState) ------------------------------------------------

def wheel_reading_from_joint_state(msg: JointState, names: Sequence[str],
                                   speed_var: float = 0.0) -> WheelReading:
    """
    Read a :class:`WheelReading` (positions and speeds) of the joints ``names`` (right, left).

    JointState has no covariance: ``speed_var`` [rad^2/s^2] is the caller's (the configured
    encoder noise).

    Raises
    ------
    Rejected
        As :func:`~wmr_sim.ros.messages.wheels_from_joint_state`, or positions missing, not
        finite or above MAX_MAGNITUDE.

    """
    w_R, w_L = wheels_from_joint_state(msg, names)
    listed = list(msg.name)
    if len(msg.position) != len(listed):
        raise Rejected(f'joint_states has {len(listed)} names but {len(msg.position)} '
                       'positions')
    phi_R = float(msg.position[listed.index(names[0])])
    phi_L = float(msg.position[listed.index(names[1])])
    check_magnitudes((phi_R, phi_L), 'wheel position')
    return WheelReading(stamp_to_seconds(msg.header.stamp), phi_R, phi_L, w_R, w_L, speed_var)
