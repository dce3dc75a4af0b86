"""
The globally convergent recovery law of the supervisor (DESIGN 14.2).

A kinematic law for the recovery point ``P_r = M + l [cos psi, sin psi]`` (a look-ahead
``l > 0`` of its own), driven onto the reference's point ``T_r = p_d + l [cos theta_d, sin
theta_d]`` with a saturated proportional feedback, followed by a PI loop on the body twist
with anti-windup. The velocity of ``P_r`` is ``[cos psi, -l sin psi; sin psi, l cos psi]
[v; w]``, invertible for every pose, so with ``z = T_r - P_r``::

    u = T_r_dot + k z / max(1, k |z| / v_max)
    v = cos(psi) u_x + sin(psi) u_y
    w = (-sin(psi) u_x + cos(psi) u_y) / l

gives ``z_dot = -k z / max(1, k |z| / v_max)``: ``|z|`` decreases from every start, at
``v_max`` [m/s] when far and exponentially (rate ``k``) when near, and the commanded speeds are
bounded by ``|T_r_dot| + v_max`` and ``(|T_r_dot| + v_max) / l``. With ``P_r = T_r`` the
heading follows ``psi_dot = (-sin psi, cos psi) . T_r_dot / l``, which turns M onto the
reference heading whenever the reference moves forward (DESIGN 14.2).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

from wmr_adp_control.trajectories import Reference

__all__ = ['RecoveryParams', 'recovery_twist', 'WheelSpeedLoop']


@dataclass(frozen=True)
class RecoveryParams:
    """
    Gains of the recovery law.

    Parameters
    ----------
    gain : float
        k [1/s]: rate of the exponential approach near the reference.
    speed : float
        v_max [m/s]: the largest approach speed of the recovery point (beyond the reference's).
    lookahead : float
        l [m]: distance of the recovery point ahead of M (> 0).
    wheel_kp : float
        Twist loop proportional gain, per wheel-speed equivalent [N m s/rad].
    wheel_ki : float
        Twist loop integral gain [N m/rad].

    """

    gain: float = 2.0
    speed: float = 1.5
    lookahead: float = 0.4
    wheel_kp: float = 3.0
    wheel_ki: float = 20.0

    def __post_init__(self) -> None:
        for name in ('gain', 'speed', 'lookahead', 'wheel_kp'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'controller.supervisor.recovery.{name} must be > 0')
        if not self.wheel_ki >= 0.0:
            raise ValueError('controller.supervisor.recovery.wheel_ki must be >= 0')


def recovery_twist(px: float, py: float, psi: float, ref: Reference,
                   p: RecoveryParams) -> Tuple[float, float]:
    """
    Commanded body twist ``(v, w)`` [m/s, rad/s] of M for the pose and the reference.

    Bounded for every pose: ``|v| <= |T_r_dot| + speed``, ``|w| <= (|T_r_dot| + speed) /
    lookahead``.
    """
    ll = p.lookahead
    c, s = math.cos(psi), math.sin(psi)
    ct, st = math.cos(ref.theta), math.sin(ref.theta)
    zx = ref.x + ll * ct - (px + ll * c)
    zy = ref.y + ll * st - (py + ll * s)
    k = p.gain
    dist = math.hypot(zx, zy)
    if k * dist > p.speed:
        k = p.speed / dist
    ux = ref.vx - ll * ref.omega * st + k * zx
    uy = ref.vy + ll * ref.omega * ct + k * zy
    return c * ux + s * uy, (c * uy - s * ux) / ll


class WheelSpeedLoop:
    """
    PI loops on the two wheel speeds, with conditional-integration anti-windup.

    The integrator of a wheel holds while its torque is saturated in the direction its error
    would drive it further. :meth:`preload` sets the integrators so that the next output
    equals a given torque (bumpless transfer into this law).
    """

    def __init__(self, kp: float, ki: float) -> None:
        self.kp = kp
        self.ki = ki
        self.integral = [0.0, 0.0]

    def reset(self) -> None:
        """Zero the integrators."""
        self.integral[0] = self.integral[1] = 0.0

    def preload(self, errors: Sequence[float], tau: Sequence[float]) -> None:
        """Set the integrators so that ``errors`` [rad/s] give the torques ``tau`` [N m]."""
        if self.ki > 0.0:
            for i in range(2):
                self.integral[i] = (tau[i] - self.kp * errors[i]) / self.ki

    def output(self, errors: Sequence[float], dt: float, limit: float) -> Tuple[float, float]:
        """
        Torques ``(tau_R, tau_L)`` [N m] for the speed errors [rad/s], saturated at ``limit``.

        The integrators advance by ``dt`` [s] unless that would deepen a saturation.
        """
        out = [0.0, 0.0]
        for i in range(2):
            e = errors[i]
            trial = self.integral[i] + dt * e
            u = self.kp * e + self.ki * trial
            if -limit <= u <= limit or (u > limit and e < 0.0) or (u < -limit and e > 0.0):
                self.integral[i] = trial
            else:
                u = self.kp * e + self.ki * self.integral[i]
            out[i] = limit if u > limit else (-limit if u < -limit else u)
        return out[0], out[1]
