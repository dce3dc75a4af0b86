"""
Offline closed loop: plant + trajectory + controller without middleware.

The sequence per control period is the one the ROS graph runs in lockstep
(DESIGN 8): the plant reports its state at ``t_k``, the trajectory its reference
at ``t_k``, the controller computes the torque, and the plant integrates to
``t_{k+1}`` with that torque held. The same algorithm objects serve both.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Callable, Dict, Iterator, NamedTuple, Optional, Tuple

import numpy as np

from wmr_adp_control.config import Scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import Measurement, TrackingController
from wmr_adp_control.sensing import Sensing
from wmr_adp_control.tracking import lumped_disturbance, tracking_state
from wmr_adp_control.trajectories import Reference, reference
from wmr_sim.geometry import wrap_angle
from wmr_sim.plants import make_plant

__all__ = ['run_closed_loop', 'closed_loop_steps', 'LoopStep', 'LOG_FIELDS']

# Columns of the run log (one row per control step); 'W' is 10 columns. 'meas_*': the pose the
# controller was given (NaN before its first measurement). 'u_op_*': the controller's torque
# beyond its disturbance compensation (status.u_op; the cost J of DESIGN 11).
LOG_FIELDS = ('t', 'x', 'y', 'psi', 'ref_x', 'ref_y', 'ref_theta', 'x1_1', 'x1_2', 'x2_1', 'x2_2',
              'position_error', 'heading_error', 'tau_R', 'tau_L', 'd_hat_1', 'd_hat_2',
              'd_true_1', 'd_true_2', 'chi', 'eta_dot', 'omega', 'ref_v', 'ref_omega',
              'delta_dot_R', 'delta_dot_L', 'tau_d_R', 'tau_d_L', 'e1', 'e2', 'meas_x', 'meas_y',
              'meas_psi', 'u_op_1', 'u_op_2')


_NO_MEASUREMENT = (math.nan, math.nan, math.nan)


class LoopStep(NamedTuple):
    """One control step of the closed loop, as the graph would publish it."""

    k: int
    t: float                     # [s]
    state: Tuple[float, ...]     # plant state at t (before the step's integration)
    ref: Reference
    meas: Optional[Measurement]
    tau_prev: Tuple[float, float]  # torque applied over the period that ended at t [N m]
    # meas is None before the sensors delivered a first measurement (zero torque then)
    tau: Tuple[float, float]     # the controller's torque at t, held until t + dt [N m]
    ev: object                   # wmr_sim.model.evaluate at (t, state, tau): true rates
    d_true: Tuple[float, float]  # true lumped disturbance under tau


def closed_loop_steps(sc: Scenario, ctrl: TrackingController,
                      duration: Optional[float] = None, engine: str = 'analytic',
                      on_halt: Optional[Callable[[str], None]] = None) -> Iterator[LoopStep]:
    """
    Yield the closed loop's steps: the one loop of ``run_closed_loop`` and of test graphs.

    The plant integrates to ``t + dt`` when the next step is asked for; the sequence ends
    early, with a message on stderr, when the plant state goes non-finite. The controller
    reads the scenario's sensors (:class:`wmr_adp_control.sensing.Sensing`); until they
    deliver a first measurement (latency) the torque is zero, and a step without a new one
    holds the torque (the controller node steps once per new state).
    """
    duration = sc.simulation.duration_s if duration is None else duration
    cp = sc.controller.params
    dt = 1.0 / cp.rate_hz
    steps = int(round(duration / dt))
    sim = make_plant(engine, sc.plant, dt)
    sim.arm()     # commanded from step 0: the exogenous inputs act from t = 0 (DESIGN 8.4)
    tp = sc.trajectory.params
    track = cp.tracking
    tau = (0.0, 0.0)
    wants_truth = ctrl.needs_true_disturbance
    sensing = Sensing(sc, sim.state, cp.rate_hz)
    evaluate = sim.evaluate      # under a torque, at the plant's state (compiled: DESIGN 20)
    last_stamp = None
    for k in range(steps):
        t = k * dt
        state = sim.state
        ref = reference(t, tp)
        ev = evaluate(tau)
        seen = sensing.measure(t, state, ev)
        if wants_truth:   # the oracle: d at this state under the torque still applied
            ctrl.true_disturbance = lumped_disturbance(
                state[0], state[1], state[2], ev.chi, ev.eta_dot, ev.omega, ev.chi_dot,
                ev.eta_ddot, ev.omega_dot, tau, ref, track)
        if seen is None:
            meas = None
            tau_prev, tau = tau, (0.0, 0.0)
        elif seen[2] == last_stamp:       # nothing new (odom slower or late): the torque holds
            meas = seen[0]
            tau_prev = tau
        else:
            meas, noise, last_stamp = seen
            if noise != ctrl.measurement_noise:
                ctrl.measurement_noise = noise      # the observer filters by it (DESIGN 4.4)
            # Stepped at the measurement's stamp with the reference there, as the node matches.
            r = ref if last_stamp == t else reference(last_stamp, tp)
            tau_prev, tau = tau, ctrl.step(last_stamp, meas, r)
        # Evaluation only: the true accelerations under the torque just chosen.
        ev = evaluate(tau)
        d_true = lumped_disturbance(state[0], state[1], state[2], ev.chi, ev.eta_dot, ev.omega,
                                    ev.chi_dot, ev.eta_ddot, ev.omega_dot, tau, ref, track)
        yield LoopStep(k, t, state, ref, meas, tau_prev, tau, ev, d_true)
        if not sim.step(tau):
            print(f'simulate: {sim.halt_reason} at t = {t:.3f} s; the plant halted',
                  file=sys.stderr)
            if on_halt is not None:
                on_halt(sim.halt_reason)
            return


def run_closed_loop(sc: Scenario, duration: Optional[float] = None,
                    progress: Optional[Callable[[float, float], None]] = None,
                    controller: Optional[TrackingController] = None,
                    engine: str = 'analytic') -> Dict[str, np.ndarray]:
    """
    Simulate the scenario and return the log.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    duration : float, optional
        Simulated seconds (default ``sc.simulation.duration_s``).
    progress : callable, optional
        ``progress(t, wall_seconds)`` called about once per simulated second.
    controller : optional
        A controller object to use instead of a new one (for example with loaded weights).
    engine : str
        The plant (:data:`wmr_sim.plants.PLANT_ENGINES`): ``'analytic'`` (the slip model,
        DESIGN 2) or ``'mujoco'`` (the physics engine, DESIGN 24).

    Returns
    -------
    dict
        ``'log'`` (n x len(LOG_FIELDS)), ``'weights'`` (n x 10), ``'fields'``, and
        ``'halt_reason'`` (empty unless the plant halted, which ends the log early).

    """
    duration = sc.simulation.duration_s if duration is None else duration
    ctrl = make_controller(sc.controller.params) if controller is None else controller
    dt = 1.0 / sc.controller.params.rate_hz
    steps = int(round(duration / dt))
    log = np.empty((steps, len(LOG_FIELDS)))
    weights = np.empty((steps, 10))
    wall0 = time.perf_counter()
    track = sc.controller.params.tracking
    every = max(1, int(round(1.0 / dt)))
    n = 0
    halts = []
    for s in closed_loop_steps(sc, ctrl, duration, engine, halts.append):
        t, state, ref, tau, ev, st, m = s.t, s.state, s.ref, s.tau, s.ev, ctrl.status, s.meas
        # The true error coordinates (the controller's st.x is what it measured or filtered).
        ts = tracking_state(state[0], state[1], state[2], ev.chi, ev.eta_dot, ev.omega, ref,
                            track)
        x = ts.x
        log[s.k] = (t, state[0], state[1], state[2], ref.x, ref.y, ref.theta, x[0], x[1], x[2],
                    x[3], math.hypot(ref.x - state[0], ref.y - state[1]),
                    wrap_angle(ref.theta - state[2]), tau[0], tau[1], st.d_hat[0], st.d_hat[1],
                    s.d_true[0], s.d_true[1], ev.chi, ev.eta_dot, ev.omega,
                    math.hypot(ref.vx, ref.vy), ref.omega, ev.delta_dot_R, ev.delta_dot_L,
                    ev.tau_d_R, ev.tau_d_L, ts.e1, ts.e2,
                    *((m.x, m.y, m.psi) if m is not None else _NO_MEASUREMENT),
                    st.u_op[0], st.u_op[1])
        weights[s.k] = ctrl.critic.W if ctrl.critic is not None else 0.0
        n = s.k + 1
        if progress is not None and s.k % every == 0:
            progress(t, time.perf_counter() - wall0)
    return {'log': log[:n], 'weights': weights[:n], 'fields': np.array(LOG_FIELDS),
            'halt_reason': halts[0] if halts else ''}
