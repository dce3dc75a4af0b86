"""
Kalman form of the disturbance observer: filtered error coordinates and d from noisy states.

DESIGN 4.4. Each axis ``i`` of the x2 equation (DESIGN 3) is modelled with the disturbance as
an integrated random walk::

    x1' = -lambda x1 + x2
    x2' = u + d + w_a          u = (K (x2 - lambda x1) + N tau)_i, known
    d'  = r + w_d
    r'  = w_r

with white ``w_a, w_d, w_r`` of intensities ``q_a, q_d, q_r``. The measurement is
``z = (x1, x2) + v`` with ``v`` white of variance ``(R1, R2)``, which follows from the
odometry's covariance (:func:`axis_noise`). A time-varying Kalman filter per axis gives
``x_hat`` and ``d_hat``; the coupling ``K`` between the axes enters as part of the known input,
evaluated on the previous estimate. Zero measurement noise is the lag observer's case
(:class:`wmr_adp_control.observer.DisturbanceObserver`), which the controller runs then.

Plain floats: a step is two 4-state filters (about 0.1 ms); the transition and process noise
of an interval ``h`` are computed once per distinct ``h`` (exact discretisation, Van Loan).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.linalg import expm

from wmr_adp_control.tracking import Mat2

__all__ = ['KalmanParams', 'KalmanObserver', 'axis_noise', 'discretise']

Vec4 = List[float]
Mat4 = List[List[float]]
_CACHE_SIZE = 64     # distinct intervals kept (late and lost states make a few)


@dataclass(frozen=True)
class KalmanParams:
    """
    Process noise of the Kalman observer (DESIGN 4.4).

    Parameters
    ----------
    accel_psd : float
        ``q_a`` [m^2/s^3] (>= 0): white acceleration of x2 besides d.
    disturbance_psd : float
        ``q_d`` [m^2/s^5] (> 0): white rate of change of d.
    disturbance_rate_psd : float
        ``q_r`` [m^2/s^7] (>= 0): white rate of change of d's slope (0: d a random walk).
    initial_std : float
        Initial standard deviation of d [m/s^2] and of its slope [m/s^3] (> 0).

    """

    accel_psd: float = 1e-5
    disturbance_psd: float = 0.1
    disturbance_rate_psd: float = 3.0
    initial_std: float = 1.0

    def __post_init__(self) -> None:
        for name in ('accel_psd', 'disturbance_rate_psd'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'controller.observer.kalman.{name} must be >= 0')
        for name in ('disturbance_psd', 'initial_std'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'controller.observer.kalman.{name} must be > 0')


def discretise(lam: float, h: float, p: KalmanParams) -> Tuple[Mat4, Vec4, Mat4]:
    """
    Exact discretisation ``(F, G, Q)`` of one axis over ``h`` [s] (DESIGN 4.4).

    ``s_k+1 = F s_k + G u_k + w_k``, ``cov(w_k) = Q`` (Van Loan), ``u`` held over the interval.
    """
    A = np.zeros((4, 4))
    A[0, 0], A[0, 1], A[1, 2], A[2, 3] = -lam, 1.0, 1.0, 1.0
    Qc = np.diag([0.0, p.accel_psd, p.disturbance_psd, p.disturbance_rate_psd])
    M = np.zeros((8, 8))
    M[:4, :4] = -A
    M[:4, 4:] = Qc
    M[4:, 4:] = A.T
    E = expm(M * h)
    F = E[4:, 4:].T
    Q = F @ E[:4, 4:]
    Q = 0.5 * (Q + Q.T)
    B = np.zeros((5, 5))
    B[:4, :4] = A
    B[1, 4] = 1.0
    G = expm(B * h)[:4, 4]
    return F.tolist(), G.tolist(), Q.tolist()


def axis_noise(pose_var: Sequence[float], twist_var: Sequence[float], lookahead: float,
               lam: float) -> Tuple[Tuple[float, float], Tuple[float, float]]:
    """
    Measurement variances ``(R1, R2)`` of ``x1`` and ``x2`` per axis near the path.

    From the odometry's variances of ``(x, y, psi)`` and ``(chi, eta_dot, omega)``, linearised
    at the operating point ``e = (L, 0)`` (DESIGN 4.4): ``x1`` sees the position and, through
    the look-ahead, the heading; ``x2`` sees the twist and ``lambda x1``. Position variance is
    taken isotropic (the mean of x and y).

    Returns
    -------
    ((R1_1, R1_2), (R2_1, R2_2)) : variances [m^2] and [m^2/s^2].

    """
    vp = 0.5 * (pose_var[0] + pose_var[1])
    r1 = (vp, vp + lookahead * lookahead * pose_var[2])
    l2 = lam * lam
    r2 = (twist_var[0] + l2 * r1[0],
          twist_var[1] + lookahead * lookahead * twist_var[2] + l2 * r1[1])
    return r1, r2


class _Axis:
    """One axis: state ``[x1, x2, d, d_dot]`` and its covariance (plain floats)."""

    __slots__ = ('s', 'P')

    def __init__(self, x1: float, x2: float, r1: float, r2: float, p0: float) -> None:
        self.s: Vec4 = [x1, x2, 0.0, 0.0]
        self.P: Mat4 = [[r1, 0.0, 0.0, 0.0], [0.0, r2, 0.0, 0.0], [0.0, 0.0, p0, 0.0],
                        [0.0, 0.0, 0.0, p0]]

    def predict(self, F: Mat4, G: Vec4, Q: Mat4, u: float) -> None:
        s = self.s
        self.s = [F[i][0] * s[0] + F[i][1] * s[1] + F[i][2] * s[2] + F[i][3] * s[3] + G[i] * u
                  for i in range(4)]
        P = self.P
        FP = [[F[i][0] * P[0][j] + F[i][1] * P[1][j] + F[i][2] * P[2][j] + F[i][3] * P[3][j]
               for j in range(4)] for i in range(4)]
        self.P = [[FP[i][0] * F[j][0] + FP[i][1] * F[j][1] + FP[i][2] * F[j][2]
                   + FP[i][3] * F[j][3] + Q[i][j] for j in range(4)] for i in range(4)]

    def update(self, z1: float, z2: float, r1: float, r2: float, learn: bool) -> None:
        """Measurement update (Joseph form); ``learn`` False leaves d and its slope."""
        P, s = self.P, self.s
        a, b, c = P[0][0] + r1, P[0][1], P[1][1] + r2
        det = a * c - b * b
        ia, ib, ic = c / det, -b / det, a / det
        rows = 4 if learn else 2
        K = [(P[i][0] * ia + P[i][1] * ib, P[i][0] * ib + P[i][1] * ic) if i < rows
             else (0.0, 0.0) for i in range(4)]
        n1, n2 = z1 - s[0], z2 - s[1]
        self.s = [s[i] + K[i][0] * n1 + K[i][1] * n2 for i in range(4)]
        # Joseph form: (I - K H) P (I - K H)^T + K R K^T, with H = [[1,0,0,0],[0,1,0,0]].
        IKH = [[(1.0 if i == j else 0.0) - (K[i][j] if j < 2 else 0.0) for j in range(4)]
               for i in range(4)]
        A = [[IKH[i][0] * P[0][j] + IKH[i][1] * P[1][j] + IKH[i][2] * P[2][j]
              + IKH[i][3] * P[3][j] for j in range(4)] for i in range(4)]
        self.P = [[A[i][0] * IKH[j][0] + A[i][1] * IKH[j][1] + A[i][2] * IKH[j][2]
                   + A[i][3] * IKH[j][3] + K[i][0] * K[j][0] * r1 + K[i][1] * K[j][1] * r2
                   for j in range(4)] for i in range(4)]


class KalmanObserver:
    """
    Filtered ``x = [x1; x2]`` and matched disturbance ``d`` of DESIGN 3 from noisy states.

    Call :meth:`estimate` with each measured state and its noise, then :meth:`propagate` with
    the model and the torque applied until the next state, as for the lag observer. The
    interval between the states' stamps is the prediction's ``h``; a state no newer than the
    last returns the last estimate, one from the past restarts the filter.

    Parameters
    ----------
    params : KalmanParams
    lam : float
        lambda of the error coordinates [1/s].

    """

    def __init__(self, params: KalmanParams, lam: float) -> None:
        self.params = params
        self.lam = float(lam)
        self._cache: Dict[float, Tuple[Mat4, Vec4, Mat4]] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the estimate; the next state starts the filter afresh (d_hat = 0)."""
        self._axes: Optional[Tuple[_Axis, _Axis]] = None
        self._pending = None
        self._t: Optional[float] = None
        self.x_hat: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.d_hat = [0.0, 0.0]

    def _model(self, h: float) -> Tuple[Mat4, Vec4, Mat4]:
        key = round(h, 9)
        m = self._cache.get(key)
        if m is None:
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            m = self._cache[key] = discretise(self.lam, key, self.params)
        return m

    def estimate(self, x: Sequence[float], r1: Sequence[float], r2: Sequence[float],
                 t: float, learn: bool = True
                 ) -> Tuple[Tuple[float, float, float, float], Tuple[float, float]]:
        """
        Return ``(x_hat, d_hat)`` after the measured state ``x`` at ``t`` [s].

        ``r1``, ``r2``: the measurement variances of x1 and x2 per axis (:func:`axis_noise`).
        ``learn`` False holds d and its slope (a step the model cannot explain, DESIGN 14.4).
        """
        axes = self._axes
        if axes is None or (self._t is not None and t < self._t):
            p0 = self.params.initial_std ** 2
            self._axes = (_Axis(x[0], x[2], r1[0], r2[0], p0),
                          _Axis(x[1], x[3], r1[1], r2[1], p0))
            self._pending = None
        elif t == self._t:
            return self.x_hat, (self.d_hat[0], self.d_hat[1])
        else:
            if self._pending is not None:
                u_1, u_2, t0 = self._pending
                h = t - t0
            else:       # no torque recorded since: the interval ran open loop as far as known
                u_1 = u_2 = 0.0
                h = t - self._t
            F, G, Q = self._model(h)
            axes[0].predict(F, G, Q, u_1)
            axes[1].predict(F, G, Q, u_2)
            axes[0].update(x[0], x[2], r1[0], r2[0], learn)
            axes[1].update(x[1], x[3], r1[1], r2[1], learn)
        self._pending = None
        self._t = t
        a, b = self._axes
        self.x_hat = (a.s[0], b.s[0], a.s[1], b.s[1])
        self.d_hat[0], self.d_hat[1] = a.s[2], b.s[2]
        return self.x_hat, (a.s[2], b.s[2])

    def bound(self, N_inv: Mat2, limit: float) -> Tuple[float, float]:
        """Scale ``d_hat`` (and its slope) so that ``|N^-1 d_hat| <= limit`` [N m] per wheel."""
        d = self.d_hat
        c1 = abs(N_inv[0] * d[0] + N_inv[1] * d[1])
        c2 = abs(N_inv[2] * d[0] + N_inv[3] * d[1])
        c = c1 if c1 > c2 else c2
        if c > limit and self._axes is not None:
            k = limit / c
            for i, ax in enumerate(self._axes):
                ax.s[2] *= k
                ax.s[3] *= k
                d[i] = ax.s[2]
        return d[0], d[1]

    def propagate(self, K: Mat2, N: Mat2, tau: Sequence[float], t: float) -> None:
        """
        Record the known input of the interval from ``t`` [s] on: model ``K``, ``N``, torque.

        ``u = K (x2_hat - lambda x1_hat) + N tau`` per axis, held until the next state.
        """
        xh = self.x_hat
        lam = self.lam
        y1, y2 = xh[2] - lam * xh[0], xh[3] - lam * xh[1]
        self._pending = (K[0] * y1 + K[1] * y2 + N[0] * tau[0] + N[1] * tau[1],
                         K[2] * y1 + K[3] * y2 + N[2] * tau[0] + N[3] * tau[1], t)
