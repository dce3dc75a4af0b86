"""
Mutation-testing gaps of wmr_adp_control.observer closed by oracles from DESIGN 4.

DESIGN 4 defines the observer state by ``d_hat = sigma + zeta(x)`` with ``zeta(x) = l_d x2``;
the module keeps ``sigma`` for inspection, but no test read it. Here ``sigma = d_hat - l_d x2``
after every estimate along a random sequence of states, models and torques.
"""

import numpy as np
import pytest

from wmr_adp_control.observer import DisturbanceObserver


@pytest.mark.parametrize('gain, lam', [(20.0, 1.0), (3.5, 1.7)])
def test_sigma_is_d_hat_minus_zeta(gain, lam):
    rng = np.random.default_rng(int(gain))
    obs = DisturbanceObserver(gain, lam)
    for _ in range(20):
        x = tuple(rng.uniform(-0.5, 0.5, 4))
        d_hat = obs.estimate(x)
        assert tuple(obs.d_hat) == d_hat
        assert obs.sigma == pytest.approx([d_hat[0] - gain * x[2], d_hat[1] - gain * x[3]],
                                          rel=1e-14, abs=1e-15)
        obs.propagate(x, tuple(rng.uniform(-0.3, 0.3, 4)), tuple(rng.uniform(-0.5, 0.5, 4)),
                      tuple(rng.uniform(-3.0, 3.0, 2)), 0.01)
    assert d_hat != (0.0, 0.0)


@pytest.mark.parametrize('dt', [0.0, -0.01])
def test_propagate_refuses_a_non_positive_step(dt):
    obs = DisturbanceObserver(10.0, 1.0)
    with pytest.raises(ValueError, match='dt'):
        obs.propagate((0.0, 0.0, 0.0, 0.0), (0.0,) * 4, (1.0, 0.0, 0.0, 1.0), (0.0, 0.0), dt)
