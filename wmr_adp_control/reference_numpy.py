"""
Reference implementation of the DOB + ADP step written the plain way with numpy.

Every quantity of DESIGN 3-6 is an ``np.ndarray`` and every product an ``@``:
2x2 H, kappa, Mbar, N, K; the 4x4 drift A and 4x2 g_u; the 10x4 Jacobian of the
quadratic basis; ``np.linalg.inv`` for Mbar^-1, kappa^-1, N^-1, R^-1 and the
least-squares Gamma of the concurrent law. It is deliberately *not* optimised:

- it is the test oracle of :class:`wmr_adp_control.controllers.dob_adp.DobAdpController`
  (``test/integration/test_bench.py``: same torque, weights and d_hat to 1e-12 along a
  closed-loop replay, for both update laws), because it follows the formulas of
  docs/design.md line by line instead of the closed-form scalar algebra of the
  production modules;
- it is the baseline of ``bench compute`` (how much the scalar code gains).

No ROS import. Only the ``dob_adp`` method (observer on, no oracle) is modelled, with
the observer's d_hat-form discretisation and the critic's Lyapunov safety supervisor
(restore the last safe weights and halve the learning rates) as in the controller.
"""
from __future__ import annotations

import math
import random
from typing import Tuple

import numpy as np

from wmr_adp_control.critic import PAIRS

__all__ = ['NumpyDobAdp', 'basis', 'basis_jacobian']

_J = np.array([[0.0, 1.0], [-1.0, 0.0]])


def basis(x: np.ndarray) -> np.ndarray:
    """Phi(x) = [x_i x_j, i <= j] (10,)."""
    return np.array([x[i] * x[j] for i, j in PAIRS])


def basis_jacobian(x: np.ndarray) -> np.ndarray:
    """grad(Phi)(x): the 10x4 matrix d Phi_k / d x_l."""
    G = np.zeros((10, 4))
    for k, (i, j) in enumerate(PAIRS):
        G[k, i] += x[j]
        G[k, j] += x[i]
    return G


class NumpyDobAdp:
    """
    DOB + single-critic ADP (DESIGN 6) with numpy matrices; same interface as the controller.

    Parameters
    ----------
    params : wmr_adp_control.controllers.ControllerParams
        The same parameters the production controller takes (``method`` is ignored:
        always DOB + ADP).

    """

    def __init__(self, params) -> None:
        self.params = params
        self.dt = 1.0 / params.rate_hz
        tp = params.tracking
        n = tp.nominal
        cp = params.critic
        self.L = tp.lookahead
        self.lam = tp.lam
        self.e1_min = tp.e1_min
        self.r, self.b, self.beta = n.r, n.b, n.beta
        self.Mbar = np.array([[n.m11, n.m12], [n.m12, n.m11]])
        self.Q = np.array(cp.Q, dtype=float).reshape(4, 4)
        self.R = np.array(cp.R, dtype=float).reshape(2, 2)
        self.W = np.array(cp.initial_weights, dtype=float)
        self.ld = params.observer_gain
        self.d_hat_state = np.zeros(2)
        self.initialised = False
        # (x2, y = x2 - lambda x1, K, N tau, dt) of the step under way
        self.pending = None
        self.rate_scale = 1.0
        self.safe_W = self.W.copy()
        self.check_every = (max(1, int(round(params.safety_check_period_s * params.rate_hz)))
                            if params.safety_check_period_s > 0.0 else 0)
        self.steps = 0
        self.unsafe_events = 0
        # Stored states of the concurrent law: drawn exactly as the critic draws them.
        rng = random.Random(cp.seed)
        self.samples = [np.array([rng.uniform(-s, s) for s in cp.sample_scale])
                        for _ in range(cp.samples)]
        self.next_sample = 0
        if cp.update_law == 'concurrent':
            Phi = np.array([basis(xj) for xj in self.samples])        # samples x 10
            self.Gamma = np.linalg.inv(Phi.T @ Phi)                     # (sum_j Phi_j Phi_j^T)^-1
        else:
            self.Gamma = None
        self.d_hat = np.zeros(2)
        self.u_op = np.zeros(2)
        self.tau = np.zeros(2)
        self.x = np.zeros(4)
        self.rejected = 0
        self.nonfinite = 0

    # -- DESIGN 3 -------------------------------------------------------------------------------
    def tracking_state(self, meas, ref) -> Tuple[np.ndarray, np.ndarray]:
        """(e, x) from the measurement and the reference."""
        L, psi = self.L, meas.psi
        c, s = math.cos(psi), math.sin(psi)
        H = np.array([[c, s], [-s, c]])
        ct, st = math.cos(ref.theta), math.sin(ref.theta)
        T = np.array([ref.x, ref.y]) + L * np.array([ct, st])
        T_dot = np.array([ref.vx, ref.vy]) + L * ref.omega * np.array([-st, ct])
        M = np.array([meas.x, meas.y])
        e = H @ (T - M)
        e_dot = meas.omega * (_J @ e) + H @ T_dot - np.array([meas.chi, meas.eta_dot])
        x1 = e - np.array([L, 0.0])
        x2 = e_dot + self.lam * x1
        return e, np.concatenate([x1, x2])

    def model(self, e: np.ndarray, omega: float):
        """(N, N^-1, K) with e1 clamped to ``e1_min`` in kappa."""
        r, b = self.r, self.b
        e1 = max(e[0], self.e1_min)
        e2 = e[1]
        kappa = np.array([[(e2 - b) * r / (2 * b), -(e2 + b) * r / (2 * b)],
                          [-e1 * r / (2 * b), e1 * r / (2 * b)]])
        Mbar_inv = np.linalg.inv(self.Mbar)
        N = kappa @ Mbar_inv
        B = self.beta * omega * _J
        K = -kappa @ Mbar_inv @ B @ np.linalg.inv(kappa)
        return N, np.linalg.inv(N), K

    # -- DESIGN 5 -------------------------------------------------------------------------------
    def policy(self, x: np.ndarray, g_u: np.ndarray) -> np.ndarray:
        """u_op = -1/2 R^-1 g_u^T grad(Phi)^T W."""
        return -0.5 * np.linalg.inv(self.R) @ g_u.T @ basis_jacobian(x).T @ self.W

    def residual(self, x: np.ndarray, A: np.ndarray, g_u: np.ndarray):
        """(u_op, sigma_c, e_c) at x."""
        u = self.policy(x, g_u)
        sigma_c = basis_jacobian(x) @ (A @ x + g_u @ u)
        e_c = sigma_c @ self.W + x @ self.Q @ x + u @ self.R @ u
        return u, sigma_c, e_c

    def critic_step(self, x: np.ndarray, A: np.ndarray, g_u: np.ndarray) -> np.ndarray:
        cp = self.params.critic
        if not self.params.learn:
            return self.policy(x, g_u)
        u, sigma_c, e_c = self.residual(x, A, g_u)
        W_dot = -cp.alpha_c * sigma_c * e_c / (1.0 + sigma_c @ sigma_c) ** 2
        x_dot = A @ x + g_u @ u
        if cp.alpha_s > 0.0 and x @ x_dot >= 0.0:            # Pi(x) = 1
            W_dot = W_dot + 0.5 * cp.alpha_s * (
                basis_jacobian(x) @ g_u @ np.linalg.inv(self.R) @ g_u.T @ x)
        if self.Gamma is not None:
            n, m = len(self.samples), cp.samples_per_step
            for _ in range(m):
                xj = self.samples[self.next_sample]
                _, _, e_cj = self.residual(xj, A, g_u)
                W_dot = W_dot + cp.alpha_cl * (n / m) * (self.Gamma @ basis(xj)) * e_cj
                self.next_sample = (self.next_sample + 1) % n
        W = self.W + self.dt * self.rate_scale * W_dot
        norm = np.linalg.norm(W)
        if norm > cp.weight_bound:
            W = W * (cp.weight_bound / norm)
        self.W = W
        return u

    # -- DESIGN 4, 6 ----------------------------------------------------------------------------
    def probing(self, t: float) -> np.ndarray:
        p = self.params.probing
        if p.amplitude == 0.0 or t >= p.until_s or t < 0.0:
            return np.zeros(2)
        k = np.arange(len(p.frequencies_hz))
        ph = 2.0 * np.pi * np.array(p.frequencies_hz) * t
        return p.amplitude * math.exp(-t / p.decay_s) * np.array(
            [np.sum(np.sin(ph + k)), np.sum(np.sin(1.3 * ph + 2.0 * k))])

    def supervise(self, A: np.ndarray, g_u: np.ndarray) -> None:
        """Lyapunov check: greedy closed loop A - g_u R^-1 g_u^T P against the open loop A."""
        P = np.zeros((4, 4))
        for w, (i, j) in zip(self.W, PAIRS):
            P[i, j] += 0.5 * w
            P[j, i] += 0.5 * w
        A_cl = A - g_u @ np.linalg.inv(self.R) @ g_u.T @ P
        margin = np.max(np.linalg.eigvals(A_cl).real)
        open_loop = np.max(np.linalg.eigvals(A).real)
        if (margin > max(open_loop, 0.0) + 0.5
                or np.linalg.norm(self.W) >= 0.999 * self.params.critic.weight_bound):
            self.unsafe_events += 1
            self.W = self.safe_W.copy()
            self.rate_scale *= 0.5
        elif margin < -0.5 and np.linalg.eigvalsh(P).min() > 0.0:
            self.safe_W = self.W.copy()

    def observe(self, x: np.ndarray) -> np.ndarray:
        """d_hat at the new state: d_bar over the last period through the exact first-order lag."""
        if not self.initialised:
            self.d_hat_state = np.zeros(2)
            self.initialised = True
        elif self.pending is not None:
            x2_0, y_0, K, Ntau, dt = self.pending
            x2 = x[2:]
            y = x2 - self.lam * x[:2]
            d_bar = (x2 - x2_0) / dt - K @ (y_0 + y) / 2.0 - Ntau
            decay = math.exp(-self.ld * dt)
            self.d_hat_state = decay * self.d_hat_state + (1.0 - decay) * d_bar
        self.pending = None
        return self.d_hat_state

    def reset_observer(self) -> None:
        self.initialised = False
        self.pending = None

    def step(self, t: float, meas, ref) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) [N m]; zero torque and an observer reset on non-finite values."""
        self.steps += 1
        if not (np.all(np.isfinite(meas)) and np.all(np.isfinite(ref)) and math.isfinite(t)):
            self.rejected += 1
            self.reset_observer()
            self.tau = np.zeros(2)
            return 0.0, 0.0
        lam = self.lam
        e, x = self.tracking_state(meas, ref)
        N, N_inv, K = self.model(e, meas.omega)
        I2, Z2 = np.eye(2), np.zeros((2, 2))
        A = np.block([[-lam * I2, I2], [-lam * K, K]])      # f(x) = A x
        g_u = np.vstack([Z2, N])
        if self.check_every and self.steps % self.check_every == 0:
            self.supervise(A, g_u)
        u = self.critic_step(x, A, g_u)
        d_hat = self.observe(x)
        tau = u - N_inv @ d_hat + self.probing(t)
        if not np.all(np.isfinite(tau)):
            self.nonfinite += 1
            self.reset_observer()
            self.tau = np.zeros(2)
            return 0.0, 0.0
        lim = self.params.torque_limit
        tau = np.clip(tau, -lim, lim)
        self.pending = (x[2:].copy(), x[2:] - lam * x[:2], K, N @ tau, self.dt)
        self.x, self.d_hat, self.u_op, self.tau = x, d_hat.copy(), u, tau
        return float(tau[0]), float(tau[1])
