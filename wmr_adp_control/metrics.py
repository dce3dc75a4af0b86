"""Run metrics of DESIGN 9, computed the same way from a simulate log or a bag."""
from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

import numpy as np

__all__ = ['compute_metrics', 'convergence_time', 'tracking_cost']


def convergence_time(t: np.ndarray, W: np.ndarray, tol: float = 0.05) -> Optional[float]:
    """
    Earliest time after which ``||W(t) - W_end|| <= tol ||W_end||`` holds to the end.

    Returns None when the final weights are zero (nothing was learned).
    """
    if len(t) == 0:
        return None
    final = W[-1]
    scale = float(np.linalg.norm(final))
    if scale == 0.0:
        return None
    dev = np.linalg.norm(W - final, axis=1) > tol * scale
    if not dev.any():
        return float(t[0])
    last = int(np.nonzero(dev)[0][-1])
    return float(t[min(last + 1, len(t) - 1)])


def tracking_cost(t: np.ndarray, x: np.ndarray, u: np.ndarray, Q: Sequence[float],
                  R: Sequence[float], eval_window: Sequence[float]) -> Dict[str, float]:
    """
    Return the critic's cost ``J = int (x^T Q x + u^T R u) dt`` over the evaluation window.

    Parameters
    ----------
    t : (n,) array
        Times of the samples [s].
    x : (n, 4) array
        Tracking error state ``[x1; x2]`` [m, m/s].
    u : (n, 2) array
        ``u_op``, the torque beyond disturbance compensation [N m] (DESIGN 11).
    Q, R : sequences of 16 and 4 floats
        The cost's weights, row-major (``controller.critic.Q``, ``R``).
    eval_window : (start, end)
        The evaluation window [s].

    Returns
    -------
    dict
        ``cost_J`` and its parts ``cost_J_state`` (the ``x^T Q x`` integral) and
        ``cost_J_control`` (``u^T R u``), by the trapezoid rule over the window's samples.

    """
    lo, hi = float(eval_window[0]), float(eval_window[1])
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    if sel.sum() < 2:
        raise ValueError(f'fewer than two samples in the evaluation window [{lo}, {hi}]')
    Qm = np.asarray(Q, dtype=float).reshape(4, 4)
    Rm = np.asarray(R, dtype=float).reshape(2, 2)
    ts, xs, us = t[sel], x[sel], u[sel]
    state = np.einsum('ni,ij,nj->n', xs, Qm, xs)
    control = np.einsum('ni,ij,nj->n', us, Rm, us)
    js = float(np.trapezoid(state, ts))
    ju = float(np.trapezoid(control, ts))
    return {'cost_J': js + ju, 'cost_J_state': js, 'cost_J_control': ju}


def _rms_change(tau: np.ndarray, sel: np.ndarray) -> Optional[float]:
    """RMS [N m] of each wheel's torque change between consecutive samples in the window."""
    both = sel[1:] & sel[:-1]
    if not both.any():
        return None
    return float(np.sqrt(np.mean(np.square(np.diff(tau, axis=0)[both]))))


def compute_metrics(t: np.ndarray, control_point_error: np.ndarray, position_error: np.ndarray,
                    heading_error: np.ndarray, tau: np.ndarray, weights: np.ndarray,
                    eval_window: Sequence[float], tol: float = 0.05,
                    weights_t: Optional[np.ndarray] = None,
                    extra: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """
    Compute the metrics over the evaluation window ``[start, end]``.

    Parameters
    ----------
    t : (n,) array
        Times of the samples [s].
    control_point_error, position_error : (n,) arrays
        ``|x1|`` and ``|p_d - M|`` [m].
    heading_error : (n,) array
        Wrapped heading error [rad].
    tau : (n, 2) array
        Wheel torques [N m], one row per control step (``rms_torque_change_per_step_Nm`` is
        the RMS of the change of each wheel's torque between consecutive rows).
    weights : (m, 10) array
        Critic weights at ``weights_t``.
    eval_window : (start, end)
        The evaluation window [s].
    tol : float
        Relative band of the critic's convergence time.
    weights_t : (m,) array, optional
        Times of the weights (default ``t``).
    extra : mapping, optional
        Entries added to the result as they are.

    """
    lo, hi = float(eval_window[0]), float(eval_window[1])
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    if not sel.any():
        raise ValueError(f'no samples in the evaluation window [{lo}, {hi}]')

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(a[sel]))))

    wt = t if weights_t is None else weights_t
    out: Dict[str, Any] = {
        'rms_control_point_error_m': rms(control_point_error),
        'max_control_point_error_m': float(np.max(np.abs(control_point_error[sel]))),
        'rms_position_error_m': rms(position_error),
        'max_position_error_m': float(np.max(np.abs(position_error[sel]))),
        'rms_heading_error_rad': rms(heading_error),
        'max_heading_error_rad': float(np.max(np.abs(heading_error[sel]))),
        'mean_abs_torque_Nm': float(np.mean(np.abs(tau[sel]))),
        'rms_torque_change_per_step_Nm': _rms_change(tau, sel),
        'critic_convergence_time_s': convergence_time(wt, weights, tol) if len(weights) else None,
        'critic_weights_final': [float(w) for w in weights[-1]] if len(weights) else [],
        'duration_s': float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        'eval_window_s': [lo, hi],
        'samples_in_window': int(sel.sum()),
    }
    if extra:
        out.update(extra)
    return out
