"""
Start-anywhere runs: seeded start states around a path and the outcome of each (DESIGN 14.5).

A start is a pose within ``radius`` of the path (a uniformly drawn path point, then a uniformly
drawn point of the disc around it), a uniform heading and a uniform body twist. Each run is an
offline closed loop (``closed_loop_steps``) of the scenario from that start; its outcome is
judged against the same method's run from the scenario's own start over the same window:

- converged: RMS ``|x1|`` over the window within ``CONVERGED_RATIO`` of the nominal run's;
- diverged: the plant state went non-finite or ``|p_d - M|`` exceeded ``DIVERGED_M``;
- bounded: neither.

The time to converge is the first instant after which ``|x1|`` stays within a band to the end:
``BAND_M``, or three times the nominal run's RMS for a method whose nominal error is larger
(:func:`band_of`).
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.riccati import wstar_at
from wmr_adp_control.trajectories import reference

__all__ = ['start_states', 'run_start', 'nominal_rms', 'classify', 'band_of', 'BAND_M',
           'DIVERGED_M', 'CONVERGED_RATIO', 'Start']

BAND_M = 0.01            # |x1| band of the time to converge [m]
DIVERGED_M = 10.0        # |p_d - M| beyond this: lost [m]
CONVERGED_RATIO = 1.10   # RMS |x1| at most 10 % above the nominal run's
LIMIT_FRACTION = 0.999   # a torque within 0.1 % of the limit counts as at the limit

Start = Tuple[Tuple[float, float, float], Tuple[float, float]]   # (x, y, psi), (chi, omega)


def start_states(path: str, n: int, seed: int, radius: float = 3.0, speed: float = 1.0,
                 yaw_rate: float = 1.0, overrides: Sequence[str] = ()) -> List[Start]:
    """
    Draw ``n`` seeded start states around the scenario's path.

    Parameters
    ----------
    path : str
        Scenario file (its trajectory is the path).
    n, seed : int
        Number of starts and the seed (the same seed gives the same starts).
    radius : float
        Largest distance of the start position from the path [m].
    speed, yaw_rate : float
        Largest initial forward speed [m/s] and yaw rate [rad/s] (uniform, either sign).
    overrides : sequence of str
        ``section.key=value`` overrides of the scenario.

    """
    sc = load_scenario(path, overrides)
    tp = sc.trajectory.params
    # One pass of the path: 400 s covers a lap of every path at the default speeds.
    pts = [(r.x, r.y) for r in (reference(t, tp) for t in np.linspace(0.0, 400.0, 8001))]
    rng = np.random.default_rng(seed)
    out: List[Start] = []
    for _ in range(n):
        px, py = pts[int(rng.integers(len(pts)))]
        rho, a = radius * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        out.append(((px + rho * math.cos(a), py + rho * math.sin(a),
                     rng.uniform(-math.pi, math.pi)),
                    (rng.uniform(-speed, speed), rng.uniform(-yaw_rate, yaw_rate))))
    return out


def band_of(nominal: float) -> float:
    """Return the band [m] of the time to converge of a method whose nominal RMS is ``nominal``."""
    return max(BAND_M, 3.0 * nominal)


def run_start(path: str, method: str, start: Optional[Start], duration: float,
              window: Tuple[float, float], overrides: Sequence[str] = (),
              band: float = BAND_M) -> Dict[str, Any]:
    """
    Run the scenario from ``start`` (None: the scenario's own) and measure the outcome.

    ``band`` [m] is the ``|x1|`` band of the time to converge. Returns the RMS of ``|x1|``
    over ``window`` [m], the largest ``|p_d - M|`` [m], the time to converge [s] (inf if
    never), the peak torque [N m], the time at the torque limit [s], the critic's final
    distance to W* (relative; None without a critic), the supervisor's hand-overs and
    fall-backs, and whether the plant went non-finite.
    """
    ov = [f'controller.method={method}', *overrides]
    if start is not None:
        (x, y, psi), (chi, omega) = start
        ov += [f'plant.initial_pose=[{x!r}, {y!r}, {psi!r}]',
               f'plant.initial_velocity=[{chi!r}, {omega!r}]']
    sc = load_scenario(path, ov)
    cp = sc.controller.params
    ctrl = make_controller(cp)
    lim = LIMIT_FRACTION * cp.torque_limit
    dt = 1.0 / cp.rate_hz
    steps = int(round(duration * cp.rate_hz))
    x1 = np.full(steps, math.inf)
    worst = peak = 0.0
    at_limit = 0
    lo, hi = window
    ops: List[Tuple[float, float, float]] = []
    last = -1
    for s in closed_loop_steps(sc, ctrl, duration):
        st = ctrl.status
        x1[s.k] = math.hypot(st.x[0], st.x[1])
        worst = max(worst, math.hypot(s.ref.x - s.state[0], s.ref.y - s.state[1]))
        a, b = abs(s.tau[0]), abs(s.tau[1])
        peak = max(peak, a, b)
        at_limit += a >= lim or b >= lim
        if lo <= s.t <= hi:
            ops.append((st.e1, st.e2, s.meas.omega))
        last = s.k
    halted = last < steps - 1
    t = np.arange(steps) * dt
    sel = (t >= lo) & (t <= hi)
    rms = math.sqrt(float(np.mean(x1[sel] ** 2))) if not halted else math.inf
    outside = np.nonzero(~(x1 <= band))[0]
    if len(outside) == 0:
        t_conv = 0.0
    elif outside[-1] + 1 < steps:
        t_conv = float(t[outside[-1] + 1])
    else:
        t_conv = math.inf
    w_err = None
    if ctrl.critic is not None and ops and not halted:
        e1, e2, om = (float(np.mean(c)) for c in zip(*ops))
        ws = np.asarray(wstar_at(cp, e1, e2, om))
        w_err = float(np.linalg.norm(np.asarray(ctrl.critic.W) - ws) / np.linalg.norm(ws))
    machine = getattr(ctrl, 'machine', None)
    return {'method': method, 'start': start, 'rms_m': rms, 'max_error_m': worst,
            't_converge_s': t_conv, 'peak_torque_Nm': peak, 'at_limit_s': at_limit * dt,
            'weight_error': w_err, 'halted': halted, 'band_m': band,
            'handovers': machine.handovers if machine else 0,
            'fallbacks': machine.fallbacks if machine else 0}


def nominal_rms(path: str, method: str, duration: float, window: Tuple[float, float],
                overrides: Sequence[str] = ()) -> float:
    """RMS ``|x1|`` [m] over ``window`` of the method's run from the scenario's own start."""
    return run_start(path, method, None, duration, window, overrides)['rms_m']


def classify(result: Dict[str, Any], nominal: float) -> str:
    """``converged``, ``bounded`` or ``diverged`` (module docstring)."""
    if result['halted'] or not result['max_error_m'] <= DIVERGED_M:
        return 'diverged'
    if result['rms_m'] <= CONVERGED_RATIO * nominal:
        return 'converged'
    return 'bounded'
