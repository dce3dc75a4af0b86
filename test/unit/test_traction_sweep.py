"""
Closed-loop oracles of the traction guard over the patch-friction sweep (DESIGN 13, issue 15).

The full controller (``make_controller``: DOB + ADP under the supervisor and the guard) on
``circle_low_friction`` and ``eight_low_friction`` with the patch at mu 0.3 down to 0.02, 60 s
each (two crossings). The issue's targets: the wheel slip stays below 1 m/s, the robot is never
lost, the control-point error returns to the nominal band within 5 s of leaving the patch,
and the critic does not learn while the guard holds it (a wheel limited or a spin setting in).

"Leaving" the patch: both wheels' contact points outside its friction transition, where the
floor's patch share ``(mu(c) - mu) / (mu_p - mu)`` (DESIGN 2.6) is below 1 %. "Nominal band":
``|x1| <= 10 mm``, the band of the start-anywhere tests. The return time of a crossing is the
time from leaving until ``|x1|`` last enters the band before the next crossing (or the end).
"""

import functools
import math

import pytest

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_sim.tyre import floor_mu

DURATION = 60.0
BAND = 0.01          # nominal |x1| band [m]
EDGE_SHARE = 0.01    # patch share below which a contact point is off the patch
RETURN_S = 5.0       # the target [s]
LOST = 1.0           # |x1| bound of the icy-strip test [m]
PEAK_SLIP = 1.0      # the target [m/s]
PATCH_X = {'circle_low_friction': (1.0, 3.0), 'eight_low_friction': (0.8, 2.6)}   # the files'


@functools.lru_cache(maxsize=None)
def _crossings(source_root, scenario, mu, shift=0.0):
    """
    Run 60 s; return the figures of the run and the return time after each crossing.

    ``shift`` [m] moves the patch along x (the same width), away from the tuned crossing.
    """
    x0, x1 = PATCH_X[scenario]
    sc = load_scenario(str(source_root / 'config' / 'scenarios' / f'{scenario}.yaml'),
                       [f'plant.traction.patch.mu={mu}',
                        f'plant.traction.patch.x=[{x0 + shift}, {x1 + shift}]'])
    ctrl = make_controller(sc.controller.params)
    floor = sc.plant.params.traction
    b = sc.plant.params.robot.b
    dt = 1.0 / sc.controller.params.rate_hz
    rows = []                     # (t, |x1|, on the patch)
    peak = worst = 0.0
    limited = 0
    learned_while_limited = 0.0
    w_prev = None
    for s in closed_loop_steps(sc, ctrl, DURATION):
        x, y, psi = s.state[:3]
        c, n = math.cos(psi), math.sin(psi)
        share = max((floor_mu(px, py, floor) - floor.mu) / (floor.patch_mu - floor.mu)
                    for px, py in ((x + b * n, y - b * c), (x - b * n, y + b * c)))
        err = abs(complex(*ctrl.status.x[:2]))
        on = share >= EDGE_SHARE
        rows.append((s.t, err, on))
        peak = max(peak, abs(s.ev.delta_dot_R), abs(s.ev.delta_dot_L))
        w = tuple(ctrl.critic.W)
        if w_prev is None:
            first_w = w
        limited += ctrl.status.traction_limited
        if ctrl.status.traction_limited or not ctrl.adapt:     # the guard held the law
            if w_prev is not None:
                learned_while_limited = max(learned_while_limited,
                                            max(abs(a - p) for a, p in zip(w, w_prev)))
        w_prev = w
    entries = [i for i in range(1, len(rows)) if rows[i][2] and not rows[i - 1][2]]
    exits = [i for i in range(1, len(rows)) if rows[i - 1][2] and not rows[i][2]]
    worst = max(r[1] for r in rows[entries[0]:]) if entries else 0.0
    returns = []
    for i in exits:
        end = min([j for j in entries if j > i], default=len(rows))
        out = [j for j in range(i, end) if rows[j][1] > BAND]
        if out and out[-1] == end - 1:
            returns.append(math.inf)             # not back in the band before the next one
        else:
            returns.append((out[-1] + 1 - i) * dt if out else 0.0)
    learned = max(abs(a - p) for a, p in zip(ctrl.critic.W, first_w))
    return {'peak': peak, 'worst': worst, 'limited_s': limited * dt, 'exits': len(exits),
            'returns': returns, 'learned_while_limited': learned_while_limited,
            'learned': learned}


SCENARIOS = ['circle_low_friction', 'eight_low_friction']
MUS = [0.3, 0.1, 0.05, 0.03, 0.02]


@pytest.mark.parametrize('scenario', SCENARIOS)
@pytest.mark.parametrize('mu', MUS)
def test_patch_sweep_slip_bounded_never_lost_critic_held(source_root, scenario, mu):
    """
    DESIGN 13, the sweep table: the slip, never-lost and no-wind-up targets on every patch.

    Peak slip < 1 m/s, ``|x1|`` < 1 m from the first entry on, the critic's weights unchanged
    while the guard holds the law (and learning otherwise); where the floor holds the wheels
    (mu >= 0.05) the guard never acts, on the ice it does.
    """
    r = _crossings(source_root, scenario, mu)
    assert r['exits'] == 2, r
    assert r['peak'] < PEAK_SLIP, r
    assert r['worst'] < LOST, r
    assert r['learned_while_limited'] == 0.0 and r['learned'] > 0.0, r
    if mu >= 0.05:
        assert r['limited_s'] == 0.0, r
    else:
        assert r['limited_s'] > 1.0, r


@pytest.mark.parametrize('scenario', SCENARIOS)
@pytest.mark.parametrize('mu', MUS)
def test_patch_sweep_back_in_the_nominal_band_within_5_s(source_root, scenario, mu):
    """DESIGN 13, the sweep table: ``|x1|`` back within 10 mm at most 5 s after each crossing."""
    r = _crossings(source_root, scenario, mu)
    assert r['exits'] == 2 and max(r['returns']) <= RETURN_S, r


@pytest.mark.parametrize('scenario', SCENARIOS)
@pytest.mark.parametrize('mu', [0.03, 0.02])
@pytest.mark.parametrize('shift', [-0.2, -0.1, 0.1, 0.2])
def test_shifted_patches_slip_bounded_never_lost(source_root, scenario, mu, shift):
    """
    The patch moved by up to 0.2 m: the slip and never-lost targets hold off the tuned case.

    The return times there are reported in DESIGN 13 (up to 5.4 s), not asserted.
    """
    r = _crossings(source_root, scenario, mu, shift)
    assert r['exits'] == 2, r
    assert r['peak'] < PEAK_SLIP and r['worst'] < LOST, r
    assert r['learned_while_limited'] == 0.0, r
