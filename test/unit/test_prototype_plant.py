"""
The plant's closed-form 2x2 solve (wmr_sim.model) against the matrix form of DESIGN 2.3.

``bench sim``'s numpy prototype writes the dynamics as
``(Mbar + Q diag(A) + G a_eta^T) v_dot = tau - tau_d - h - Q b_delta - G c_eta`` with numpy
matrices and ``np.linalg.solve``: an independent implementation of the same equations. On every
floor of ``test_model.py`` and an odd robot, both must give the same rates and body twist.
"""

import numpy as np
import pytest
from test_model import DISTURBANCE, ODD_ROBOT, SLIPS

from wmr_adp_control.tools.bench.prototype import matrix_rates
from wmr_sim.model import evaluate, PlantParams


@pytest.mark.parametrize('floor', sorted(SLIPS))
def test_matrix_form_equals_the_closed_form(floor):
    p = PlantParams(robot=ODD_ROBOT, slip=SLIPS[floor], disturbance=DISTURBANCE)
    rng = np.random.default_rng(3)
    for _ in range(40):
        s = np.array([rng.uniform(-0.6, 0.8), rng.uniform(-0.5, 0.8), rng.uniform(-4, 4),
                      0.0, 0.0, rng.uniform(-8, 8), rng.uniform(-8, 8)])
        t = float(rng.uniform(0.0, 4.0))
        tau = tuple(rng.uniform(-15, 15, size=2))
        rates, twist = matrix_rates(t, s, tau, p)
        ev = evaluate(t, tuple(s), tau, p)
        assert rates == pytest.approx(ev.state_dot, rel=1e-10, abs=1e-10)
        assert twist == pytest.approx((ev.chi, ev.eta_dot, ev.omega), rel=1e-12, abs=1e-12)
