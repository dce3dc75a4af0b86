"""Conversions between ROS messages and the pure algorithm types (DESIGN 8).

The nodes are thin: every message they read or write is converted here, so the
conversions and the rules that reject bad input are unit-testable without a
ROS graph. Needs the message packages, not a running rclpy context.

Incoming messages are validated; a message that cannot be used raises
:class:`Rejected` with a one-line reason, which the node counts and reports
(throttled) instead of acting on it. The rules (README, "What each node does on
each fault"): every value the controller reads must be finite and at most
:data:`MAX_MAGNITUDE` in magnitude (SI units); frames and joint names must be the
configured ones; a quaternion may be unnormalised but not (near) zero; the
stamps follow :func:`stamp_problem` (real time) and :func:`clock_problem`
(``/clock``). Values the nodes do not read (wheel positions and efforts, the
quaternion's roll and pitch) are not checked.
"""
from __future__ import annotations

import math
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped, Quaternion, Transform, Twist
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_adp_control.controllers import ControllerStatus, Measurement
from wmr_adp_control.interfaces import (COMMAND_FIELDS, CRITIC_WEIGHT_FIELDS, DISTURBANCE_FIELDS,
                                        GROUND_TRUTH_FIELDS, TRACKING_ERROR_FIELDS,
                                        fields_from_label, layout_label)
from wmr_adp_control.trajectories import Reference

__all__ = ["Rejected", "REFERENCE_JOINT", "stamp_to_ns", "ns_to_stamp", "seconds_to_ns",
           "stamp_to_seconds", "yaw_to_quaternion", "quaternion_to_yaw", "labelled_array",
           "array_fields", "array_as_dict", "command_msg", "command_from_msg", "command_stamp",
           "COMMAND_STAMP_LABEL", "odometry_msg",
           "pose_twist_from_odometry", "joint_state_msg", "wheels_from_joint_state",
           "measurement_from", "reference_msg", "reference_from_msg", "path_msg",
           "ground_truth_values", "ground_truth_msg", "tracking_error_msg",
           "disturbance_msg", "critic_weights_msg", "MAX_MAGNITUDE", "MAX_STAMP_NS",
           "clock_problem", "stamp_problem"]

# The single "joint" of the reference trajectory: the robot base (DESIGN 8).
REFERENCE_JOINT = "base_link"

_NS = 1_000_000_000

# Largest magnitude accepted for any value read from odom, joint_states or reference
# (positions [m], speeds [m/s, rad/s], accelerations): 1000 km, far beyond a wheeled robot.
# Larger finite values are garbage; they could overflow the control law's squares.
MAX_MAGNITUDE = 1.0e6

# Latest time a builtin_interfaces/Time can hold (int32 seconds).
MAX_STAMP_NS = (2 ** 31 - 1) * _NS + _NS - 1


class Rejected(ValueError):
    """An incoming message that cannot be used; ``str(exc)`` is the reason."""


# -- time ------------------------------------------------------------------------------------

def seconds_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds, rounded to the nearest nanosecond."""
    return int(round(t * _NS))


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (``ns >= 0``)."""
    sec, nsec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nsec)


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact: use it to match stamps)."""
    return stamp.sec * _NS + stamp.nanosec


def stamp_to_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def clock_problem(stamp) -> Optional[str]:
    """Why a ``/clock`` time cannot be used (None when it can): negative (rclpy refuses it:
    its time source would raise), or ``nanosec`` not below 1e9 (not a normalised time)."""
    if stamp.sec < 0:
        return f"negative time {stamp.sec} s"
    if stamp.nanosec >= _NS:
        return f"nanosec {stamp.nanosec} is not below 1e9"
    return None


def stamp_problem(ns: int, newest_ns: Optional[int], now_ns: int, timeout_ns: int
                  ) -> Optional[str]:
    """Real-time input: why a message stamped ``ns`` must not replace the newest one
    (stamped ``newest_ns``; None if there is none) at node time ``now_ns``; None if it may.

    Rejected: a stamp more than ``timeout_ns`` ahead of the node clock (garbage or clock
    skew; it would stay "fresh" for ever), and a stamp older than the newest accepted one
    while that one is still current (at most ``timeout_ns`` old): out of order or going
    back. Once the newest is stale any stamp not from the future is taken again, so a
    source whose clock was set back recovers after ``timeout_ns``.
    """
    if ns > now_ns + timeout_ns:
        return f"stamp {(ns - now_ns) * 1e-9:.3f} s ahead of the clock"
    if newest_ns is not None and ns < newest_ns and now_ns - newest_ns <= timeout_ns:
        return f"stamp went back by {(newest_ns - ns) * 1e-9:.3f} s"
    return None


def _check_magnitudes(values: Iterable[float], what: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise Rejected(f"{what} is not finite")
    for v in values:
        if abs(v) > MAX_MAGNITUDE:
            raise Rejected(f"{what} has a value of magnitude {abs(v):.3g} "
                           f"(above {MAX_MAGNITUDE:g})")


# -- orientation -----------------------------------------------------------------------------

def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` [rad]."""
    h = 0.5 * yaw
    return Quaternion(x=0.0, y=0.0, z=math.sin(h), w=math.cos(h))


def quaternion_to_yaw(q) -> float:
    """Yaw [rad] in (-pi, pi] of any (not necessarily unit) quaternion.

    Raises
    ------
    Rejected
        Non-finite or (near) zero quaternion.
    """
    x, y, z, w = q.x, q.y, q.z, q.w
    if not all(math.isfinite(v) for v in (x, y, z, w)):
        raise Rejected("orientation quaternion is not finite")
    # Scale by the largest component first: squares of huge components overflow to inf.
    m = max(abs(x), abs(y), abs(z), abs(w))
    if m == 0.0:
        raise Rejected("orientation quaternion has zero norm")
    x, y, z, w = x / m, y / m, z / m, w / m
    n2 = x * x + y * y + z * z + w * w
    if m * m * n2 < 1e-12:
        raise Rejected("orientation quaternion has zero norm")
    return math.atan2(2.0 * (w * z + x * y), n2 - 2.0 * (y * y + z * z))


# -- labelled Float64MultiArray --------------------------------------------------------------

def labelled_array(fields: Sequence[str], values: Iterable[float],
                   out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    """One dimension whose label lists ``fields`` (interfaces.layout_label).

    ``out``: a message made by this function for the same fields, refilled in place
    (saves the construction on hot paths; publish copies the data).
    """
    data = [float(v) for v in values]
    if len(data) != len(fields):
        raise ValueError(f"{len(data)} values for {len(fields)} fields")
    if out is not None:
        out.data = data
        return out
    msg = Float64MultiArray(data=data)
    msg.layout.dim = [MultiArrayDimension(label=layout_label(tuple(fields)), size=len(data),
                                          stride=len(data))]
    msg.layout.data_offset = 0
    return msg


def array_fields(msg: Float64MultiArray) -> Tuple[str, ...]:
    """Field names of a labelled array (empty when it has no label)."""
    if not msg.layout.dim:
        return ()
    return fields_from_label(msg.layout.dim[0].label)


def array_as_dict(msg: Float64MultiArray) -> Dict[str, float]:
    """``{field: value}`` of a labelled array.

    Raises
    ------
    Rejected
        No label, or a label that does not match the data length.
    """
    fields = array_fields(msg)
    data = list(msg.data)
    if not fields:
        raise Rejected("array has no layout label")
    if len(fields) != len(data):
        raise Rejected(f"label lists {len(fields)} fields, data has {len(data)} values")
    return dict(zip(fields, data))


# -- wheel effort command (std_msgs/Float64MultiArray [tau_R, tau_L]) ------------------------

# Second layout dimension of a lockstep command: ``for_stamp_ns=<ns>``, the stamp of the
# state it answers (size 1, so the layout still describes the 2 values). ros2_control
# ignores the layout; the lockstep plant uses it to refuse a late command for an earlier
# step, which it would otherwise take as the current step's (commands carry no header).
COMMAND_STAMP_LABEL = "for_stamp_ns="


def command_msg(tau: Sequence[float], out: Optional[Float64MultiArray] = None,
                stamp_ns: Optional[int] = None) -> Float64MultiArray:
    """The command of a JointGroupEffortController: ``[tau_R, tau_L]`` [N m], labelled;
    with ``stamp_ns``, also the stamp of the state it answers (lockstep)."""
    msg = labelled_array(COMMAND_FIELDS, tau, out)
    dims = msg.layout.dim
    if stamp_ns is None:
        if len(dims) > 1:
            del dims[1:]
    elif len(dims) > 1:
        dims[1].label = f"{COMMAND_STAMP_LABEL}{stamp_ns}"
    else:
        dims.append(MultiArrayDimension(label=f"{COMMAND_STAMP_LABEL}{stamp_ns}", size=1,
                                        stride=1))
    return msg


def command_stamp(msg: Float64MultiArray) -> Optional[int]:
    """The stamp [ns] of the state a command answers, or None (no mark, or one that is not
    an integer of at most MAX_STAMP_NS in magnitude). A negative mark answers no step."""
    dims = msg.layout.dim
    if len(dims) < 2 or not dims[1].label.startswith(COMMAND_STAMP_LABEL):
        return None
    text = dims[1].label[len(COMMAND_STAMP_LABEL):]
    if len(text) > 20:          # int() of a long digit string is slow; no stamp is that long
        return None
    try:
        value = int(text)
    except ValueError:
        return None
    return value if abs(value) <= MAX_STAMP_NS else None


def command_from_msg(msg: Float64MultiArray, max_effort: Optional[float] = None
                     ) -> Tuple[Tuple[float, float], bool]:
    """``((tau_R, tau_L), clamped)`` from a command, clamped to ``+-max_effort``.

    The layout is not required (ros2_control commanders send bare data).

    Raises
    ------
    Rejected
        Not exactly 2 values, or a non-finite value.
    """
    data = msg.data
    if len(data) != 2:
        raise Rejected(f"expected 2 efforts [right, left], got {len(data)}")
    tr, tl = float(data[0]), float(data[1])
    if not (math.isfinite(tr) and math.isfinite(tl)):
        raise Rejected(f"non-finite effort [{tr}, {tl}]")
    clamped = False
    if max_effort is not None:
        lim = max_effort
        if abs(tr) > lim:
            tr, clamped = math.copysign(lim, tr), True
        if abs(tl) > lim:
            tl, clamped = math.copysign(lim, tl), True
    return (tr, tl), clamped


# -- odometry (nav_msgs/Odometry) ------------------------------------------------------------

def odometry_msg(stamp: Time, x: float, y: float, psi: float, chi: float, eta_dot: float,
                 omega: float, frame_id: str = "odom", child_frame_id: str = "base_link",
                 out: Optional[Odometry] = None) -> Odometry:
    """Pose of M in ``frame_id``; twist in ``child_frame_id`` (x = chi, y = eta_dot, z = omega).

    ``out``: a previous result to refill in place (hot path).
    """
    msg = Odometry() if out is None else out
    msg.header.stamp = stamp
    if out is None:
        msg.header.frame_id = frame_id
        msg.child_frame_id = child_frame_id
    p = msg.pose.pose
    p.position.x = float(x)
    p.position.y = float(y)
    h = 0.5 * psi
    q = p.orientation
    q.z = math.sin(h)
    q.w = math.cos(h)
    tw = msg.twist.twist
    tw.linear.x = float(chi)
    tw.linear.y = float(eta_dot)
    tw.angular.z = float(omega)
    return msg


def pose_twist_from_odometry(msg: Odometry, frame_id: Optional[str] = None,
                             child_frame_id: Optional[str] = None
                             ) -> Tuple[float, float, float, float, float, float]:
    """``(x, y, psi, chi, eta_dot, omega)`` of M.

    ``frame_id`` / ``child_frame_id``: the frames the message must name (not checked if None).

    Raises
    ------
    Rejected
        Other frames, non-finite or absurd (above MAX_MAGNITUDE) pose or twist, invalid
        quaternion.
    """
    if frame_id is not None and msg.header.frame_id != frame_id:
        raise Rejected(f"odometry frame_id '{msg.header.frame_id}', expected '{frame_id}'")
    if child_frame_id is not None and msg.child_frame_id != child_frame_id:
        raise Rejected(f"odometry child_frame_id '{msg.child_frame_id}', "
                       f"expected '{child_frame_id}'")
    p = msg.pose.pose.position
    tw = msg.twist.twist
    vals = (p.x, p.y, tw.linear.x, tw.linear.y, tw.angular.z)
    _check_magnitudes(vals, "odometry pose or twist")
    psi = quaternion_to_yaw(msg.pose.pose.orientation)
    return p.x, p.y, psi, tw.linear.x, tw.linear.y, tw.angular.z


# -- joint states (sensor_msgs/JointState) ---------------------------------------------------

def joint_state_msg(stamp: Time, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float], effort: Sequence[float],
                    out: Optional[JointState] = None) -> JointState:
    """``out``: a previous result for the same names to refill in place (hot path)."""
    msg = JointState() if out is None else out
    msg.header.stamp = stamp
    if out is None:
        msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def wheels_from_joint_state(msg: JointState, names: Sequence[str]) -> Tuple[float, float]:
    """Wheel speeds ``(w_R, w_L)`` [rad/s] of the joints ``names`` (right, left), any order.

    Raises
    ------
    Rejected
        A wheel joint missing or duplicated, velocities missing, not finite or above
        MAX_MAGNITUDE (positions and efforts are not read).
    """
    listed = list(msg.name)
    vel = msg.velocity
    if len(vel) != len(listed):
        raise Rejected(f"joint_states has {len(listed)} names but {len(vel)} velocities")
    out = []
    for n in names:
        count = listed.count(n)
        if count != 1:
            raise Rejected(f"joint '{n}' {'missing from' if count == 0 else 'repeated in'} "
                           f"joint_states (names {listed})")
        v = float(vel[listed.index(n)])
        if not math.isfinite(v):
            raise Rejected(f"velocity of '{n}' is not finite")
        if abs(v) > MAX_MAGNITUDE:
            raise Rejected(f"velocity of '{n}' has magnitude {abs(v):.3g} "
                           f"(above {MAX_MAGNITUDE:g})")
        out.append(v)
    return out[0], out[1]


def measurement_from(pose_twist: Sequence[float], wheels: Sequence[float]) -> Measurement:
    """Measurement from :func:`pose_twist_from_odometry` and :func:`wheels_from_joint_state`."""
    x, y, psi, chi, eta_dot, omega = pose_twist
    return Measurement(x, y, psi, chi, eta_dot, omega, wheels[0], wheels[1])


# -- reference (trajectory_msgs/MultiDOFJointTrajectory) -------------------------------------

def reference_msg(stamp: Time, ref: Reference, frame_id: str = "odom",
                  out: Optional[MultiDOFJointTrajectory] = None) -> MultiDOFJointTrajectory:
    """One point: desired pose of M, its velocity and acceleration, time_from_start 0.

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
    """The reference in the first point (accelerations default to zero when absent).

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
                       f"got {list(msg.joint_names)}")
    if not msg.points:
        raise Rejected("reference has no point")
    pt = msg.points[0]
    if not pt.transforms:
        raise Rejected("reference point has no transform")
    if not pt.velocities:
        raise Rejected("reference point has no velocity")
    tf, vel = pt.transforms[0], pt.velocities[0]
    if pt.accelerations:
        acc = pt.accelerations[0]
        ax, ay, alpha = acc.linear.x, acc.linear.y, acc.angular.z
    else:
        ax = ay = alpha = 0.0
    vals = (tf.translation.x, tf.translation.y, vel.linear.x, vel.linear.y, vel.angular.z,
            ax, ay, alpha)
    _check_magnitudes(vals, "reference")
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


# -- evaluation and status arrays ------------------------------------------------------------

def ground_truth_values(t: float, state: Sequence[float], ev, tau: Sequence[float]) -> List[float]:
    """Values in GROUND_TRUTH_FIELDS order from the plant state and ``model.evaluate``."""
    x, y, psi, _, _, w_R, w_L = state
    return [t, x, y, psi, w_R, w_L, ev.delta_dot_R, ev.delta_dot_L, ev.eta_dot, ev.tau_d_R,
            ev.tau_d_L, tau[0], tau[1], ev.chi, ev.omega, ev.chi_dot, ev.eta_ddot, ev.omega_dot]


def ground_truth_msg(t: float, state: Sequence[float], ev, tau: Sequence[float],
                     out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    return labelled_array(GROUND_TRUTH_FIELDS, ground_truth_values(t, state, ev, tau), out)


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
