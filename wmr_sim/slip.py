"""
Wheel-slip models (DESIGN 2.4).

Slip velocities are models of the floor, not free inputs. Every model returns
the slip velocities and their time derivatives written as functions that are
affine in the wheel accelerations ``v_dot = [w_dot_R, w_dot_L]``::

    delta_ddot_i = A_i * w_dot_i + b_i          (longitudinal, wheel i)
    eta_ddot     = aR * w_dot_R + aL * w_dot_L + c

so the plant solves one 2x2 linear system per derivative evaluation.

The components compose: a uniform slip ratio plus a slippery patch (smooth
logistic edges, optionally switched on for a time window) plus exogenous
sinusoids for the longitudinal slip; a lateral skid gain (uniform and inside the
patch) plus an exogenous sinusoid for the lateral slip.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

__all__ = ['SlipParams', 'evaluate_slip', 'logistic', 'patch_factor', 'time_window']

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SlipParams:
    """
    Floor model.

    Parameters
    ----------
    ratio_R, ratio_L : float
        Uniform slip ratio of each wheel, ``delta_dot_i = -s_i r w_i``, in [0, 1].
    patch_enabled : bool
        Whether the rectangular slippery patch exists.
    patch_x, patch_y : tuple of float
        Patch extent ``(min, max)`` in the odom frame [m].
    patch_edge_width : float
        Width of the logistic edge [m] (> 0; smaller is sharper).
    patch_ratio : float
        Extra slip ratio inside the patch; ``ratio + patch_ratio <= 1``.
    patch_lateral_gain : float
        Extra lateral skid gain inside the patch [1/(rad/s)].
    patch_active_from_s, patch_active_until_s, patch_time_ramp_s : float
        Time window in which the patch is slippery, with logistic ramps [s].
    lateral_gain : float
        Uniform lateral skid gain ``c_lat``: ``eta_dot = -c_lat * chi * omega`` [s].
    exo_delta_amplitude : tuple of float
        Amplitude of the exogenous longitudinal slip velocity per wheel [m/s].
    exo_delta_frequency_hz : float
    exo_delta_phase : tuple of float
        Phase per wheel [rad].
    exo_eta_amplitude : float
        Amplitude of the exogenous lateral slip velocity [m/s].
    exo_eta_frequency_hz, exo_eta_phase : float

    """

    ratio_R: float = 0.0
    ratio_L: float = 0.0
    patch_enabled: bool = False
    patch_x: Tuple[float, float] = (-1.0, 1.0)
    patch_y: Tuple[float, float] = (-1.0, 1.0)
    patch_edge_width: float = 0.05
    patch_ratio: float = 0.0
    patch_lateral_gain: float = 0.0
    patch_active_from_s: float = -1.0e9
    patch_active_until_s: float = 1.0e9
    patch_time_ramp_s: float = 0.1
    lateral_gain: float = 0.0
    exo_delta_amplitude: Tuple[float, float] = (0.0, 0.0)
    exo_delta_frequency_hz: float = 0.0
    exo_delta_phase: Tuple[float, float] = (0.0, 0.0)
    exo_eta_amplitude: float = 0.0
    exo_eta_frequency_hz: float = 0.0
    exo_eta_phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ('ratio_R', 'ratio_L'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'slip.{name} must lie in [0, 1], got {value!r}')
        if self.patch_enabled:
            if not 0.0 <= self.patch_ratio <= 1.0:
                raise ValueError(f'slip.patch.ratio must lie in [0, 1], got {self.patch_ratio!r}')
            if max(self.ratio_R, self.ratio_L) + self.patch_ratio > 1.0:
                raise ValueError('slip.ratio + slip.patch.ratio must not exceed 1 (full slip)')
            if not self.patch_edge_width > 0.0:
                raise ValueError('slip.patch.edge_width must be > 0')
            if not self.patch_time_ramp_s > 0.0:
                raise ValueError('slip.patch.time_ramp_s must be > 0')
            if not (self.patch_x[0] < self.patch_x[1] and self.patch_y[0] < self.patch_y[1]):
                raise ValueError('slip.patch.x and slip.patch.y must be [min, max] with min < max')


def logistic(u: float) -> float:
    """Overflow-safe logistic function 1 / (1 + exp(-u))."""
    if u >= 0.0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


def patch_factor(px: float, py: float, p: SlipParams) -> Tuple[float, float, float]:
    """
    Smooth indicator of the patch at ``(px, py)`` and its gradient.

    Returns
    -------
    (P, dP/dx, dP/dy) : tuple of float
        P in [0, 1]: a product of four logistic edges.

    """
    w = p.patch_edge_width
    sxa = logistic((px - p.patch_x[0]) / w)
    sxb = logistic((p.patch_x[1] - px) / w)
    sya = logistic((py - p.patch_y[0]) / w)
    syb = logistic((p.patch_y[1] - py) / w)
    value = sxa * sxb * sya * syb
    # d ln(sigma(u))/du = 1 - sigma(u)
    return (value, value * ((1.0 - sxa) - (1.0 - sxb)) / w,
            value * ((1.0 - sya) - (1.0 - syb)) / w)


def time_window(t: float, p: SlipParams) -> Tuple[float, float]:
    """Smooth time window of the patch and its time derivative."""
    tr = p.patch_time_ramp_s
    sa = logistic((t - p.patch_active_from_s) / tr)
    sb = logistic((p.patch_active_until_s - t) / tr)
    value = sa * sb
    return value, value * ((1.0 - sa) - (1.0 - sb)) / tr


def evaluate_slip(t: float, x: float, y: float, psi: float, w_R: float, w_L: float,
                  r: float, b: float, p: SlipParams) -> Tuple[float, ...]:
    """
    Slip velocities and their affine-in-``v_dot`` derivatives.

    Parameters
    ----------
    t : float
        Time [s].
    x, y, psi : float
        Pose of M in the odom frame [m, m, rad].
    w_R, w_L : float
        Wheel angular velocities [rad/s].
    r, b : float
        Wheel radius and half axle [m].
    p : SlipParams
        The floor model.

    Returns
    -------
    tuple of 10 floats
        ``(dd_R, dd_L, eta_dot, A_R, A_L, b_R, b_L, a_eta_R, a_eta_L, c_eta)`` with
        ``delta_ddot_i = A_i w_dot_i + b_i`` and
        ``eta_ddot = a_eta_R w_dot_R + a_eta_L w_dot_L + c_eta``. SI units.

    """
    c = math.cos(psi)
    s = math.sin(psi)
    s_R = p.ratio_R
    s_L = p.ratio_L
    sdot_R = 0.0
    sdot_L = 0.0
    lat = p.lateral_gain
    # Patch factors; their velocities need the motion of M, computed below.
    if p.patch_enabled:
        win, win_dot = time_window(t, p)
        # Contact points: the right wheel is at -b along the body y axis.
        pR, gRx, gRy = patch_factor(x + b * s, y - b * c, p)
        pL, gLx, gLy = patch_factor(x - b * s, y + b * c, p)
        pM, gMx, gMy = patch_factor(x, y, p)
        s_R += p.patch_ratio * pR * win
        s_L += p.patch_ratio * pL * win
        lat += p.patch_lateral_gain * pM * win

    # Longitudinal slip velocity and the wheel-ground speeds.
    dd_R = -s_R * r * w_R
    dd_L = -s_L * r * w_L
    ex_R_dot = ex_L_dot = 0.0
    if p.exo_delta_frequency_hz > 0.0 or p.exo_delta_amplitude[0] or p.exo_delta_amplitude[1]:
        om = _TWO_PI * p.exo_delta_frequency_hz
        ph_R = om * t + p.exo_delta_phase[0]
        ph_L = om * t + p.exo_delta_phase[1]
        dd_R += p.exo_delta_amplitude[0] * math.sin(ph_R)
        dd_L += p.exo_delta_amplitude[1] * math.sin(ph_L)
        ex_R_dot = p.exo_delta_amplitude[0] * om * math.cos(ph_R)
        ex_L_dot = p.exo_delta_amplitude[1] * om * math.cos(ph_L)
    ground_R = r * w_R + dd_R
    ground_L = r * w_L + dd_L
    chi = 0.5 * (ground_R + ground_L)
    omega = (ground_R - ground_L) / (2.0 * b)

    # Lateral slip velocity of M (slides outward in turns for lat > 0).
    eta_dot = -lat * chi * omega
    exo_eta_dot = 0.0
    if p.exo_eta_amplitude:
        om = _TWO_PI * p.exo_eta_frequency_hz
        ph = om * t + p.exo_eta_phase
        eta_dot += p.exo_eta_amplitude * math.sin(ph)
        exo_eta_dot = p.exo_eta_amplitude * om * math.cos(ph)

    lat_dot = 0.0
    if p.patch_enabled:
        vx = chi * c - eta_dot * s
        vy = chi * s + eta_dot * c
        # Contact-point velocities: M_dot -/+ b omega [cos psi, sin psi] ... sign by side.
        vRx = vx + b * omega * c
        vRy = vy + b * omega * s
        vLx = vx - b * omega * c
        vLy = vy - b * omega * s
        k = p.patch_ratio
        sdot_R = k * ((gRx * vRx + gRy * vRy) * win + pR * win_dot)
        sdot_L = k * ((gLx * vLx + gLy * vLy) * win + pL * win_dot)
        lat_dot = p.patch_lateral_gain * ((gMx * vx + gMy * vy) * win + pM * win_dot)

    A_R = -s_R * r
    A_L = -s_L * r
    b_R = -sdot_R * r * w_R + ex_R_dot
    b_L = -sdot_L * r * w_L + ex_L_dot
    # ground_i_dot = r (1 - s_i) w_dot_i + b_i; chi_dot and omega_dot follow.
    g_R = r * (1.0 - s_R)
    g_L = r * (1.0 - s_L)
    a_eta_R = -lat * g_R * (0.5 * omega + chi / (2.0 * b))
    a_eta_L = -lat * g_L * (0.5 * omega - chi / (2.0 * b))
    c_eta = (-lat * (0.5 * omega * (b_R + b_L) + chi * (b_R - b_L) / (2.0 * b))
             - lat_dot * chi * omega + exo_eta_dot)
    return dd_R, dd_L, eta_dot, A_R, A_L, b_R, b_L, a_eta_R, a_eta_L, c_eta
