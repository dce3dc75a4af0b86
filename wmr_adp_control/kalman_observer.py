"""
Kalman form of the disturbance observer: filtered x2 and d from noisy states (DESIGN 4.4).

Each axis ``i`` of the x2 equation (DESIGN 3) is modelled with the disturbance as a random walk
with an optional slope ``r`` (``q_r = 0``, the default: ``r`` stays zero)::

    x2' = u + d + w_a          u = (K (x2 - lambda x1) + N tau)_i, known
    d'  = r + w_d
    r'  = w_r

with white ``w_a, w_d, w_r`` of intensities ``q_a, q_d, q_r``, and ``x2`` measured with white
noise of variance ``R2`` (:func:`axis_noise`, from the odometry's covariance). A
time-varying Kalman filter per axis gives ``x2_hat`` and ``d_hat``; the coupling ``K``
between the axes enters as part of the known input, evaluated on the previous estimate. Like
the lag observer it reads ``x2`` only: ``x1`` (from the pose, precise) is used as measured
(DESIGN 4.4 says why). Zero measurement noise is the lag observer's case
(:class:`wmr_adp_control.observer.DisturbanceObserver`), which the controller runs then.

Plain floats, closed-form discretisation: a step is two 3-state filters.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

from wmr_adp_control.kalman_kernel import axis_step, discretise as _discretise, warm_up
from wmr_adp_control.tracking import Mat2

__all__ = ['KalmanParams', 'KalmanObserver', 'axis_noise', 'discretise']


@dataclass(frozen=True)
class KalmanParams:
    """
    Process noise of the Kalman observer (DESIGN 4.4).

    Parameters
    ----------
    enabled : bool
        Whether noisy states are filtered (False: the lag observer on the raw states always).
    accel_psd : float
        ``q_a`` [m^2/s^3] (>= 0): white acceleration of x2 besides d.
    disturbance_psd : float
        ``q_d`` [m^2/s^5] (> 0): white rate of change of d.
    disturbance_rate_psd : float
        ``q_r`` [m^2/s^7] (>= 0): white rate of change of d's slope (0: d a random walk).
    initial_std : float
        Initial standard deviation of d [m/s^2] and of its slope [m/s^3] (> 0).

    """

    enabled: bool = True
    accel_psd: float = 1e-5
    disturbance_psd: float = 1.0
    disturbance_rate_psd: float = 0.0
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


def discretise(h: float, p: KalmanParams):
    """
    Exact discretisation ``(F, G, Q)`` (numpy arrays) of one axis over ``h`` [s] (DESIGN 4.4).

    ``s_k+1 = F s_k + G u_k + w_k`` for ``s = [x2, d, r]``, ``cov(w_k) = Q``, ``u`` held: the
    matrices the compiled filter step uses (:func:`wmr_adp_control.kalman_kernel.discretise`).
    """
    return _discretise(h, p.accel_psd, p.disturbance_psd, p.disturbance_rate_psd)


def axis_noise(pose_var: Sequence[float], twist_var: Sequence[float], lookahead: float,
               lam: float, speed: float = 0.0) -> Tuple[float, float]:
    """
    Measurement variances ``(R2_1, R2_2)`` [m^2/s^2] of ``x2`` per axis near the path.

    From the odometry's variances of ``(x, y, psi)`` and ``(chi, eta_dot, omega)``, linearised
    at the operating point ``e = (L, 0)`` with the target moving at ``speed`` [m/s] along the
    heading (DESIGN 4.4): ``x2 = e_dot + lambda x1`` sees the twist (the yaw rate through
    ``omega J e``), the position through ``lambda x1``, and the heading through both
    ``H(psi) T_dot`` (``speed``) and ``lambda x1`` (``lambda L``), which add. Position
    variance is taken isotropic (the mean of x and y).
    """
    vp = 0.5 * (pose_var[0] + pose_var[1])
    l2, L2 = lam * lam, lookahead * lookahead
    g = speed + lam * lookahead
    return (twist_var[0] + l2 * vp,
            twist_var[1] + L2 * twist_var[2] + l2 * vp + g * g * pose_var[2])


class _Axis:
    """One axis: state ``[x2, d, d_dot]`` and its covariance (row-major, plain floats)."""

    __slots__ = ('s', 'P')

    def __init__(self, x2: float, r2: float, p0: float, p0_slope: float) -> None:
        self.s: List[float] = [x2, 0.0, 0.0]
        self.P: Tuple[float, ...] = (r2, 0.0, 0.0, 0.0, p0, 0.0, 0.0, 0.0, p0_slope)

    def step(self, h: float, p: KalmanParams, u: float, z: float, r: float,
             learn: bool) -> None:
        """Predict over ``h`` [s] with ``u`` held, then update with ``x2 = z`` (variance r)."""
        s, self.P = axis_step(tuple(self.s), self.P, h, p.accel_psd, p.disturbance_psd,
                              p.disturbance_rate_psd, u, z, r, learn)
        self.s = list(s)


class KalmanObserver:
    """
    Filtered ``x2`` and matched disturbance ``d`` of DESIGN 3 from noisy states.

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
        self.reset()
        warm_up()     # numba loads the kernel now, not in the first control step (DESIGN 20)

    def reset(self) -> None:
        """Forget the estimate; the next state starts the filter afresh (d_hat = 0)."""
        self._axes: Optional[Tuple[_Axis, _Axis]] = None
        self._pending = None
        self._t: Optional[float] = None
        self.x_hat: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.d_hat = [0.0, 0.0]

    def estimate(self, x: Sequence[float], r2: Sequence[float], t: float, learn: bool = True
                 ) -> Tuple[Tuple[float, float, float, float], Tuple[float, float]]:
        """
        Return ``(x_hat, d_hat)`` after the measured state ``x = [x1; x2]`` at ``t`` [s].

        ``x_hat = [x1; x2_hat]``. ``r2``: the measurement variances of x2 per axis
        (:func:`axis_noise`). ``learn`` False holds d and its slope (a step the model cannot
        explain, DESIGN 14.4).
        """
        axes = self._axes
        if axes is None or (self._t is not None and t < self._t):
            p0 = self.params.initial_std ** 2
            # q_r = 0: d a random walk, its slope held at zero (not a constant to estimate).
            ps = p0 if self.params.disturbance_rate_psd > 0.0 else 0.0
            self._axes = axes = (_Axis(x[2], r2[0], p0, ps), _Axis(x[3], r2[1], p0, ps))
            self._pending = None
        elif t == self._t:
            return self.x_hat, (self.d_hat[0], self.d_hat[1])
        else:
            if self._pending is not None:
                u_1, u_2, t0 = self._pending
                h = t - t0
            else:       # no torque recorded since the last state: the prediction has none
                u_1 = u_2 = 0.0
                h = t - self._t
            # Prediction and update in one compiled step per axis (kalman_kernel).
            axes[0].step(h, self.params, u_1, x[2], r2[0], bool(learn))
            axes[1].step(h, self.params, u_2, x[3], r2[1], bool(learn))
        self._pending = None
        self._t = t
        a, b = axes
        self.x_hat = (x[0], x[1], a.s[0], b.s[0])
        self.d_hat[0], self.d_hat[1] = a.s[1], b.s[1]
        return self.x_hat, (a.s[1], b.s[1])

    def bound(self, N_inv: Mat2, limit: float) -> Tuple[float, float]:
        """Scale ``d_hat`` (and its slope) so that ``|N^-1 d_hat| <= limit`` [N m] per wheel."""
        d = self.d_hat
        c1 = abs(N_inv[0] * d[0] + N_inv[1] * d[1])
        c2 = abs(N_inv[2] * d[0] + N_inv[3] * d[1])
        c = c1 if c1 > c2 else c2
        if c > limit and self._axes is not None:
            k = limit / c
            for i, ax in enumerate(self._axes):
                ax.s[1] *= k
                ax.s[2] *= k
                d[i] = ax.s[1]
        return d[0], d[1]

    def propagate(self, K: Mat2, N: Mat2, tau: Sequence[float], t: float) -> None:
        """
        Record the known input of the interval from ``t`` [s] on: model ``K``, ``N``, torque.

        ``u = K (x2_hat - lambda x1) + N tau`` per axis, held until the next state.
        """
        xh = self.x_hat
        lam = self.lam
        y1, y2 = xh[2] - lam * xh[0], xh[3] - lam * xh[1]
        self._pending = (K[0] * y1 + K[1] * y2 + N[0] * tau[0] + N[1] * tau[1],
                         K[2] * y1 + K[3] * y2 + N[2] * tau[0] + N[3] * tau[1], t)
