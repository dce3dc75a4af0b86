"""Offline closed loop: plant + trajectory + controller without middleware.

The sequence per control period is the one the ROS graph runs in lockstep
(DESIGN 8): the plant reports its state at ``t_k``, the trajectory its reference
at ``t_k``, the controller computes the torque, and the plant integrates to
``t_{k+1}`` with that torque held. The same algorithm objects serve both.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Callable, Dict, Optional

import numpy as np

from wmr_adp_control.config import Scenario
from wmr_adp_control.controllers import Measurement, make_controller, wrap_angle
from wmr_adp_control.tracking import lumped_disturbance
from wmr_adp_control.trajectories import reference
from wmr_sim.integrator import rk4_step
from wmr_sim.model import evaluate

__all__ = ["run_closed_loop", "measure", "LOG_FIELDS"]

# Columns of the run log (one row per control step); 'W' is 10 columns.
LOG_FIELDS = ("t", "x", "y", "psi", "ref_x", "ref_y", "ref_theta", "x1_1", "x1_2", "x2_1", "x2_2",
              "position_error", "heading_error", "tau_R", "tau_L", "d_hat_1", "d_hat_2",
              "d_true_1", "d_true_2", "chi", "eta_dot", "omega", "ref_v", "ref_omega",
              "delta_dot_R", "delta_dot_L", "tau_d_R", "tau_d_L", "e1", "e2")


def measure(t: float, state, ev) -> Measurement:
    """What a fused odometry and the wheel encoders report for the plant state."""
    return Measurement(state[0], state[1], state[2], ev.chi, ev.eta_dot, ev.omega, state[5], state[6])


def run_closed_loop(sc: Scenario, duration: Optional[float] = None,
                    progress: Optional[Callable[[float, float], None]] = None,
                    controller=None) -> Dict[str, np.ndarray]:
    """Simulate the scenario and return the log.

    Parameters
    ----------
    sc : Scenario
    duration : float, optional
        Simulated seconds (default ``sc.simulation.duration_s``).
    progress : callable, optional
        ``progress(t, wall_seconds)`` called about once per simulated second.
    controller : optional
        A controller object to use instead of a new one (for example with loaded weights).

    Returns
    -------
    dict
        ``'log'`` (n x len(LOG_FIELDS)), ``'weights'`` (n x 10), ``'fields'``.
    """
    duration = sc.simulation.duration_s if duration is None else duration
    cp = sc.controller.params
    ctrl = make_controller(cp) if controller is None else controller
    plant = sc.plant.params
    dt = 1.0 / cp.rate_hz
    steps = int(round(duration / dt))
    sub = sc.plant.substeps(dt)
    h = dt / sub
    state = sc.plant.initial_state()
    tp = sc.trajectory.params
    track = cp.tracking
    log = np.empty((steps, len(LOG_FIELDS)))
    weights = np.empty((steps, 10))
    tau = (0.0, 0.0)
    wants_truth = getattr(ctrl, "oracle", False)
    wall0 = time.perf_counter()
    every = max(1, int(round(1.0 / dt)))
    for k in range(steps):
        t = k * dt
        ref = reference(t, tp)
        ev = evaluate(t, state, tau, plant)
        meas = measure(t, state, ev)
        if wants_truth:   # the oracle: d at this state under the torque still applied
            ctrl.true_disturbance = lumped_disturbance(
                meas.x, meas.y, meas.psi, ev.chi, ev.eta_dot, ev.omega, ev.chi_dot, ev.eta_ddot,
                ev.omega_dot, tau, ref, track)
        tau = ctrl.step(t, meas, ref)
        # Evaluation only: the true accelerations under the torque just chosen.
        ev = evaluate(t, state, tau, plant)
        d_true = lumped_disturbance(meas.x, meas.y, meas.psi, ev.chi, ev.eta_dot, ev.omega,
                                    ev.chi_dot, ev.eta_ddot, ev.omega_dot, tau, ref, track)
        st = ctrl.status
        x = st.x
        log[k] = (t, state[0], state[1], state[2], ref.x, ref.y, ref.theta, x[0], x[1], x[2], x[3],
                  math.hypot(ref.x - state[0], ref.y - state[1]), wrap_angle(ref.theta - state[2]),
                  tau[0], tau[1], st.d_hat[0], st.d_hat[1], d_true[0], d_true[1],
                  ev.chi, ev.eta_dot, ev.omega, math.hypot(ref.vx, ref.vy), ref.omega,
                  ev.delta_dot_R, ev.delta_dot_L, ev.tau_d_R, ev.tau_d_L, st.e1, st.e2)
        weights[k] = ctrl.critic.W if hasattr(ctrl, "critic") else 0.0
        for i in range(sub):
            state = rk4_step(t + i * h, state, tau, h, plant)
        if progress is not None and k % every == 0:
            progress(t, time.perf_counter() - wall0)
        if not all(math.isfinite(v) for v in state):
            print(f"simulate: the plant state went non-finite at t = {t:.3f} s", file=sys.stderr)
            log, weights = log[:k + 1], weights[:k + 1]
            break
    return {"log": log, "weights": weights, "fields": np.array(LOG_FIELDS)}
