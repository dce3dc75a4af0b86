"""
Oracles for the Kalman form of the disturbance observer (DESIGN 4.4).

* The closed-form discretisation against an independent one: the transition by the matrix
  exponential of the axis model, the process noise by quadrature of ``e^{As} Qc e^{A^T s}``.
* Consistency: the truth is simulated from the filter's own model (process noise drawn with
  the discretised covariance, white measurement noise); over seeded Monte Carlo runs the mean
  NEES of the 3-state of each axis lies in its two-sided 95 % chi-square band.
* The time-varying covariance converges to the steady-state solution of scipy's discrete
  algebraic Riccati equation (an independent solver).
* A constant disturbance under noise is estimated without bias, within the reported variance.
* The measurement variance of x2 from the odometry's covariance against Monte Carlo of the
  error coordinates.
"""

import math
import random

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_discrete_are
from scipy.stats import chi2

from wmr_adp_control.kalman_observer import axis_noise, discretise, KalmanObserver, KalmanParams
from wmr_adp_control.tracking import tracking_state, TrackingParams
from wmr_adp_control.trajectories import Reference

LAM = 1.0
DT = 0.01
P = KalmanParams(disturbance_psd=0.05, disturbance_rate_psd=3.0)   # all three states live


def axis_A():
    A = np.zeros((3, 3))
    A[0, 1], A[1, 2] = 1.0, 1.0
    return A


@pytest.mark.parametrize('h', [DT, 0.037])
def test_discretisation_matches_quadrature(h):
    F, G, Q = (np.array(m) for m in discretise(h, P))
    A = axis_A()
    np.testing.assert_allclose(F, expm(A * h), rtol=1e-12, atol=1e-15)
    b = np.array([1.0, 0.0, 0.0])
    g, _ = quad_vec(lambda s: expm(A * s) @ b, 0.0, h)
    np.testing.assert_allclose(G, g, rtol=1e-9, atol=1e-15)
    Qc = np.diag([P.accel_psd, P.disturbance_psd, P.disturbance_rate_psd])
    q, _ = quad_vec(lambda s: expm(A * s) @ Qc @ expm(A * s).T, 0.0, h, epsrel=1e-12)
    np.testing.assert_allclose(Q, q, rtol=1e-7, atol=1e-18)


def simulate_axis(rng, steps, r2, u=0.3):
    """Return the true states [x2, d, r] and the x2 measurements of one axis (own model)."""
    F, G, Q = (np.array(m) for m in discretise(DT, P))
    Lq = np.linalg.cholesky(Q)
    s = np.array([0.02, 0.3, 0.0]) + rng.normal(size=3) * [0, 1.0, 1.0]
    truth, z = [], []
    for _ in range(steps):
        truth.append(s.copy())
        z.append(s[0] + math.sqrt(r2) * rng.normal())
        s = F @ s + G * u + Lq @ rng.normal(size=3)
    return np.array(truth), np.array(z)


def run_filter(z, r2, u=0.3):
    """Run the observer on one axis (the second axis is fed zeros); return states and P."""
    obs = KalmanObserver(P, LAM)
    K0 = (0.0, 0.0, 0.0, 0.0)
    N = (1.0, 0.0, 0.0, 1.0)   # u enters as N tau with tau = (u, 0)
    est, cov = [], []
    for k, z2 in enumerate(z):
        obs.estimate((0.0, 0.0, z2, 0.0), (r2, r2), k * DT)
        ax = obs._axes[0]
        est.append(list(ax.s))
        cov.append(np.reshape(ax.P, (3, 3)))     # row-major
        obs.propagate(K0, N, (u, 0.0), k * DT)
    return np.array(est), np.array(cov)


def mean_nees(runs, filter_r2, r2=0.01 ** 2, steps=400, burn=100):
    """Return the NEES per step, averaged over ``runs`` seeded runs of the filter's own model."""
    nees = np.zeros(steps - burn)
    for seed in range(runs):
        truth, z = simulate_axis(np.random.default_rng(seed), steps, r2)
        est, cov = run_filter(z, filter_r2)
        e = (est - truth)[burn:]
        nees += np.einsum('ki,kij,kj->k', e, np.linalg.inv(cov[burn:]), e)
    return nees / runs


def test_nees_in_the_chi_square_band():
    runs = 40
    mean = mean_nees(runs, 0.01 ** 2)
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    inside = np.mean((mean > lo) & (mean < hi))
    print(f'mean NEES {mean.mean():.3f} (3 dof), band [{lo:.2f}, {hi:.2f}], {inside:.0%} inside')
    assert lo < mean.mean() < hi
    assert inside > 0.85


def test_a_wrong_noise_model_fails_the_nees_band():
    """The same check with the measurement variance understated tenfold: outside the band."""
    runs = 20
    assert mean_nees(runs, 0.01 ** 2 / 10.0).mean() > chi2.ppf(0.975, 3 * runs) / runs


def test_covariance_converges_to_the_riccati_solution():
    r2 = 0.01 ** 2
    _, z = simulate_axis(np.random.default_rng(3), 3000, r2)
    _, cov = run_filter(z, r2)
    F, _, Q = (np.array(m) for m in discretise(DT, P))
    H = np.array([[1.0, 0.0, 0.0]])
    R = np.array([[r2]])
    prior = solve_discrete_are(F.T, H.T, Q, R)        # steady predicted covariance
    post = prior - prior @ H.T @ np.linalg.solve(H @ prior @ H.T + R, H @ prior)
    np.testing.assert_allclose(cov[-1], post, rtol=1e-5, atol=1e-14)


def test_constant_disturbance_estimated_within_its_variance():
    """A truth with d = 0.4 constant, no process noise: d_hat is unbiased over seeds."""
    r2 = 0.01 ** 2
    F, G, _ = (np.array(m) for m in discretise(DT, P))
    errs, sds = [], []
    for seed in range(30):
        rng = np.random.default_rng(100 + seed)
        s = np.array([0.0, 0.4, 0.0])
        z = []
        for _ in range(500):
            z.append(s[0] + 0.01 * rng.normal())
            s = F @ s + G * (-0.4)      # the control cancels d: x2 stays at rest
        est, cov = run_filter(np.array(z), r2, u=-0.4)
        errs.append(est[-1, 1] - 0.4)
        sds.append(math.sqrt(cov[-1, 1, 1]))
    errs = np.array(errs)
    sd = float(np.mean(sds))
    print(f'd_hat error mean {errs.mean():.4f}, std {errs.std():.4f}; reported std {sd:.4f}')
    assert abs(errs.mean()) < 3.0 * sd / math.sqrt(len(errs))
    assert errs.std() < 1.5 * sd          # the process noise makes the reported std larger


@pytest.mark.parametrize('speed', [0.0, 0.5])
def test_axis_noise_against_monte_carlo_of_the_error_coordinates(speed):
    """The variance of x2 from noisy odometry at the steady point e = (L, 0), moving or not."""
    rng = random.Random(5)
    tp = TrackingParams()
    sp, sy, sv, se, sw = 0.002, 0.01, 0.01, 0.02, 0.01     # heading noise of an estimator
    r21, r22 = axis_noise((sp ** 2, sp ** 2, sy ** 2), (sv ** 2, se ** 2, sw ** 2),
                          tp.lookahead, tp.lam, speed)
    # M at the origin heading 0.3 rad, on the reference (T = M + L heading), both moving at
    # ``speed`` along the heading.
    psi = 0.3
    c, s = math.cos(psi), math.sin(psi)
    ref = Reference(0.0, 0.0, psi, speed * c, speed * s, 0.0, 0.0, 0.0, 0.0)
    x2 = []
    for _ in range(40000):
        ts = tracking_state(rng.gauss(0, sp), rng.gauss(0, sp), psi + rng.gauss(0, sy),
                            speed + rng.gauss(0, sv), rng.gauss(0, se), rng.gauss(0, sw), ref,
                            tp)
        x2.append(ts.x[2:])
    v = np.var(np.array(x2), axis=0)
    print(f'speed {speed}: x2 variance Monte Carlo {v}, axis_noise {(r21, r22)}')
    assert v[0] == pytest.approx(r21, rel=0.05)
    assert v[1] == pytest.approx(r22, rel=0.05)


def test_default_is_a_random_walk_whose_nees_is_in_band():
    """The default (q_r = 0): d a random walk, the slope stays 0; NEES of [x2, d] in band."""
    p = KalmanParams()
    assert p.disturbance_rate_psd == 0.0
    F3, G3, Q3 = discretise(DT, p)
    F, G, Q = np.array(F3)[:2, :2], np.array(G3)[:2], np.array(Q3)[:2, :2]
    r2, runs, steps, burn = 0.01 ** 2, 40, 400, 100
    Lq = np.linalg.cholesky(Q)
    nees = np.zeros(steps - burn)
    for seed in range(runs):
        rng = np.random.default_rng(200 + seed)
        s_true = np.array([0.02, 0.3 + rng.normal()])
        obs = KalmanObserver(p, LAM)
        for k in range(steps):
            z = s_true[0] + 0.01 * rng.normal()
            obs.estimate((0.0, 0.0, z, 0.0), (r2, r2), k * DT)
            ax = obs._axes[0]
            assert ax.s[2] == 0.0
            if k >= burn:
                e = np.array(ax.s[:2]) - s_true
                nees[k - burn] += e @ np.linalg.solve(np.reshape(ax.P, (3, 3))[:2, :2], e)
            obs.propagate((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 1.0), (0.3, 0.0), k * DT)
            s_true = F @ s_true + G * 0.3 + Lq @ rng.normal(size=2)
    lo, hi = chi2.ppf([0.025, 0.975], 2 * runs) / runs
    print(f'random walk: mean NEES {(nees / runs).mean():.3f} (2 dof), band [{lo:.2f}, {hi:.2f}]')
    assert lo < (nees / runs).mean() < hi
