"""
Oracles for the single-critic ADP (DESIGN 5).

The LTI problem is the tracking model frozen at steady tracking, e = [L, 0], omega in {0, 0.25}
(K, N from tracking.model_terms); its optimum is the CARE solution (scipy). Checked:

* W* of DESIGN 5 is reproduced, and riccati_weights / local_riccati_weights map the CARE
  solution onto the basis (mapping written independently here);
* the closed-form pieces: grad V, u_op = -1/2 R^-1 g_u^T grad V, the HJB residual
  e_c = x^T (A^T P + P A + Q - P B R^-1 B^T P) x at u_op, one step of the eq. 25 law (both
  branches of Pi) and of the concurrent value-iteration term (= Riccati flow);
* convergence: concurrent from zero weights without probing reaches W* (1 % by 5 s); the
  gradient law without probing does not move towards it; the gradient law from W* + 30 % with
  probing halves the error within 200 s;
* projection onto ||W|| <= weight_bound; invalid Q / R refused naming Q or R.
"""

import math

import numpy as np
from oracles import basis, basis_jacobian, sym_of, weights_of  # noqa: F401 - the basis oracles
import pytest
from scipy.linalg import expm, solve_continuous_are

from wmr_adp_control.controllers.dob_adp import probing_torque
from wmr_adp_control.controllers.params import ProbingParams
from wmr_adp_control.critic import (Critic, CriticParams, matrix_to_weights, PAIRS, tracking_drift,
                                    weights_to_matrix)
from wmr_adp_control.riccati import local_riccati_weights, riccati_weights
from wmr_adp_control.tracking import model_terms, TrackingParams

TP = TrackingParams()              # Table 1, L = 0.2, lambda = 1
Q_DESIGN = np.diag([40.0, 40.0, 4.0, 4.0])
R_DESIGN = np.eye(2)
W_STAR_DESIGN = [16.69, 0, 12.49, 0, 19.22, 0, 24.99, 9.86, 0, 53.87]


def lti(omega, tp=TP):
    mt = model_terms(tp.lookahead, 0.0, omega, tp)
    K, N = np.array(mt.K).reshape(2, 2), np.array(mt.N).reshape(2, 2)
    lam = tp.lam
    A = np.block([[-lam * np.eye(2), np.eye(2)], [-lam * K, K]])
    B = np.vstack([np.zeros((2, 2)), N])
    return mt, A, B


def system(name):
    """
    Return (N as a 4-tuple, A, B) of the named system.

    The system is the frozen tracking model, or a generic one (every entry of A and N non-zero,
    so that no term of the critic's algebra multiplies a structural zero).
    """
    if name == 'random':
        rng = np.random.default_rng(42)
        A = rng.normal(size=(4, 4))
        N = rng.normal(size=(2, 2))
        return tuple(N.ravel()), A, np.vstack([np.zeros((2, 2)), N])
    mt, A, B = lti(float(name.split('=')[1]))
    return mt.N, A, B


SYSTEMS = ['omega=0', 'omega=0.25', 'random']


def w_star(omega, Q=Q_DESIGN, R=R_DESIGN):
    _, A, B = lti(omega)
    return weights_of(solve_continuous_are(A, B, Q, R))


def ricc(P, A, B, Q, R):
    return A.T @ P + P @ A + Q - P @ B @ np.linalg.solve(R, B.T) @ P


def random_spd(rng, n):
    X = rng.normal(size=(n, n))
    return X @ X.T + n * np.eye(n)


def params(**kw):
    base = {'Q': tuple(Q_DESIGN.ravel()), 'R': tuple(R_DESIGN.ravel())}
    base.update(kw)
    return CriticParams(**base)


# --------------------------------------------------------------------------------------------
# The Riccati anchor
# --------------------------------------------------------------------------------------------

def test_design_w_star_is_reproduced():
    mt, A, B = lti(0.0)
    W = local_riccati_weights(mt.N, mt.K, TP.lam, tuple(Q_DESIGN.ravel()), tuple(R_DESIGN.ravel()))
    assert np.array(W) == pytest.approx(W_STAR_DESIGN, abs=0.006)      # printed to 2 decimals
    assert np.array(W) == pytest.approx(w_star(0.0), rel=1e-10, abs=1e-10)
    P = sym_of(W)
    assert np.abs(ricc(P, A, B, Q_DESIGN, R_DESIGN)).max() < 1e-9
    assert np.all(np.linalg.eigvals(A - B @ B.T @ P).real < 0)


def test_tracking_drift_is_the_x_system():
    rng = np.random.default_rng(0)
    K = rng.normal(size=(2, 2))
    A = np.array(tracking_drift(tuple(K.ravel()), 1.7)).reshape(4, 4)
    x = rng.normal(size=4)
    y = x[2:] - 1.7 * x[:2]
    assert A @ x == pytest.approx(np.concatenate([y, K @ y]), abs=1e-14)   # [x2 - lam x1; K (..)]


@pytest.mark.parametrize('omega', [0.0, 0.25, -0.6])
def test_riccati_weights_map_the_care_solution(omega):
    rng = np.random.default_rng(1)
    Q, R = random_spd(rng, 4), random_spd(rng, 2)
    mt, A, B = lti(omega)
    P = solve_continuous_are(A, B, Q, R)
    assert np.array(riccati_weights(A, B, Q, R)) == pytest.approx(weights_of(P), rel=1e-10,
                                                                  abs=1e-10)
    assert (np.array(local_riccati_weights(mt.N, mt.K, TP.lam, tuple(Q.ravel()),
                                           tuple(R.ravel())))
            == pytest.approx(weights_of(P), rel=1e-10, abs=1e-10))


def test_weight_matrix_maps():
    rng = np.random.default_rng(2)
    for _ in range(10):
        W = rng.normal(size=10)
        P = weights_to_matrix(W)
        assert P == pytest.approx(sym_of(W), abs=1e-15)
        x = rng.normal(size=4)
        assert x @ P @ x == pytest.approx(W @ basis(x), rel=1e-12)
        assert np.array(matrix_to_weights(P)) == pytest.approx(W, abs=1e-15)
    assert PAIRS == ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3),
                     (3, 3))


# --------------------------------------------------------------------------------------------
# Closed-form pieces
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('name', SYSTEMS)
def test_gradient_policy_and_hjb_residual(name):
    rng = np.random.default_rng(3)
    N, A, B = system(name)
    for _ in range(10):
        Q, R = random_spd(rng, 4), random_spd(rng, 2)
        W = rng.normal(size=10) * 5
        cr = Critic(params(Q=tuple(Q.ravel()), R=tuple(R.ravel()), update_law='gradient',
                           alpha_c=0.0, alpha_s=0.0, initial_weights=tuple(W)))
        P = sym_of(W)
        x = rng.normal(size=4) * 0.2
        assert np.array(cr.grad_value(x)) == pytest.approx(2 * P @ x, rel=1e-12, abs=1e-14)
        assert np.array(cr.grad_value(x)) == pytest.approx(basis_jacobian(x).T @ W, rel=1e-10,
                                                           abs=1e-12)
        u = -0.5 * np.linalg.solve(R, B.T @ (2 * P @ x))
        assert np.array(cr.policy(x, N)) == pytest.approx(u, rel=1e-10, abs=1e-13)
        u_step = cr.step(tuple(x), tuple(A.ravel()), N, 0.01)
        assert np.array(u_step) == pytest.approx(u, rel=1e-10, abs=1e-13)
        assert cr.W == pytest.approx(list(W), abs=0.0)          # alpha_c = alpha_s = 0: no change
        assert cr.last_residual == pytest.approx(x @ ricc(P, A, B, Q, R) @ x, rel=1e-9, abs=1e-12)


def test_hjb_residual_vanishes_at_the_riccati_weights():
    rng = np.random.default_rng(4)
    mt, A, B = lti(0.25)
    cr = Critic(params(update_law='gradient', alpha_c=0.0, alpha_s=0.0,
                       initial_weights=tuple(w_star(0.25))))
    for _ in range(10):
        x = rng.normal(size=4) * 0.3
        cr.step(tuple(x), tuple(A.ravel()), mt.N, 0.01)
        assert abs(cr.last_residual) < 1e-9 * (1 + x @ x)


def _eq25_rate(W, x, A, B, Q, R, alpha_c, alpha_s):
    """W_dot of DESIGN 5 (eq. 25) in numpy; returns (W_dot, Pi)."""
    P = sym_of(W)
    u = -np.linalg.solve(R, B.T @ P @ x)
    xdot = A @ x + B @ u
    sigma = basis_jacobian(x) @ xdot
    e_c = sigma @ W + x @ Q @ x + u @ R @ u
    pi = 0.0 if x @ xdot < 0 else 1.0
    rate = -alpha_c * sigma * e_c / (1 + sigma @ sigma) ** 2
    rate += 0.5 * alpha_s * pi * basis_jacobian(x) @ B @ np.linalg.solve(R, B.T @ x)
    return rate, pi


@pytest.mark.parametrize('name', SYSTEMS)
def test_one_step_of_the_gradient_law(name):
    rng = np.random.default_rng(5)
    N, A, B = system(name)
    Q, R = random_spd(rng, 4), random_spd(rng, 2)
    W_opt = weights_of(solve_continuous_are(A, B, Q, R))
    seen = set()
    dt = 0.01
    for k in range(40):
        # near the optimum (V decreasing: Pi = 0) and random weights (often Pi = 1)
        W = W_opt + rng.normal(size=10) * 3 if k % 2 else rng.normal(size=10) * 3
        x = rng.normal(size=4) * 0.5
        alpha_s = (0.5, 3.0)[(k // 2) % 2]
        cr = Critic(params(Q=tuple(Q.ravel()), R=tuple(R.ravel()), update_law='gradient',
                           alpha_c=7.0, alpha_s=alpha_s, initial_weights=tuple(W)))
        cr.step(tuple(x), tuple(A.ravel()), N, dt)
        rate, pi = _eq25_rate(W, x, A, B, Q, R, 7.0, alpha_s)
        seen.add(pi)
        assert np.array(cr.W) == pytest.approx(W + dt * rate, rel=1e-10, abs=1e-12)
        assert cr.updates == 1
    assert seen == {0.0, 1.0}          # both branches of Pi exercised


@pytest.mark.parametrize('name', SYSTEMS)
def test_concurrent_term_with_every_sample_is_the_riccati_flow(name):
    """
    With every stored state visited, the concurrent term is exactly the Riccati flow.

    Visiting all stored states, the least-squares fit of Phi^T W_dot = e_c gives exactly
    P_dot = alpha_cl (A^T P + P A + Q - P B R^-1 B^T P).
    """
    rng = np.random.default_rng(6)
    N, A, B = system(name)
    for _ in range(5):
        W = rng.normal(size=10) * 5
        cr = Critic(params(update_law='concurrent', alpha_c=0.0, alpha_s=0.0, samples=32,
                           samples_per_step=32, alpha_cl=3.0, initial_weights=tuple(W), seed=7))
        cr.step(tuple(rng.normal(size=4)), tuple(A.ravel()), N, 0.01)
        expected = W + 0.01 * 3.0 * weights_of(ricc(sym_of(W), A, B, Q_DESIGN, R_DESIGN))
        assert np.array(cr.W) == pytest.approx(expected, rel=1e-8, abs=1e-9)


def test_learn_false_freezes_the_weights():
    mt, A, B = lti(0.25)
    W = w_star(0.25) * 1.2
    cr = Critic(params(initial_weights=tuple(W)))
    x = (0.1, -0.05, 0.02, 0.03)
    u = cr.step(x, tuple(A.ravel()), mt.N, 0.01, learn=False)
    assert cr.W == list(W) and cr.updates == 0
    assert u == cr.policy(x, mt.N)


# --------------------------------------------------------------------------------------------
# Convergence on the LTI problem
# --------------------------------------------------------------------------------------------

X0 = np.array([0.05, -0.03, 0.02, 0.01])


def simulate(omega, cp, T, probe=None, dt=0.01, x0=X0):
    """
    Run the critic in the loop of the exactly integrated LTI x-system (ZOH torque).

    Return the relative weight error every second and the final state.
    """
    mt, A, B = lti(omega)
    Ws = w_star(omega)
    M = np.zeros((6, 6))
    M[:4, :4], M[:4, 4:] = A, B
    E = expm(M * dt)
    Ad, Bd = E[:4, :4], E[:4, 4:]
    cr = Critic(cp)
    x = np.array(x0, float)
    Af = tuple(A.ravel())
    err = [np.linalg.norm(np.array(cr.W) - Ws) / np.linalg.norm(Ws)]
    per_second = int(round(1.0 / dt))
    for k in range(int(round(T / dt))):
        u = np.array(cr.step(tuple(x), Af, mt.N, dt))
        if probe is not None:
            u = u + np.array(probing_torque(k * dt, probe))
        x = Ad @ x + Bd @ u
        if (k + 1) % per_second == 0:
            err.append(np.linalg.norm(np.array(cr.W) - Ws) / np.linalg.norm(Ws))
    return np.array(err), x


@pytest.mark.parametrize('omega', [0.0, 0.25])
def test_concurrent_law_converges_to_riccati_from_zero_without_probing(omega):
    """
    The default concurrent critic reaches W* from W(0) = 0 without probing.

    Default concurrent critic (alpha_cl = 4, 2 of 32 stored states per step, alpha_c = 20,
    alpha_s = 0.5), W(0) = 0, no probing. Measured: below 1 % after 2 s for both omega,
    7e-9 at 5 s, 1e-15 after 30 s. Asserted: 1 % by 5 s and 1e-6 by 30 s.
    """
    err, x = simulate(omega, params(), 30.0)
    assert err[0] == pytest.approx(1.0)
    assert err[5] < 0.01
    assert err[30] < 1e-6
    assert np.linalg.norm(x) < 1e-3 * np.linalg.norm(X0)     # and the loop it closes is stable


@pytest.mark.parametrize('omega', [0.0, 0.25])
def test_gradient_law_without_probing_does_not_learn(omega):
    """
    Same run with the paper's law alone: one trajectory that settles excites too few directions.

    Measured relative error 0.99998 after 30 s; asserted > 0.9.
    """
    err, _ = simulate(omega, params(update_law='gradient'), 30.0)
    assert err[-1] > 0.9


@pytest.mark.parametrize('omega', [0.0, 0.25])
def test_gradient_law_with_probing_reduces_the_error(omega):
    """
    Eq.

    25 from W* perturbed by +-30 % (seeded signs), alpha_c = 200, probing 1 N m (sum of five
    sinusoids, controllers.probing_torque). Measured relative error 0.30 -> 0.084 (90 s) ->
    0.031-0.032 (200 s) for both omega; asserted below half the initial error at 200 s and
    decreasing over every 50 s.
    """
    rng = np.random.default_rng(7)
    signs = rng.choice([-1.0, 1.0], 10)
    W0 = w_star(omega) * (1 + 0.3 * signs)
    err, _ = simulate(omega,
                      params(update_law='gradient', alpha_c=200.0, initial_weights=tuple(W0)),
                      200.0, probe=ProbingParams(amplitude=1.0, until_s=1e9))
    assert err[0] == pytest.approx(0.3, rel=1e-9)
    assert err[-1] < 0.5 * err[0]
    assert np.all(np.diff(err[::50]) < 0)


# --------------------------------------------------------------------------------------------
# Safeguards and validation
# --------------------------------------------------------------------------------------------

def test_projection_keeps_the_weights_in_the_ball():
    mt, A, B = lti(0.25)
    bound = 20.0
    rng = np.random.default_rng(8)
    W0 = w_star(0.25)            # norm ~ 70: outside the ball after the first step
    big = Critic(params(initial_weights=tuple(W0), weight_bound=1e9))
    small = Critic(params(initial_weights=tuple(W0), weight_bound=bound))
    x = tuple(rng.normal(size=4) * 0.2)
    big.step(x, tuple(A.ravel()), mt.N, 0.01)
    small.step(x, tuple(A.ravel()), mt.N, 0.01)
    unprojected = np.array(big.W)
    assert np.linalg.norm(unprojected) > bound
    assert np.array(small.W) == pytest.approx(unprojected * bound / np.linalg.norm(unprojected),
                                              rel=1e-12)
    for _ in range(300):
        small.step(tuple(rng.normal(size=4) * 0.5), tuple(A.ravel()), mt.N, 0.01)
        assert np.linalg.norm(small.W) <= bound * (1 + 1e-12)
    # Inside the ball nothing is scaled.
    inside = Critic(params(initial_weights=tuple(W0), weight_bound=1e9))
    inside.step(x, tuple(A.ravel()), mt.N, 0.01)
    assert inside.W == big.W


def _sym_bad():
    q = np.diag([40.0, 40.0, 4.0, 4.0])
    q[0, 1] = 1.0
    return tuple(q.ravel())


@pytest.mark.parametrize('kw, match', [
    ({'Q': tuple(np.diag([40.0, -1.0, 4.0, 4.0]).ravel())}, r'critic\.Q'),
    ({'Q': tuple(np.zeros(16))}, r'critic\.Q'),
    ({'Q': _sym_bad()}, r'critic\.Q'),
    ({'Q': tuple(np.diag([40.0, math.nan, 4.0, 4.0]).ravel())}, r'critic\.Q'),
    ({'Q': (1.0,) * 9}, r'critic\.Q'),
    ({'R': (1.0, 0.0, 0.0, -1.0)}, r'critic\.R'),
    ({'R': (1.0, 0.5, 0.0, 1.0)}, r'critic\.R'),
    ({'R': (1.0, 2.0, 2.0, 1.0)}, r'critic\.R'),
    ({'update_law': 'sarsa'}, 'update_law'),
    ({'alpha_c': -1.0}, 'learning rates'),
    ({'weight_bound': 0.0}, 'weight_bound'),
    ({'initial_weights': (0.0,) * 9}, 'initial_weights'),
    ({'samples': 4, 'samples_per_step': 8}, 'samples_per_step'),
])
def test_invalid_critic_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        CriticParams(**kw)


@pytest.mark.parametrize('kw', [{'alpha_c': 0.0, 'alpha_s': 0.0, 'alpha_cl': 0.0},
                                {'alpha_cl': 0.5}, {'weight_bound': 0.5},
                                {'samples': 10, 'samples_per_step': 1},
                                {'samples': 12, 'samples_per_step': 12}])
def test_boundary_parameters_are_accepted(kw):
    cr = Critic(CriticParams(**kw))
    assert cr.last_residual == 0.0 and cr.updates == 0


def test_too_few_samples_to_span_the_basis():
    with pytest.raises(ValueError, match='samples'):
        Critic(CriticParams(samples=6, samples_per_step=2))


def test_reset():
    cr = Critic(params(initial_weights=tuple(range(10))))
    cr.W[3] = 99.0
    cr.reset()
    assert cr.W == [float(i) for i in range(10)]
    cr.reset([1.0] * 10)
    assert cr.W == [1.0] * 10
    for bad in ([1.0] * 9, [math.nan] + [0.0] * 9):
        with pytest.raises(ValueError, match='10 finite'):
            cr.reset(bad)


def test_closed_loop_margin_matches_numpy_eigenvalues():
    """The compiled Lyapunov check (critic_kernel) against LAPACK through numpy (DESIGN 5)."""
    rng = np.random.default_rng(5)
    cr = Critic(CriticParams(R=(2.0, 0.3, 0.3, 1.0)))
    R = np.array(cr.params.R).reshape(2, 2)
    for _ in range(50):
        A = rng.normal(size=(4, 4))
        N = rng.normal(size=(2, 2))
        cr.W[:] = list(rng.normal(size=10) * 3.0)
        P = weights_to_matrix(cr.W)
        B = np.vstack([np.zeros((2, 2)), N])
        acl = A - B @ np.linalg.solve(R, B.T) @ P
        expected = (np.linalg.eigvals(acl).real.max(), np.linalg.eigvals(A).real.max(),
                    np.linalg.eigvalsh(P).min())
        got = cr.closed_loop_margin(tuple(A.ravel()), tuple(N.ravel()))
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)
