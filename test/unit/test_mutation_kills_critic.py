"""
Mutation-testing gaps of wmr_adp_control.critic closed by oracles from DESIGN 5.

test_critic.py checks the weight law only at the steady-tracking operating point, where the
x-system has a special structure: K = -kappa Mbar^-1 B kappa^-1 has a zero diagonal and the
first row of N = kappa Mbar^-1 has two equal entries. A law that reads the wrong entry of A or
N there (A[8] for A[10], N[1] for N[0], ...) or drops a term multiplied by one of those zeros
cannot fail. Critic.step takes a general row-major drift A and input matrix N, so here they
are random and full, and everything is compared with DESIGN 5 written in numpy:

    u_op    = -1/2 R^-1 g_u^T grad(Phi)^T W,   g_u = [0; N]
    sigma_c = grad(Phi) (A x + g_u u_op),  e_c = sigma_c^T W + x^T Q x + u_op^T R u_op
    W_dot   = -alpha_c sigma_c e_c / (1 + sigma_c^T sigma_c)^2
              + alpha_s/2 Pi grad(Phi) g_u R^-1 g_u^T x,   Pi = [x^T (A x + g_u u_op) >= 0]

grad(Phi) by central differences of the basis (exact for a quadratic up to round-off). The
safety supervisor's ``rate_scale`` multiplies every learning rate (critic.py,
controllers/dob_adp.py), so the Euler step is ``W + dt rate_scale W_dot``. The concurrent term
visiting every stored state is the Riccati flow
``P_dot = alpha_cl (A^T P + P A + Q - P B R^-1 B^T P)`` (DESIGN 5.3; the docstring of
wmr_adp_control.critic_kernel) for any A, B.
"""

import numpy as np
from oracles import basis_jacobian, sym_of, weights_of  # the same oracles
import pytest

from wmr_adp_control.critic import Critic, CriticParams


def random_spd(rng, n):
    X = rng.normal(size=(n, n))
    return X @ X.T + n * np.eye(n)


def design5(W, x, A, N, Q, R, alpha_c, alpha_s):
    """(u_op, e_c, W_dot, Pi) of DESIGN 5 in numpy."""
    B = np.vstack([np.zeros((2, 2)), N])
    D = basis_jacobian(x)                       # 10 x 4
    grad_v = D.T @ W
    u = -0.5 * np.linalg.solve(R, B.T @ grad_v)
    xdot = A @ x + B @ u
    sigma = D @ xdot
    e_c = sigma @ W + x @ Q @ x + u @ R @ u
    pi = 1.0 if x @ xdot >= 0.0 else 0.0
    rate = -alpha_c * sigma * e_c / (1.0 + sigma @ sigma) ** 2
    rate = rate + 0.5 * alpha_s * pi * D @ B @ np.linalg.solve(R, B.T @ x)
    return u, e_c, rate, pi


def _random_problem(rng):
    A = rng.normal(size=(4, 4))
    N = rng.normal(size=(2, 2))
    Q, R = random_spd(rng, 4), random_spd(rng, 2)
    W = rng.normal(size=10) * 3
    x = rng.normal(size=4) * 0.5
    return A, N, Q, R, W, x


@pytest.mark.parametrize('rate_scale', [1.0, 0.25])
def test_one_step_of_the_gradient_law_with_a_general_drift_and_input(rate_scale):
    rng = np.random.default_rng(11)
    dt, alpha_c, alpha_s = 0.01, 7.0, 3.0
    seen = set()
    for _ in range(400):
        A, N, Q, R, W, x = _random_problem(rng)
        cr = Critic(CriticParams(Q=tuple(Q.ravel()), R=tuple(R.ravel()), update_law='gradient',
                                 alpha_c=alpha_c, alpha_s=alpha_s, initial_weights=tuple(W)))
        cr.rate_scale = rate_scale
        u, e_c, rate, pi = design5(W, x, A, N, Q, R, alpha_c, alpha_s)
        seen.add(pi)
        assert np.array(cr.policy(tuple(x), tuple(N.ravel()))) == pytest.approx(u, rel=1e-10,
                                                                                abs=1e-12)
        u_step = cr.step(tuple(x), tuple(A.ravel()), tuple(N.ravel()), dt)
        assert np.array(u_step) == pytest.approx(u, rel=1e-10, abs=1e-12)
        assert cr.last_residual == pytest.approx(e_c, rel=1e-10, abs=1e-12)
        assert np.array(cr.W) == pytest.approx(W + dt * rate_scale * rate, rel=1e-10, abs=1e-12)
    assert seen == {0.0, 1.0}


def test_stabilising_term_alone_with_a_general_input():
    """alpha_c = 0: only W_RB acts, so W moves exactly when Pi = 1 and by the DESIGN 5 term."""
    rng = np.random.default_rng(12)
    dt = 0.01
    moved = still = 0
    for _ in range(400):
        A, N, Q, R, W, x = _random_problem(rng)
        cr = Critic(CriticParams(Q=tuple(Q.ravel()), R=tuple(R.ravel()), update_law='gradient',
                                 alpha_c=0.0, alpha_s=2.0, initial_weights=tuple(W)))
        cr.step(tuple(x), tuple(A.ravel()), tuple(N.ravel()), dt)
        _, _, rate, pi = design5(W, x, A, N, Q, R, 0.0, 2.0)
        assert np.array(cr.W) == pytest.approx(W + dt * rate, rel=1e-10, abs=1e-12)
        if pi:
            moved += 1
        else:
            still += 1
            assert cr.W == list(W)
    assert moved > 20 and still > 20


def test_concurrent_term_is_the_riccati_flow_for_a_general_system():
    rng = np.random.default_rng(13)
    for _ in range(10):
        A, N, Q, R, W, x = _random_problem(rng)
        B = np.vstack([np.zeros((2, 2)), N])
        cr = Critic(CriticParams(Q=tuple(Q.ravel()), R=tuple(R.ravel()), update_law='concurrent',
                                 alpha_c=0.0, alpha_s=0.0, samples=24, samples_per_step=24,
                                 alpha_cl=2.0, initial_weights=tuple(W), seed=3))
        cr.step(tuple(x), tuple(A.ravel()), tuple(N.ravel()), 0.01)
        P = sym_of(W)
        flow = A.T @ P + P @ A + Q - P @ B @ np.linalg.solve(R, B.T) @ P
        assert np.array(cr.W) == pytest.approx(W + 0.01 * 2.0 * weights_of(flow), rel=1e-8,
                                               abs=1e-9)
