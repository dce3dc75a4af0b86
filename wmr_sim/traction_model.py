"""
Dynamics of the WMR on friction-limited tyres (DESIGN 2.6).

The state extends the kinematic model's seven entries by the body twist of M as free states:
``(x, y, psi, phi_R, phi_L, w_R, w_L, chi, eta_dot, omega)`` [m, m, rad, rad, rad, rad/s,
rad/s, m/s, m/s, rad/s]. The contact forces come from the slip curve of ``wmr_sim.tyre``; the
rigid body (mass ``m``, centre of mass ``a m_G / m`` ahead of M, yaw inertia ``I`` about M) and
the two wheels follow Newton-Euler::

    chi_dot = (F_xR + F_xL) / m + omega eta_dot + (a m_G / m) omega^2
    [m, a m_G; a m_G, I] [eta_ddot, omega_dot] = [F_yR + F_yL - m omega chi,
                                                  b (F_xR - F_xL) - a m_G omega chi]
    I_W w_dot_i = tau_i - tau_d_i - r F_xi

Plain floats: this is the plant's hot path when traction is enabled.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.robot import RobotParams
from wmr_sim.tyre import ContactParams, floor_mu, GRAVITY, tyre_force

__all__ = ['TRACTION_STATE_SIZE', 'evaluate_traction', 'wheel_load', 'slip_mobility',
           'required_rate_hz', 'RK4_STEP_LIMIT']

TRACTION_STATE_SIZE = 10

# Largest |lambda| h the integrator may see on the stiffest contact mode. Classical RK4 is
# stable on the negative real axis for |lambda| h < 2.785; 2.0 keeps a margin for the speed
# dependence of the regularised slip (DESIGN 2.6).
RK4_STEP_LIMIT = 2.0


def wheel_load(robot: RobotParams, p: ContactParams) -> float:
    """Return the static normal load on each driven wheel [N]: ``drive_load_fraction m g / 2``."""
    return 0.5 * p.drive_load_fraction * robot.m * GRAVITY


def evaluate_traction(t: float, state: Sequence[float], tau: Sequence[float], rb: RobotParams,
                      p: ContactParams, dist: DisturbanceParams) -> Tuple:
    """
    Evaluate the traction dynamics at ``(t, state)`` under the wheel torque ``tau`` [N m].

    Returns
    -------
    tuple
        The fields of ``wmr_sim.model.PlantEval``: ``(state_dot, delta_dot_R, delta_dot_L,
        eta_dot, chi, omega, chi_dot, omega_dot, eta_ddot, tau_d_R, tau_d_L)``, with the
        longitudinal slip velocity ``delta_dot_i = v_i - r w_i`` (the contact point's forward
        speed ``v_i = chi +- b omega`` minus the wheel's surface speed, DESIGN 2.2).

    """
    r = rb.r
    b = rb.b
    x, y, psi, _, _, w_R, w_L, chi, eta, om = state
    c = math.cos(psi)
    s = math.sin(psi)
    bo = b * om
    v_R = chi + bo
    v_L = chi - bo
    rw_R = r * w_R
    rw_L = r * w_L
    n = 0.5 * p.drive_load_fraction * rb.m * GRAVITY
    v0 = p.regularisation_speed
    # Contact points: the right wheel at -b along the body y axis (DESIGN 2.2).
    mun_R = floor_mu(x + b * s, y - b * c, p) * n
    mun_L = floor_mu(x - b * s, y + b * c, p) * n
    fx_R, fy_R = tyre_force(rw_R - v_R, -eta, max(abs(rw_R), abs(v_R), v0), mun_R, p)
    fx_L, fy_L = tyre_force(rw_L - v_L, -eta, max(abs(rw_L), abs(v_L), v0), mun_L, p)
    tdR, tdL = disturbance_torque(t, dist)

    iw = rb.I_W
    wd_R = (tau[0] - tdR - r * fx_R) / iw
    wd_L = (tau[1] - tdL - r * fx_L) / iw
    m = rb.m
    inertia = rb.I
    mga = rb.a * rb.m_G
    chi_dot = (fx_R + fx_L) / m + om * eta + mga * om * om / m
    f_lat = fy_R + fy_L - m * om * chi
    moment = b * (fx_R - fx_L) - mga * om * chi
    det = m * inertia - mga * mga
    eta_dd = (inertia * f_lat - mga * moment) / det
    om_dot = (m * moment - mga * f_lat) / det
    state_dot = (chi * c - eta * s, chi * s + eta * c, om, w_R, w_L, wd_R, wd_L,
                 chi_dot, eta_dd, om_dot)
    return (state_dot, v_R - rw_R, v_L - rw_L, eta, chi, om, chi_dot, om_dot, eta_dd,
            tdR, tdL)


def slip_mobility(rb: RobotParams) -> float:
    """
    Largest eigenvalue [1/kg] of the map from contact forces to slip accelerations.

    ``J M^-1 J^T`` over the four slip velocities (two along, two across the wheels) splits by
    the left-right symmetry into the common mode ``2/m + r^2/I_W`` and a 2x2 block that couples
    the differential mode with the lateral one (DESIGN 2.6).
    """
    m = rb.m
    mga = rb.a * rb.m_G
    det = m * rb.I - mga * mga
    wheel = rb.r ** 2 / rb.I_W
    common = 2.0 / m + wheel
    d11 = 2.0 * rb.b ** 2 * m / det + wheel
    d22 = 2.0 * rb.I / det
    d12 = -2.0 * rb.b * mga / det
    block = 0.5 * (d11 + d22) + math.hypot(0.5 * (d11 - d22), d12)
    return max(common, block)


def required_rate_hz(rb: RobotParams, p: ContactParams) -> float:
    """
    Lowest RK4 rate [Hz] at which the stiffest contact mode stays within RK4_STEP_LIMIT.

    The slip curve's slope is at most ``B C`` (for ``E`` in [0, 1]), so the contact stiffness
    is at most ``k = mu_max N B C / v0`` [N/(m/s)], reached near standstill; the fastest slip
    mode decays at ``k`` times :func:`slip_mobility`.
    """
    k = p.mu_max * wheel_load(rb, p) * p.shape_B * p.shape_C / p.regularisation_speed
    return k * slip_mobility(rb) / RK4_STEP_LIMIT
