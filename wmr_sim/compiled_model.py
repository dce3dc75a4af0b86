"""
The kinematic-slip plant compiled with numba: one derivative, one evaluation, one period of RK4.

The same equations as :mod:`wmr_sim.model`, :mod:`wmr_sim.slip` and
:mod:`wmr_sim.disturbance` (DESIGN 2.2-2.4), written over a flat parameter vector so that
numba can compile them (DESIGN 20). The pure-Python modules stay the readable reference and
the test oracle (``test/unit/test_compiled_model.py``); the operations are in the same order,
so the two agree to the last bit or within a few ulps.

The traction model (DESIGN 2.6) is not compiled: :func:`compiled_dynamics` returns None for it
and callers fall back to the Python model.

Compiled functions are cached on disk (``cache=True``): the first import after an install
compiles them (a few seconds; ``make build`` does it once, :func:`warm_up`), later processes
load them.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Optional, Sequence, Tuple

from numba import njit
import numpy as np

from wmr_sim.model import PlantEval, PlantParams

__all__ = ['CompiledDynamics', 'compiled_dynamics', 'pack', 'warm_up']

# Layout of the parameter vector (pack()).
(_R, _B, _A, _MG, _M, _M11, _M12, _Q1, _Q2, _G,
 _RATIO_R, _RATIO_L, _PATCH, _PX0, _PX1, _PY0, _PY1, _PW, _PRATIO, _PLAT, _PFROM, _PUNTIL,
 _PRAMP, _LAT, _EXD0, _EXD1, _EXDF, _EXDP0, _EXDP1, _EXE, _EXEF, _EXEP,
 _C0, _C1, _STEPT, _STEP0, _STEP1, _SIN0, _SIN1, _SINF, _SINP0, _SINP1, _NOISE) = range(43)
_SIZE = 43

_TWO_PI = 2.0 * math.pi


def pack(p: PlantParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the parameter vector and the noise table of the kinematic-slip model ``p``.

    The noise table is ``(2, n, 3)``: per wheel, the (amplitude, angular frequency, phase) of
    each component of the disturbance's band-limited noise (``n = 0`` without noise).
    """
    rb, s, d = p.robot, p.slip, p.disturbance
    v = np.zeros(_SIZE)
    v[_R], v[_B], v[_A], v[_MG], v[_M] = rb.r, rb.b, rb.a, rb.m_G, rb.m
    v[_M11], v[_M12], v[_Q1], v[_Q2], v[_G] = rb.m11, rb.m12, rb.Q1, rb.Q2, rb.G
    v[_RATIO_R], v[_RATIO_L] = s.ratio_R, s.ratio_L
    v[_PATCH] = 1.0 if s.patch_enabled else 0.0
    v[_PX0], v[_PX1], v[_PY0], v[_PY1] = s.patch_x[0], s.patch_x[1], s.patch_y[0], s.patch_y[1]
    v[_PW], v[_PRATIO], v[_PLAT] = s.patch_edge_width, s.patch_ratio, s.patch_lateral_gain
    v[_PFROM], v[_PUNTIL], v[_PRAMP] = (s.patch_active_from_s, s.patch_active_until_s,
                                        s.patch_time_ramp_s)
    v[_LAT] = s.lateral_gain
    v[_EXD0], v[_EXD1], v[_EXDF] = (s.exo_delta_amplitude[0], s.exo_delta_amplitude[1],
                                    s.exo_delta_frequency_hz)
    v[_EXDP0], v[_EXDP1] = s.exo_delta_phase
    v[_EXE], v[_EXEF], v[_EXEP] = s.exo_eta_amplitude, s.exo_eta_frequency_hz, s.exo_eta_phase
    v[_C0], v[_C1] = d.constant
    v[_STEPT], v[_STEP0], v[_STEP1] = d.step_time_s, d.step_value[0], d.step_value[1]
    v[_SIN0], v[_SIN1], v[_SINF] = d.sine_amplitude[0], d.sine_amplitude[1], d.sine_frequency_hz
    v[_SINP0], v[_SINP1] = d.sine_phase
    noise = np.array(d._noise, dtype=float).reshape(2, -1, 3) if d._noise else np.zeros((2, 0, 3))
    v[_NOISE] = 1.0 if d._noise else 0.0
    return v, np.ascontiguousarray(noise)


@njit(cache=True)
def _logistic(u):
    if u >= 0.0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


@njit(cache=True)
def _patch_factor(px, py, v):
    w = v[_PW]
    sxa = _logistic((px - v[_PX0]) / w)
    sxb = _logistic((v[_PX1] - px) / w)
    sya = _logistic((py - v[_PY0]) / w)
    syb = _logistic((v[_PY1] - py) / w)
    value = sxa * sxb * sya * syb
    return (value, value * ((1.0 - sxa) - (1.0 - sxb)) / w,
            value * ((1.0 - sya) - (1.0 - syb)) / w)


@njit(cache=True)
def _disturbance(t, v, noise):
    d_R = v[_C0]
    d_L = v[_C1]
    if t >= v[_STEPT]:
        d_R += v[_STEP0]
        d_L += v[_STEP1]
    if v[_SINF] > 0.0:
        om = _TWO_PI * v[_SINF] * t
        d_R += v[_SIN0] * math.sin(om + v[_SINP0])
        d_L += v[_SIN1] * math.sin(om + v[_SINP1])
    if v[_NOISE] != 0.0:
        for i in range(noise.shape[1]):
            d_R += noise[0, i, 0] * math.sin(noise[0, i, 1] * t + noise[0, i, 2])
        for i in range(noise.shape[1]):
            d_L += noise[1, i, 0] * math.sin(noise[1, i, 1] * t + noise[1, i, 2])
    return d_R, d_L


@njit(cache=True)
def _evaluate(t, x, y, psi, w_R, w_L, tau_R, tau_L, v, noise):
    """Return the 7 state rates and the evaluation quantities (see PlantEval)."""
    r = v[_R]
    b = v[_B]
    # --- evaluate_slip (wmr_sim.slip) ---
    c = math.cos(psi)
    s = math.sin(psi)
    s_R = v[_RATIO_R]
    s_L = v[_RATIO_L]
    sdot_R = 0.0
    sdot_L = 0.0
    lat = v[_LAT]
    patch = v[_PATCH] != 0.0
    win = win_dot = 0.0
    pR = gRx = gRy = pL = gLx = gLy = pM = gMx = gMy = 0.0
    if patch:
        tr = v[_PRAMP]
        sa = _logistic((t - v[_PFROM]) / tr)
        sb = _logistic((v[_PUNTIL] - t) / tr)
        win = sa * sb
        win_dot = win * ((1.0 - sa) - (1.0 - sb)) / tr
        pR, gRx, gRy = _patch_factor(x + b * s, y - b * c, v)
        pL, gLx, gLy = _patch_factor(x - b * s, y + b * c, v)
        pM, gMx, gMy = _patch_factor(x, y, v)
        s_R += v[_PRATIO] * pR * win
        s_L += v[_PRATIO] * pL * win
        lat += v[_PLAT] * pM * win
    dd_R = -s_R * r * w_R
    dd_L = -s_L * r * w_L
    ex_R_dot = ex_L_dot = 0.0
    if v[_EXDF] > 0.0 or v[_EXD0] != 0.0 or v[_EXD1] != 0.0:
        om = _TWO_PI * v[_EXDF]
        ph_R = om * t + v[_EXDP0]
        ph_L = om * t + v[_EXDP1]
        dd_R += v[_EXD0] * math.sin(ph_R)
        dd_L += v[_EXD1] * math.sin(ph_L)
        ex_R_dot = v[_EXD0] * om * math.cos(ph_R)
        ex_L_dot = v[_EXD1] * om * math.cos(ph_L)
    ground_R = r * w_R + dd_R
    ground_L = r * w_L + dd_L
    chi = 0.5 * (ground_R + ground_L)
    omega = (ground_R - ground_L) / (2.0 * b)
    eta_dot = -lat * chi * omega
    exo_eta_dot = 0.0
    if v[_EXE] != 0.0:
        om = _TWO_PI * v[_EXEF]
        ph = om * t + v[_EXEP]
        eta_dot += v[_EXE] * math.sin(ph)
        exo_eta_dot = v[_EXE] * om * math.cos(ph)
    lat_dot = 0.0
    if patch:
        vx = chi * c - eta_dot * s
        vy = chi * s + eta_dot * c
        vRx = vx + b * omega * c
        vRy = vy + b * omega * s
        vLx = vx - b * omega * c
        vLy = vy - b * omega * s
        k = v[_PRATIO]
        sdot_R = k * ((gRx * vRx + gRy * vRy) * win + pR * win_dot)
        sdot_L = k * ((gLx * vLx + gLy * vLy) * win + pL * win_dot)
        lat_dot = v[_PLAT] * ((gMx * vx + gMy * vy) * win + pM * win_dot)
    A_R = -s_R * r
    A_L = -s_L * r
    bd_R = -sdot_R * r * w_R + ex_R_dot
    bd_L = -sdot_L * r * w_L + ex_L_dot
    g_R = r * (1.0 - s_R)
    g_L = r * (1.0 - s_L)
    ae_R = -lat * g_R * (0.5 * omega + chi / (2.0 * b))
    ae_L = -lat * g_L * (0.5 * omega - chi / (2.0 * b))
    ce = (-lat * (0.5 * omega * (bd_R + bd_L) + chi * (bd_R - bd_L) / (2.0 * b))
          - lat_dot * chi * omega + exo_eta_dot)
    # --- evaluate (wmr_sim.model) ---
    tdR, tdL = _disturbance(t, v, noise)
    # chi and omega are recomputed there from the same ground speeds: the same values.
    kk = r * omega / (2.0 * b)
    amg = v[_A] * v[_MG]
    bm = b * v[_M] * eta_dot
    h_R = kk * (amg * ground_L - bm)
    h_L = kk * (-amg * ground_R - bm)
    m11 = v[_M11]
    m12 = v[_M12]
    q1 = v[_Q1]
    q2 = v[_Q2]
    g = v[_G]
    a11 = m11 + q1 * A_R + g * ae_R
    a12 = m12 + q2 * A_L + g * ae_L
    a21 = m12 + q2 * A_R - g * ae_R
    a22 = m11 + q1 * A_L - g * ae_L
    r1 = tau_R - tdR - h_R - (q1 * bd_R + q2 * bd_L) - g * ce
    r2 = tau_L - tdL - h_L - (q2 * bd_R + q1 * bd_L) + g * ce
    det = a11 * a22 - a12 * a21
    wd_R = (a22 * r1 - a12 * r2) / det
    wd_L = (a11 * r2 - a21 * r1) / det
    gd_R = r * wd_R + A_R * wd_R + bd_R
    gd_L = r * wd_L + A_L * wd_L + bd_L
    return ((chi * c - eta_dot * s, chi * s + eta_dot * c, omega, w_R, w_L, wd_R, wd_L),
            (dd_R, dd_L, eta_dot, chi, omega, 0.5 * (gd_R + gd_L), (gd_R - gd_L) / (2.0 * b),
             ae_R * wd_R + ae_L * wd_L + ce, tdR, tdL))


@njit(cache=True)
def _rates(t, s, tau_R, tau_L, v, noise):
    return _evaluate(t, s[0], s[1], s[2], s[5], s[6], tau_R, tau_L, v, noise)[0]


@njit(cache=True)
def _integrate(t, s0, tau_R, tau_L, duration, substeps, v, noise):
    """RK4 over ``duration`` in ``substeps`` equal steps, torque held (wmr_sim.integrator)."""
    dt = duration / substeps
    s = s0
    for i in range(substeps):
        ti = t + i * dt
        h = 0.5 * dt
        k1 = _rates(ti, s, tau_R, tau_L, v, noise)
        s2 = (s[0] + h * k1[0], s[1] + h * k1[1], s[2] + h * k1[2], s[3] + h * k1[3],
              s[4] + h * k1[4], s[5] + h * k1[5], s[6] + h * k1[6])
        k2 = _rates(ti + h, s2, tau_R, tau_L, v, noise)
        s3 = (s[0] + h * k2[0], s[1] + h * k2[1], s[2] + h * k2[2], s[3] + h * k2[3],
              s[4] + h * k2[4], s[5] + h * k2[5], s[6] + h * k2[6])
        k3 = _rates(ti + h, s3, tau_R, tau_L, v, noise)
        s4 = (s[0] + dt * k3[0], s[1] + dt * k3[1], s[2] + dt * k3[2], s[3] + dt * k3[3],
              s[4] + dt * k3[4], s[5] + dt * k3[5], s[6] + dt * k3[6])
        k4 = _rates(ti + dt, s4, tau_R, tau_L, v, noise)
        w = dt / 6.0
        s = (s[0] + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
             s[1] + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
             s[2] + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
             s[3] + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
             s[4] + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
             s[5] + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
             s[6] + w * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]))
    return s


class CompiledDynamics(NamedTuple):
    """
    The compiled model of one :class:`~wmr_sim.model.PlantParams` (kinematic slip).

    ``integrate`` and ``evaluate`` have the contracts of :func:`wmr_sim.integrator.integrate`
    and :func:`wmr_sim.model.evaluate` without the parameters argument.
    """

    vector: np.ndarray
    noise: np.ndarray

    def integrate(self, t: float, state: Sequence[float], tau: Sequence[float],
                  duration: float, substeps: int) -> Tuple[float, ...]:
        """Integrate ``duration`` [s] in ``substeps`` RK4 steps with ``tau`` [N m] held."""
        return _integrate(t, tuple(state), float(tau[0]), float(tau[1]), duration, substeps,
                          self.vector, self.noise)

    def evaluate(self, t: float, state: Sequence[float], tau: Sequence[float]) -> PlantEval:
        """Evaluate the dynamics at ``(t, state)`` under ``tau`` (see wmr_sim.model.evaluate)."""
        rates, q = _evaluate(t, state[0], state[1], state[2], state[5], state[6],
                             float(tau[0]), float(tau[1]), self.vector, self.noise)
        return PlantEval(rates, *q)


def compiled_dynamics(p: PlantParams) -> Optional[CompiledDynamics]:
    """
    Return the compiled model of ``p``, its kernels loaded; None for the traction model.

    The traction model (DESIGN 2.6) is not compiled.
    """
    if p.traction is not None:
        return None
    model = CompiledDynamics(*pack(p))
    # Load the kernels now (numba's first call initialises LLVM, about 0.4 s), not in the
    # plant's first step.
    model.integrate(0.0, (0.0,) * 7, (0.0, 0.0), 1e-3, 1)
    model.evaluate(0.0, (0.0,) * 7, (0.0, 0.0))
    return model


def warm_up() -> None:
    """Compile (or load from the cache) every compiled function once."""
    compiled_dynamics(PlantParams())      # builds and calls both kernels
