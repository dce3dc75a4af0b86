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

from wmr_adp_control.critic_kernel import (closed_loop_margin as kernel_margin, critic_step,
                                           pack_constants, warm_up)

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
        # The compiled law (critic_kernel, DESIGN 20): constants and stored states as arrays.
        concurrent = params.update_law == 'concurrent'
        self._constants = pack_constants(params.Q, params.R, self._Rinv, params.alpha_c,
                                         params.alpha_s, params.alpha_cl, params.weight_bound,
                                         params.samples_per_step, concurrent)
        self._sample_array = np.array(self._samples, dtype=float).reshape(-1, 4)
        self._direction_array = np.array(self._gamma_phi, dtype=float).reshape(-1, 10)
        warm_up()     # numba loads the kernels now, not in the first control step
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

    def closed_loop_margin(self, A: Sequence[float], N: Sequence[float]) -> Tuple[float, float,
                                                                                  float]:
        """
        Lyapunov check of the current weights at the current operating point.

        Returns ``(max Re eig(A - B R^-1 B^T P), max Re eig(A), min eig(P))`` with
        B = [0; N]: the greedy policy must not destabilise the nominal tracking model beyond
        what no control does, and ``V = x^T P x`` is a Lyapunov function of it only if
        P > 0. Compiled (critic_kernel); still a few eigenvalue problems: call it every so
        often, not every step.
        """
        if not all(math.isfinite(w) for w in self.W):
            open_loop = float(np.max(np.linalg.eigvals(np.asarray(A, float).reshape(4, 4)).real))
            return math.inf, open_loop, -math.inf
        margin, open_loop, p_min = kernel_margin(tuple(map(float, A)), tuple(map(float, N)),
                                                 tuple(map(float, self.W)), self._Rinv)
        return float(margin), float(open_loop), float(p_min)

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
        if not learn:
            return self.policy(x, N)
        if type(x) is not tuple:
            x = tuple(x)
        if type(A) is not tuple:
            A = tuple(A)
        if type(N) is not tuple:
            N = tuple(N)
        u1, u2, ec, new, self._next_sample, ok = critic_step(
            x, A, N, tuple(self.W), dt, self.rate_scale, self._constants, self._sample_array,
            self._direction_array, self._next_sample)
        self.last_residual = ec
        if not ok:
            # An absurd (finite) state overflowed the update: keep the weights, count it.
            self.rejected_updates += 1
            return u1, u2
        self.W[:] = new
        self.updates += 1
        return u1, u2
