"""
The EKF of the estimator: time, state, covariance and the held IMU input (DESIGN 16).

In-order only: :class:`Ekf` predicts to a reading's stamp and applies it. The history
(:mod:`wmr_adp_control.estimation.history`) rewinds it for late readings by copying it.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from wmr_adp_control.estimation import model
from wmr_adp_control.estimation.model import H_FIX, H_GYRO, H_WHEEL, N, PSI
from wmr_adp_control.estimation.params import EstimatorParams
from wmr_sim.geometry import wrap_angle
from wmr_sim.sensors.readings import FixReading, ImuReading, WheelOdomReading

__all__ = ['Ekf']


class Ekf:
    """
    Extended Kalman filter state at time ``t``.

    Parameters
    ----------
    params : EstimatorParams
        Tuning.
    t : float
        Time of the prior [s].

    """

    __slots__ = ('p', 't', 'x', 'P', 'accel', 'accel_var', 'accel_stamp')

    def __init__(self, params: EstimatorParams, t: float) -> None:
        self.p = params
        self.t = t
        self.x = np.zeros(N)
        self.P = model.initial_covariance(params)
        self.accel: Optional[tuple] = None      # held specific force (ax, ay) [m/s^2]
        self.accel_var = 0.0                    # its per-sample variance [m^2/s^4]
        self.accel_stamp = -math.inf            # its stamp [s]

    def copy(self) -> 'Ekf':
        """Return an independent duplicate (a checkpoint)."""
        e = Ekf.__new__(Ekf)
        e.p, e.t, e.x, e.P = self.p, self.t, self.x.copy(), self.P.copy()
        e.accel, e.accel_var, e.accel_stamp = self.accel, self.accel_var, self.accel_stamp
        return e

    def predict_to(self, t: float) -> None:
        """
        Propagate to ``t`` [s] (no-op if ``t <= self.t``).

        The held IMU input drives the prediction up to ``timeout_s`` after its stamp; after
        that the constant-twist model does.
        """
        if t <= self.t:
            return
        if self.accel is not None:
            end = min(t, self.accel_stamp + self.p.timeout_s)
            if end > self.t:
                self.x, self.P = model.predict(self.x, self.P, end - self.t, self.accel,
                                               self.accel_var, self.p)
                self.t = end
            if t > self.t:
                self.accel = None
        if t > self.t:
            self.x, self.P = model.predict(self.x, self.P, t - self.t, None, 0.0, self.p)
            self.t = t

    def _update(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray) -> float:
        """Apply one measurement (Joseph form); return its NIS."""
        PHt = self.P @ H.T
        S = H @ PHt + R
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(S, PHt.T).T
        nis = float(innovation @ np.linalg.solve(S, innovation))
        self.x = self.x + K @ innovation
        self.x[PSI] = wrap_angle(self.x[PSI])
        IKH = np.eye(N) - K @ H
        P = IKH @ self.P @ IKH.T + K @ R @ K.T
        self.P = 0.5 * (P + P.T)
        return nis

    def apply(self, r, floor: float) -> float:
        """
        Predict to ``r.stamp`` and apply reading ``r``; return its NIS.

        ``floor``: smallest variance taken from a reading [unit^2].
        """
        self.predict_to(r.stamp)
        if isinstance(r, ImuReading):
            self.accel = (r.ax, r.ay)
            self.accel_var = max(r.accel_var, floor)
            self.accel_stamp = r.stamp
            x = self.x
            nu = np.array([r.omega - x[model.OMEGA] - x[model.BG]])
            return self._update(nu, H_GYRO, np.array([[max(r.omega_var, floor)]]))
        if isinstance(r, WheelOdomReading):
            x = self.x
            nu = np.array([r.chi - x[model.CHI] - x[model.SV],
                           r.omega - x[model.OMEGA] - x[model.SW]])
            R = np.diag([max(r.twist_var[0], floor), max(r.twist_var[2], floor)])
            return self._update(nu, H_WHEEL, R)
        if isinstance(r, FixReading):
            x = self.x
            nu = np.array([r.x - x[model.X], r.y - x[model.Y],
                           wrap_angle(r.psi - x[model.PSI])])
            R = np.diag([max(v, floor) for v in r.var])
            return self._update(nu, H_FIX, R)
        raise TypeError(f'not a reading the estimator applies: {type(r).__name__}')
