"""
Slip-aware dynamics of the differential-drive WMR (DESIGN 2.2, 2.3, 2.6).

The plant state is the tuple ``(x, y, psi, phi_R, phi_L, w_R, w_L)``: pose of the
axle midpoint M in the odom frame [m, m, rad], wheel angles [rad] and wheel
angular velocities [rad/s]. The slip velocities are functions of the state and
time (``wmr_sim.slip``), so they need no state of their own.

With ``PlantParams.traction`` set, the friction-limited tyre model of
``wmr_sim.traction_model`` replaces the kinematic slip models: the state has ten entries, the
body twist ``(chi, eta_dot, omega)`` of M appended as free states (DESIGN 2.6).

Dynamics, with ``v = [w_R, w_L]``::

    Mbar v_dot + Q delta_ddot + G eta_ddot + h + tau_d = tau

and the slip accelerations affine in ``v_dot`` give one 2x2 linear system,
solved in closed form.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple, Optional, Sequence, Tuple

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.robot import RobotParams
from wmr_sim.slip import evaluate_slip, SlipParams
from wmr_sim.traction_model import evaluate_traction, TRACTION_STATE_SIZE
from wmr_sim.tyre import ContactParams

__all__ = ['PlantParams', 'PlantEval', 'derivative', 'evaluate', 'body_twist',
           'STATE_SIZE', 'TRACTION_STATE_SIZE']

STATE_SIZE = 7


@dataclass(frozen=True)
class PlantParams:
    """
    Everything the plant's dynamics depend on.

    ``traction`` is None for the kinematic slip models (DESIGN 2.4, the paper's model) and the
    wheel-floor contact for the traction model (DESIGN 2.6, 10-entry state); with traction the
    ``slip`` section is not used.
    """

    robot: RobotParams = field(default_factory=RobotParams)
    slip: SlipParams = field(default_factory=SlipParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    traction: Optional[ContactParams] = None


class PlantEval(NamedTuple):
    """
    One evaluation of the dynamics with the quantities evaluation needs.

    All in SI units; ``state_dot`` is the derivative of the state (7 or 10 entries). The
    ground speed of wheel i's contact point is ``r w_i + delta_dot_i``.
    """

    state_dot: Tuple[float, ...]
    delta_dot_R: float
    delta_dot_L: float
    eta_dot: float
    chi: float
    omega: float
    chi_dot: float
    omega_dot: float
    eta_ddot: float
    tau_d_R: float
    tau_d_L: float


def evaluate(t: float, state: Sequence[float], tau: Sequence[float], p: PlantParams) -> PlantEval:
    """
    Evaluate the dynamics at ``(t, state)`` under wheel torque ``tau``.

    Parameters
    ----------
    t : float
        Time [s].
    state : sequence of 7 floats (10 with traction)
        ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` (``+ (chi, eta_dot, omega)``).
    tau : sequence of 2 floats
        Wheel torques ``[tau_R, tau_L]`` [N m].
    p : PlantParams
        The plant's parameters.

    Returns
    -------
    PlantEval

    """
    if p.traction is not None:
        return PlantEval(*evaluate_traction(t, state, tau, p.robot, p.traction, p.disturbance))
    rb = p.robot
    r = rb.r
    b = rb.b
    x, y, psi, _, _, w_R, w_L = state
    (dd_R, dd_L, eta_dot, A_R, A_L, bd_R, bd_L,
     ae_R, ae_L, ce) = evaluate_slip(t, x, y, psi, w_R, w_L, r, b, p.slip)
    tdR, tdL = disturbance_torque(t, p.disturbance)

    ground_R = r * w_R + dd_R
    ground_L = r * w_L + dd_L
    chi = 0.5 * (ground_R + ground_L)
    omega = (ground_R - ground_L) / (2.0 * b)

    # h = (r omega / 2b) [a m_G s_L - b m eta_dot, -a m_G s_R - b m eta_dot]
    k = r * omega / (2.0 * b)
    amg = rb.a * rb.m_G
    bm = b * rb.m * eta_dot
    h_R = k * (amg * ground_L - bm)
    h_L = k * (-amg * ground_R - bm)

    # (Mbar + Q diag(A) + G a_eta^T) v_dot = tau - tau_d - h - Q b_delta - G c_eta
    m11, m12, q1, q2, g = rb.m11, rb.m12, rb.Q1, rb.Q2, rb.G
    a11 = m11 + q1 * A_R + g * ae_R
    a12 = m12 + q2 * A_L + g * ae_L
    a21 = m12 + q2 * A_R - g * ae_R
    a22 = m11 + q1 * A_L - g * ae_L
    r1 = tau[0] - tdR - h_R - (q1 * bd_R + q2 * bd_L) - g * ce
    r2 = tau[1] - tdL - h_L - (q2 * bd_R + q1 * bd_L) + g * ce
    det = a11 * a22 - a12 * a21
    wd_R = (a22 * r1 - a12 * r2) / det
    wd_L = (a11 * r2 - a21 * r1) / det

    c = math.cos(psi)
    s = math.sin(psi)
    gd_R = r * wd_R + A_R * wd_R + bd_R
    gd_L = r * wd_L + A_L * wd_L + bd_L
    state_dot = (chi * c - eta_dot * s, chi * s + eta_dot * c, omega, w_R, w_L, wd_R, wd_L)
    return PlantEval(
        state_dot, dd_R, dd_L, eta_dot, chi, omega,
        0.5 * (gd_R + gd_L), (gd_R - gd_L) / (2.0 * b),
        ae_R * wd_R + ae_L * wd_L + ce, tdR, tdL)


def derivative(t: float, state: Sequence[float], tau: Sequence[float],
               p: PlantParams) -> Tuple[float, ...]:
    """State derivative ``f(t, x, u, params)`` (7- or 10-tuple), see :func:`evaluate`."""
    return evaluate(t, state, tau, p).state_dot


def body_twist(t: float, state: Sequence[float], p: PlantParams) -> Tuple[float, float, float]:
    """
    Twist of M in the body frame ``(chi, eta_dot, omega)`` [m/s, m/s, rad/s].

    This is what a fused odometry reports: the true motion, slip included. With traction the
    twist is the state's last three entries (DESIGN 2.6).
    """
    if p.traction is not None:
        return state[7], state[8], state[9]
    rb = p.robot
    x, y, psi, _, _, w_R, w_L = state
    dd_R, dd_L, eta_dot = evaluate_slip(t, x, y, psi, w_R, w_L, rb.r, rb.b, p.slip)[:3]
    ground_R = rb.r * w_R + dd_R
    ground_L = rb.r * w_L + dd_L
    return 0.5 * (ground_R + ground_L), eta_dot, (ground_R - ground_L) / (2.0 * rb.b)
