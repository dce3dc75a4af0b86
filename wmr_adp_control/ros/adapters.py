"""
The controller's messages <-> the pure algorithm types (DESIGN 8.1, 8.5).

The robot's messages (odometry, joint states, commands, ground truth) are converted by
:mod:`wmr_sim.ros.messages`; this module adds the reference, the path and the controller's
status arrays. Needs the message packages, not a running rclpy context. An unusable
reference raises :class:`wmr_sim.ros.messages.Rejected` with the reason.
"""
from __future__ import annotations

import math
from typing import Iterable, List, Optional, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped, Transform, Twist
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_adp_control.controllers.interface import (ControllerStatus, Measurement,
                                                   MeasurementNoise)
from wmr_adp_control.interfaces import (CRITIC_WEIGHT_FIELDS, DISTURBANCE_FIELDS, REFERENCE_JOINT,
                                        TRACKING_ERROR_FIELDS)
from wmr_adp_control.trajectories import Reference
from wmr_sim.interfaces import ODOM_FRAME
from wmr_sim.ros.messages import (check_magnitudes, labelled_array, quaternion_to_yaw, Rejected,
                                  yaw_to_quaternion)
from wmr_sim.ros.sensor_messages import covariance_diagonal

__all__ = ['measurement_from', 'noise_from_odometry', 'reference_msg', 'reference_from_msg',
           'path_msg', 'tracking_error_msg', 'disturbance_msg', 'critic_weights_msg']


def measurement_from(pose_twist: Sequence[float], wheels: Sequence[float]) -> Measurement:
    """Measurement from :func:`pose_twist_from_odometry` and :func:`wheels_from_joint_state`."""
    x, y, psi, chi, eta_dot, omega = pose_twist
    return Measurement(x, y, psi, chi, eta_dot, omega, wheels[0], wheels[1])


def noise_from_odometry(msg: Odometry) -> MeasurementNoise:
    """
    Return the measurement noise an odometry message reports: its covariance diagonals.

    DESIGN 4.4: the controller's observer filters by it.

    Raises
    ------
    Rejected
        A used diagonal entry non-finite or negative (a covariance of -1, "unknown" in some
        drivers, included).

    """
    return MeasurementNoise(covariance_diagonal(msg.pose.covariance, 'odometry pose'),
                            covariance_diagonal(msg.twist.covariance, 'odometry twist'))


# -- reference (trajectory_msgs/MultiDOFJointTrajectory) -------------------------------------

def reference_msg(stamp: Time, ref: Reference, frame_id: str = ODOM_FRAME,
                  out: Optional[MultiDOFJointTrajectory] = None) -> MultiDOFJointTrajectory:
    """
    One point: desired pose of M, its velocity and acceleration, time_from_start 0.

    ``out``: a previous result to refill in place (hot path).
    """
    if out is None:
        msg = MultiDOFJointTrajectory()
        msg.header.frame_id = frame_id
        msg.joint_names = [REFERENCE_JOINT]
        pt = MultiDOFJointTrajectoryPoint()
        pt.transforms = [Transform()]
        pt.velocities = [Twist()]
        pt.accelerations = [Twist()]
        pt.time_from_start = Duration(sec=0, nanosec=0)
        msg.points = [pt]
    else:
        msg = out
        pt = msg.points[0]
    msg.header.stamp = stamp
    tf, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
    tf.translation.x = float(ref.x)
    tf.translation.y = float(ref.y)
    h = 0.5 * ref.theta
    tf.rotation.z = math.sin(h)
    tf.rotation.w = math.cos(h)
    vel.linear.x = float(ref.vx)
    vel.linear.y = float(ref.vy)
    vel.angular.z = float(ref.omega)
    acc.linear.x = float(ref.ax)
    acc.linear.y = float(ref.ay)
    acc.angular.z = float(ref.alpha)
    return msg


def reference_from_msg(msg: MultiDOFJointTrajectory, frame_id: Optional[str] = None
                       ) -> Reference:
    """
    Return the reference in the first point (accelerations default to zero when absent).

    ``frame_id``: the frame the message must name (not checked if None).

    Raises
    ------
    Rejected
        Another frame, joint names other than ``['base_link']``, no point, no transform or
        velocity, non-finite or absurd (above MAX_MAGNITUDE) values.

    """
    if frame_id is not None and msg.header.frame_id != frame_id:
        raise Rejected(f"reference frame_id '{msg.header.frame_id}', expected '{frame_id}'")
    if list(msg.joint_names) != [REFERENCE_JOINT]:
        raise Rejected(f"reference joint_names must be ['{REFERENCE_JOINT}'], "
                       f'got {list(msg.joint_names)}')
    if not msg.points:
        raise Rejected('reference has no point')
    pt = msg.points[0]
    if not pt.transforms:
        raise Rejected('reference point has no transform')
    if not pt.velocities:
        raise Rejected('reference point has no velocity')
    tf, vel = pt.transforms[0], pt.velocities[0]
    if pt.accelerations:
        acc = pt.accelerations[0]
        ax, ay, alpha = acc.linear.x, acc.linear.y, acc.angular.z
    else:
        ax = ay = alpha = 0.0
    vals = (tf.translation.x, tf.translation.y, vel.linear.x, vel.linear.y, vel.angular.z,
            ax, ay, alpha)
    check_magnitudes(vals, 'reference')
    theta = quaternion_to_yaw(tf.rotation)
    return Reference(tf.translation.x, tf.translation.y, theta, vel.linear.x, vel.linear.y,
                     vel.angular.z, ax, ay, alpha)


def path_msg(stamp: Time, frame_id: str, refs: Iterable[Reference]) -> Path:
    """nav_msgs/Path of the reference poses (for RViz)."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    poses: List[PoseStamped] = []
    for r in refs:
        ps = PoseStamped()
        ps.header.stamp = stamp
        ps.header.frame_id = frame_id
        ps.pose.position.x = float(r.x)
        ps.pose.position.y = float(r.y)
        ps.pose.orientation = yaw_to_quaternion(r.theta)
        poses.append(ps)
    msg.poses = poses
    return msg


# -- status arrays ----------------------------------------------------------------------------

def tracking_error_msg(t: float, status: ControllerStatus, meas: Measurement, ref: Reference,
                       out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    x = status.x
    return labelled_array(TRACKING_ERROR_FIELDS, (
        t, x[0], x[1], x[2], x[3], status.e1, status.e2,
        math.hypot(ref.x - meas.x, ref.y - meas.y), status.heading_error), out)


def disturbance_msg(t: float, status: ControllerStatus,
                    out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    return labelled_array(DISTURBANCE_FIELDS, (t, status.d_hat[0], status.d_hat[1]), out)


def critic_weights_msg(weights: Sequence[float],
                       out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    return labelled_array(CRITIC_WEIGHT_FIELDS, weights, out)
