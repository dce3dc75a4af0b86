"""
Oracles for the slip damping of the traction-aware DOB + ADP (DESIGN 13.1).

The detection as a function of its inputs (a slip that rises like a spin switches the damping
on, the steady slip of the kinematic slip model does not); then the physics on the traction
plant of DESIGN 2.6: on the mu 0.03 strip of ``circle_low_friction`` the plant's own slip
(its state, not the controller's reading) stays far below the 0.3 m/s target while the paper's
law in the same run spins its wheels, and over the scenario's evaluation window
``dob_adp_traction`` tracks within 5 mm and at least as well as backstepping, the best other
method there. On the paper's scenario (kinematic slip, ``config/wmr.yaml``) the damping never
switches on: ``dob_adp_traction`` is ``dob_adp`` there, torque for torque.
"""

import math

import numpy as np

from wmr_adp_control.closed_loop import closed_loop_steps, LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.traction import TractionGuard, TractionParams

R, B, I_W = 0.15, 0.3, 0.1
DT = 0.01


def _guard(**kw):
    return TractionGuard(TractionParams(**kw), R, B, I_W)


def _rises(guard, slips, chi=0.5):
    """Feed right-wheel slips [m/s] at DT (straight run at ``chi``); whether any step rose."""
    out = False
    for s in slips:
        w = (chi + s) / R
        out = out or guard.slip_rising(w, chi / R, chi, 0.0)
        guard.limit(w, chi / R, chi, 0.0, 0.0, 0.0, DT)
    return out


def test_a_slip_growing_past_the_onset_rate_switches_the_damping_on():
    """0.5 m/s^2 from 0.02 m/s on: on; 0.2 m/s^2 (below a_d = 0.3): off; a steady 0.2: off."""
    fast = [0.005 * k for k in range(20)]          # 0.5 m/s^2 at 100 Hz
    slow = [0.002 * k for k in range(60)]          # 0.2 m/s^2
    steady = [0.2] * 50
    assert _rises(_guard(), fast)
    assert not _rises(_guard(), slow)
    assert not _rises(_guard(), steady)            # the kinematic slip model's steady slip
    assert not _rises(_guard(damping_onset_slip=0.2), fast)   # never above 0.095 m/s
    assert not _rises(_guard(enabled=False), fast)


def test_the_measurement_noise_raises_the_onset():
    """With 0.02 m/s of slip noise the 0.5 m/s^2 ramp no longer counts (4.5 sigma margin)."""
    g = _guard()
    g.set_noise(0.02 ** 2, 0.0, 0.0)
    assert not _rises(g, [0.005 * k for k in range(20)])


def test_traction_aware_dob_adp_crosses_the_icy_strip_without_a_spin(source_root):
    """
    circle_low_friction's first crossing of the mu 0.03 strip (4.8-12 s), the plant's slip.

    ``dob_adp_traction``: peak slip below 0.3 m/s (the issue's target), the guard never limits;
    ``dob_adp`` in the same run: its observer reads the lost traction as a disturbance and
    the wheels slip at over 0.3 m/s, the robot 0.3 m off the target.
    """
    path = str(source_root / 'config' / 'scenarios' / 'circle_low_friction.yaml')
    result = {}
    for method in ('dob_adp_traction', 'dob_adp'):
        sc = load_scenario(path, [f'controller.method={method}'])
        ctrl = make_controller(sc.controller.params)
        peak = worst = 0.0
        limited = damped = 0
        for s in closed_loop_steps(sc, ctrl, 12.0):
            if s.t < 4.8:
                continue
            peak = max(peak, abs(s.ev.delta_dot_R), abs(s.ev.delta_dot_L))
            worst = max(worst, math.hypot(*ctrl.status.x[:2]))
            limited += ctrl.status.traction_limited
            damped += ctrl.status.slip_damped
        result[method] = (peak, worst, limited, damped)
    peak, worst, limited, damped = result['dob_adp_traction']
    assert peak < 0.3 and limited == 0 and damped > 0 and worst < 0.05, result
    peak, worst, limited, damped = result['dob_adp']
    assert peak > 0.3 and worst > 0.3 and damped == 0, result


def test_traction_aware_dob_adp_holds_the_low_friction_circle(source_root):
    """Over 60-120 s of circle_low_friction: RMS |x1| <= 5 mm and <= backstepping's."""
    path = str(source_root / 'config' / 'scenarios' / 'circle_low_friction.yaml')
    rms = {}
    for method in ('dob_adp_traction', 'backstepping'):
        sc = load_scenario(path, [f'controller.method={method}'])
        log = run_closed_loop(sc, 120.0)['log']
        col = {n: log[:, i] for i, n in enumerate(LOG_FIELDS)}
        sel = col['t'] >= 60.0
        rms[method] = float(np.sqrt(np.mean(col['x1_1'][sel] ** 2 + col['x1_2'][sel] ** 2)))
    ours = rms['dob_adp_traction']
    assert ours <= 5e-3 and ours <= rms['backstepping'], rms


def test_on_the_paper_scenario_the_traction_aware_law_is_the_paper_s(source_root):
    """config/wmr.yaml (kinematic slip patch), 20 s: never damped, the same torques bit for bit."""
    path = str(source_root / 'config' / 'wmr.yaml')
    taus = {}
    for method in ('dob_adp_traction', 'dob_adp'):
        sc = load_scenario(path, [f'controller.method={method}'])
        ctrl = make_controller(sc.controller.params)
        taus[method] = []
        for s in closed_loop_steps(sc, ctrl, 20.0):
            assert not ctrl.status.slip_damped, s.t
            taus[method].append(s.tau)
    assert taus['dob_adp_traction'] == taus['dob_adp']
