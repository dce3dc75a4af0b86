"""
Oracles for the disturbance observer (DESIGN 4).

The x-system of DESIGN 3 is frozen at a steady-tracking point (K, N from tracking.model_terms)
and integrated exactly (matrix exponential, torque held over the control period, the
disturbance d(t) = d0 + c t integrated exactly as well). Against it:

* one step with x held equals the exact solution of DESIGN 4's law (scipy solve_ivp), so a
  changed sign or gain in the sigma law fails;
* composite use (tau = -F x - N^-1 d_hat, as the controller does): a constant d is estimated
  with time constant 1/l_d (the e^-1 time within one control period of 1/l_d) and without
  steady error; a ramp c t is followed with the steady lag c / l_d (within one period of
  the ramp, c dt);
* the DESIGN 4 error dynamics (d - d_hat)' = -l_d (d - d_hat) + d_dot do not depend on the
  control: with the torque held at zero (x accelerating) the constant d must still be
  estimated and the ramp lag must still be c / l_d.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_continuous_are

from wmr_adp_control.observer import DisturbanceObserver
from wmr_adp_control.tracking import model_terms, TrackingParams

TP = TrackingParams()          # Table 1, L = 0.2, lambda = 1
DT = 0.01                      # the default control period
D0 = np.array([0.8, -0.5])     # m/s^2, the size of the default scenario's d
RAMP = np.array([0.3, 0.2])    # m/s^3


def frozen_model(omega):
    mt = model_terms(TP.lookahead + 0.02, 0.01, omega, TP)
    K, N = np.array(mt.K).reshape(2, 2), np.array(mt.N).reshape(2, 2)
    lam = TP.lam
    A = np.block([[-lam * np.eye(2), np.eye(2)], [-lam * K, K]])
    Bm = np.vstack([np.zeros((2, 2)), N])
    return mt, A, Bm, N


def augmented_model(omega):
    """
    Return ``(model terms, N, LQR gain F, one-period transition Phi)`` of the augmented system.

    The augmented system is z = [x (4), d (2), c (2), tau (2)]: x' = A x + Bm tau + [0; d],
    d' = c, c' = 0, tau' = 0.
    """
    mt, A, Bm, N = frozen_model(omega)
    F = Bm.T @ solve_continuous_are(A, Bm, np.eye(4), np.eye(2))
    M = np.zeros((10, 10))
    M[:4, :4] = A
    M[2:4, 4:6] = np.eye(2)
    M[4:6, 6:8] = np.eye(2)
    M[:4, 8:10] = Bm
    return mt, N, F, expm(M * DT)


def run(ld, omega, control, ramp=np.zeros(2), T=2.0):
    """Observer on the exactly integrated x-system; returns times and d - d_hat."""
    mt, N, F, Phi = augmented_model(omega)
    obs = DisturbanceObserver(ld, TP.lam)
    z = np.concatenate([np.zeros(4), D0, ramp, np.zeros(2)])
    ts, errs = [], []
    for k in range(int(round(T / DT))):
        x = z[:4]
        d_hat = np.array(obs.estimate(tuple(x)))
        ts.append(k * DT)
        errs.append(z[4:6] - d_hat)
        if control == 'composite':
            tau = -F @ x - np.linalg.solve(N, d_hat)
        else:                                   # torque held at zero: x accelerates under d
            tau = np.zeros(2)
        obs.propagate(tuple(x), mt.K, mt.N, tuple(tau), DT)
        z[8:10] = tau
        z = Phi @ z
    return np.array(ts), np.array(errs)


def efold_time(ts, errs):
    """First time at which |d - d_hat| falls to e^-1 of its initial value (log-interpolated)."""
    n = np.linalg.norm(errs, axis=1) / np.linalg.norm(errs[0])
    i = int(np.argmax(n < math.exp(-1.0)))
    assert i > 0
    a, b = math.log(n[i - 1]), math.log(n[i])
    return ts[i - 1] + (a + 1.0) / (a - b) * (ts[i] - ts[i - 1])


# --------------------------------------------------------------------------------------------

def test_first_estimate_is_zero_and_reset_restarts():
    obs = DisturbanceObserver(10.0, 1.0)
    x = (0.1, -0.2, 0.3, 0.4)
    assert obs.estimate(x) == (0.0, 0.0)
    obs.propagate(x, (0.1, 0.0, 0.0, 0.1), (1.0, 0.0, 0.0, 1.0), (0.5, -0.5), 0.01)
    assert obs.estimate(x) != (0.0, 0.0)
    obs.reset()
    assert obs.estimate((1.0, 2.0, 3.0, 4.0)) == (0.0, 0.0)


@pytest.mark.parametrize('gain', [0.0, -1.0])
def test_gain_must_be_positive(gain):
    with pytest.raises(ValueError, match='observer.gain'):
        DisturbanceObserver(gain, 1.0)


@pytest.mark.parametrize('gain', [1e-3, 0.5])
def test_any_positive_gain_is_accepted(gain):
    assert DisturbanceObserver(gain, 1.0).gain == gain


@pytest.mark.parametrize('ld, dt', [(50.0, 0.01), (5.0, 0.01), (300.0, 0.01), (20.0, 0.002)])
def test_one_step_is_the_exact_solution_of_the_design_law_for_held_x(ld, dt):
    """
    With x held over the step, one observer step is the exact solution of the DESIGN 4 law.

    With x (so x2) held over the step, d_hat = sigma + l_d x2 obeys
    d_hat' = sigma' = -l_d (d_hat + K x2 - lambda K x1 + N tau) (DESIGN 4), for any l_d dt.
    """
    rng = np.random.default_rng(int(ld))
    lam = 1.3
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, 4)
        K = rng.uniform(-0.3, 0.3, (2, 2))
        N = rng.uniform(-0.5, 0.5, (2, 2))
        tau = rng.uniform(-3, 3, 2)
        obs = DisturbanceObserver(ld, lam)
        assert obs.estimate(tuple(x)) == (0.0, 0.0)
        obs.propagate(tuple(x), tuple(K.ravel()), tuple(N.ravel()), tuple(tau), dt)

        def rhs(t, dh):
            return -ld * (dh + K @ x[2:] - lam * K @ x[:2] + N @ tau)

        sol = solve_ivp(rhs, (0.0, dt), np.zeros(2), rtol=1e-12, atol=1e-14, method='DOP853')
        d1 = obs.estimate(tuple(x))
        assert d1 == pytest.approx(tuple(sol.y[:, -1]), rel=1e-9, abs=1e-12)
        # a second step from a non-zero estimate
        obs.propagate(tuple(x), tuple(K.ravel()), tuple(N.ravel()), tuple(tau), dt)
        sol = solve_ivp(rhs, (0.0, dt), np.array(d1), rtol=1e-12, atol=1e-14, method='DOP853')
        assert obs.estimate(tuple(x)) == pytest.approx(tuple(sol.y[:, -1]), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('omega', [0.0, 0.25])
@pytest.mark.parametrize('ld', [5.0, 20.0, 50.0])
def test_constant_disturbance_time_constant(ld, omega):
    """
    The observer tracks a constant d with time constant 1/l_d, within one control period.

    e^-1 time = 1/l_d within one control period (DESIGN 4 / the issue); measured 1/l_d to
    within 1e-7 s for l_d = 5, 20, 50 with the d_hat-form discretisation (195/45/14 ms with
    the earlier held-x sigma step). Residual after 2 s: measured < 5e-5 of |d|; bound 1 %.
    """
    ts, errs = run(ld, omega, 'composite')
    assert abs(efold_time(ts, errs) - 1.0 / ld) <= DT
    assert np.linalg.norm(errs[-1]) < 0.01 * np.linalg.norm(D0)


@pytest.mark.parametrize('ld', [5.0, 20.0, 50.0])
def test_ramp_disturbance_steady_lag(ld):
    """
    A ramp d = d0 + c t is tracked with the steady lag c / l_d (within c dt).

    Measured lag / (c / l_d) = 1.0002, 1.0033, 1.021 for l_d = 5, 20, 50 (the excess is the
    half-period delay of sampling, c dt / 2 at most).
    """
    ts, errs = run(ld, 0.25, 'composite', ramp=RAMP, T=3.0)
    lag = errs[-1]
    assert np.all(np.abs(lag - RAMP / ld) <= np.abs(RAMP) * DT)
    # ... and it is steady: the last 0.5 s are flat
    assert np.abs(errs[-50:] - lag).max() <= np.abs(RAMP).max() * DT


@pytest.mark.parametrize('ld', [5.0, 50.0])
def test_constant_disturbance_is_estimated_whatever_the_torque(ld):
    """
    Torque held at zero, so x2 accelerates under d.

    DESIGN 4: (d - d_hat)' = -l_d (d - d_hat) for a constant d regardless of the control. Bound 5 %
    of |d| after 3 s: measured 2.4-2.6 % at l_d = 5 and 25-28 % at l_d = 50 with the earlier held-x
    sigma step; the d_hat-form discretisation of observer.py gives < 0.01 %.
    """
    ts, errs = run(ld, 0.25, 'zero', T=3.0)
    assert np.all(np.abs(errs[-1]) <= 0.05 * np.abs(D0))


@pytest.mark.parametrize('ld', [5.0, 50.0])
def test_ramp_lag_does_not_depend_on_the_torque(ld):
    """Torque held at zero: the lag of a ramp must still be c / l_d (within c dt)."""
    ts, errs = run(ld, 0.25, 'zero', ramp=RAMP, T=3.0)
    assert np.all(np.abs(errs[-1] - RAMP / ld) <= np.abs(RAMP) * DT)


def run_lossy(ld, control, lost, ramp=np.zeros(2), T=3.0, use_times=True):
    """
    Run as ``run`` does, but the states of the ticks in ``lost`` never reach the observer.

    The controller holds its last torque over the lost ticks (controller_node in real time)
    and the next state arrives after two or more periods. ``use_times`` False differences
    over the nominal period anyway (what the observer did before it took the states' times).
    """
    mt, N, F, Phi = augmented_model(0.25)
    obs = DisturbanceObserver(ld, TP.lam)
    z = np.concatenate([np.zeros(4), D0, ramp, np.zeros(2)])
    tau = np.zeros(2)
    ts, errs = [], []
    for k in range(int(round(T / DT))):
        if k not in lost:
            t, x = k * DT, z[:4]
            d_hat = np.array(obs.estimate(tuple(x), t if use_times else None))
            ts.append(t)
            errs.append(z[4:6] - d_hat)
            tau = -F @ x - np.linalg.solve(N, d_hat) if control == 'composite' else np.zeros(2)
            obs.propagate(tuple(x), mt.K, mt.N, tuple(tau), DT, t if use_times else None)
        z[8:10] = tau
        z = Phi @ z
    return np.array(ts), np.array(errs)


LOST = frozenset(k for k in range(1, 300) if np.random.default_rng(7).random(300)[k] < 0.2)


@pytest.mark.parametrize('control', ['composite', 'zero'])
@pytest.mark.parametrize('ld', [5.0, 50.0])
def test_lost_states_leave_the_estimate_unbiased(ld, control):
    """
    With 20 % of the states lost the estimate of a constant or a ramp d stays unbiased.

    20 % of the states lost (seeded): the differences span the real interval, so the d_hat
    form stays exact for a constant d (e^-1 time 1/l_d, measured to 1e-7 s; only the
    e^-l_d t transient remains), and a ramp's lag is still c / l_d (within 2 c dt: a lost
    sample can straddle the end). With the torque held at zero (x accelerating), differencing
    over the nominal period instead misses d by far: measured 34 % (l_d = 5) and 141 %
    (l_d = 50) of |d|.
    """
    assert 0.15 < len(LOST) / 300 < 0.25
    ts, errs = run_lossy(ld, control, LOST)
    if control == 'composite':
        assert abs(efold_time(ts, errs) - 1.0 / ld) <= DT
    assert np.all(np.abs(errs[-30:]) <= 1e-4 * np.abs(D0))    # e^-l_d t decay: 3e-6 at l_d = 5
    ts, errs = run_lossy(ld, control, LOST, ramp=RAMP)
    assert np.all(np.abs(errs[-1] - RAMP / ld) <= np.abs(RAMP) * 2 * DT)
    if control == 'zero':
        _, nominal = run_lossy(ld, control, LOST, use_times=False)
        assert np.abs(nominal[-30:]).max() > 0.2 * np.abs(D0).min()   # the test can tell


def test_the_same_state_again_changes_nothing_and_time_going_back_restarts():
    mt, *_ = frozen_model(0.0)
    obs = DisturbanceObserver(20.0, TP.lam)
    x0, x1 = (0.1, -0.2, 0.3, 0.4), (0.1, -0.19, 0.31, 0.38)
    obs.estimate(x0, 1.0)
    obs.propagate(x0, mt.K, mt.N, (0.5, -0.5), DT, 1.0)
    d = obs.estimate(x1, 1.01)
    assert d != (0.0, 0.0)
    obs.propagate(x1, mt.K, mt.N, (0.5, -0.5), DT, 1.01)
    assert obs.estimate(x1, 1.01) == d              # no new state: no new information
    obs.propagate(x1, mt.K, mt.N, (0.4, -0.4), DT, 1.01)
    assert obs.estimate((0.0, 0.0, 0.0, 0.0), 0.5) == (0.0, 0.0)    # time went back
