"""
Messages of the robot's ROS interface <-> plain numbers (DESIGN 8.1, 8.5).

Both sides of the robot interface use these: the plant node writes odometry, joint states
and ground truth and reads commands; the controller reads odometry and joint states and
writes commands. Needs the message packages, not a running rclpy context.

Incoming messages are validated: one that cannot be used raises :class:`Rejected` with a
one-line reason, which the node counts and reports (throttled) instead of acting on it.
Every value read must be finite and at most :data:`MAX_MAGNITUDE` in magnitude (SI units);
frames and joint names must be the configured ones; a quaternion may be unnormalised but
not (near) zero. Values no node reads (wheel positions and efforts, roll and pitch) are not
checked.
"""
from __future__ import annotations

import math
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from wmr_sim.geometry import yaw_of_quaternion
from wmr_sim.interfaces import (BASE_FRAME, COMMAND_FIELDS, COMMAND_STAMP_LABEL, fields_from_label,
                                GROUND_TRUTH_FIELDS, layout_label, ODOM_FRAME)
from wmr_sim.timebase import MAX_STAMP_NS

__all__ = ['Rejected', 'MAX_MAGNITUDE', 'check_magnitudes', 'yaw_to_quaternion',
           'quaternion_to_yaw', 'labelled_array', 'array_fields', 'array_as_dict',
           'command_msg', 'command_from_msg', 'command_stamp', 'odometry_msg',
           'pose_twist_from_odometry', 'joint_state_msg', 'wheels_from_joint_state',
           'ground_truth_values', 'ground_truth_msg']

# Largest magnitude accepted for any value read from odom, joint_states or reference
# (positions [m], speeds [m/s, rad/s], accelerations): 1000 km, far beyond a wheeled robot.
# Larger finite values are garbage; they could overflow the control law's squares.
MAX_MAGNITUDE = 1.0e6


class Rejected(ValueError):
    """An incoming message that cannot be used; ``str(exc)`` is the reason."""


def check_magnitudes(values: Iterable[float], what: str) -> None:
    """Raise :class:`Rejected` unless every value is finite and at most MAX_MAGNITUDE."""
    for v in values:
        if not math.isfinite(v):
            raise Rejected(f'{what} is not finite')
    for v in values:
        if abs(v) > MAX_MAGNITUDE:
            raise Rejected(f'{what} has a value of magnitude {abs(v):.3g} '
                           f'(above {MAX_MAGNITUDE:g})')


# -- orientation ---------------------------------------------------------------------------

def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` [rad]."""
    h = 0.5 * yaw
    return Quaternion(x=0.0, y=0.0, z=math.sin(h), w=math.cos(h))


def quaternion_to_yaw(q) -> float:
    """
    Yaw [rad] in (-pi, pi] of any (not necessarily unit) quaternion.

    Raises
    ------
    Rejected
        Non-finite or (near) zero quaternion.

    """
    x, y, z, w = q.x, q.y, q.z, q.w
    if not all(math.isfinite(v) for v in (x, y, z, w)):
        raise Rejected('orientation quaternion is not finite')
    # Scale by the largest component first: squares of huge components overflow to inf.
    m = max(abs(x), abs(y), abs(z), abs(w))
    if m == 0.0:
        raise Rejected('orientation quaternion has zero norm')
    x, y, z, w = x / m, y / m, z / m, w / m
    if m * m * (x * x + y * y + z * z + w * w) < 1e-12:
        raise Rejected('orientation quaternion has zero norm')
    return yaw_of_quaternion(x, y, z, w)


# -- labelled Float64MultiArray ----------------------------------------------------------

def labelled_array(fields: Sequence[str], values: Iterable[float],
                   out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    """
    One dimension whose label lists ``fields`` (interfaces.layout_label).

    ``out``: a message made by this function for the same fields, refilled in place
    (saves the construction on hot paths; publish copies the data).
    """
    data = [float(v) for v in values]
    if len(data) != len(fields):
        raise ValueError(f'{len(data)} values for {len(fields)} fields')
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
    """
    ``{field: value}`` of a labelled array.

    Raises
    ------
    Rejected
        No label, or a label that does not match the data length.

    """
    fields = array_fields(msg)
    data = list(msg.data)
    if not fields:
        raise Rejected('array has no layout label')
    if len(fields) != len(data):
        raise Rejected(f'label lists {len(fields)} fields, data has {len(data)} values')
    return dict(zip(fields, data))


# -- wheel effort command (std_msgs/Float64MultiArray [tau_R, tau_L]) --------------------

def command_msg(tau: Sequence[float], out: Optional[Float64MultiArray] = None,
                stamp_ns: Optional[int] = None,
                fields: Sequence[str] = COMMAND_FIELDS) -> Float64MultiArray:
    """
    Build the command of a JointGroupEffortController: two efforts [N m], labelled.

    ``tau`` and ``fields`` are in the controller's joint order (by default ``[tau_R, tau_L]``;
    :meth:`wmr_sim.wheels.WheelMap.to_driver` and ``command_fields`` give another robot's).
    With ``stamp_ns``, the command also carries the stamp of the state it answers (lockstep).
    """
    msg = labelled_array(fields, tau, out)
    dims = msg.layout.dim
    if stamp_ns is None:
        if len(dims) > 1:
            del dims[1:]
    elif len(dims) > 1:
        dims[1].label = f'{COMMAND_STAMP_LABEL}{stamp_ns}'
    else:
        dims.append(MultiArrayDimension(label=f'{COMMAND_STAMP_LABEL}{stamp_ns}', size=1,
                                        stride=1))
    return msg


def command_stamp(msg: Float64MultiArray) -> Optional[int]:
    """
    Return the stamp [ns] of the state a command answers, or None.

    None: no mark, or one that is not an integer of at most MAX_STAMP_NS in magnitude. A
    negative mark answers no step.
    """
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
    """
    ``((tau_0, tau_1), clamped)`` from a command, clamped to ``+-max_effort``.

    The two efforts in the command's joint order (``[tau_R, tau_L]`` by default;
    :meth:`wmr_sim.wheels.WheelMap.from_driver` maps another order back). The layout is not
    required (ros2_control commanders send bare data).

    Raises
    ------
    Rejected
        Not exactly 2 values, or a non-finite value.

    """
    data = msg.data
    if len(data) != 2:
        raise Rejected(f'expected 2 efforts [right, left], got {len(data)}')
    tr, tl = float(data[0]), float(data[1])
    if not (math.isfinite(tr) and math.isfinite(tl)):
        raise Rejected(f'non-finite effort [{tr}, {tl}]')
    clamped = False
    if max_effort is not None:
        lim = max_effort
        if abs(tr) > lim:
            tr, clamped = math.copysign(lim, tr), True
        if abs(tl) > lim:
            tl, clamped = math.copysign(lim, tl), True
    return (tr, tl), clamped


# -- odometry (nav_msgs/Odometry) --------------------------------------------------------

def odometry_msg(stamp: Time, x: float, y: float, psi: float, chi: float, eta_dot: float,
                 omega: float, frame_id: str = ODOM_FRAME, child_frame_id: str = BASE_FRAME,
                 out: Optional[Odometry] = None) -> Odometry:
    """
    Pose of M in ``frame_id``; twist in ``child_frame_id`` (x = chi, y = eta_dot, z = omega).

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
    """
    ``(x, y, psi, chi, eta_dot, omega)`` of M.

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
    check_magnitudes(vals, 'odometry pose or twist')
    psi = quaternion_to_yaw(msg.pose.pose.orientation)
    return p.x, p.y, psi, tw.linear.x, tw.linear.y, tw.angular.z


# -- joint states (sensor_msgs/JointState) -----------------------------------------------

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
    """
    Wheel speeds ``(w_R, w_L)`` [rad/s] of the joints ``names`` (right, left), any order.

    Raises
    ------
    Rejected
        A wheel joint missing or duplicated, velocities missing, not finite or above
        MAX_MAGNITUDE (positions and efforts are not read).

    """
    listed = list(msg.name)
    vel = msg.velocity
    if len(vel) != len(listed):
        raise Rejected(f'joint_states has {len(listed)} names but {len(vel)} velocities')
    out = []
    for n in names:
        count = listed.count(n)
        if count != 1:
            raise Rejected(f"joint '{n}' {'missing from' if count == 0 else 'repeated in'} "
                           f'joint_states (names {listed})')
        v = float(vel[listed.index(n)])
        if not math.isfinite(v):
            raise Rejected(f"velocity of '{n}' is not finite")
        if abs(v) > MAX_MAGNITUDE:
            raise Rejected(f"velocity of '{n}' has magnitude {abs(v):.3g} "
                           f'(above {MAX_MAGNITUDE:g})')
        out.append(v)
    return out[0], out[1]


# -- ground truth (plant/ground_truth) ------------------------------------------------------

def ground_truth_values(t: float, state: Sequence[float], ev, tau: Sequence[float]) -> List[float]:
    """Values in GROUND_TRUTH_FIELDS order from the plant state and ``model.evaluate``."""
    x, y, psi, _, _, w_R, w_L = state[:7]     # 7 entries, 10 with traction (DESIGN 2.6)
    return [t, x, y, psi, w_R, w_L, ev.delta_dot_R, ev.delta_dot_L, ev.eta_dot, ev.tau_d_R,
            ev.tau_d_L, tau[0], tau[1], ev.chi, ev.omega, ev.chi_dot, ev.eta_ddot, ev.omega_dot]


def ground_truth_msg(t: float, state: Sequence[float], ev, tau: Sequence[float],
                     out: Optional[Float64MultiArray] = None) -> Float64MultiArray:
    return labelled_array(GROUND_TRUTH_FIELDS, ground_truth_values(t, state, ev, tau), out)
