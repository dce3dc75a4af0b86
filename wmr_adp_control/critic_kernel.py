"""
The critic's weight law compiled with numba (DESIGN 5, DESIGN 20).

:func:`critic_step` is :meth:`wmr_adp_control.critic.Critic.step` with learning on: the
greedy control, the normalised-gradient term, the stabilising term and the concurrent
value-iteration term at stored states, one Euler step and the projection onto the weight
ball. The arithmetic is the closed-form algebra of DESIGN 5 in the same order as the Python
methods it replaces, so the weights are those of the earlier pure-Python law to the last bit.
The tests check the whole step against a numpy transcription of DESIGN 5
(``test/unit/test_mutation_kills_critic.py``). No rclpy, no state: everything the step reads
comes in as arguments.

The concurrent term is ``W_dot += alpha_cl Gamma sum_j Phi(x_j) e_c(x_j) (n / m)`` over the
m stored states visited this step (cycling through all n). With every state visited this is
the least-squares fit of ``Phi^T W_dot = e_c``, i.e. ``P_dot = A^T P + P A + Q - P B R^-1 B^T
P``: the Riccati flow from P = 0 converges to the stabilising solution, so zero weights need
no initial stabilising policy and no excitation (DESIGN 5.3).

Constants (:func:`pack_constants`): ``c = [Q (16), R (4), R^-1 (4), alpha_c, alpha_s,
alpha_cl, weight_bound, samples_per_step, concurrent]``.
"""
from __future__ import annotations

import math
from typing import Sequence

from numba import njit
import numpy as np

__all__ = ['critic_step', 'closed_loop_margin', 'pack_constants', 'warm_up']

_AC, _AS, _ACL, _BOUND, _M, _CONC = 24, 25, 26, 27, 28, 29


def pack_constants(Q: Sequence[float], R: Sequence[float], Rinv: Sequence[float],
                   alpha_c: float, alpha_s: float, alpha_cl: float, weight_bound: float,
                   samples_per_step: int, concurrent: bool) -> np.ndarray:
    """Return the constant vector of :func:`critic_step` (layout in the module docstring)."""
    return np.array(list(Q) + list(R) + list(Rinv)
                    + [alpha_c, alpha_s, alpha_cl, weight_bound, float(samples_per_step),
                       1.0 if concurrent else 0.0], dtype=float)


@njit(cache=True)
def _residual(x0, x1, x2, x3, A, N, W, c):
    """Return (u1, u2, sigma (10), e_c) at x for the drift A x (Critic._residual)."""
    g2 = W[2] * x0 + W[5] * x1 + 2.0 * W[7] * x2 + W[8] * x3
    g3 = W[3] * x0 + W[6] * x1 + W[8] * x2 + 2.0 * W[9] * x3
    a = N[0] * g2 + N[2] * g3
    b = N[1] * g2 + N[3] * g3
    u0 = -0.5 * (c[20] * a + c[21] * b)
    u1 = -0.5 * (c[22] * a + c[23] * b)
    f0 = A[0] * x0 + A[1] * x1 + A[2] * x2 + A[3] * x3
    f1 = A[4] * x0 + A[5] * x1 + A[6] * x2 + A[7] * x3
    f2 = A[8] * x0 + A[9] * x1 + A[10] * x2 + A[11] * x3
    f3 = A[12] * x0 + A[13] * x1 + A[14] * x2 + A[15] * x3
    v0 = f0
    v1 = f1
    v2 = f2 + N[0] * u0 + N[1] * u1
    v3 = f3 + N[2] * u0 + N[3] * u1
    sig = (2.0 * x0 * v0, x0 * v1 + v0 * x1, x0 * v2 + v0 * x2, x0 * v3 + v0 * x3,
           2.0 * x1 * v1, x1 * v2 + v1 * x2, x1 * v3 + v1 * x3,
           2.0 * x2 * v2, x2 * v3 + v2 * x3, 2.0 * x3 * v3)
    # x^T Q x row by row, then u^T R u (Critic._cost).
    qx = 0.0
    qx += x0 * (c[0] * x0 + c[1] * x1 + c[2] * x2 + c[3] * x3)
    qx += x1 * (c[4] * x0 + c[5] * x1 + c[6] * x2 + c[7] * x3)
    qx += x2 * (c[8] * x0 + c[9] * x1 + c[10] * x2 + c[11] * x3)
    qx += x3 * (c[12] * x0 + c[13] * x1 + c[14] * x2 + c[15] * x3)
    cost = qx + u0 * (c[16] * u0 + c[17] * u1) + u1 * (c[18] * u0 + c[19] * u1)
    ec = (sig[0] * W[0] + sig[1] * W[1] + sig[2] * W[2] + sig[3] * W[3] + sig[4] * W[4]
          + sig[5] * W[5] + sig[6] * W[6] + sig[7] * W[7] + sig[8] * W[8] + sig[9] * W[9]
          + cost)
    return u0, u1, sig, ec


@njit(cache=True)
def critic_step(x, A, N, W, dt, rate_scale, c, samples, directions, next_sample):
    """
    One learning step of the critic.

    Parameters
    ----------
    x : 4-tuple
        ``[x1; x2]`` [m, m, m/s, m/s].
    A : 16-tuple
        Row-major drift matrix of the nominal model.
    N : 4-tuple
        Row-major input matrix of the x2 equation.
    W : 10-tuple
        The weights before the step.
    dt, rate_scale : float
        Step [s] and the supervisor's learning-rate scale.
    c : ndarray
        Constants (:func:`pack_constants`).
    samples, directions : ndarray
        Stored states (n x 4) and ``Gamma Phi(x_j)`` (n x 10) of the concurrent law.
    next_sample : int
        Index of the next stored state to visit.

    Returns
    -------
    (u1, u2, e_c, W_new, next_sample, ok)
        ``u_op`` of the weights before the step [N m], the HJB residual, the new weights
        (the old ones when ``ok`` is False: the update overflowed) and the next index.

    """
    x0, x1, x2, x3 = x
    u1, u2, sig, ec = _residual(x0, x1, x2, x3, A, N, W, c)
    ss = 0.0
    for i in range(10):
        ss += sig[i] * sig[i]
    k = -c[_AC] * ec / ((1.0 + ss) * (1.0 + ss))
    dW = np.empty(10)
    for i in range(10):
        dW[i] = k * sig[i]
    f0 = A[0] * x0 + A[1] * x1 + A[2] * x2 + A[3] * x3
    f1 = A[4] * x0 + A[5] * x1 + A[6] * x2 + A[7] * x3
    f2 = A[8] * x0 + A[9] * x1 + A[10] * x2 + A[11] * x3
    f3 = A[12] * x0 + A[13] * x1 + A[14] * x2 + A[15] * x3
    xd2 = f2 + N[0] * u1 + N[1] * u2
    xd3 = f3 + N[2] * u1 + N[3] * u2
    if c[_AS] > 0.0 and x0 * f0 + x1 * f1 + x2 * xd2 + x3 * xd3 >= 0.0:
        a = N[0] * x2 + N[2] * x3
        b = N[1] * x2 + N[3] * x3
        ra = c[20] * a + c[21] * b
        rb = c[22] * a + c[23] * b
        v2 = N[0] * ra + N[1] * rb
        v3 = N[2] * ra + N[3] * rb
        grad = (0.0, 0.0, x0 * v2, x0 * v3, 0.0, x1 * v2, x1 * v3,
                2.0 * x2 * v2, x2 * v3 + v2 * x3, 2.0 * x3 * v3)
        # _basis_derivative(x, (0, 0, v2, v3)): 2 x0 0 = 0.0 and x0 0 + 0 x1 = 0.0 exactly.
        k = 0.5 * c[_AS]
        for i in range(10):
            dW[i] += k * grad[i]
    j = next_sample
    if c[_CONC] != 0.0:
        n = samples.shape[0]
        m = int(c[_M])
        kc = c[_ACL] * n / m
        for _ in range(m):
            ke = kc * _residual(samples[j, 0], samples[j, 1], samples[j, 2], samples[j, 3],
                                A, N, W, c)[3]
            for i in range(10):
                dW[i] += ke * directions[j, i]
            j = (j + 1) % n
    h = dt * rate_scale
    new = np.empty(10)
    norm2 = 0.0
    for i in range(10):
        new[i] = W[i] + h * dW[i]
        norm2 += new[i] * new[i]
    norm = math.sqrt(norm2)
    if not math.isfinite(norm):
        return u1, u2, ec, W, j, False
    if norm > c[_BOUND]:
        kb = c[_BOUND] / norm
        for i in range(10):
            new[i] = new[i] * kb
    return (u1, u2, ec, (new[0], new[1], new[2], new[3], new[4], new[5], new[6], new[7],
                         new[8], new[9]), j, True)


@njit(cache=True)
def closed_loop_margin(A, N, W, Rinv):
    """
    Return ``(max Re eig(A - B R^-1 B^T P), max Re eig(A), min eig(P))`` with ``B = [0; N]``.

    ``A`` (16), ``N`` (4), ``W`` (10) and ``Rinv`` (4) are row-major tuples; ``P`` is the
    symmetric matrix of the weights (``W^T Phi(x) = x^T P x``).
    """
    Am = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            Am[i, j] = A[4 * i + j]
    # numba's real eigvals refuses complex eigenvalues: solve in complex arithmetic.
    open_loop = np.max(np.linalg.eigvals(Am.astype(np.complex128)).real)
    P = np.empty((4, 4))
    k = 0
    for i in range(4):
        for j in range(i, 4):
            if i == j:
                P[i, i] = W[k]
            else:
                P[i, j] = 0.5 * W[k]
                P[j, i] = P[i, j]
            k += 1
    B = np.zeros((4, 2))
    B[2, 0], B[2, 1], B[3, 0], B[3, 1] = N[0], N[1], N[2], N[3]
    Ri = np.empty((2, 2))
    Ri[0, 0], Ri[0, 1], Ri[1, 0], Ri[1, 1] = Rinv[0], Rinv[1], Rinv[2], Rinv[3]
    Acl = Am - B @ Ri @ B.T @ P
    margin = np.max(np.linalg.eigvals(Acl.astype(np.complex128)).real)
    return margin, open_loop, np.min(np.linalg.eigvalsh(P))


def warm_up() -> None:
    """Compile (or load from the cache) the kernels once."""
    x = (0.1, -0.1, 0.2, 0.0)
    A = tuple(float(v) for v in np.eye(4).ravel())
    W = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0)
    N = (1.0, 0.0, 0.0, 1.0)
    c = pack_constants(tuple(float(v) for v in np.eye(4).ravel()), N, N, 1.0, 1.0, 1.0, 1e4,
                       1, True)
    critic_step(x, A, N, W, 0.01, 1.0, c, np.zeros((1, 4)), np.zeros((1, 10)), 0)
    closed_loop_margin(A, N, W, N)
