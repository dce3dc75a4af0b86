"""
Mutation-testing gaps of wmr_sim.slip closed by oracles from DESIGN 2.4.

The exogenous longitudinal slip is a sinusoid per wheel, ``delta_dot_i = A_i sin(2 pi f t +
phi_i)``, with its analytic time derivative. The existing tests only use profiles with f > 0
and both amplitudes non-zero; here one wheel at a time, and f = 0 (a constant offset
``A_i sin(phi_i)`` with zero derivative), which a branch guard that looks at only one of the
amplitudes (or at the frequency) would drop.
"""

import math

import numpy as np
import pytest

from wmr_sim.slip import evaluate_slip, SlipParams

R, B = 0.15, 0.3      # Table 1


@pytest.mark.parametrize('freq', [0.0, 0.6])
@pytest.mark.parametrize('amp', [(0.0, 0.03), (-0.025, 0.0)], ids=['left-only', 'right-only'])
def test_exogenous_delta_one_wheel_and_zero_frequency(amp, freq):
    phase = (0.4, 0.9)
    p = SlipParams(exo_delta_amplitude=amp, exo_delta_frequency_hz=freq, exo_delta_phase=phase)
    om = 2.0 * math.pi * freq
    rng = np.random.default_rng(3)
    for t in np.linspace(0.0, 4.0, 9):
        wR, wL = rng.uniform(-6.0, 6.0, 2)
        dd_R, dd_L, eta, A_R, A_L, b_R, b_L, a_R, a_L, c = evaluate_slip(
            t, 0.2, -0.1, 0.3, wR, wL, R, B, p)
        expected = [amp[i] * math.sin(om * t + phase[i]) for i in range(2)]
        expected_dot = [amp[i] * om * math.cos(om * t + phase[i]) for i in range(2)]
        assert (dd_R, dd_L) == pytest.approx(tuple(expected), abs=1e-15)
        assert (A_R, A_L) == (0.0, 0.0)                     # no slip ratio: no v_dot dependence
        assert (b_R, b_L) == pytest.approx(tuple(expected_dot), abs=1e-15)
        assert (eta, a_R, a_L, c) == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-15)
