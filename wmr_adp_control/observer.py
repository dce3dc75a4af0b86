"""
Nonlinear disturbance observer of DESIGN 4 (W.-H. Chen 2004; paper eq. 26-31).

Continuous form, with ``zeta(x) = l_d x2``::

    d_hat     = sigma + l_d x2
    sigma_dot = -l_d (sigma + l_d x2) - l_d (K x2 - lambda K x1 + N tau)

so that ``d_hat_dot = l_d (d - d_hat)``: the estimate is d through a first-order lag. It is
discretised in the ``d_hat`` form, exact for d constant over the interval (DESIGN 4.2)::

    d_bar_k   = (x2_k+1 - x2_k) / dt - K (y_k + y_k+1) / 2 - N tau_k,   y = x2 - lambda x1
    d_hat_k+1 = exp(-l_d dt) d_hat_k + (1 - exp(-l_d dt)) d_bar_k

with ``dt`` the interval between the states' stamps (DESIGN 4.3); ``sigma = d_hat - l_d x2``
is kept for inspection. A constant d is estimated with time constant 1/l_d and
``|d - d_hat| <= sup|d_dot| / l_d``.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

from wmr_adp_control.tracking import Mat2

__all__ = ['DisturbanceObserver']


class DisturbanceObserver:
    """
    Estimator of the matched lumped disturbance d in the x2 equation.

    Call :meth:`estimate` with each new state, then :meth:`propagate` with the
    model and the torque applied until the next state. Given the states' times ``t``,
    the finite difference spans the real interval between them (a late or lost state
    makes it longer than the nominal ``dt``); a state no newer than the last leaves
    the estimate as it is, one from the past restarts it.

    Parameters
    ----------
    gain : float
        Observer gain ``l_d`` > 0 [1/s]; the estimation time constant is ``1/l_d``.
    lam : float
        lambda of the error coordinates [1/s].

    """

    def __init__(self, gain: float, lam: float) -> None:
        if not gain > 0.0:
            raise ValueError(f'controller.observer.gain must be > 0, got {gain!r}')
        self.gain = float(gain)
        self.lam = float(lam)
        self.d_hat = [0.0, 0.0]
        self.sigma = [0.0, 0.0]
        self.initialised = False
        # What propagate() saw: x2, y = x2 - lambda x1, K, N tau, nominal dt, time of x.
        self._pending = None

    def reset(self) -> None:
        """Forget the estimate; the next call starts from ``d_hat = 0``."""
        self.initialised = False
        self._pending = None

    def estimate(self, x: Sequence[float], t: Optional[float] = None) -> Tuple[float, float]:
        """
        ``d_hat`` for the new state ``x = [x1; x2]`` measured at ``t`` [s]; zero on first use.

        Without ``t`` (or without a time given to :meth:`propagate`) the interval is the ``dt``
        given to :meth:`propagate`.
        """
        d = self.d_hat
        if not self.initialised:
            d[0] = d[1] = 0.0
            self.initialised = True
        elif self._pending is not None:
            x2a_0, x2b_0, ya_0, yb_0, K, nta, ntb, dt, t0 = self._pending
            if t is not None and t0 is not None:
                if t == t0:       # the same state again: nothing new to difference
                    return d[0], d[1]
                if t < t0:        # time went back: the difference means nothing
                    self.reset()
                    return self.estimate(x)
                dt = t - t0
            x1a, x1b, x2a, x2b = x
            ya, yb = x2a - self.lam * x1a, x2b - self.lam * x1b
            sa, sb = 0.5 * (ya_0 + ya), 0.5 * (yb_0 + yb)
            dbar_a = (x2a - x2a_0) / dt - (K[0] * sa + K[1] * sb) - nta
            dbar_b = (x2b - x2b_0) / dt - (K[2] * sa + K[3] * sb) - ntb
            decay = math.exp(-self.gain * dt)
            d[0] = decay * d[0] + (1.0 - decay) * dbar_a
            d[1] = decay * d[1] + (1.0 - decay) * dbar_b
        self._pending = None
        self.sigma[0] = d[0] - self.gain * x[2]
        self.sigma[1] = d[1] - self.gain * x[3]
        return d[0], d[1]

    def hold(self) -> None:
        """
        Keep the estimate and forget the interval under way.

        The next :meth:`estimate` then does not difference across the held interval. An
        observer not yet initialised holds zero.
        """
        self._pending = None
        if not self.initialised:
            self.d_hat[0] = self.d_hat[1] = 0.0

    def bound(self, N_inv: Mat2, limit: float) -> Tuple[float, float]:
        """
        Scale the estimate so that its torque ``N^-1 d_hat`` stays within +-``limit`` [N m].

        A larger estimate asks for more than the actuators can give: it can only be a model
        error (traction lost, a clamped model), and integrating it would wind up (DESIGN 14.4).
        Returns the (possibly scaled) estimate; the observer continues from it.
        """
        d = self.d_hat
        c1 = abs(N_inv[0] * d[0] + N_inv[1] * d[1])
        c2 = abs(N_inv[2] * d[0] + N_inv[3] * d[1])
        c = c1 if c1 > c2 else c2
        if c > limit:
            k = limit / c
            d[0] *= k
            d[1] *= k
        return d[0], d[1]

    def propagate(self, x: Sequence[float], K: Mat2, N: Mat2, tau: Sequence[float], dt: float,
                  t: Optional[float] = None) -> None:
        """
        Record the state, the model and the torque held until the next state.

        ``x`` was measured at ``t`` [s] (if known); K, N are the model there and ``tau`` the
        applied torque, held until the next state, nominally ``dt`` [s] later.
        """
        if not dt > 0.0:
            raise ValueError('observer step dt must be > 0')
        x1a, x1b, x2a, x2b = x
        lam = self.lam
        self._pending = (x2a, x2b, x2a - lam * x1a, x2b - lam * x1b, tuple(K),
                         N[0] * tau[0] + N[1] * tau[1], N[2] * tau[0] + N[3] * tau[1], dt, t)
