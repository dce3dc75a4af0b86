"""
Closed-loop oracles of the traction guard over the patch-friction sweep (DESIGN 13, issue 15).

The full controller (``make_controller``: DOB + ADP under the supervisor and the guard) on
``circle_low_friction`` and ``eight_low_friction`` with the patch at mu 0.3 down to 0.02, 60 s
each (two crossings). The issue's targets: the wheel slip stays below 1 m/s, the robot is never
lost, the control-point error returns to the nominal band within 5 s of leaving the patch,
and the critic does not learn while the guard holds it (a wheel limited or a spin setting in).

"Leaving" the patch, the nominal band (``|x1| <= 10 mm``, the start-anywhere band) and the
return time are those of :mod:`wmr_adp_control.tools.bench.traction_sweep`.
"""

import functools

import pytest

from wmr_adp_control.tools.bench.traction_sweep import run_crossings

RETURN_S = 5.0       # the target [s]
LOST = 1.0           # |x1| bound of the icy-strip test [m]
PEAK_SLIP = 1.0      # the target [m/s]


@functools.lru_cache(maxsize=None)
def _crossings(source_root, scenario, mu, shift=0.0):
    """Run 60 s of DOB + ADP over the patch at ``mu`` moved by ``shift`` [m]; its figures."""
    r = run_crossings(str(source_root / 'config' / 'scenarios' / f'{scenario}.yaml'),
                      'dob_adp', mu, shift)
    return {'peak': r['peak_slip_mps'], 'worst': r['worst_m'], 'limited_s': r['limited_s'],
            'exits': r['exits'], 'returns': r['returns_s'],
            'learned_while_limited': r['learned_while_held'], 'learned': r['learned']}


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
