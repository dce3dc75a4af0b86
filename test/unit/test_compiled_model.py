"""
The compiled plant (DESIGN 20) against the Python model it transcribes (DESIGN 2.2-2.4).

``wmr_sim.model`` is checked against physics in ``test_model.py`` (Newton-Euler, energy, the
full-slip limit); here the numba transcription must give the same numbers on every floor of
that file (patch edges and time window, lateral skid, exogenous slip, every disturbance
component) for an odd robot, at random states, times and torques: every rate and every
evaluation quantity, and whole RK4 periods. A dropped or reordered term shows as a difference
many orders above the 1e-12 relative tolerance (the two run the same operations in the same
order; measured difference: 0).
"""

import math

import numpy as np
import pytest
from test_model import DISTURBANCE, ODD_ROBOT, SLIPS

from wmr_sim.compiled_model import compiled_dynamics
from wmr_sim.dynamics import dynamics_model, PythonDynamics
from wmr_sim.integrator import integrate
from wmr_sim.model import evaluate, PlantParams
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config
from wmr_sim.tyre import ContactParams

RTOL = 1e-12


def _close(a, b):
    return all(abs(x - y) <= RTOL * max(1.0, abs(x)) for x, y in zip(a, b))


def _cases(seed, n):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        state = (rng.uniform(-0.6, 0.8), rng.uniform(-0.5, 0.8), rng.uniform(-4, 4),
                 rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-8, 8), rng.uniform(-8, 8))
        yield float(rng.uniform(0.0, 4.0)), state, tuple(rng.uniform(-15, 15, size=2))


@pytest.mark.parametrize('floor', sorted(SLIPS))
@pytest.mark.parametrize('disturbed', [False, True])
def test_compiled_evaluation_equals_the_python_model(floor, disturbed):
    p = PlantParams(robot=ODD_ROBOT, slip=SLIPS[floor],
                    disturbance=DISTURBANCE if disturbed else PlantParams().disturbance)
    model = compiled_dynamics(p)
    for t, state, tau in _cases(7, 60):
        ref = evaluate(t, state, tau, p)
        got = model.evaluate(t, state, tau)
        assert _close(ref.state_dot, got.state_dot), (floor, t, state, tau)
        assert _close(ref[1:], got[1:]), (floor, t, state, tau)


@pytest.mark.parametrize('floor', sorted(SLIPS))
def test_compiled_rk4_period_equals_the_python_integrator(floor):
    p = PlantParams(robot=ODD_ROBOT, slip=SLIPS[floor], disturbance=DISTURBANCE)
    model = compiled_dynamics(p)
    for t, state, tau in _cases(11, 20):
        for substeps in (1, 5):
            ref = integrate(t, state, tau, 0.01, substeps, p)
            assert _close(ref, model.integrate(t, state, tau, 0.01, substeps))


def test_a_non_finite_state_stays_non_finite():
    """The plant halts on a non-finite state (wmr_sim.plant): the kernel must not hide one."""
    model = compiled_dynamics(PlantParams(robot=ODD_ROBOT, slip=SLIPS['combined']))
    out = model.integrate(0.0, (0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 1.0), (1.0, 1.0), 0.01, 5)
    assert not all(math.isfinite(v) for v in out)


def test_the_traction_model_runs_in_python_and_the_plant_steps_the_compiled_one():
    traction = PlantParams(traction=ContactParams())
    assert compiled_dynamics(traction) is None
    assert isinstance(dynamics_model(traction), PythonDynamics)
    cfg = plant_config({'slip.ratio': [0.2, 0.1], 'slip.lateral_gain': 0.3,
                        'disturbance.sinusoid.amplitude': [1.0, -1.0],
                        'disturbance.sinusoid.frequency_hz': 0.5})
    plant = Plant(cfg, 0.01)
    plant.arm()
    start = plant.state
    plant.step((2.0, -1.0))
    assert _close(integrate(0.0, start, (2.0, -1.0), 0.01, plant.substeps, cfg.params),
                  plant.state)
    assert not isinstance(plant.model, PythonDynamics)
