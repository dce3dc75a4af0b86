"""
Oracles for the wheel-spin guard (DESIGN 13).

The guard as a pure function of its inputs: silent at the kinematic slip models' ratios and in
the project's kinematic scenarios, never more torque than asked, a cut of the torque that
drives a spin, the release hysteresis. Then the physics: on the traction plant of DESIGN 2.6 on
a mu 0.03 floor, a 20 N m command through the guard keeps the slip below 1 m/s, while the same
command alone spins the wheels past 5 m/s.
"""

import random

import pytest

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller, make_law
from wmr_adp_control.traction import TractionGuard, TractionParams
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config

R, B = 0.15, 0.3
DT = 0.01


def _guard(**kw):
    return TractionGuard(TractionParams(**kw), R, B)


def _wheels(ratio, chi, omega):
    """Wheel speeds of the kinematic slip ratio model: ground speed = (1 - S) r w (DESIGN 2.4)."""
    return ((chi + B * omega) / ((1.0 - ratio) * R), (chi - B * omega) / ((1.0 - ratio) * R))


def test_silent_at_the_kinematic_slip_ratio():
    """Ratio 0.3 at 0.5 m/s (s = 0.21 m/s) and every ratio to 0.35 at any speed: untouched."""
    g = _guard()
    w_R, w_L = _wheels(0.3, 0.5, 0.0)
    assert g.limit(w_R, w_L, 0.5, 0.0, 20.0, 20.0, DT) == (20.0, 20.0)
    assert g.slip[0] == pytest.approx(0.3 * R * w_R) == pytest.approx(0.5 * 0.3 / 0.7)
    rng = random.Random(1)
    for _ in range(5000):
        chi, omega = rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0)
        w_R, w_L = _wheels(rng.uniform(0.0, 0.35), chi, omega)
        tau = (rng.uniform(-20, 20), rng.uniform(-20, 20))
        assert g.limit(w_R, w_L, chi, omega, *tau, DT) == tau
        assert not g.active


@pytest.mark.parametrize('scenario', ['circle_combined', 'eight_combined', 'circle_low_friction'])
def test_silent_in_the_kinematic_scenarios_and_on_a_normal_floor(source_root, scenario):
    """Fed the closed loop's measurements, the guard never acts (the patch is crossed by 8 s)."""
    overrides = (['plant.traction.patch.enabled=false'] if 'low_friction' in scenario else [])
    sc = load_scenario(str(source_root / 'config' / 'scenarios' / f'{scenario}.yaml'),
                       overrides)
    g = TractionGuard(sc.controller.params.traction, sc.controller.params.tracking.nominal.r,
                      sc.controller.params.tracking.nominal.b)
    ctrl = make_controller(sc.controller.params)
    peak = 0.0
    for s in closed_loop_steps(sc, ctrl, 9.0):
        m = s.meas
        assert g.limit(m.w_R, m.w_L, m.chi, m.omega, *s.tau, DT) == s.tau
        assert not g.active
        peak = max(peak, *map(abs, g.slip))
    assert peak > (0.05 if 'low_friction' not in scenario else 1e-4)   # the slip was there


def test_never_more_torque_than_asked():
    """Same sign, no larger magnitude, for random sequences that spin, stick and release."""
    rng = random.Random(7)
    g = _guard(hold_s=0.03, release_rate=50.0)
    acted = 0
    for _ in range(20000):
        chi, omega = rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)
        spin = rng.choice((0.0, 0.0, rng.uniform(-3.0, 3.0)))
        w_R = (chi + B * omega + spin) / R
        w_L = (chi - B * omega + rng.choice((0.0, spin))) / R
        tau = (rng.uniform(-20, 20), rng.uniform(-20, 20))
        out = g.limit(w_R, w_L, chi, omega, *tau, DT)
        for a, b in zip(tau, out):
            assert abs(b) <= abs(a) and a * b >= 0.0
        acted += out != tau
    assert acted > 1000


def test_cuts_the_torque_that_drives_a_spin_and_passes_the_one_that_brakes_it():
    g = _guard()
    # right wheel spins forward at 1 m/s over a body at rest; the left one rolls
    assert g.limit(1.0 / R, 0.0, 0.0, 0.0, 20.0, 20.0, DT) == (0.0, 20.0)
    assert g.active and g.slip == pytest.approx((1.0, 0.0))
    assert g.limit(1.0 / R, 0.0, 0.0, 0.0, -5.0, 20.0, DT) == (-5.0, 20.0)
    g.reset()
    assert g.limit(-1.0 / R, 0.0, 0.0, 0.0, -20.0, 3.0, DT) == (0.0, 3.0)   # backwards
    g = _guard(enabled=False)
    assert g.limit(1.0 / R, 0.0, 0.0, 0.0, 20.0, 20.0, DT) == (20.0, 20.0) and not g.active


def test_release_hysteresis_hold_off_and_ramp():
    """
    The ceiling stays at zero in the band, then hold_s below it, then ramps at release_rate.

    At rest the spin threshold is s0 = 0.1 m/s and the release threshold 0.05 m/s.
    """
    g = _guard(hold_s=0.1, release_rate=20.0)
    g.limit(1.0 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT)
    for _ in range(50):                              # 0.08 m/s: in the band, for 0.5 s
        assert g.limit(0.08 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT) == (0.0, 0.0)
    outs, active = [], []
    for _ in range(70):
        outs.append(g.limit(0.01 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT)[0])
        active.append(g.active)
    assert outs[:10] == pytest.approx([0.0] * 10, abs=1e-12)   # hold-off: 0.1 s
    assert outs[10:15] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])   # 20 N m/s
    assert outs[58] == pytest.approx(9.8) and outs[59] == 10.0
    assert active == [True] * 59 + [False] * 11
    assert g.limit(0.01 / R, 0.0, 0.0, 0.0, 20.0, 0.0, DT) == (20.0, 0.0)   # released
    g.limit(1.0 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT)
    g.limit(0.01 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT)
    assert g.limit(0.2 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT) == (0.0, 0.0)   # spins again: cut
    g.reset()
    assert not g.active and g.limit(0.0, 0.0, 0.0, 0.0, 10.0, 0.0, DT) == (10.0, 0.0)


def _spin_run(guarded, initial_speed):
    """Drive the traction plant on mu 0.03 with 20 N m (right), 18 N m (left) for 2 s."""
    cfg = plant_config({'traction.enabled': True, 'traction.mu': 0.03,
                        'initial_velocity': [initial_speed, 0.0]})
    plant = Plant(cfg, DT)
    g = _guard()
    peak = 0.0
    for _ in range(200):
        w_R, w_L, chi, _, omega = plant.state[5:]
        tau = g.limit(w_R, w_L, chi, omega, 20.0, 18.0, DT) if guarded else (20.0, 18.0)
        assert plant.step(tau)
        w_R, w_L, chi, _, omega = plant.state[5:]
        peak = max(peak, abs(R * w_R - chi - B * omega), abs(R * w_L - chi + B * omega))
    return peak, plant.state[7]


@pytest.mark.parametrize('speed', [0.0, 0.5])
def test_on_ice_the_guard_keeps_the_slip_below_1_m_s(speed):
    """
    Peak slip < 1 m/s with the guard, > 5 m/s without, and the guarded robot still accelerates.

    The floor transmits at most mu (share) g = 0.235 m/s^2: in 2 s the guarded robot gains at
    least half of the 0.47 m/s it could.
    """
    guarded, v_end = _spin_run(True, speed)
    free, _ = _spin_run(False, speed)
    assert guarded < 1.0 and free > 5.0, (guarded, free)
    assert v_end - speed > 0.5 * 0.03 * 0.8 * 9.80665 * 2.0


def test_dob_adp_through_the_guard_crosses_the_icy_strip(source_root):
    """
    circle_low_friction, first crossing of the mu 0.03 strip (4.8-11.3 s), dob_adp.

    The bare law (no guard): the observer asks for ever more torque and the wheels spin past
    5 m/s; the controller users get (guard and supervisor, DESIGN 13, 14) keeps the peak slip
    below 1 m/s and the robot within 1 m of the target.
    """
    sc = load_scenario(str(source_root / 'config' / 'scenarios' / 'circle_low_friction.yaml'))
    cp = sc.controller.params
    free = max(max(abs(s.ev.delta_dot_R), abs(s.ev.delta_dot_L))
               for s in closed_loop_steps(sc, make_law(cp), 12.0))
    ctrl = make_controller(cp)
    peak = worst = 0.0
    acted = 0
    for s in closed_loop_steps(sc, ctrl, 12.0):
        peak = max(peak, abs(s.ev.delta_dot_R), abs(s.ev.delta_dot_L))
        worst = max(worst, abs(complex(*ctrl.status.x[:2])))
        acted += ctrl.status.traction_limited
    assert free > 5.0 and peak < 1.0 and worst < 1.0, (free, peak, worst)
    assert acted > 100                                # it did act on the ice
