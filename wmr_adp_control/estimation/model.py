"""
Process and measurement models of the estimator, with their Jacobians (DESIGN 16).

State ``[x, y, psi, chi, eta_dot, omega, b_g, b_ax, b_ay, s_v, s_w]``: pose of M in ``odom``,
body twist of M, gyro and accelerometer biases, and the slip errors of wheel odometry
(Gauss-Markov). The IMU's specific force is the input of the prediction; without it the body
twist is modelled constant (driven by white acceleration).
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from wmr_adp_control.estimation.params import EstimatorParams
from wmr_sim.geometry import wrap_angle

__all__ = ['N', 'X', 'Y', 'PSI', 'CHI', 'ETA', 'OMEGA', 'BG', 'BAX', 'BAY', 'SV', 'SW',
           'MAX_STEP_S', 'MAX_STEPS', 'initial_covariance', 'predict', 'H_GYRO', 'H_WHEEL',
           'H_FIX']

N = 11
X, Y, PSI, CHI, ETA, OMEGA, BG, BAX, BAY, SV, SW = range(N)

# A prediction longer than this is split into steps; at most MAX_STEPS of them.
MAX_STEP_S = 0.02
MAX_STEPS = 200

H_GYRO = np.zeros((1, N))
H_GYRO[0, OMEGA] = H_GYRO[0, BG] = 1.0
H_WHEEL = np.zeros((2, N))
H_WHEEL[0, CHI] = H_WHEEL[0, SV] = 1.0
H_WHEEL[1, OMEGA] = H_WHEEL[1, SW] = 1.0
H_FIX = np.zeros((3, N))
H_FIX[0, X] = H_FIX[1, Y] = H_FIX[2, PSI] = 1.0

Accel = Optional[Tuple[float, float]]


def initial_covariance(p: EstimatorParams) -> np.ndarray:
    """Return the prior covariance (diagonal; the slip errors at their stationary std)."""
    std = [p.initial_position_std, p.initial_position_std, p.initial_heading_std,
           p.initial_speed_std, p.initial_speed_std, p.initial_yaw_rate_std,
           p.initial_gyro_bias_std, p.initial_accel_bias_std, p.initial_accel_bias_std,
           p.wheel_odom_slip_speed, p.wheel_odom_slip_yaw_rate]
    return np.diag(np.square(std))


def _rate(s: list, accel: Accel) -> list:
    """Time derivative of the kinematic part ``s = [x, y, psi, chi, eta_dot, omega]``."""
    _, _, psi, chi, eta, omega = s
    c, sn = math.cos(psi), math.sin(psi)
    if accel is None:
        dchi = deta = 0.0
    else:
        dchi = accel[0] + omega * eta
        deta = accel[1] - omega * chi
    return [chi * c - eta * sn, chi * sn + eta * c, omega, dchi, deta, 0.0]


def _jacobian(x: np.ndarray, imu: bool) -> np.ndarray:
    """Return ``A = df/dx`` of the continuous process model at ``x``."""
    a = np.zeros((N, N))
    psi, chi, eta, omega = x[PSI], x[CHI], x[ETA], x[OMEGA]
    c, s = math.cos(psi), math.sin(psi)
    a[X, PSI], a[X, CHI], a[X, ETA] = -chi * s - eta * c, c, -s
    a[Y, PSI], a[Y, CHI], a[Y, ETA] = chi * c - eta * s, s, c
    a[PSI, OMEGA] = 1.0
    if imu:
        a[CHI, ETA], a[CHI, OMEGA], a[CHI, BAX] = omega, eta, -1.0
        a[ETA, CHI], a[ETA, OMEGA], a[ETA, BAY] = -omega, -chi, -1.0
    return a


def _step(x: np.ndarray, P: np.ndarray, dt: float, accel_meas: Accel, accel_psd: float,
          p: EstimatorParams) -> Tuple[np.ndarray, np.ndarray]:
    """One step of ``dt`` [s]: midpoint rule for the mean, ``F = I + A dt + A^2 dt^2 / 2``."""
    imu = accel_meas is not None
    accel = (accel_meas[0] - x[BAX], accel_meas[1] - x[BAY]) if imu else None
    s0 = [float(v) for v in x[:6]]
    k1 = _rate(s0, accel)
    mid = [v + 0.5 * dt * d for v, d in zip(s0, k1)]
    k2 = _rate(mid, accel)
    xn = x.copy()
    xn[:6] = [v + dt * d for v, d in zip(s0, k2)]
    xn[PSI] = wrap_angle(xn[PSI])
    A = _jacobian(x, imu) * dt
    F = np.eye(N) + A + 0.5 * (A @ A)
    qc = np.zeros(N)
    qc[CHI] = qc[ETA] = accel_psd
    qc[OMEGA] = p.process_angular_accel_psd
    qc[BG] = p.process_gyro_bias_psd
    qc[BAX] = qc[BAY] = p.process_accel_bias_psd
    # Gauss-Markov slip errors: exact discretisation (stable for any dt / tau).
    phi = math.exp(-dt / p.wheel_odom_slip_time_s)
    F[SV, SV] = F[SW, SW] = phi
    xn[SV] = x[SV] * phi
    xn[SW] = x[SW] * phi
    Qc = np.diag(qc)
    Q = 0.5 * dt * (F @ Qc @ F.T + Qc)
    g = 1.0 - phi * phi
    Q[SV, SV] = p.wheel_odom_slip_speed ** 2 * g
    Q[SW, SW] = p.wheel_odom_slip_yaw_rate ** 2 * g
    Pn = F @ P @ F.T + Q
    return xn, 0.5 * (Pn + Pn.T)


def predict(x: np.ndarray, P: np.ndarray, dt: float, accel_meas: Accel, accel_var: float,
            p: EstimatorParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Propagate the mean and covariance over ``dt``.

    Parameters
    ----------
    x, P : numpy.ndarray
        State (11) and covariance (11 x 11); not modified.
    dt : float
        Time span [s], >= 0.
    accel_meas : (float, float) or None
        The held specific force ``(ax, ay)`` [m/s^2] of the IMU, bias included; ``None``: no
        IMU, constant-twist model.
    accel_var : float
        Per-sample variance of the accelerometer's white noise [m^2/s^4].
    p : EstimatorParams
        Process noise and slip allowance.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The predicted state and covariance.

    """
    if dt <= 0.0:
        return x.copy(), P.copy()
    if accel_meas is None:
        psd = p.process_twist_accel_psd
    else:
        psd = accel_var / p.imu_rate_hz
    steps = min(MAX_STEPS, max(1, math.ceil(dt / MAX_STEP_S)))
    h = dt / steps
    for _ in range(steps):
        x, P = _step(x, P, h, accel_meas, psd, p)
    return x, P
