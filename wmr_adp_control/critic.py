"""
Single-critic online ADP (DESIGN 5; paper eq. 16-25).

Critic ``V_hat(x) = W^T Phi(x)`` with the quadratic basis
``Phi = [x_i x_j, i <= j]`` (10 terms, order X0X0, X0X1, X0X2, X0X3, X1X1, X1X2,
X1X3, X2X2, X2X3, X3X3), so ``V_hat = x^T P x`` with ``P_ii = W_ii`` and
``P_ij = W_ij / 2``. For the system ``x_dot = A x + g_u u`` with ``g_u = [0; N]``
(the tracking model of DESIGN 3 is linear in x at a frozen K, N)::

    u_op    = -1/2 R^-1 g_u^T grad(Phi)^T W
    sigma_c = grad(Phi) (A x + g_u u_op)
    e_c     = sigma_c^T W + x^T Q x + u_op^T R u_op
    W_dot   = -alpha_c sigma_c e_c / (1 + sigma_c^T sigma_c)^2
              + alpha_s/2 Pi(x) grad(Phi) g_u R^-1 g_u^T x

``d e_c / dW = sigma_c`` exactly (the u_op terms cancel), so the first term is a
normalised gradient descent on ``e_c^2 / 2``. Everything is written out for
n = 4, m = 2 in plain floats: one step allocates a handful of tuples only.

``update_law: gradient`` is the paper's law on the measured state alone;
``update_law: concurrent`` adds the HJB residual at stored states extrapolated
with the current nominal model (Bellman-error extrapolation, Kamalapurkar,
Walters and Dixon 2016), used as a least-squares value-iteration step
(continuous-time VI, Bian and Jiang 2016): it needs no excitation of the robot
and no initial stabilising policy, and converges to the local Riccati weights.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import random
from typing import List, Optional, Sequence, Tuple

import numpy as np

__all__ = ['CriticParams', 'Critic', 'PAIRS', 'weights_to_matrix', 'matrix_to_weights',
           'tracking_drift']

PAIRS: Tuple[Tuple[int, int], ...] = tuple((i, j) for i in range(4) for j in range(i, 4))


@dataclass(frozen=True)
class CriticParams:
    """
    Cost, learning rates and safeguards of the critic.

    Parameters
    ----------
    Q : tuple of 16 floats
        State weight (row-major 4x4, symmetric positive definite).
    R : tuple of 4 floats
        Control weight (row-major 2x2, symmetric positive definite).
    alpha_c : float
        Critic learning rate (>= 0; 0 freezes the weights).
    alpha_s : float
        Gain of the stabilising term W_RB (>= 0).
    update_law : str
        ``gradient`` or ``concurrent``.
    initial_weights : tuple of 10 floats
    weight_bound : float
        Projection radius: ``||W||`` is kept at or below this (> 0).
    samples : int
        Concurrent law: number of stored extrapolation states.
    samples_per_step : int
        Concurrent law: stored states visited per step (cycled).
    sample_scale : tuple of 4 floats
        Concurrent law: half-widths of the sampling box for x1 [m] and x2 [m/s].
    alpha_cl : float
        Concurrent law: rate of the value-iteration term [1/s] (Euler-stable for
        ``alpha_cl * dt`` well below 1 / |2 lambda_min| of the closed loop).
    seed : int
        Seed of the stored states.

    """

    Q: Tuple[float, ...] = (40.0, 0, 0, 0, 0, 40.0, 0, 0, 0, 0, 4.0, 0, 0, 0, 0, 4.0)
    R: Tuple[float, ...] = (1.0, 0.0, 0.0, 1.0)
    alpha_c: float = 20.0
    alpha_s: float = 0.5
    update_law: str = 'concurrent'
    initial_weights: Tuple[float, ...] = (0.0,) * 10
    weight_bound: float = 1.0e4
    samples: int = 32
    samples_per_step: int = 2
    sample_scale: Tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)
    alpha_cl: float = 4.0
    seed: int = 1

    def __post_init__(self) -> None:
        if len(self.Q) != 16 or len(self.R) != 4:
            raise ValueError('controller.critic.Q must have 16 entries (4x4), R 4 entries (2x2)')
        for name, flat, n in (('Q', self.Q, 4), ('R', self.R, 2)):
            mat = np.asarray(flat, dtype=float).reshape(n, n)
            if not np.all(np.isfinite(mat)) or not np.allclose(mat, mat.T):
                raise ValueError(f'controller.critic.{name} must be finite and symmetric')
            if np.linalg.eigvalsh(mat).min() <= 0.0:
                raise ValueError(f'controller.critic.{name} must be positive definite')
        if len(self.initial_weights) != 10:
            raise ValueError('controller.critic.initial_weights must have 10 entries')
        if self.update_law not in ('gradient', 'concurrent'):
            raise ValueError("controller.critic.update_law must be 'gradient' or 'concurrent'")
        if self.alpha_c < 0.0 or self.alpha_s < 0.0 or self.alpha_cl < 0.0:
            raise ValueError('controller.critic learning rates must be >= 0')
        if not self.weight_bound > 0.0:
            raise ValueError('controller.critic.weight_bound must be > 0')
        if self.update_law == 'concurrent' and not (1 <= self.samples_per_step <= self.samples):
            raise ValueError('controller.critic needs 1 <= samples_per_step <= samples')


def weights_to_matrix(W: Sequence[float]):
    """P (4x4 numpy array) with ``W^T Phi(x) = x^T P x``."""
    P = np.zeros((4, 4))
    for w, (i, j) in zip(W, PAIRS):
        if i == j:
            P[i, i] = w
        else:
            P[i, j] = P[j, i] = 0.5 * w
    return P


def matrix_to_weights(P) -> Tuple[float, ...]:
    """Inverse of :func:`weights_to_matrix` for a symmetric P."""
    return tuple(float(P[i, i] if i == j else 2.0 * P[i, j]) for i, j in PAIRS)


def tracking_drift(K: Sequence[float], lam: float) -> Tuple[float, ...]:
    """Row-major 4x4 A with ``f(x) = A x = [x2 - lam x1; K (x2 - lam x1)]``."""
    k11, k12, k21, k22 = K
    return (-lam, 0.0, 1.0, 0.0,
            0.0, -lam, 0.0, 1.0,
            -lam * k11, -lam * k12, k11, k12,
            -lam * k21, -lam * k22, k21, k22)


class Critic:
    """Online critic and its greedy policy."""

    def __init__(self, params: CriticParams) -> None:
        self.params = params
        self.W: List[float] = [float(w) for w in params.initial_weights]
        r11, r12, r21, r22 = params.R
        det = r11 * r22 - r12 * r21
        self._Rinv = (r22 / det, -r12 / det, -r21 / det, r11 / det)
        rng = random.Random(params.seed)
        sc = params.sample_scale
        self._samples = [tuple(rng.uniform(-s, s) for s in sc) for _ in range(params.samples)]
        self._next_sample = 0
        # Gamma Phi(x_j) per stored state: the step then costs 10 multiply-adds per state.
        self._gamma_phi = (self._least_squares_directions(self._samples)
                           if params.update_law == 'concurrent' else ())
        self.last_residual = 0.0
        self.updates = 0
        self.rejected_updates = 0
        # Multiplies every learning rate; the safety supervisor halves it after an unsafe event.
        self.rate_scale = 1.0

    def reset(self, weights: Optional[Sequence[float]] = None) -> None:
        """Set the weights (default: the initial weights)."""
        src = self.params.initial_weights if weights is None else weights
        if len(src) != 10 or not all(math.isfinite(w) for w in src):
            raise ValueError('critic weights must be 10 finite numbers')
        self.W[:] = [float(w) for w in src]

    @staticmethod
    def _least_squares_directions(samples) -> Tuple[Tuple[float, ...], ...]:
        """Return ``Gamma Phi(x_j)`` per stored state, ``Gamma = (sum_j Phi_j Phi_j^T)^-1``."""
        phi = np.array([[x[i] * x[j] for i, j in PAIRS] for x in samples])
        gram = phi.T @ phi
        if np.linalg.matrix_rank(gram) < len(PAIRS):
            raise ValueError('controller.critic.concurrent.samples: the stored states do not span '
                             'the quadratic basis; use at least 10 samples')
        directions = phi @ np.linalg.inv(gram)      # row j = (Gamma Phi_j)^T, Gamma symmetric
        return tuple(tuple(float(v) for v in row) for row in directions)

    def _extrapolate(self, A, N, dW: List[float]) -> None:
        """
        Value-iteration term from the HJB residual at stored states.

        ``W_dot += alpha_cl Gamma sum_j Phi(x_j) e_c(x_j) (n / m)`` over the m states
        visited this step (cycling through all n). With every state visited this is
        the least-squares fit of ``Phi^T W_dot = e_c``, i.e. ``P_dot = A^T P + P A + Q -
        P B R^-1 B^T P``: the Riccati flow from P = 0 converges to the stabilising
        solution, so zero weights need no initial stabilising policy and no excitation.
        """
        p = self.params
        m = p.samples_per_step
        samples = self._samples
        directions = self._gamma_phi
        n = len(samples)
        k = p.alpha_cl * n / m
        j = self._next_sample
        for _ in range(m):
            ke = k * self._residual(samples[j], A, N)[2]
            g = directions[j]
            for i in range(10):
                dW[i] += ke * g[i]
            j = (j + 1) % n
        self._next_sample = j

    def closed_loop_margin(self, A: Sequence[float], N: Sequence[float]) -> Tuple[float, float,
                                                                                  float]:
        """
        Lyapunov check of the current weights at the current operating point.

        Returns ``(max Re eig(A - B R^-1 B^T P), max Re eig(A), min eig(P))`` with
        B = [0; N]: the greedy policy must not destabilise the nominal tracking model beyond
        what no control does, and ``V = x^T P x`` is a Lyapunov function of it only if
        P > 0. Uses numpy: call it every so often, not every step.
        """
        open_loop = float(np.max(np.linalg.eigvals(np.asarray(A, float).reshape(4, 4)).real))
        if not all(math.isfinite(w) for w in self.W):
            return math.inf, open_loop, -math.inf
        P = weights_to_matrix(self.W)
        B = np.zeros((4, 2))
        B[2:, :] = np.asarray(N, float).reshape(2, 2)
        Rinv = np.asarray(self._Rinv).reshape(2, 2)
        Acl = np.asarray(A, float).reshape(4, 4) - B @ Rinv @ B.T @ P
        return (float(np.max(np.linalg.eigvals(Acl).real)), open_loop,
                float(np.linalg.eigvalsh(P).min()))

    # -- closed-form pieces ------------------------------------------------------------------
    def grad_value(self, x: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return grad V_hat(x) = grad(Phi)^T W (4-tuple)."""
        W = self.W
        x0, x1, x2, x3 = x
        return (2.0 * W[0] * x0 + W[1] * x1 + W[2] * x2 + W[3] * x3,
                W[1] * x0 + 2.0 * W[4] * x1 + W[5] * x2 + W[6] * x3,
                W[2] * x0 + W[5] * x1 + 2.0 * W[7] * x2 + W[8] * x3,
                W[3] * x0 + W[6] * x1 + W[8] * x2 + 2.0 * W[9] * x3)

    def policy(self, x: Sequence[float], N: Sequence[float]) -> Tuple[float, float]:
        """u_op = -1/2 R^-1 N^T [dV/dx2a, dV/dx2b] [N m]."""
        g = self.grad_value(x)
        return self._policy_from_grad(g, N)

    def _policy_from_grad(self, g, N) -> Tuple[float, float]:
        a = N[0] * g[2] + N[2] * g[3]
        b = N[1] * g[2] + N[3] * g[3]
        ri = self._Rinv
        return -0.5 * (ri[0] * a + ri[1] * b), -0.5 * (ri[2] * a + ri[3] * b)

    def _cost(self, x, u) -> float:
        q = self.params.Q
        x0, x1, x2, x3 = x
        qx = 0.0
        for i, xi in enumerate(x):
            row = 4 * i
            qx += xi * (q[row] * x0 + q[row + 1] * x1 + q[row + 2] * x2 + q[row + 3] * x3)
        r = self.params.R
        return qx + u[0] * (r[0] * u[0] + r[1] * u[1]) + u[1] * (r[2] * u[0] + r[3] * u[1])

    @staticmethod
    def _basis_derivative(x, v) -> Tuple[float, ...]:
        """grad(Phi)(x) v: d/dt of the basis along v."""
        x0, x1, x2, x3 = x
        v0, v1, v2, v3 = v
        return (2.0 * x0 * v0, x0 * v1 + v0 * x1, x0 * v2 + v0 * x2, x0 * v3 + v0 * x3,
                2.0 * x1 * v1, x1 * v2 + v1 * x2, x1 * v3 + v1 * x3,
                2.0 * x2 * v2, x2 * v3 + v2 * x3, 2.0 * x3 * v3)

    @staticmethod
    def _matvec(A, x) -> Tuple[float, float, float, float]:
        x0, x1, x2, x3 = x
        return (A[0] * x0 + A[1] * x1 + A[2] * x2 + A[3] * x3,
                A[4] * x0 + A[5] * x1 + A[6] * x2 + A[7] * x3,
                A[8] * x0 + A[9] * x1 + A[10] * x2 + A[11] * x3,
                A[12] * x0 + A[13] * x1 + A[14] * x2 + A[15] * x3)

    def _residual(self, x, A, N):
        """(u_op, sigma_c, e_c) at the state x for the drift A x."""
        u = self.policy(x, N)
        f = self._matvec(A, x)
        xd = (f[0], f[1], f[2] + N[0] * u[0] + N[1] * u[1], f[3] + N[2] * u[0] + N[3] * u[1])
        sig = self._basis_derivative(x, xd)
        W = self.W
        ec = (sig[0] * W[0] + sig[1] * W[1] + sig[2] * W[2] + sig[3] * W[3] + sig[4] * W[4]
              + sig[5] * W[5] + sig[6] * W[6] + sig[7] * W[7] + sig[8] * W[8] + sig[9] * W[9]
              + self._cost(x, u))
        return u, sig, ec

    # -- the law -------------------------------------------------------------------------------
    def step(self, x: Sequence[float], A: Sequence[float], N: Sequence[float], dt: float,
             learn: bool = True) -> Tuple[float, float]:
        """
        Greedy control at ``x`` and (if ``learn``) one Euler step of the weight law.

        Parameters
        ----------
        x : 4 floats
            ``[x1; x2]``.
        A : 16 floats
            Row-major drift matrix, ``f(x) = A x`` (nominal model, no d).
        N : 4 floats
            Row-major input matrix of the x2 equation.
        dt : float
            Step [s].
        learn : bool
            Whether the weights take the step (else only the control is computed).

        Returns
        -------
        (u1, u2) : the control ``u_op`` of the weights before the update [N m].

        """
        p = self.params
        if not learn:
            return self.policy(x, N)
        (u1, u2), sig, ec = self._residual(x, A, N)
        self.last_residual = ec
        ss = sum(v * v for v in sig)
        k = -p.alpha_c * ec / ((1.0 + ss) * (1.0 + ss))
        dW = [k * v for v in sig]
        # Stabilising term: active while V_s = |x|^2/2 is not decreasing under u_op.
        f = self._matvec(A, x)
        xd2 = f[2] + N[0] * u1 + N[1] * u2
        xd3 = f[3] + N[2] * u1 + N[3] * u2
        if p.alpha_s > 0.0 and x[0] * f[0] + x[1] * f[1] + x[2] * xd2 + x[3] * xd3 >= 0.0:
            ri = self._Rinv
            a = N[0] * x[2] + N[2] * x[3]
            b = N[1] * x[2] + N[3] * x[3]
            ra, rb = ri[0] * a + ri[1] * b, ri[2] * a + ri[3] * b
            v = (0.0, 0.0, N[0] * ra + N[1] * rb, N[2] * ra + N[3] * rb)
            grad = self._basis_derivative(x, v)
            k = 0.5 * p.alpha_s
            for i in range(10):
                dW[i] += k * grad[i]
        if p.update_law == 'concurrent':
            self._extrapolate(A, N, dW)
        h = dt * self.rate_scale
        new = [w + h * d for w, d in zip(self.W, dW)]
        norm = math.sqrt(sum(w * w for w in new))
        if not math.isfinite(norm):
            # An absurd (finite) state overflowed the update: keep the weights, count it.
            self.rejected_updates += 1
            return u1, u2
        if norm > p.weight_bound:   # projection onto the ball ||W|| <= bound
            k = p.weight_bound / norm
            new = [w * k for w in new]
        self.W[:] = new
        self.updates += 1
        return u1, u2
