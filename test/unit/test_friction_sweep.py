"""
Closed-loop oracles of the MuJoCo plant over the patch friction (DESIGN 24, issue 14 item 4).

The default scenario (the 2 m circle at 0.5 m/s across the patch on the right) on the
physics-engine plant, through :mod:`wmr_adp_control.tools.bench.friction_sweep` (what
``bench friction`` runs). The issue's target: DOB + ADP on the mu 0.03 patch tracks within
3 mm RMS (control point, the default window 60-120 s) without saturating. The physics oracle:
below the centripetal limit mu_c the floor cannot give the force that holds the circle, so no
method tracks; the limit itself from the statics (the wheels' share of the weight measured from
the engine's contact forces at rest against the lever-arm formula).
"""

import functools

import pytest

from wmr_adp_control.tools.bench.friction_sweep import (centripetal_limit, friction_scenario,
                                                        rest_loads, run_friction)

TARGET_RMS_M = 0.003      # the target [m]
SHORT_S = 40.0            # the physics oracle's runs [s]: one patch crossing in 20-40 s
SHORT_WINDOW = (20.0, 40.0)
SLIDE_FRACTION = 0.1      # a lateral slip speed of this share of the path speed: sliding


@functools.lru_cache(maxsize=None)
def _limit():
    sc = friction_scenario('dob_adp', 0.03)
    loads = rest_loads(sc)
    return loads, centripetal_limit(sc, loads)


def test_rest_loads_are_the_static_share():
    """At rest the contacts carry the weight; the wheels' share is the lever-arm formula's."""
    loads, lim = _limit()
    assert loads['total'] == pytest.approx(loads['weight'], rel=1e-4), loads
    assert loads['right'] == pytest.approx(loads['left'], rel=1e-6), loads
    assert loads['rear'] == 0.0, loads        # the rear caster only stops a tip
    assert lim['f_measured'] == pytest.approx(lim['f_formula'], rel=1e-3), lim


def test_refined_limit_is_the_per_wheel_friction_circle():
    """
    The refined mu_c: both wheels' resultants on their friction circles, above the simple one.

    At mu_c the lateral room sqrt((mu N_i)^2 - F_xi^2) of the two wheels sums to F_y; the
    yaw moment's longitudinal forces make it exceed v^2 / (R g f), and it is below the inner
    wheel's demand with the lateral force split evenly (the optimal split does better).
    """
    _, lim = _limit()
    mu = lim['mu_c_refined']
    room = sum(((mu * n) ** 2 - fx ** 2) ** 0.5
               for n, fx in ((lim['N_R_N'], lim['F_xR_N']), (lim['N_L_N'], lim['F_xL_N'])))
    assert room == pytest.approx(lim['F_y_N'], rel=1e-9), lim
    v, R, g = lim['v_mps'], lim['R_m'], lim['g_mps2']
    assert lim['mu_c_simple'] == pytest.approx(v * v / (R * g * lim['f_measured']), rel=1e-12)
    assert lim['mu_c_simple'] < mu < max(lim['demand_R'], lim['demand_L']), lim


def test_dob_adp_tracks_the_003_patch_within_3_mm_unsaturated():
    """The issue's target: DOB + ADP, mu 0.03 patch, the default 120 s and window 60-120 s."""
    r = run_friction('dob_adp', 0.03)
    assert r['eval_window_s'] == [60.0, 120.0] and r['duration_s'] == 120.0, r
    assert not r['halted'] and not r['lost'], r
    assert r['rms_control_point_error_m'] <= TARGET_RMS_M, r
    assert not r['saturated'], r


@pytest.mark.parametrize('method', ['dob_adp', 'dob_pd', 'pid', 'fl_pd', 'backstepping'])
def test_below_the_centripetal_limit_no_method_holds_the_circle(method):
    """
    On a patch at half the refined mu_c the robot leaves the circle whatever the method.

    40 s, window 20-40 s (the second crossing of the patch): the control-point error is ten
    times the tracking target and more, and the robot slides sideways (lateral slip speed a
    tenth of the path speed and more).
    """
    _, lim = _limit()
    r = run_friction(method, 0.5 * lim['mu_c_refined'], SHORT_S, SHORT_WINDOW)
    assert not r['halted'], r
    assert r['rms_control_point_error_m'] > 10.0 * TARGET_RMS_M, r
    assert r['max_control_point_error_m'] > 0.1, r
    assert r['peak_lateral_slip_mps'] > SLIDE_FRACTION * lim['v_mps'], r


def test_sliding_sets_in_at_the_refined_limit_not_the_simple_one():
    """
    Backstepping (the least torque activity) holds at 1.1 refined mu_c, not at the simple one.

    The simple limit is v^2 / (R g f). Above: no sideways slide (lateral slip speed under 2 %
    of the path speed: the contacts' creep). At the simple limit the yaw moment's share of the
    friction is missing: the robot slides sideways (a tenth of the path speed and more) and
    its error at least doubles.
    40 s, window 20-40 s.
    """
    _, lim = _limit()
    above = run_friction('backstepping', 1.1 * lim['mu_c_refined'], SHORT_S, SHORT_WINDOW)
    below = run_friction('backstepping', lim['mu_c_simple'], SHORT_S, SHORT_WINDOW)
    assert not above['halted'] and not below['halted'], (above, below)
    assert above['peak_lateral_slip_mps'] < 0.02 * lim['v_mps'], above
    assert below['peak_lateral_slip_mps'] > SLIDE_FRACTION * lim['v_mps'], below
    assert below['rms_control_point_error_m'] > 2.0 * above['rms_control_point_error_m'], \
        (above, below)
