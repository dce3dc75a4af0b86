"""
Low-friction crossings: one closed-loop run over a patch of given friction (DESIGN 13).

The full controller (``make_controller``: the method under the supervisor and the guard) on a
friction-limited scenario (``circle_low_friction``, ``eight_low_friction``) with the patch's
``mu`` set, optionally moved along x. "Leaving" the patch: both wheels' contact points outside
its friction transition, where the floor's patch share ``(mu(c) - mu) / (mu_p - mu)``
(DESIGN 2.6) is below ``EDGE_SHARE``. The return time of a crossing is the time from leaving
until ``|x1|`` last enters the band ``BAND_M`` before the next crossing (or the end); inf if it
is not back by then. Used by ``bench traction`` and by ``test/unit/test_traction_sweep.py``.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Sequence

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_sim.tyre import floor_mu

__all__ = ['run_crossings', 'BAND_M', 'EDGE_SHARE']

BAND_M = 0.01          # nominal |x1| band [m] (the start-anywhere band, DESIGN 14.5)
EDGE_SHARE = 0.01      # patch share below which a contact point is off the patch
LIMIT_FRACTION = 0.999  # a torque within 0.1 % of the limit counts as at the limit


def run_crossings(path: str, method: str, mu: float, shift: float = 0.0,
                  duration: float = 60.0, overrides: Sequence[str] = ()) -> Dict[str, Any]:
    """
    Run ``duration`` [s] with the patch at ``mu``, moved by ``shift`` [m] along x.

    Returns the peak slip speed [m/s], the worst ``|x1|`` from the first entry on [m], the time
    the guard limited a torque [s], the number of exits, the return time after each [s], the
    peak torque [N m], the time at the torque limit [s], and for methods with a critic the
    largest weight change over a step in which the guard held the law and over the run.
    """
    sc0 = load_scenario(path, [f'controller.method={method}', *overrides])
    x0, x1 = sc0.plant.params.traction.patch_x
    sc = load_scenario(path, [f'controller.method={method}', f'plant.traction.patch.mu={mu}',
                              f'plant.traction.patch.x=[{x0 + shift!r}, {x1 + shift!r}]',
                              *overrides])
    ctrl = make_controller(sc.controller.params)
    floor = sc.plant.params.traction
    b = sc.plant.params.robot.b
    lim = LIMIT_FRACTION * sc.controller.params.torque_limit
    dt = 1.0 / sc.controller.params.rate_hz
    rows = []                     # (|x1|, on the patch)
    peak = peak_tau = held_change = 0.0
    limited = at_limit = 0
    w_first = w_prev = None
    for s in closed_loop_steps(sc, ctrl, duration):
        x, y, psi = s.state[:3]
        c, n = math.cos(psi), math.sin(psi)
        share = max((floor_mu(px, py, floor) - floor.mu) / (floor.patch_mu - floor.mu)
                    for px, py in ((x + b * n, y - b * c), (x - b * n, y + b * c)))
        rows.append((math.hypot(ctrl.status.x[0], ctrl.status.x[1]), share >= EDGE_SHARE))
        peak = max(peak, abs(s.ev.delta_dot_R), abs(s.ev.delta_dot_L))
        a, bb = abs(s.tau[0]), abs(s.tau[1])
        peak_tau = max(peak_tau, a, bb)
        at_limit += a >= lim or bb >= lim
        limited += ctrl.status.traction_limited
        if ctrl.critic is not None:
            w = tuple(ctrl.critic.W)
            if w_first is None:
                w_first = w
            held = ctrl.status.traction_limited or not ctrl.adapt
            if held and w_prev is not None:
                held_change = max(held_change, max(abs(p - q) for p, q in zip(w, w_prev)))
            w_prev = w
    entries = [i for i in range(1, len(rows)) if rows[i][1] and not rows[i - 1][1]]
    exits = [i for i in range(1, len(rows)) if rows[i - 1][1] and not rows[i][1]]
    worst = max(r[0] for r in rows[entries[0]:]) if entries else 0.0
    returns = []
    for i in exits:
        end = min([j for j in entries if j > i], default=len(rows))
        out = [j for j in range(i, end) if rows[j][0] > BAND_M]
        if out and out[-1] == end - 1:
            returns.append(math.inf)             # not back in the band before the next one
        else:
            returns.append((out[-1] + 1 - i) * dt if out else 0.0)
    learned = (max(abs(p - q) for p, q in zip(ctrl.critic.W, w_first))
               if w_first is not None else None)
    return {'method': method, 'mu': mu, 'shift': shift, 'peak_slip_mps': peak,
            'worst_m': worst, 'limited_s': limited * dt, 'exits': len(exits),
            'returns_s': returns, 'peak_torque_Nm': peak_tau, 'at_limit_s': at_limit * dt,
            'learned_while_held': held_change if w_first is not None else None,
            'learned': learned}
