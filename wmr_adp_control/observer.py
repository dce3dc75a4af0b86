"""Nonlinear disturbance observer of DESIGN 4 (W.-H. Chen 2004; paper eq. 26-31).

With ``zeta(x) = l_d x2``::

    d_hat     = sigma + l_d x2
    sigma_dot = -l_d (sigma + l_d x2) - l_d (K x2 - lambda K x1 + N tau)

so ``(d - d_hat)_dot = -l_d (d - d_hat) + d_dot``. sigma is propagated exactly
for inputs held over the control period (zero-order hold), so any ``l_d dt`` is
stable; accuracy still wants ``l_d dt`` well below 1.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

from wmr_adp_control.tracking import Mat2

__all__ = ["DisturbanceObserver"]


class DisturbanceObserver:
    """Estimator of the matched lumped disturbance d in the x2 equation.

    Parameters
    ----------
    gain : float
        Observer gain ``l_d`` > 0 [1/s]; the estimation time constant is ``1/l_d``.
    lam : float
        lambda of the error coordinates [1/s].
    """

    def __init__(self, gain: float, lam: float) -> None:
        if not gain > 0.0:
            raise ValueError(f"controller.observer.gain must be > 0, got {gain!r}")
        self.gain = float(gain)
        self.lam = float(lam)
        self.sigma = [0.0, 0.0]
        self.initialised = False

    def reset(self) -> None:
        """Forget the estimate; the next call starts from ``d_hat = 0``."""
        self.initialised = False

    def estimate(self, x: Sequence[float]) -> Tuple[float, float]:
        """``d_hat`` for the state ``x = [x1; x2]``; starts at zero on first use."""
        ld = self.gain
        if not self.initialised:
            self.sigma[0] = -ld * x[2]
            self.sigma[1] = -ld * x[3]
            self.initialised = True
        return self.sigma[0] + ld * x[2], self.sigma[1] + ld * x[3]

    def propagate(self, x: Sequence[float], K: Mat2, N: Mat2, tau: Sequence[float], dt: float) -> None:
        """Advance sigma over ``dt`` [s] with ``x``, K, N and the applied ``tau`` held."""
        ld, lam = self.gain, self.lam
        x1a, x1b, x2a, x2b = x
        ya, yb = x2a - lam * x1a, x2b - lam * x1b          # x2 - lambda x1
        qa = ld * x2a + K[0] * ya + K[1] * yb + N[0] * tau[0] + N[1] * tau[1]
        qb = ld * x2b + K[2] * ya + K[3] * yb + N[2] * tau[0] + N[3] * tau[1]
        decay = math.exp(-ld * dt)
        self.sigma[0] = decay * self.sigma[0] - (1.0 - decay) * qa
        self.sigma[1] = decay * self.sigma[1] - (1.0 - decay) * qb
