"""
Oracles for the fixed-step RK4 integrator with zero-order-hold torque (DESIGN 2.4).

* one step on x' = a x equals the degree-4 Taylor polynomial of exp(a dt) (the RK4 stability
  polynomial), and the quadrature x' = t^3 is exact (Simpson weights, stage times);
* the torque is held over the step (the same value at all four stages);
* on the slip-aware plant with a sinusoidal disturbance the global error at a fixed end time
  falls by ~2^4 when the step halves;
* without slip, the kinetic energy gained along an RK4 run with a time-varying (piecewise
  constant) torque equals the work done by tau - tau_d, to the integrator's accuracy.
"""

import math

import numpy as np
import pytest

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.integrator import integrate, rk4_step
from wmr_sim.model import derivative, PlantParams
from wmr_sim.robot import RobotParams
from wmr_sim.slip import SlipParams


@pytest.mark.parametrize('z', [-2.0, -0.3, 0.1, 1.0])
def test_one_step_on_a_linear_ode_is_the_rk4_polynomial(z):
    a, dt = z / 0.1, 0.1

    def f(t, x, tau, p):
        return (a * x[0],)

    x1 = rk4_step(0.0, (1.0,), (0.0, 0.0), dt, None, f=f)[0]
    assert x1 == pytest.approx(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24, rel=1e-14)


def test_quadrature_of_a_cubic_is_exact():
    """
    On x' = t^3 + tau one RK4 step is exact (Simpson's rule) at the right stage times.

    RK4 reduces to Simpson's rule, exact for cubics, with the stage times t, t + dt/2,
    t + dt/2, t + dt.
    """
    def f(t, x, tau, p):
        return (t ** 3 + tau[0], 2.0 * t)

    t0, dt = 0.7, 0.3
    x = rk4_step(t0, (0.5, 0.0), (2.0, 0.0), dt, None, f=f)
    assert x[0] == pytest.approx(0.5 + ((t0 + dt) ** 4 - t0 ** 4) / 4 + 2.0 * dt, rel=1e-14)
    assert x[1] == pytest.approx((t0 + dt) ** 2 - t0 ** 2, rel=1e-14)


def test_torque_is_held_over_the_step():
    calls = []

    def f(t, x, tau, p):
        calls.append((t, tuple(tau)))
        return (0.0,) * len(x)

    rk4_step(2.0, (0.0,) * 7, (1.5, -0.25), 0.01, None, f=f)
    assert [c[1] for c in calls] == [(1.5, -0.25)] * 4
    assert [c[0] for c in calls] == pytest.approx([2.0, 2.005, 2.005, 2.01], abs=1e-15)


SMOOTH = PlantParams(
    robot=RobotParams(),
    slip=SlipParams(ratio_R=0.15, ratio_L=0.25, lateral_gain=0.2, patch_enabled=True,
                    patch_x=(-1.0, 1.5), patch_y=(-1.0, 1.0), patch_edge_width=0.5,
                    patch_ratio=0.2, patch_lateral_gain=0.2, exo_delta_amplitude=(0.02, -0.01),
                    exo_delta_frequency_hz=0.5, exo_eta_amplitude=0.01, exo_eta_frequency_hz=0.3),
    disturbance=DisturbanceParams(sine_amplitude=(0.8, -0.5), sine_frequency_hz=0.5,
                                  sine_phase=(0.0, 0.3)))
S0 = (0.0, -0.5, 0.3, 0.0, 0.0, 2.0, 1.0)


def test_integrate_equals_repeated_steps_at_the_right_times():
    tau = (1.0, -0.5)
    state = S0
    for i in range(7):
        state = rk4_step(1.0 + i * 0.05, state, tau, 0.05, SMOOTH)
    assert integrate(1.0, S0, tau, 0.35, 7, SMOOTH) == pytest.approx(state, abs=1e-14)


def test_rk4_converges_at_fourth_order_on_the_slipping_plant():
    """
    Error at T = 2 s against a 1600-step run: halving the step divides it by ~16.

    Measured ratios 15.9-16.0 for n = 25 ... 200 steps; the bound [12, 20] leaves room for
    the reference error (1e-14) and higher-order terms, and fails for any order-3 scheme (8).
    """
    tau, T = (1.2, 0.4), 2.0
    ref = np.array(integrate(0.0, S0, tau, T, 1600, SMOOTH))
    errors = [np.abs(np.array(integrate(0.0, S0, tau, T, n, SMOOTH)) - ref).max()
              for n in (25, 50, 100)]
    assert errors[0] > 1e-8            # the scenario is not trivially integrated
    for coarse, fine in zip(errors, errors[1:]):
        assert 12.0 < coarse / fine < 20.0


MBAR = np.array([[0.4825, -0.225], [-0.225, 0.4825]])
NOSLIP = PlantParams(disturbance=DisturbanceParams(constant=(0.1, 0.0), sine_amplitude=(0.8, -0.5),
                                                   sine_frequency_hz=0.5, sine_phase=(0.0, 0.3)))


def _with_work(t, s, tau, p):
    """Plant derivative augmented with the power of tau - tau_d (the work is state 8)."""
    td = disturbance_torque(t, p.disturbance)
    return derivative(t, s[:7], tau, p) + ((tau[0] - td[0]) * s[5] + (tau[1] - td[1]) * s[6],)


def _energy_error(substeps, T=10.0, period=0.02):
    s = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -0.5, 0.0)

    def energy(st):
        v = np.array(st[5:7])
        return 0.5 * v @ MBAR @ v

    e0 = energy(s)
    h = period / substeps
    worst = 0.0
    for k in range(int(round(T / period))):
        t = k * period
        tau = (2.0 * math.sin(0.7 * t) + 0.5, 1.5 * math.cos(1.1 * t))     # changes every period
        for i in range(substeps):
            s = rk4_step(t + i * h, s, tau, h, NOSLIP, f=_with_work)
        worst = max(worst, abs(energy(s) - e0 - s[7]))
    return worst, energy(s) - e0


def test_energy_gained_equals_work_done_along_an_rk4_run():
    """
    Along an RK4 run the energy gained equals the work done, up to a fourth-order error.

    |Delta E - W| over 10 s: measured 1.4e-7, 8.6e-9, 5.4e-10 J for h = 20, 10, 5 ms with
    Delta E = 28 J. Asserted: below 1e-8 of the energy change at h = 5 ms, and shrinking ~16x
    per halving of h (in [12, 20]).
    """
    errors = []
    for sub in (1, 2, 4):
        err, gained = _energy_error(sub)
        errors.append(err)
    assert abs(gained) > 10.0
    assert errors[-1] < 1e-8 * abs(gained)
    for coarse, fine in zip(errors, errors[1:]):
        assert 12.0 < coarse / fine < 20.0
