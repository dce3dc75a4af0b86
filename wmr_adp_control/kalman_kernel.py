"""
One axis of the Kalman disturbance observer compiled with numba (DESIGN 4.4, DESIGN 20).

:func:`axis_step` is the prediction over ``h`` (:func:`discretise`) followed by the
measurement update of ``x2`` in Joseph form, on the state ``s = [x2, d, d_dot]`` and its
covariance ``P`` (row-major 9-tuple). The operations are those of the Python filter it
replaced, in the same order, so the estimates are the same to the last bit;
``test/unit/test_kalman_observer.py`` holds the observer to its oracles. No rclpy, no state.
"""
from __future__ import annotations

from numba import njit
import numpy as np

__all__ = ['axis_step', 'discretise', 'warm_up']


@njit(cache=True)
def discretise(h, qa, qd, qr):
    """
    Exact discretisation ``(F, G, Q)`` of one axis over ``h`` [s] (DESIGN 4.4).

    ``s_k+1 = F s_k + G u_k + w_k`` for ``s = [x2, d, r]``, ``cov(w_k) = Q``, ``u`` held;
    ``qa``, ``qd``, ``qr``: the spectral densities of x2's acceleration, of d and of its slope.
    """
    h2 = h * h
    h3, h4, h5 = h2 * h, h2 * h2, h2 * h2 * h
    F = np.array([[1.0, h, 0.5 * h2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    G = np.array([h, 0.0, 0.0])
    Q = np.array([[qa * h + qd * h3 / 3.0 + qr * h5 / 20.0, qd * h2 / 2.0 + qr * h4 / 8.0,
                   qr * h3 / 6.0],
                  [qd * h2 / 2.0 + qr * h4 / 8.0, qd * h + qr * h3 / 3.0, qr * h2 / 2.0],
                  [qr * h3 / 6.0, qr * h2 / 2.0, qr * h]])
    return F, G, Q


@njit(cache=True)
def axis_step(s, P, h, qa, qd, qr, u, z, r, learn):
    """
    Predict ``s``, ``P`` over ``h`` [s] with input ``u`` held, then update with ``x2 = z``.

    Parameters
    ----------
    s : 3-tuple
        ``[x2, d, d_dot]`` [m/s, m/s^2, m/s^3].
    P : 9-tuple
        Its covariance, row-major.
    h : float
        Interval since the last state [s].
    qa, qd, qr : float
        Spectral densities of x2's acceleration, of d and of its slope.
    u : float
        Known input of the interval [m/s^2].
    z, r : float
        The measured x2 and its variance.
    learn : bool
        False leaves d and its slope as predicted (the gain's rows 1 and 2 are zero).

    Returns
    -------
    (s, P) : the updated state (3-tuple) and covariance (9-tuple).

    """
    F, G, Q = discretise(h, qa, qd, qr)
    sp = np.empty(3)
    for i in range(3):
        sp[i] = F[i, 0] * s[0] + F[i, 1] * s[1] + F[i, 2] * s[2] + G[i] * u
    Pm = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Pm[i, j] = P[3 * i + j]
    FP = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            FP[i, j] = F[i, 0] * Pm[0, j] + F[i, 1] * Pm[1, j] + F[i, 2] * Pm[2, j]
    Pp = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Pp[i, j] = FP[i, 0] * F[j, 0] + FP[i, 1] * F[j, 1] + FP[i, 2] * F[j, 2] + Q[i, j]
    S = Pp[0, 0] + r
    if learn:
        K = (Pp[0, 0] / S, Pp[1, 0] / S, Pp[2, 0] / S)
    else:
        K = (Pp[0, 0] / S, 0.0, 0.0)
    n = z - sp[0]
    s_new = (sp[0] + K[0] * n, sp[1] + K[1] * n, sp[2] + K[2] * n)
    # Joseph form (I - K H) P (I - K H)^T + K r K^T with H = [1, 0, 0]: valid for any K.
    A = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = Pp[i, j] - K[i] * Pp[0, j]
    out = np.empty(9)
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = A[i, j] - A[i, 0] * K[j] + K[i] * K[j] * r
    return s_new, (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8])


def warm_up() -> None:
    """Compile (or load from the cache) the kernel once."""
    axis_step((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), 0.01, 1e-5, 1.0,
              0.0, 0.0, 0.1, 1e-3, True)
