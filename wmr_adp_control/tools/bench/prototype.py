"""
The plain numpy prototype of plant + controller: the baseline of ``bench sim`` (DESIGN 20).

What a first sketch of the closed loop looks like: the plant's dynamics in their matrix form
(DESIGN 2.3) with numpy arrays and ``np.linalg.solve``, RK4 on arrays, and the DOB + ADP law
of :class:`wmr_adp_control.reference_numpy.NumpyDobAdp` (matrices and ``@`` throughout). The
slip and disturbance models are the project's own (plain floats), so the prototype simulates
the same floor. Its speed is the reference the simulator is measured against; its plant is
also an independent implementation of DESIGN 2.3 that the tests hold the model to.
"""
from __future__ import annotations

import math
import time
from typing import Dict, Sequence

import numpy as np

from wmr_adp_control.config import Scenario
from wmr_adp_control.controllers.interface import Measurement
from wmr_adp_control.reference_numpy import NumpyDobAdp
from wmr_adp_control.trajectories import reference
from wmr_sim.disturbance import disturbance_torque
from wmr_sim.model import PlantParams
from wmr_sim.slip import evaluate_slip

__all__ = ['matrix_rates', 'run_prototype']


def matrix_rates(t: float, s: np.ndarray, tau: Sequence[float], p: PlantParams):
    """
    Return ``(state_dot, (chi, eta_dot, omega))`` of DESIGN 2.3 in matrix form.

    ``(Mbar + Q diag(A) + G a_eta^T) v_dot = tau - tau_d - h - Q b_delta - G c_eta`` with
    ``Q = [[Q1, Q2], [Q2, Q1]]`` and ``G = (a m_G r / 2b) [1, -1]``, solved with numpy.
    """
    rb = p.robot
    r, b = rb.r, rb.b
    x, y, psi, _, _, w_R, w_L = s
    dd_R, dd_L, eta_dot, A_R, A_L, bd_R, bd_L, ae_R, ae_L, ce = evaluate_slip(
        t, x, y, psi, w_R, w_L, r, b, p.slip)
    ground = r * np.array([w_R, w_L]) + np.array([dd_R, dd_L])
    chi = 0.5 * (ground[0] + ground[1])
    omega = (ground[0] - ground[1]) / (2.0 * b)
    mbar = np.array([[rb.m11, rb.m12], [rb.m12, rb.m11]])
    q = np.array([[rb.Q1, rb.Q2], [rb.Q2, rb.Q1]])
    g = np.array([rb.G, -rb.G])
    h = (r * omega / (2.0 * b)) * np.array([rb.a * rb.m_G * ground[1] - b * rb.m * eta_dot,
                                            -rb.a * rb.m_G * ground[0] - b * rb.m * eta_dot])
    lhs = mbar + q @ np.diag([A_R, A_L]) + np.outer(g, [ae_R, ae_L])
    rhs = (np.asarray(tau, float) - np.array(disturbance_torque(t, p.disturbance)) - h
           - q @ np.array([bd_R, bd_L]) - g * ce)
    v_dot = np.linalg.solve(lhs, rhs)
    c, sn = math.cos(psi), math.sin(psi)
    rates = np.array([chi * c - eta_dot * sn, chi * sn + eta_dot * c, omega, w_R, w_L,
                      v_dot[0], v_dot[1]])
    return rates, (chi, eta_dot, omega)


def _rk4(t: float, s: np.ndarray, tau, dt: float, p: PlantParams) -> np.ndarray:
    k1 = matrix_rates(t, s, tau, p)[0]
    k2 = matrix_rates(t + 0.5 * dt, s + 0.5 * dt * k1, tau, p)[0]
    k3 = matrix_rates(t + 0.5 * dt, s + 0.5 * dt * k2, tau, p)[0]
    k4 = matrix_rates(t + dt, s + dt * k3, tau, p)[0]
    return s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def run_prototype(sc: Scenario, duration: float) -> Dict[str, float]:
    """
    Run the prototype on the scenario's floor, robot and reference; return speed and error.

    Perfect measurements, the plant armed from ``t = 0``, control at ``rate_hz``, RK4 at
    ``integration_rate_hz``. Returns ``wall_s``, ``real_time_factor``, ``cpu_s``,
    ``real_time_factor_cpu`` and the RMS position error ``rms_position_error_m`` over the
    second half.
    """
    cp = sc.controller.params
    p = sc.plant.params
    dt = 1.0 / cp.rate_hz
    sub = sc.plant.substeps(dt)
    h = dt / sub
    ctrl = NumpyDobAdp(cp)
    s = np.array(sc.plant.initial_state(), dtype=float)
    tau = (0.0, 0.0)
    steps = int(round(duration / dt))
    errors = []
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        t = k * dt
        _, (chi, eta_dot, omega) = matrix_rates(t, s, tau, p)
        ref = reference(t, sc.trajectory.params)
        meas = Measurement(float(s[0]), float(s[1]), float(s[2]), chi, eta_dot, omega,
                           float(s[5]), float(s[6]))
        tau = ctrl.step(t, meas, ref)
        if t >= 0.5 * duration:
            errors.append(math.hypot(ref.x - s[0], ref.y - s[1]))
        for i in range(sub):
            s = _rk4(t + i * h, s, tau, h, p)
        if not np.all(np.isfinite(s)):
            break
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {'simulated_s': duration, 'wall_s': wall, 'real_time_factor': duration / wall,
            'cpu_s': cpu, 'real_time_factor_cpu': duration / cpu if cpu > 0 else float('nan'),
            'rms_position_error_m': float(np.sqrt(np.mean(np.square(errors))))
            if errors else float('nan')}
