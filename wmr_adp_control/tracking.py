"""
Tracking formulation of DESIGN 3 (paper eq. 4-15, with the look-ahead point).

The controller regulates the look-ahead point ``P = M + L [cos psi, sin psi]``
onto the target ``T = p_d + L [cos theta_d, sin theta_d]``::

    e      = H(psi) (T - M)
    x1     = e - [L, 0]
    e_dot  = omega J e + H T_dot - [chi, eta_dot]         (measured twist)
    x2     = e_dot + lambda x1
    x1_dot = x2 - lambda x1
    x2_dot = K x2 - lambda K x1 + N tau + d

with ``N = kappa Mbar^-1`` and ``K = -kappa Mbar^-1 B kappa^-1``. 2x2 matrices
are row-major 4-tuples ``(a11, a12, a21, a22)``; all algebra is closed form.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple, Sequence, Tuple

from wmr_adp_control.trajectories import Reference
from wmr_sim.robot import RobotParams

__all__ = ['TrackingParams', 'TrackingState', 'ModelTerms', 'tracking_state', 'model_terms',
           'target_point', 'lumped_disturbance', 'Mat2']

Mat2 = Tuple[float, float, float, float]


@dataclass(frozen=True)
class TrackingParams:
    """
    Look-ahead and filter gain of the error coordinates, and the nominal robot.

    Parameters
    ----------
    lookahead : float
        L > 0 [m], distance of the control point ahead of M.
    lam : float
        lambda > 0 [1/s] of ``x2 = e_dot + lambda x1``.
    e1_min : float
        Lower clamp of e1 in kappa [m] (0 < e1_min <= lookahead): keeps N invertible
        when the target is beside or behind the axle.
    nominal : RobotParams
        The controller's model of the robot (may differ from the plant's).

    """

    lookahead: float = 0.2
    lam: float = 1.0
    e1_min: float = 0.05
    nominal: RobotParams = field(default_factory=RobotParams)
    # Mbar^-1 entries, derived.
    _mi11: float = field(init=False, repr=False, compare=False)
    _mi12: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.lookahead > 0.0:
            raise ValueError(f'controller.lookahead must be > 0, got {self.lookahead!r}')
        if not self.lam > 0.0:
            raise ValueError(f'controller.lambda must be > 0, got {self.lam!r}')
        if not 0.0 < self.e1_min <= self.lookahead:
            raise ValueError('controller.e1_min must satisfy 0 < e1_min <= lookahead')
        n = self.nominal
        det = n.m11 * n.m11 - n.m12 * n.m12
        object.__setattr__(self, '_mi11', n.m11 / det)
        object.__setattr__(self, '_mi12', -n.m12 / det)


class TrackingState(NamedTuple):
    """Error coordinates at one instant (body frame of M, SI units)."""

    e1: float
    e2: float
    e1_dot: float
    e2_dot: float
    x: Tuple[float, float, float, float]   # [x1; x2]


class ModelTerms(NamedTuple):
    """Nominal model matrices at the current state; ``clamped`` is the e1 guard."""

    kappa: Mat2
    N: Mat2
    N_inv: Mat2
    K: Mat2
    clamped: bool


def target_point(ref: Reference, lookahead: float) -> Tuple[float, float, float, float]:
    """Target point T and its velocity ``(Tx, Ty, Tx_dot, Ty_dot)`` in the odom frame."""
    ct, st = math.cos(ref.theta), math.sin(ref.theta)
    return (ref.x + lookahead * ct, ref.y + lookahead * st,
            ref.vx - lookahead * ref.omega * st, ref.vy + lookahead * ref.omega * ct)


def tracking_state(px: float, py: float, psi: float, chi: float, eta_dot: float, omega: float,
                   ref: Reference, p: TrackingParams) -> TrackingState:
    """
    Error coordinates from the measured pose and twist of M and the reference.

    Parameters
    ----------
    px, py, psi : float
        Pose of M [m, m, rad].
    chi, eta_dot, omega : float
        Body twist of M (forward, lateral [m/s]; yaw rate [rad/s]).
    ref : Reference
        The desired motion of M at the same instant.
    p : TrackingParams
        Look-ahead, lambda and the nominal robot.

    """
    L = p.lookahead
    tx, ty, tvx, tvy = target_point(ref, L)
    c, s = math.cos(psi), math.sin(psi)
    dx, dy = tx - px, ty - py
    e1 = c * dx + s * dy
    e2 = -s * dx + c * dy
    e1d = omega * e2 + c * tvx + s * tvy - chi
    e2d = -omega * e1 - s * tvx + c * tvy - eta_dot
    x1a, x1b = e1 - L, e2
    lam = p.lam
    return TrackingState(e1, e2, e1d, e2d, (x1a, x1b, e1d + lam * x1a, e2d + lam * x1b))


def model_terms(e1: float, e2: float, omega: float, p: TrackingParams) -> ModelTerms:
    """
    kappa, N = kappa Mbar^-1, N^-1 and K = -kappa Mbar^-1 B kappa^-1 (closed form).

    ``e1`` is clamped to ``>= p.e1_min`` (DESIGN 3 guard); ``clamped`` reports it.
    """
    n = p.nominal
    r, b = n.r, n.b
    clamped = e1 < p.e1_min
    if clamped:
        e1 = p.e1_min
    k = r / (2.0 * b)
    k11, k12, k21, k22 = (e2 - b) * k, -(e2 + b) * k, -e1 * k, e1 * k
    mi11, mi12 = p._mi11, p._mi12
    # N = kappa Mbar^-1 (Mbar^-1 symmetric)
    n11 = k11 * mi11 + k12 * mi12
    n12 = k11 * mi12 + k12 * mi11
    n21 = k21 * mi11 + k22 * mi12
    n22 = k21 * mi12 + k22 * mi11
    det_n = n11 * n22 - n12 * n21
    ninv = (n22 / det_n, -n12 / det_n, -n21 / det_n, n11 / det_n)
    # kappa^-1
    det_k = k11 * k22 - k12 * k21
    ki11, ki12, ki21, ki22 = k22 / det_k, -k12 / det_k, -k21 / det_k, k11 / det_k
    # K = -beta omega N J kappa^-1, J = [[0, 1], [-1, 0]]: J kappa^-1 = [[ki21, ki22], [-ki11,
    # -ki12]]
    g = -n.beta * omega
    K = (g * (n11 * ki21 - n12 * ki11), g * (n11 * ki22 - n12 * ki12),
         g * (n21 * ki21 - n22 * ki11), g * (n21 * ki22 - n22 * ki12))
    return ModelTerms((k11, k12, k21, k22), (n11, n12, n21, n22), ninv, K, clamped)


def lumped_disturbance(px: float, py: float, psi: float, chi: float, eta_dot: float, omega: float,
                       chi_dot: float, eta_ddot: float, omega_dot: float, tau: Sequence[float],
                       ref: Reference, p: TrackingParams) -> Tuple[float, float]:
    """
    Return the true matched disturbance d = x2_dot - (K (x2 - lambda x1) + N tau).

    For evaluation only: needs the true accelerations of M (a simulator knows them).
    ``x2_dot = e_ddot + lambda e_dot`` with
    ``e_ddot = omega_dot J e + omega J e_dot + omega J H T_dot + H T_ddot - [chi_dot, eta_ddot]``.
    """
    L = p.lookahead
    ts = tracking_state(px, py, psi, chi, eta_dot, omega, ref, p)
    ct, st = math.cos(ref.theta), math.sin(ref.theta)
    _, _, tvx, tvy = target_point(ref, L)
    tax = ref.ax - L * (ref.alpha * st + ref.omega**2 * ct)
    tay = ref.ay + L * (ref.alpha * ct - ref.omega**2 * st)
    c, s = math.cos(psi), math.sin(psi)
    htv1, htv2 = c * tvx + s * tvy, -s * tvx + c * tvy
    hta1, hta2 = c * tax + s * tay, -s * tax + c * tay
    e1, e2, e1d, e2d = ts.e1, ts.e2, ts.e1_dot, ts.e2_dot
    # J v = [v2, -v1]
    e1dd = omega_dot * e2 + omega * e2d + omega * htv2 + hta1 - chi_dot
    e2dd = -omega_dot * e1 - omega * e1d - omega * htv1 + hta2 - eta_ddot
    lam = p.lam
    x2d1, x2d2 = e1dd + lam * e1d, e2dd + lam * e2d
    mt = model_terms(e1, e2, omega, p)
    K, N = mt.K, mt.N
    return (x2d1 - (K[0] * e1d + K[1] * e2d + N[0] * tau[0] + N[1] * tau[1]),
            x2d2 - (K[2] * e1d + K[3] * e2d + N[2] * tau[0] + N[3] * tau[1]))
