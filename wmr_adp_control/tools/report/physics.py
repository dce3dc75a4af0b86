"""
Model quantities of a recorded run: true lumped disturbance, tracking errors and W*.

Pure functions of series at the control instants (numpy arrays, SI units); no bag access.
A reference row is ``(x, y, theta, vx, vy, omega, ax, ay, alpha)`` as in
:class:`wmr_adp_control.trajectories.Reference`; a pose row ``(x, y, psi)`` of M, a twist row
``(chi, eta_dot, omega)``.
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.controllers.params import CRITIC_METHODS
from wmr_adp_control.riccati import wstar_at
from wmr_adp_control.tracking import lumped_disturbance, tracking_state, TrackingParams
from wmr_adp_control.trajectories import Reference
from wmr_sim.geometry import wrap_angle

__all__ = ['GROUND_TRUTH_INPUTS', 'true_disturbance', 'tracking_errors', 'local_wstar']

# The plant/ground_truth fields the true disturbance is computed from.
GROUND_TRUTH_INPUTS = ('x', 'y', 'psi', 'chi', 'eta_dot', 'omega', 'chi_dot', 'eta_ddot',
                       'omega_dot', 'tau_R', 'tau_L')


def _reference(r) -> Reference:
    return Reference(*[float(v) for v in r])


def true_disturbance(gt: Dict[str, np.ndarray], idx: np.ndarray, ref: np.ndarray,
                     tp: TrackingParams) -> np.ndarray:
    """
    Return the true lumped disturbance ``[d_1, d_2]`` [m/s^2] at each control instant.

    Parameters
    ----------
    gt : dict of str to numpy.ndarray
        Ground-truth columns (at least :data:`GROUND_TRUTH_INPUTS`), rows in time order.
    idx : numpy.ndarray of int
        Row of ``gt`` for each control instant, -1 where there is none.
    ref : numpy.ndarray
        (n, 9) reference rows at the control instants (NaN where unknown).
    tp : TrackingParams
        The controller's tracking parameters
        (:func:`wmr_adp_control.tracking.lumped_disturbance`).

    Returns
    -------
    numpy.ndarray
        (n, 2), NaN where the instant has no ground-truth row or no reference.

    """
    out = np.full((len(idx), 2), np.nan)
    c = {k: gt[k] for k in GROUND_TRUTH_INPUTS}
    for i in np.nonzero(idx >= 0)[0]:
        j = idx[i]
        r = ref[i]
        if np.isnan(r).any():
            continue
        out[i] = lumped_disturbance(c['x'][j], c['y'][j], c['psi'][j], c['chi'][j],
                                    c['eta_dot'][j], c['omega'][j], c['chi_dot'][j],
                                    c['eta_ddot'][j], c['omega_dot'][j],
                                    (c['tau_R'][j], c['tau_L'][j]), _reference(r), tp)
    return out


def tracking_errors(pose: np.ndarray, twist: np.ndarray, ref: np.ndarray,
                    tp: TrackingParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the control-point, position and wrapped heading errors from odometry and reference.

    The control-point error is ``|x1|`` [m] of :func:`wmr_adp_control.tracking.tracking_state`,
    the position error ``|p_d - M|`` [m], the heading error ``theta_d - psi`` wrapped [rad].
    """
    cpe = np.array([math.hypot(*tracking_state(p[0], p[1], p[2], v[0], v[1], v[2],
                                               _reference(r), tp).x[:2])
                    for p, v, r in zip(pose, twist, ref)])
    pe = np.hypot(ref[:, 0] - pose[:, 0], ref[:, 1] - pose[:, 1])
    he = wrap_angle(ref[:, 2] - pose[:, 2])
    return cpe, pe, he


def local_wstar(sc, t: np.ndarray, e12: Optional[Sequence[np.ndarray]],
                twist: Optional[np.ndarray]) -> Tuple[Optional[np.ndarray], str]:
    """
    Return the local Riccati weights W* (DESIGN 5) of the run and a note saying what they are.

    W* is :func:`wmr_adp_control.riccati.wstar_at` at the mean ``e1``, ``e2`` and yaw rate over
    the scenario's evaluation window, the definition ``simulate`` uses for
    ``critic_local_wstar``.

    Parameters
    ----------
    sc : wmr_adp_control.config.Scenario
        The scenario of the run.
    t : numpy.ndarray
        Control instants [s].
    e12 : pair of numpy.ndarray or None
        ``(e1, e2)`` [m] at the control instants.
    twist : numpy.ndarray or None
        (n, 3) odometry twist at the control instants (NaN where unknown).

    Returns
    -------
    tuple
        ``(W*, note)``; W* is None (the note says why) for a method without a critic, without
        ``e12`` or odometry, without samples in the window or without a stabilising solution.

    """
    cp = sc.controller.params
    if cp.method not in CRITIC_METHODS:
        return None, f'W* not shown: method {cp.method} has no critic'
    if e12 is None or twist is None:
        return None, 'W* not shown: needs e1, e2 (controller/tracking_error) and odom'
    lo, hi = sc.simulation.eval_window_s
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9) & ~np.isnan(twist[:, 2])
    if not sel.any():
        return None, 'W* not shown: no samples in the evaluation window'
    e1, e2 = float(np.mean(e12[0][sel])), float(np.mean(e12[1][sel]))
    omega = float(np.mean(twist[sel, 2]))
    try:
        W = np.asarray(wstar_at(cp, e1, e2, omega))
    except Exception as exc:  # noqa: BLE001 - no stabilising solution: just leave it out
        return None, f'W* not shown: Riccati equation not solvable ({exc})'
    return W, (f'W* = local Riccati solution frozen at the evaluation-window means '
               f'e1 = {e1:.3f} m, e2 = {e2:.3f} m, omega = {omega:.3f} rad/s')
