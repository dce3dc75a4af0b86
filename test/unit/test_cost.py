"""
Oracles for the cost J of ``bench accuracy`` (DESIGN 11).

* ``metrics.tracking_cost`` against the integral written plainly here (a loop of trapezoids
  over ``x^T Q x + u^T R u`` with a full, non-diagonal Q and R) and against closed forms:
  an exponential decay, and the LQR value ``x0^T P x0`` of a linear closed loop under its
  Riccati gain (scipy's CARE, not the package's), which J must reproduce;
* ``log_metrics``' ``cost_J`` of a real run equals the plain integral over its log, and the
  logged ``u_op`` is each method's torque beyond its disturbance compensation: ``tau +
  N^-1 d_hat`` for ``dob_pd`` and ``dob_adp``, the whole torque for ``pid``.
"""
import math
import os

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.metrics import tracking_cost
from wmr_adp_control.tools.simulate import log_metrics
from wmr_adp_control.tracking import model_terms

ROOT = os.path.join(os.path.dirname(__file__), '..', '..')
DEFAULT = os.path.join(ROOT, 'config', 'wmr.yaml')
# The paper's printed Q (section IV) is 5x5; its upper-left 4x4 block weighs x = [x1; x2].
PAPER_Q5 = np.array([[40, 2, -4, 4, 8], [2, 40, 4, -6, 0], [-4, 4, 4, 0, -4],
                     [4, -6, 0, 4, 2], [8, 0, -4, 2, 8]], dtype=float)
PAPER_Q = PAPER_Q5[:4, :4]
R_TEST = np.array([[2.0, 0.3], [0.3, 0.5]])


def plain_cost(t, x, u, Q, R, lo, hi):
    """J by hand: trapezoids between consecutive samples inside [lo, hi]."""
    total = 0.0
    prev = None
    for k in range(len(t)):
        if not (lo - 1e-9 <= t[k] <= hi + 1e-9):
            continue
        cost = 0.0
        for i in range(4):
            for j in range(4):
                cost += x[k][i] * Q[i][j] * x[k][j]
        for i in range(2):
            for j in range(2):
                cost += u[k][i] * R[i][j] * u[k][j]
        if prev is not None:
            total += 0.5 * (cost + prev[1]) * (t[k] - prev[0])
        prev = (t[k], cost)
    return total


def random_log(n=400, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    return t, rng.normal(0.0, 0.01, (n, 4)), rng.normal(0.0, 0.5, (n, 2))


def test_cost_equals_the_plain_integral():
    t, x, u = random_log()
    got = tracking_cost(t, x, u, PAPER_Q.ravel(), R_TEST.ravel(), (1.0, 3.0))
    assert got['cost_J'] == pytest.approx(plain_cost(t, x, u, PAPER_Q, R_TEST, 1.0, 3.0),
                                          rel=1e-12)
    assert got['cost_J_state'] == pytest.approx(
        plain_cost(t, x, 0 * u, PAPER_Q, R_TEST, 1.0, 3.0), rel=1e-12)
    assert got['cost_J_control'] == pytest.approx(
        plain_cost(t, 0 * x, u, PAPER_Q, R_TEST, 1.0, 3.0), rel=1e-12)
    assert got['cost_J_state'] > 0.0 and got['cost_J_control'] > 0.0


def test_cost_is_zero_without_error_and_effort_and_ignores_samples_outside_the_window():
    t, x, u = random_log()
    assert tracking_cost(t, 0 * x, 0 * u, PAPER_Q.ravel(), R_TEST.ravel(),
                         (1.0, 3.0))['cost_J'] == 0.0
    outside = (t < 1.0) | (t > 3.0)
    x2, u2 = x.copy(), u.copy()
    x2[outside] *= 100.0
    u2[outside] = 7.0
    a = tracking_cost(t, x, u, PAPER_Q.ravel(), R_TEST.ravel(), (1.0, 3.0))
    b = tracking_cost(t, x2, u2, PAPER_Q.ravel(), R_TEST.ravel(), (1.0, 3.0))
    assert a == b


def test_cost_scales_with_its_weights():
    t, x, u = random_log()
    a = tracking_cost(t, x, u, PAPER_Q.ravel(), R_TEST.ravel(), (0.0, 4.0))
    b = tracking_cost(t, x, u, (3.0 * PAPER_Q).ravel(), (0.5 * R_TEST).ravel(), (0.0, 4.0))
    assert b['cost_J_state'] == pytest.approx(3.0 * a['cost_J_state'], rel=1e-12)
    assert b['cost_J_control'] == pytest.approx(0.5 * a['cost_J_control'], rel=1e-12)
    c = tracking_cost(t, 2.0 * x, 2.0 * u, PAPER_Q.ravel(), R_TEST.ravel(), (0.0, 4.0))
    assert c['cost_J'] == pytest.approx(4.0 * a['cost_J'], rel=1e-12)


def test_cost_of_an_exponential_decay_is_the_closed_form():
    # x(t) = x0 exp(-a t), u = u0 exp(-b t): J = x0'Q x0 (1 - e^-2aT)/(2a) + u0'R u0 (...)/(2b).
    a, b, T = 0.7, 1.9, 5.0
    t = np.linspace(0.0, T, 50001)
    x0, u0 = np.array([0.1, -0.05, 0.2, 0.03]), np.array([1.0, -0.4])
    x = np.outer(np.exp(-a * t), x0)
    u = np.outer(np.exp(-b * t), u0)
    got = tracking_cost(t, x, u, PAPER_Q.ravel(), R_TEST.ravel(), (0.0, T))
    want_x = x0 @ PAPER_Q @ x0 * (1.0 - math.exp(-2 * a * T)) / (2 * a)
    want_u = u0 @ R_TEST @ u0 * (1.0 - math.exp(-2 * b * T)) / (2 * b)
    assert got['cost_J_state'] == pytest.approx(want_x, rel=1e-7)
    assert got['cost_J_control'] == pytest.approx(want_u, rel=1e-7)


def test_cost_of_the_lqr_closed_loop_is_its_value_x0_P_x0():
    # The tracking model frozen on the default circle (A = [[-lam I, I], [-lam K, K]],
    # B = [0; N]) under the Riccati gain: the cost to go from x0 is x0^T P x0 (Q = the paper's).
    sc = load_scenario(DEFAULT)
    tp = sc.controller.params.tracking
    mt = model_terms(tp.lookahead, 0.0, 0.25, tp)
    K, N = np.array(mt.K).reshape(2, 2), np.array(mt.N).reshape(2, 2)
    lam = tp.lam
    A = np.block([[-lam * np.eye(2), np.eye(2)], [-lam * K, K]])
    B = np.vstack([np.zeros((2, 2)), N])
    P = solve_continuous_are(A, B, PAPER_Q, R_TEST)
    G = np.linalg.solve(R_TEST, B.T @ P)
    dt, T = 1e-3, 40.0
    Phi = expm((A - B @ G) * dt)
    n = int(round(T / dt)) + 1
    x = np.empty((n, 4))
    x[0] = (0.02, -0.01, 0.05, 0.03)
    for k in range(1, n):
        x[k] = Phi @ x[k - 1]
    assert np.linalg.norm(x[-1]) < 1e-9 * np.linalg.norm(x[0])    # converged: tail negligible
    u = -x @ G.T
    got = tracking_cost(np.arange(n) * dt, x, u, PAPER_Q.ravel(), R_TEST.ravel(), (0.0, T))
    assert got['cost_J'] == pytest.approx(x[0] @ P @ x[0], rel=1e-6)
    # Any other gain costs more (here: the Riccati gain of a different Q).
    G2 = np.linalg.solve(R_TEST, B.T @ solve_continuous_are(A, B, 10.0 * PAPER_Q, R_TEST))
    Phi2 = expm((A - B @ G2) * dt)
    x2 = x.copy()
    for k in range(1, n):
        x2[k] = Phi2 @ x2[k - 1]
    other = tracking_cost(np.arange(n) * dt, x2, -x2 @ G2.T, PAPER_Q.ravel(), R_TEST.ravel(),
                          (0.0, T))
    assert other['cost_J'] > 1.01 * got['cost_J']


@pytest.mark.parametrize('method', ['dob_adp', 'dob_pd', 'pid'])
def test_log_metrics_cost_is_the_integral_of_its_log_with_each_methods_u_op(method):
    sc = load_scenario(DEFAULT, [f'controller.method={method}',
                                 'simulation.eval_window_s=[2.0, 4.0]'])
    out = run_closed_loop(sc, 4.0)
    m = log_metrics(sc, out)
    col = {name: out['log'][:, i] for i, name in enumerate(LOG_FIELDS)}
    cp = sc.controller.params
    Q = np.array(cp.critic.Q).reshape(4, 4)
    R = np.array(cp.critic.R).reshape(2, 2)
    x = np.column_stack([col['x1_1'], col['x1_2'], col['x2_1'], col['x2_2']])
    u = np.column_stack([col['u_op_1'], col['u_op_2']])
    assert m['cost_J'] == pytest.approx(plain_cost(col['t'], x, u, Q, R, 2.0, 4.0), rel=1e-10)
    assert m['cost_J'] > 0.0
    # u_op is the torque beyond the disturbance compensation (unsaturated here: |tau| < 20).
    tau = np.column_stack([col['tau_R'], col['tau_L']])
    sel = (col['t'] >= 2.0) & (np.max(np.abs(tau), axis=1) < cp.torque_limit)
    assert sel.sum() > 150
    for k in np.nonzero(sel)[0]:
        if method == 'pid':
            want = tau[k]
        else:       # tau = u_op - N^-1 d_hat; N of the (noise-free) measured e and omega
            ni = np.array(model_terms(col['e1'][k], col['e2'][k], col['omega'][k],
                                      cp.tracking).N_inv).reshape(2, 2)
            want = tau[k] + ni @ (col['d_hat_1'][k], col['d_hat_2'][k])
        assert u[k] == pytest.approx(want, rel=1e-6, abs=1e-9)
    if method != 'pid':     # the compensation is most of the torque: u_op is not tau
        assert np.mean(np.abs(u[sel])) < 0.5 * np.mean(np.abs(tau[sel]))
    # The method-independent J: u = tau + N^-1 d with the true d.
    ni = [np.array(model_terms(col['e1'][k], col['e2'][k], col['omega'][k],
                               cp.tracking).N_inv).reshape(2, 2) for k in range(len(tau))]
    ut = np.array([tau[k] + ni[k] @ (col['d_true_1'][k], col['d_true_2'][k])
                   for k in range(len(tau))])
    assert m['cost_J_true_d'] == pytest.approx(plain_cost(col['t'], x, ut, Q, R, 2.0, 4.0),
                                               rel=1e-10)
