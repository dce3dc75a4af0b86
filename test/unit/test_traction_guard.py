"""
Oracles for the wheel-spin guard (DESIGN 13).

The guard as a pure function of its inputs: silent at the kinematic slip models' ratios and in
the project's kinematic scenarios, never more torque than asked, the ceiling of a spinning
wheel (transmissible torque from the wheel's own dynamics minus the slip term), the release
hysteresis. Then the physics: on the traction plant of DESIGN 2.6 on a mu 0.03 floor, a 20 N m
command through the guard keeps the slip below 1 m/s and transmits the force of the curve at
the target slip (near mu N with the target on the curve's knee), while the same command alone
spins the wheels past 5 m/s.
"""

import random

import pytest

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller, make_law
from wmr_adp_control.traction import TractionGuard, TractionParams
from wmr_sim.model import evaluate
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config

R, B, I_W = 0.15, 0.3, 0.1
DT = 0.01
MU_N = 0.03 * 0.5 * 0.8 * 14.0 * 9.80665   # mu N on each driven wheel at mu 0.03 [N]


def _guard(**kw):
    return TractionGuard(TractionParams(**kw), R, B, I_W)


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
    n = sc.controller.params.tracking.nominal
    g = TractionGuard(sc.controller.params.traction, n.r, n.b, n.I_W)
    ctrl = make_controller(sc.controller.params)
    peak = 0.0
    for s in closed_loop_steps(sc, ctrl, 9.0):
        m = s.meas
        assert not g.spinning(m.w_R, m.w_L, m.chi, m.omega)     # nor a spin setting in
        assert g.limit(m.w_R, m.w_L, m.chi, m.omega, *s.tau, DT) == s.tau
        assert not g.active
        peak = max(peak, *map(abs, g.slip))
    assert peak > (0.05 if 'low_friction' not in scenario else 1e-4)   # the slip was there


def test_never_more_torque_than_asked():
    """Same sign, no larger magnitude, for random sequences that spin, stick and release."""
    rng = random.Random(7)
    g = _guard(hold_s=0.03, slip_gain=50.0)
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


def test_ceiling_is_the_transmissible_torque_minus_the_slip_term():
    """
    DESIGN 13: T = d tau' - (I_W / (r dt)) d (s - s') + k_s (s_t + k_t |v| - d s), T >= 0.

    The wheel spins forward over a body at rest (s_on = 0.1 m/s, target 0.005 m/s); the torque
    let through last (tau') and the slip change (s - s') give the wheel's own r F + tau_d.
    """
    g = _guard(slip_gain=2.0, target_slip=0.005, target_ratio=0.03)
    assert g.limit(0.05 / R, 0.0, 0.0, 0.0, 3.0, 0.0, DT) == (3.0, 0.0)   # rolls: untouched
    assert g.limit(0.2 / R, 0.0, 0.0, 0.0, 3.0, 0.0, DT) == (0.0, 0.0)    # a spin: 3 N m - 10
    # Slip 0.2 -> 0.19 m/s under zero torque: r F = I_W 0.01 / (r dt) = 0.667 N m transmitted.
    rf = I_W * 0.01 / (R * DT)
    expect = rf + 2.0 * (0.005 - 0.19)
    assert g.limit(0.19 / R, 0.0, 0.0, 0.0, 3.0, 0.0, DT)[0] == pytest.approx(expect)
    # Slip 0.19 -> 0.185 m/s under that torque; then held there: the slip term alone acts,
    # and a ceiling that would turn negative is 0 (the guard never reverses a torque).
    out = g.limit(0.185 / R, 0.0, 0.0, 0.0, 3.0, 0.0, DT)[0]
    expect += I_W * 0.005 / (R * DT) + 2.0 * (0.005 - 0.185)
    assert out == pytest.approx(expect) and 0.0 < out < 3.0
    assert expect + 2.0 * (0.005 - 0.185) < 0.0
    assert g.limit(0.185 / R, 0.0, 0.0, 0.0, 3.0, 0.0, DT)[0] == 0.0
    # A command below the ceiling (2.04 N m as the slip falls to 0.15) passes; a braking one
    # always does.
    assert g.limit(0.15 / R, 0.0, 0.0, 0.0, 0.1, 0.0, DT) == (0.1, 0.0)
    assert g.limit(0.15 / R, 0.0, 0.0, 0.0, -4.0, 0.0, DT) == (-4.0, 0.0)
    # Backwards spin at 0.5 m/s forward body speed (s_on = 0.4): the same in the spin direction.
    g.reset()
    w = (0.5 - 0.6) / R
    assert g.limit(w, 0.5 / R, 0.5, 0.0, -3.0, 1.0, DT) == (0.0, 1.0)
    out = g.limit(w + 0.02 / R, 0.5 / R, 0.5, 0.0, -3.0, 1.0, DT)[0]
    assert out == pytest.approx(-(I_W * 0.02 / (R * DT) + 2.0 * (0.005 + 0.03 * 0.5 - 0.58)))
    assert out < 0.0 and g.active


def test_spinning_reports_a_spin_setting_in_without_changing_a_torque():
    """
    A slip above onset_slip growing faster than onset_accel is reported before s_on trips.

    At rest s_on = 0.1 m/s; defaults a_on = 2.5 m/s^2 (0.025 m/s a 10 ms period), s_a = 0.05.
    """
    g = _guard()
    assert not g.spinning(0.06 / R, 0.0, 0.0, 0.0)            # no slip seen yet
    assert g.limit(0.06 / R, 0.0, 0.0, 0.0, 5.0, 5.0, DT) == (5.0, 5.0)
    assert g.spinning(0.09 / R, 0.0, 0.0, 0.0)                # +0.03 m/s in 10 ms: sets in
    assert not g.spinning(0.08 / R, 0.0, 0.0, 0.0)            # +0.02: a slip that settles
    assert not g.spinning(0.05 / R, 0.0, 0.0, 0.0)            # falling back
    assert not g.spinning(0.06 / R, 0.045 / R, 0.0, 0.0)      # the left one below s_a
    assert g.spinning(0.06 / R, -0.08 / R, 0.0, 0.0)          # the left one, backwards
    assert g.limit(0.09 / R, 0.0, 0.0, 0.0, 5.0, 5.0, DT) == (5.0, 5.0)   # only reported
    assert not g.active
    g.reset()
    assert not g.spinning(0.09 / R, 0.0, 0.0, 0.0)            # after a reset: no slip seen
    assert not _guard(enabled=False).spinning(1.0 / R, 0.0, 0.0, 0.0)


def test_release_hysteresis_and_hold_off():
    """
    Release once the slip stayed below release_fraction s_on for hold_s and the command fits.

    In the band (0.05 to 0.1 m/s at rest) the limit stays and the hold-off restarts.
    """
    g = _guard(hold_s=0.1, slip_gain=2.0, target_slip=0.005)
    assert g.limit(1.0 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT) == (0.0, 0.0)
    for _ in range(50):                              # 0.08 m/s: in the band, for 0.5 s
        g.limit(0.08 / R, 0.0, 0.0, 0.0, 0.001, 0.0, DT)
        assert g.active                              # even when the command fits
    assert g.limit(0.08 / R, 0.0, 0.0, 0.0, 0.001, 0.0, DT) == (0.0, 0.0)   # above target
    active = []
    for _ in range(20):                              # 0.002 m/s, below the target 0.005
        assert g.limit(0.002 / R, 0.0, 0.0, 0.0, 0.001, 0.0, DT) == (0.001, 0.0)
        active.append(g.active)
    assert active == [True] * 9 + [False] * 11       # hold-off 0.1 s, then released
    assert g.limit(0.002 / R, 0.0, 0.0, 0.0, 20.0, 0.0, DT) == (20.0, 0.0)   # released
    g.limit(1.0 / R, 0.0, 0.0, 0.0, 10.0, 0.0, DT)
    g.reset()
    assert not g.active and g.limit(0.0, 0.0, 0.0, 0.0, 10.0, 0.0, DT) == (10.0, 0.0)


def _spin_run(guarded, initial_speed, **kw):
    """
    Drive the traction plant on mu 0.03 with 20 N m (right), 18 N m (left) for 2 s.

    Returns the peak slip [m/s], the speed gained [m/s] and the smallest longitudinal force
    over mu N of both wheels while limited in the second second (from the wheel equation,
    ``r F = tau - tau_d - I_W w_dot``, DESIGN 2.6).
    """
    cfg = plant_config({'traction.enabled': True, 'traction.mu': 0.03,
                        'initial_velocity': [initial_speed, 0.0]})
    plant = Plant(cfg, DT)
    g = _guard(**kw)
    peak = 0.0
    force = []
    for k in range(200):
        w_R, w_L, chi, _, omega = plant.state[5:]
        tau = g.limit(w_R, w_L, chi, omega, 20.0, 18.0, DT) if guarded else (20.0, 18.0)
        ev = evaluate(k * DT, plant.state, tau, cfg.params)
        if g.active and k >= 100:
            force += [(tau[0] - ev.tau_d_R - I_W * ev.state_dot[5]) / (R * MU_N),
                      (tau[1] - ev.tau_d_L - I_W * ev.state_dot[6]) / (R * MU_N)]
        assert plant.step(tau)
        w_R, w_L, chi, _, omega = plant.state[5:]
        peak = max(peak, abs(R * w_R - chi - B * omega), abs(R * w_L - chi + B * omega))
    return peak, plant.state[7] - initial_speed, min(force, default=0.0)


@pytest.mark.parametrize('speed', [0.0, 0.5, 1.0])
def test_on_ice_the_guard_keeps_the_slip_below_1_m_s_and_transmits_the_floor_s_force(speed):
    """
    Peak slip < 1 m/s with the guard, > 5 m/s without; the guarded robot accelerates.

    The floor transmits at most mu (share) g = 0.235 m/s^2 (0.47 m/s in 2 s). The default
    target 0.04 m/s (DESIGN 13) lies low on the curve at speed (rho = 0.04 at 1 m/s): each
    wheel transmits at least 45 % of mu N and the robot gains 80 % of the 0.47 m/s; with
    the target on the curve's knee (k_t = 0.1: rho 0.1 to 0.14) at least 97 % of mu N and of
    the speed.
    """
    free, _, _ = _spin_run(False, speed)
    peak, gain, force = _spin_run(True, speed)
    assert peak < 1.0 and free > 5.0, (peak, free)
    assert force > 0.45 and gain > 0.8 * 0.47, (force, gain)
    peak, gain, force = _spin_run(True, speed, target_ratio=0.1)
    assert peak < 1.0 and force > 0.97 and gain > 0.97 * 0.47, (peak, force, gain)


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
