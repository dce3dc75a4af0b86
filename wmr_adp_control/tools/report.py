"""
``report BAG --out DIR [--config YAML]``: figures, metrics.json and summary.md from a rosbag2.

Works on any rosbag2 (sqlite3 or mcap; the ``recorder``'s or one from ``ros2 bag record``) that
holds the topics of DESIGN 8, also under a namespace (topics are matched by name suffix). An
incomplete bag (recorder killed) is recovered first (:func:`wmr_adp_control.bag.recovery.recover_bag`).

The series are built at the controller's control instants, the stamps ``t`` inside
``controller/tracking_error``, so the metrics (:func:`wmr_adp_control.metrics.compute_metrics`,
the same function ``simulate`` uses) are comparable with the offline run of the same config:

- control-point error ``hypot(x1_1, x1_2)``, position error ``|p_d - M|`` and the wrapped
  heading error from ``controller/tracking_error``;
- torques ``[tau_R, tau_L]`` from the command topic and critic weights from
  ``controller/critic_weights``, one per control step: paired in order when their counts match
  the control steps; otherwise the torques come from ``plant/ground_truth`` (the torque applied
  from each control instant, stamped) when it covers every instant, and anything else is held
  from the last message received at or before the instant;
- the true lumped disturbance from ``plant/ground_truth`` (true accelerations), the reference and
  the controller's tracking parameters of the config (:func:`wmr_adp_control.tracking.lumped_disturbance`).

Figures (PNG, counterparts of the paper's Figs. 3-8 and beyond): ``fig3_path.png``,
``fig4_error_x.png``, ``fig5_error_y.png``, ``fig6_error_heading.png``,
``fig7_velocity_errors.png``, ``fig8_critic_weights.png``, ``fig9_disturbance.png``,
``fig10_torques.png``, ``fig11_control_point_error.png``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control import interfaces as itf
from wmr_sim import interfaces as robot_itf
from wmr_sim.geometry import wrap_angle
from wmr_adp_control.metrics import compute_metrics

__all__ = ['RunData', 'extract', 'run_metrics', 'make_figures', 'write_report', 'main',
           'FIGURES', 'DESIGN_METRIC_KEYS']

DESIGN_METRIC_KEYS = ('rms_control_point_error_m', 'rms_position_error_m', 'max_position_error_m',
                      'rms_heading_error_rad', 'critic_convergence_time_s',
                      'critic_weights_final', 'mean_abs_torque_Nm', 'duration_s',
                      'eval_window_s')

FIGURES = {
    'fig3_path.png': 'Reference and actual path of M (paper Fig. 3)',
    'fig4_error_x.png': 'Tracking error in x (paper Fig. 4)',
    'fig5_error_y.png': 'Tracking error in y (paper Fig. 5)',
    'fig6_error_heading.png': 'Heading tracking error (paper Fig. 6)',
    'fig7_velocity_errors.png': 'Linear and angular velocity errors (paper Fig. 7)',
    'fig8_critic_weights.png': 'Convergence of the critic weights (paper Fig. 8)',
    'fig9_disturbance.png': 'Disturbance estimate against the true lumped disturbance',
    'fig10_torques.png': 'Wheel torques and their limit',
    'fig11_control_point_error.png': 'Control-point and position error',
}

SUFFIX = {
    'tracking_error': 'controller/tracking_error',
    'weights': 'controller/critic_weights',
    'dhat': 'controller/disturbance_estimate',
    'commands': 'wheel_effort_controller/commands',
    'gt': 'plant/ground_truth',
    'odom': 'odom',
    'reference': 'reference',
    'path': 'reference_path',
    'joint_states': 'joint_states',
}


# -- extraction --------------------------------------------------------------------------------

def _stamp_s(st) -> float:
    return st.sec + st.nanosec * 1e-9


def _table(bag, suffix: str, default_fields: Sequence[str]):
    """(receive stamps [s], {field: array}) of a labelled Float64MultiArray topic, or None."""
    topic = bag.find(suffix)
    if topic is None or not bag.messages.get(topic):
        return None
    stamps, rows, fields = [], [], None
    for t_ns, msg in bag.messages[topic]:
        data = np.asarray(msg.data, dtype=float)
        f = None
        if msg.layout.dim and msg.layout.dim[0].label:
            f = robot_itf.fields_from_label(msg.layout.dim[0].label)
        if not f or len(f) != len(data):
            f = tuple(default_fields) if len(default_fields) == len(data) else None
        if f is None:
            continue
        if fields is None:
            fields = f
        elif f != fields:
            continue
        stamps.append(t_ns * 1e-9)
        rows.append(data)
    if not rows:
        return None
    arr = np.vstack(rows)
    return np.asarray(stamps), {name: arr[:, i] for i, name in enumerate(fields)}, arr


def _key(t: float) -> int:
    return int(round(t * 1e6))   # microsecond keys: stamps of one step agree exactly


def _lookup(src_t: np.ndarray, t: np.ndarray, tol: float) -> np.ndarray:
    """Index into ``src_t`` (sorted) of the sample nearest to each ``t`` (-1 if none within tol)."""
    if len(src_t) == 0:
        return np.full(len(t), -1)
    i = np.clip(np.searchsorted(src_t, t), 1, max(1, len(src_t) - 1))
    i0 = np.clip(i - 1, 0, len(src_t) - 1)
    i1 = np.clip(i, 0, len(src_t) - 1)
    pick = np.where(np.abs(src_t[i1] - t) < np.abs(src_t[i0] - t), i1, i0)
    ok = np.abs(src_t[pick] - t) <= tol
    return np.where(ok, pick, -1)


def _hold(src_t: np.ndarray, t: np.ndarray, eps: float) -> np.ndarray:
    """
    Index of the sample received last at or before each ``t`` (sample and hold; the first
    sample if none). Of several samples with that same stamp the first is taken: in a lockstep
    bag a step's command is received before any late extra (e.g. a watchdog's zero command)."""
    if len(src_t) == 0:
        return np.zeros(len(t), dtype=int)
    last = np.clip(np.searchsorted(src_t, t + eps, side='right') - 1, 0, len(src_t) - 1)
    return np.searchsorted(src_t, src_t[last], side='left')


@dataclass
class RunData:
    """Series of one run at the control instants ``t`` (and others), SI units."""

    t: np.ndarray
    control_point_error: np.ndarray
    position_error: np.ndarray
    heading_error: np.ndarray
    tau: np.ndarray                       # (n, 2)
    weights: np.ndarray                   # (n, 10) (or (0, 10))
    dt: float
    notes: List[str] = field(default_factory=list)
    # reference and actual motion at the control instants (NaN where unknown)
    ref: Optional[np.ndarray] = None      # (n, 9): x y theta vx vy omega ax ay alpha
    pose: Optional[np.ndarray] = None     # (n, 3): x y psi of M
    twist: Optional[np.ndarray] = None    # (n, 3): chi eta_dot omega
    d_hat: Optional[np.ndarray] = None    # (n, 2)
    d_true: Optional[np.ndarray] = None   # (n, 2)
    path_ref: Optional[np.ndarray] = None  # (m, 2) reference_path poses
    counts: Dict[str, int] = field(default_factory=dict)
    recovered: bool = False
    torque_limit: Optional[float] = None
    max_effort: Optional[float] = None
    w_star: Optional[np.ndarray] = None
    w_star_note: str = ''
    patch: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None


def _reference_series(bag, t: np.ndarray, tol: float, sc, notes: List[str]) -> Optional[np.ndarray]:
    topic = bag.find(SUFFIX['reference'])
    out = np.full((len(t), 9), np.nan)
    if topic and bag.messages.get(topic):
        rt, rows = [], []
        for _t_ns, m in bag.messages[topic]:
            if not m.points or not m.points[0].transforms:
                continue
            p = m.points[0]
            tf = p.transforms[0]
            q = tf.rotation
            theta = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
            v = p.velocities[0] if p.velocities else None
            a = p.accelerations[0] if p.accelerations else None
            rt.append(_stamp_s(m.header.stamp) + p.time_from_start.sec
                      + p.time_from_start.nanosec * 1e-9)
            rows.append((tf.translation.x, tf.translation.y, theta,
                         v.linear.x if v else np.nan, v.linear.y if v else np.nan,
                         v.angular.z if v else np.nan, a.linear.x if a else np.nan,
                         a.linear.y if a else np.nan, a.angular.z if a else np.nan))
        if rows:
            rt_arr = np.asarray(rt)
            order = np.argsort(rt_arr, kind='stable')
            rt_arr, rows_arr = rt_arr[order], np.asarray(rows)[order]
            idx = _lookup(rt_arr, t, tol)
            ok = idx >= 0
            out[ok] = rows_arr[idx[ok]]
            if ok.all():
                return out
            notes.append(f'reference: {int((~ok).sum())} control instants without a reference '
                         'message of the same stamp')
    if sc is not None and (len(t) == 0 or t[0] < 1e6):   # not for ROS (epoch) time stamps
        from wmr_adp_control.trajectories import reference

        missing = np.isnan(out[:, 0])
        for i in np.nonzero(missing)[0]:
            out[i] = tuple(reference(float(t[i]), sc.trajectory.params))
        if missing.any():
            notes.append("reference: computed from the config's trajectory where the bag has none")
        return out
    if np.isnan(out[:, 0]).all():
        notes.append("reference: no 'reference' topic and no config; reference plots skipped")
        return None
    return out


def _odom_series(bag, t: np.ndarray, tol: float):
    topic = bag.find(SUFFIX['odom'])
    if topic is None or not bag.messages.get(topic):
        return None, None
    ot, pose, twist = [], [], []
    for _t_ns, m in bag.messages[topic]:
        q = m.pose.pose.orientation
        ot.append(_stamp_s(m.header.stamp))
        pose.append((m.pose.pose.position.x, m.pose.pose.position.y,
                     math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))))
        twist.append((m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z))
    ot_arr = np.asarray(ot)
    order = np.argsort(ot_arr, kind='stable')
    ot_arr, pose_arr, twist_arr = ot_arr[order], np.asarray(pose)[order], np.asarray(twist)[order]
    idx = _lookup(ot_arr, t, tol)
    P = np.full((len(t), 3), np.nan)
    V = np.full((len(t), 3), np.nan)
    ok = idx >= 0
    P[ok], V[ok] = pose_arr[idx[ok]], twist_arr[idx[ok]]
    return P, V


def _per_step(name: str, table, t: np.ndarray, dt: float, notes: List[str], width: int):
    """Values of a per-step topic without its own stamp, at the control instants."""
    if table is None:
        notes.append(f'{name}: topic missing')
        return np.zeros((0, width))
    stamps, _cols, arr = table
    if arr.shape[1] != width:
        notes.append(f'{name}: expected {width} values per message, got {arr.shape[1]}')
        return np.zeros((0, width))
    if len(arr) == len(t):
        return arr
    notes.append(f'{name}: {len(arr)} messages for {len(t)} control steps; matched by receive '
                 'time (sample and hold)')
    order = np.argsort(stamps, kind='stable')
    return arr[order][_hold(stamps[order], t, 0.5 * dt)]


def extract(bag, sc=None, until: Optional[float] = None) -> RunData:
    """
    Build the run's series from a :class:`wmr_adp_control.bag.reader.Bag`.

    Parameters
    ----------
    bag : the read bag.
    sc : the scenario (``wmr_adp_control.config.Scenario``) the run used, if known: tracking
        parameters for the true disturbance and W*, the slippery patch, torque limits.
    until : drop control instants at or after this time [s] (the scenario duration, so that a
        graph stopped a little late compares with ``simulate``).
    """
    notes: List[str] = []
    te = _table(bag, SUFFIX['tracking_error'], itf.TRACKING_ERROR_FIELDS)
    dt_cfg = 1.0 / sc.controller.params.rate_hz if sc is not None else None
    if te is not None and 't' in te[1]:
        _, cols, _ = te
        order = np.argsort(cols['t'], kind='stable')
        cols = {k: v[order] for k, v in cols.items()}
        t = cols['t']
        dt = float(np.median(np.diff(t))) if len(t) > 1 else (dt_cfg or 0.01)
        cpe = np.hypot(cols['x1_1'], cols['x1_2'])
        pe = cols['position_error']
        he = wrap_angle(cols['heading_error'])
        e12 = (cols['e1'], cols['e2']) if 'e1' in cols and 'e2' in cols else None
        keep = np.ones(len(t), bool)
    else:
        # No controller output recorded: errors from odometry and the reference.
        notes.append('controller/tracking_error missing: errors computed from odom and the '
                     'reference at the odometry stamps')
        topic = bag.find(SUFFIX['odom'])
        if topic is None:
            raise ValueError('the bag has neither controller/tracking_error nor odom')
        t = np.unique([_stamp_s(m.header.stamp) for _ts, m in bag.messages[topic]])
        dt = float(np.median(np.diff(t))) if len(t) > 1 else (dt_cfg or 0.01)
        cpe = pe = he = e12 = None
        keep = np.ones(len(t), bool)
    if until is not None:
        keep &= t < until - 1e-9
    # A stamp answered twice (not by this package's controller, which never does): first wins.
    first = np.zeros(len(t), bool)
    first[np.unique(np.round(t * 1e6).astype(np.int64), return_index=True)[1]] = True
    if not first.all():
        notes.append(f'{int((~first).sum())} repeated control instants ignored')
    keep &= first
    tol = 0.25 * dt

    # Per-step topics without stamps are paired before cropping (their counts match the
    # control steps of the whole recording).
    cmd = _table(bag, SUFFIX['commands'], robot_itf.COMMAND_FIELDS)
    gt_tau = (_ground_truth_tau(bag, t, tol, keep)
              if cmd is None or len(cmd[2]) != len(t) else None)
    if gt_tau is not None:
        # The commands carry no stamp and do not pair one to one with the control steps (e.g.
        # watchdog commands while the plant was not stepping): the torque the plant applied
        # from each control instant on, from its ground truth, is exact.
        tau = gt_tau
        notes.append(f'commands: {0 if cmd is None else len(cmd[2])} messages for {len(t)} '
                     'control steps; torques taken from plant/ground_truth (tau applied from '
                     'each control instant)')
    else:
        tau = _per_step('commands', cmd, t, dt, notes, 2)
    W = _per_step('critic_weights', _table(bag, SUFFIX['weights'], itf.CRITIC_WEIGHT_FIELDS), t,
                  dt, notes, 10)
    t = t[keep]
    if len(tau):
        tau = tau[keep]
    else:
        tau = np.full((len(t), 2), np.nan)
    if len(W):
        W = W[keep]
    ref = _reference_series(bag, t, tol, sc, notes)
    pose, twist = _odom_series(bag, t, tol)
    if cpe is None:
        from wmr_adp_control.tracking import TrackingParams, tracking_state

        tp = sc.controller.params.tracking if sc is not None else TrackingParams()
        if ref is None or pose is None:
            raise ValueError('cannot compute tracking errors without reference and odom')
        cpe = np.array([math.hypot(*tracking_state(p[0], p[1], p[2], v[0], v[1], v[2],
                                                   _ref_tuple(r), tp).x[:2])
                        for p, v, r in zip(pose, twist, ref)])
        pe = np.hypot(ref[:, 0] - pose[:, 0], ref[:, 1] - pose[:, 1])
        he = wrap_angle(ref[:, 2] - pose[:, 2])
    else:
        cpe, pe, he = cpe[keep], pe[keep], he[keep]
        if e12 is not None:
            e12 = (e12[0][keep], e12[1][keep])

    t_off = 0.0
    if len(t) and t[0] > 1e6:
        # A real-time run: stamps are ROS (epoch) time. Times count from the first control
        # step, so that windows and plots read as seconds of the run.
        t_off = float(t[0])
        notes.append(f'real-time run: times are seconds since the first control step '
                     f'(ROS time {t_off:.3f})')
    run = RunData(t=t - t_off, control_point_error=cpe, position_error=pe, heading_error=he,
                  tau=tau,
                  weights=W, dt=dt, notes=notes, ref=ref, pose=pose, twist=twist,
                  counts=dict(bag.counts), recovered=bag.recovered)

    dh = _table(bag, SUFFIX['dhat'], itf.DISTURBANCE_FIELDS)
    if dh is not None and 't' in dh[1]:
        order = np.argsort(dh[1]['t'], kind='stable')
        idx = _lookup(dh[1]['t'][order], t, tol)
        run.d_hat = np.full((len(t), 2), np.nan)
        ok = idx >= 0
        run.d_hat[ok, 0] = dh[1]['d_hat_1'][order][idx[ok]]
        run.d_hat[ok, 1] = dh[1]['d_hat_2'][order][idx[ok]]
    else:
        notes.append('controller/disturbance_estimate missing')
    run.d_true = _true_disturbance(bag, t, tol, ref, sc, notes)

    path_topic = bag.find(SUFFIX['path'])
    if path_topic and bag.messages.get(path_topic):
        last = bag.messages[path_topic][-1][1]
        run.path_ref = np.array([(p.pose.position.x, p.pose.position.y) for p in last.poses])

    if sc is not None:
        run.torque_limit = sc.controller.params.torque_limit
        run.max_effort = sc.sections.get('plant', {}).get('max_effort')
        slip = sc.plant.params.slip
        if slip.patch_enabled:
            run.patch = (tuple(slip.patch_x), tuple(slip.patch_y))
        run.w_star, run.w_star_note = _w_star(sc, run, e12)
    else:
        notes.append("no config: slippery patch, torque limit, W* and the controller's tracking "
                     'parameters unknown (pass --config)')
    return run


def _ground_truth_tau(bag, t: np.ndarray, tol: float, need: np.ndarray) -> Optional[np.ndarray]:
    """
    [tau_R, tau_L] the plant applied from each control instant on (None unless every
    control instant in ``need`` has its ground-truth row)."""
    gt = _table(bag, SUFFIX['gt'], robot_itf.GROUND_TRUTH_FIELDS)
    if gt is None or not {'t', 'tau_R', 'tau_L'} <= set(gt[1]):
        return None
    cols = gt[1]
    order = np.argsort(cols['t'], kind='stable')
    idx = _lookup(cols['t'][order], t, tol)
    if (idx[need] < 0).any():
        return None
    out = np.full((len(t), 2), np.nan)
    ok = idx >= 0   # the last instant of a stopped run may have no truth yet (cropped anyway)
    out[ok, 0] = cols['tau_R'][order][idx[ok]]
    out[ok, 1] = cols['tau_L'][order][idx[ok]]
    return out


def _ref_tuple(r):
    from wmr_adp_control.trajectories import Reference

    return Reference(*[float(v) for v in r])


def _true_disturbance(bag, t, tol, ref, sc, notes) -> Optional[np.ndarray]:
    gt = _table(bag, SUFFIX['gt'], robot_itf.GROUND_TRUTH_FIELDS)
    if gt is None or 't' not in gt[1]:
        notes.append('plant/ground_truth missing: true disturbance not shown (a real robot has '
                     'none)')
        return None
    if ref is None:
        notes.append('true disturbance needs the reference; skipped')
        return None
    from wmr_adp_control.tracking import TrackingParams, lumped_disturbance

    if sc is not None:
        tp = sc.controller.params.tracking
    else:
        tp = TrackingParams()
        notes.append('true disturbance computed with the default tracking parameters '
                     '(no config)')
    cols = gt[1]
    need = ('x', 'y', 'psi', 'chi', 'eta_dot', 'omega', 'chi_dot', 'eta_ddot', 'omega_dot',
            'tau_R', 'tau_L')
    if any(k not in cols for k in need):
        notes.append('plant/ground_truth lacks fields for the true disturbance; skipped')
        return None
    order = np.argsort(cols['t'], kind='stable')
    idx = _lookup(cols['t'][order], t, tol)
    out = np.full((len(t), 2), np.nan)
    c = {k: cols[k][order] for k in need}
    for i in np.nonzero(idx >= 0)[0]:
        j = idx[i]
        r = ref[i]
        if np.isnan(r).any():
            continue
        out[i] = lumped_disturbance(c['x'][j], c['y'][j], c['psi'][j], c['chi'][j],
                                    c['eta_dot'][j], c['omega'][j], c['chi_dot'][j],
                                    c['eta_ddot'][j], c['omega_dot'][j],
                                    (c['tau_R'][j], c['tau_L'][j]), _ref_tuple(r), tp)
    if np.isnan(out).all():
        notes.append('plant/ground_truth stamps do not match the control instants')
        return None
    return out


def _w_star(sc, run: 'RunData', e12) -> Tuple[Optional[np.ndarray], str]:
    """
    Local Riccati weights W* (DESIGN 5), frozen at the mean e1, e2 and yaw rate of the
    evaluation window (the definition ``simulate`` uses for ``critic_local_wstar``)."""
    from wmr_adp_control.critic import local_riccati_weights
    from wmr_adp_control.tracking import model_terms

    cp = sc.controller.params
    if cp.method not in ('dob_adp', 'adp', 'oracle'):
        return None, f'W* not shown: method {cp.method} has no critic'
    if e12 is None or run.twist is None:
        return None, 'W* not shown: needs e1, e2 (controller/tracking_error) and odom'
    lo, hi = sc.simulation.eval_window_s
    t = run.t
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9) & ~np.isnan(run.twist[:, 2])
    if not sel.any():
        return None, 'W* not shown: no samples in the evaluation window'
    e1, e2 = float(np.mean(e12[0][sel])), float(np.mean(e12[1][sel]))
    omega = float(np.mean(run.twist[sel, 2]))
    tp = cp.tracking
    try:
        mt = model_terms(e1, e2, omega, tp)
        W = np.asarray(local_riccati_weights(mt.N, mt.K, tp.lam, cp.critic.Q, cp.critic.R))
    except Exception as exc:  # noqa: BLE001 - no stabilising solution: just leave it out
        return None, f'W* not shown: Riccati equation not solvable ({exc})'
    return W, (f'W* = local Riccati solution frozen at the evaluation-window means '
               f'e1 = {e1:.3f} m, e2 = {e2:.3f} m, omega = {omega:.3f} rad/s')


# -- metrics -----------------------------------------------------------------------------------

def run_metrics(run: RunData, eval_window: Sequence[float], tol: float = 0.05) -> Dict[str, Any]:
    """DESIGN 9 metrics of the run via :func:`wmr_adp_control.metrics.compute_metrics`."""
    return compute_metrics(run.t, run.control_point_error, run.position_error, run.heading_error,
                           run.tau, run.weights, eval_window, tol=tol)


# -- figures -----------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    plt.rcParams.update({
        'figure.dpi': 150, 'savefig.dpi': 150, 'font.size': 9, 'axes.titlesize': 10,
        'axes.labelsize': 9, 'legend.fontsize': 8, 'axes.grid': True, 'grid.alpha': 0.3,
        'lines.linewidth': 1.1, 'figure.constrained_layout.use': True,
    })
    return plt


def _shade_window(ax, window):
    if window is not None:
        ax.axvspan(window[0], window[1], color='0.85', alpha=0.5, lw=0, zorder=0,
                   label='evaluation window')


def _legend(fig, axes, ncol=None) -> None:
    """One legend for the figure, below the axes (never over the curves)."""
    seen: Dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith('_') and lab not in seen:
                seen[lab] = h
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc='outside lower center',
                   ncol=ncol or min(len(seen), 4), frameon=False)


def _save(fig, out: Path, name: str, written: List[str]) -> None:
    fig.savefig(out / name)
    written.append(name)
    import matplotlib.pyplot as plt

    plt.close(fig)


def make_figures(run: RunData, out: Path, window=None, title: str = '') -> List[str]:
    """Write the PNG figures into ``out``; returns the file names written."""
    plt = _plt()
    from matplotlib.patches import Rectangle

    out = Path(out)
    written: List[str] = []
    t = run.t
    suffix = f' - {title}' if title else ''

    # Fig. 3: path
    if run.pose is not None or run.ref is not None:
        fig, ax = plt.subplots(figsize=(5.0, 5.0))
        if run.patch is not None:
            (x0, x1), (y0, y1) = run.patch
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor='tab:blue', alpha=0.12,
                                   edgecolor='tab:blue', lw=0.8, ls=':',
                                   label='slippery patch'))
        if run.path_ref is not None and len(run.path_ref):
            ax.plot(run.path_ref[:, 0], run.path_ref[:, 1], color='0.6', lw=0.8, ls=':',
                    label='reference_path (published)')
        if run.pose is not None:
            ax.plot(run.pose[:, 0], run.pose[:, 1], color='tab:red', lw=1.8, alpha=0.8,
                    label='actual M', zorder=2)
        if run.ref is not None:   # on top, dashed: visible where the robot tracks it closely
            ax.plot(run.ref[:, 0], run.ref[:, 1], 'k--', lw=0.9, label='reference $p_d$',
                    zorder=3)
            ok = ~np.isnan(run.pose[:, 0])
            if ok.any():
                i0 = int(np.argmax(ok))
                ax.plot(run.pose[i0, 0], run.pose[i0, 1], 'o', color='tab:red', ms=4,
                        label='start')
        ax.set_aspect('equal', adjustable='datalim')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.set_title('Reference and actual path' + suffix)
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=3, frameon=False)
        _save(fig, out, 'fig3_path.png', written)

    # Figs. 4-6: x, y, heading errors
    if run.ref is not None and run.pose is not None:
        for name, data, label, axis in (
                ('fig4_error_x.png', run.ref[:, 0] - run.pose[:, 0], '$x_d - x$', 'x'),
                ('fig5_error_y.png', run.ref[:, 1] - run.pose[:, 1], '$y_d - y$', 'y')):
            fig, ax = plt.subplots(figsize=(6.0, 2.8))
            _shade_window(ax, window)
            ax.plot(t, data, color='tab:blue', label=label)
            ax.axhline(0.0, color='k', lw=0.6)
            ax.set_xlabel('time [s]')
            ax.set_ylabel(f'{label} [m]')
            ax.set_title(f'Tracking error in {axis}' + suffix)
            _legend(fig, [ax])
            _save(fig, out, name, written)
    else:
        run.notes.append('x/y error figures need odom and the reference')
    fig, ax = plt.subplots(figsize=(6.0, 2.8))
    _shade_window(ax, window)
    ax.plot(t, run.heading_error, color='tab:blue', label=r'$\theta_d - \psi$ (wrapped)')
    ax.axhline(0.0, color='k', lw=0.6)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('heading error [rad]')
    ax.set_title('Heading tracking error' + suffix)
    _legend(fig, [ax])
    _save(fig, out, 'fig6_error_heading.png', written)

    # Fig. 7: velocity errors
    if run.ref is not None and run.twist is not None:
        v_ref = np.hypot(run.ref[:, 3], run.ref[:, 4])
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.0, 4.2), sharex=True)
        _shade_window(a1, window)
        _shade_window(a2, window)
        a1.plot(t, v_ref - run.twist[:, 0], color='tab:blue', label=r'$v_d - \chi$')
        a1.set_ylabel('linear [m/s]')
        a2.plot(t, run.ref[:, 5] - run.twist[:, 2], color='tab:orange',
                label=r'$\omega_d - \omega$')
        a2.set_ylabel('angular [rad/s]')
        a2.set_xlabel('time [s]')
        for a in (a1, a2):
            a.axhline(0.0, color='k', lw=0.6)
        a1.set_title('Velocity errors (reference minus odometry)' + suffix)
        _legend(fig, [a1, a2])
        _save(fig, out, 'fig7_velocity_errors.png', written)
    else:
        run.notes.append('velocity error figure needs odom and the reference')

    # Fig. 8: critic weights (and their distance to W* when it is known)
    if len(run.weights):
        colors = plt.get_cmap('tab10').colors
        if run.w_star is not None:
            fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True,
                                          gridspec_kw={'height_ratios': (3, 1.2)})
        else:
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            ax2 = None
        for i, name in enumerate(itf.CRITIC_WEIGHT_FIELDS):
            ax.plot(t, run.weights[:, i], color=colors[i], label=name)
            if run.w_star is not None:
                ax.axhline(run.w_star[i], color=colors[i], ls='--', lw=0.8)
        if run.w_star is not None:
            ax.plot([], [], 'k--', lw=0.8, label='$W^*$ (dashed)')
            rel = (np.linalg.norm(run.weights - run.w_star, axis=1)
                   / np.linalg.norm(run.w_star))
            _shade_window(ax2, window)
            ax2.semilogy(t, np.maximum(rel, 1e-6), color='k', lw=1.0)
            ax2.set_ylabel(r'$\|W - W^*\| / \|W^*\|$')
            ax2.set_xlabel('time [s]')
        else:
            ax.set_xlabel('time [s]')
        ax.set_ylabel('critic weight $W_i$')
        ax.set_title('Convergence of the critic weights' + suffix)
        ax.legend(loc='center left', bbox_to_anchor=(1.01, 0.5), title='basis $X_iX_j$')
        _save(fig, out, 'fig8_critic_weights.png', written)

    # Fig. 9: disturbance
    if run.d_hat is not None or run.d_true is not None:
        fig, axs = plt.subplots(2, 1, figsize=(6.0, 4.2), sharex=True)
        for k, a in enumerate(axs):
            _shade_window(a, window)
            if run.d_true is not None:
                a.plot(t, run.d_true[:, k], color='k', lw=1.4,
                       label='true $d_i$ (from ground truth)')
            if run.d_hat is not None:
                a.plot(t, run.d_hat[:, k], color='tab:red', lw=0.9, ls='--',
                       label=r'observer estimate $\hat d_i$')
            a.set_ylabel(f'$d_{k + 1}$ [m/s$^2$]')
        axs[1].set_xlabel('time [s]')
        _legend(fig, axs, ncol=3)
        axs[0].set_title('Lumped disturbance: observer estimate and truth' + suffix)
        _save(fig, out, 'fig9_disturbance.png', written)

    # Fig. 10: torques
    if not np.isnan(run.tau).all():
        fig, ax = plt.subplots(figsize=(6.0, 3.0))
        _shade_window(ax, window)
        ax.plot(t, run.tau[:, 0], color='tab:blue', label=r'$\tau_R$')
        ax.plot(t, run.tau[:, 1], color='tab:orange', label=r'$\tau_L$')
        peak = float(np.nanmax(np.abs(run.tau))) or 1.0
        span = 1.25 * peak
        for lim, style, label in ((run.torque_limit, ('tab:red', '--'), 'controller limit'),
                                  (run.max_effort, ('0.4', ':'), 'actuator limit')):
            if lim is None:
                continue
            lim = float(lim)
            if lim <= 1.6 * peak:
                span = max(span, 1.1 * lim)
                for sgn in (1, -1):
                    ax.axhline(sgn * lim, color=style[0], ls=style[1], lw=0.8,
                               label=f'{label} $\\pm${lim:g} N m' if sgn == 1 else None)
            else:  # far off scale: say so instead of squashing the torques
                ax.plot([], [], color=style[0], ls=style[1], lw=0.8,
                        label=f'{label} $\\pm${lim:g} N m (off scale)')
        ax.set_ylim(-span, span)
        ax.set_xlabel('time [s]')
        ax.set_ylabel('wheel torque [N m]')
        ax.set_title('Wheel torque commands' + suffix)
        _legend(fig, [ax], ncol=2)
        _save(fig, out, 'fig10_torques.png', written)

    # Fig. 11: control-point and position error
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    _shade_window(ax, window)
    ax.plot(t, run.control_point_error, color='tab:blue', label='control point $|x_1|$')
    ax.plot(t, run.position_error, color='tab:green', label='position $|p_d - M|$')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('error [m]')
    ax.set_ylim(bottom=0.0)
    ax.set_title('Control-point and position error' + suffix)
    _legend(fig, [ax])
    _save(fig, out, 'fig11_control_point_error.png', written)
    return written


# -- summary -----------------------------------------------------------------------------------

def _fmt(v) -> str:
    if v is None:
        return '–'
    if isinstance(v, float):
        return f'{v:.4g}'
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_fmt(x) for x in v) + ']'
    return str(v)


_UNITS = {'_m': 'm', '_rad': 'rad', '_s': 's', '_Nm': 'N m'}


def write_summary(out: Path, metrics: Dict[str, Any], run: RunData, figures: List[str],
                  bag_path: str, config: Optional[str]) -> None:
    lines = ['# Run report', '',
             f'- bag: `{bag_path}`' + (' (recovered: the recorder did not close it)'
                                       if run.recovered else ''),
             f'- config: `{config}`' if config else '- config: none',
             f'- control steps: {len(run.t)} (dt = {run.dt * 1e3:.3g} ms), '
             f't = {run.t[0]:.2f} ... {run.t[-1]:.2f} s' if len(run.t) else '- no control steps',
             f"- evaluation window: {metrics['eval_window_s'][0]:g} ... "
             f"{metrics['eval_window_s'][1]:g} s ({metrics['samples_in_window']} samples)",
             '', '## Metrics', '', '| metric | value |', '|---|---|']
    for k, v in metrics.items():
        if k in ('critic_weights_final',):
            continue
        lines.append(f'| `{k}` | {_fmt(v)} |')
    if metrics.get('critic_weights_final'):
        lines += ['', 'Final critic weights (basis ' + ', '.join(itf.CRITIC_WEIGHT_FIELDS) + '):',
                  '', '`' + _fmt(metrics['critic_weights_final']) + '`']
        if run.w_star is not None:
            lines += ['', run.w_star_note + ':', '', '`' + _fmt(list(run.w_star)) + '`']
    lines += ['', '## Figures', '']
    for name in figures:
        lines += [f'### {FIGURES.get(name, name)}', '', f'![{FIGURES.get(name, name)}]({name})',
                  '']
    notes = list(run.notes) + ([run.w_star_note] if run.w_star is None and run.w_star_note
                               else [])
    if notes:
        lines += ['## Notes', ''] + [f'- {n}' for n in notes] + ['']
    lines += ['## Messages per topic', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{k}` | {v} |' for k, v in sorted(run.counts.items())]
    (out / 'summary.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')


def _find_config(bag: Path) -> Optional[Path]:
    for cand in (bag / 'config.yaml', bag.parent / 'config.yaml'):
        if cand.is_file():
            return cand
    return None


def write_report(bag_path, out, config: Optional[str] = None,
                 eval_window: Optional[Sequence[float]] = None,
                 until: Optional[float] = None, quiet: bool = False) -> Dict[str, Any]:
    """Read the bag, write figures, metrics.json and summary.md into ``out``; return metrics."""
    from wmr_adp_control.bag.reader import read_bag
    from wmr_adp_control.config import load_scenario

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag_dir = Path(bag_path)
    if bag_dir.is_file():
        bag_dir = bag_dir.parent
    if config is None:
        found = _find_config(bag_dir)
        config = str(found) if found else None
    sc = load_scenario(config) if config else None
    bag = read_bag(bag_dir)
    run = extract(bag, sc, until=until)
    if len(run.t) == 0:
        raise ValueError('the bag holds no control steps')
    if eval_window is None:
        if sc is not None:
            eval_window = sc.simulation.eval_window_s
        else:
            mid = 0.5 * (run.t[0] + run.t[-1])
            eval_window = (float(mid), float(run.t[-1]))
            run.notes.append('no config and no --eval-window: evaluation window = second half '
                             'of the recording')
    lo, hi = eval_window
    if not ((run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)).any():
        raise ValueError(f'no control steps in the evaluation window [{lo}, {hi}] s '
                         f'(recorded {run.t[0]:.2f} ... {run.t[-1]:.2f} s); pass --eval-window')
    tol = sc.simulation.convergence_tolerance if sc is not None else 0.05
    metrics = run_metrics(run, (lo, hi), tol)
    sel = (run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)
    if run.w_star is not None and len(run.weights):
        err = np.linalg.norm(run.weights - run.w_star, axis=1) / np.linalg.norm(run.w_star)
        metrics['critic_local_wstar'] = [float(w) for w in run.w_star]
        metrics['critic_wstar_relative_error_final'] = float(err[-1])
    if run.d_hat is not None and run.d_true is not None:
        diff = (run.d_hat - run.d_true)[sel]
        diff = diff[~np.isnan(diff).any(axis=1)]
        metrics['rms_d_hat_error'] = (float(np.sqrt(np.mean(np.sum(diff ** 2, axis=1))))
                                      if len(diff) else None)
    if sc is not None:
        metrics['method'] = sc.controller.params.method
    metrics['source'] = 'bag'
    metrics['bag'] = str(bag_dir)
    figures = make_figures(run, out, (lo, hi))
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n', encoding='utf-8')
    write_summary(out, metrics, run, figures, str(bag_dir), config)
    if bag.recovered and not quiet:
        print(f'report: {bag_dir} was incomplete (recorder killed?); recovered it',
              file=sys.stderr)
    return metrics


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog='report', description='Figures, metrics.json and summary.md from a rosbag2 of the '
        'wmr_adp_control graph (recorder or ros2 bag record; sqlite3 or mcap).')
    ap.add_argument('bag', help='bag directory (metadata.yaml missing: recovered first)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--config', help='scenario YAML the run used (default: config.yaml next to '
                    'the bag); gives the patch, limits, W* and the tracking parameters')
    ap.add_argument('--eval-window', nargs=2, type=float, metavar=('START', 'END'),
                    help="metrics window [s] (default: the config's simulation.eval_window_s)")
    ap.add_argument('--until', type=float, help='ignore control steps at or after this time [s]')
    # ROS tools pass --ros-args when started by ros2 run/launch; nothing here uses them.
    argv = sys.argv[1:] if argv is None else argv
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    a = ap.parse_args(argv)
    from wmr_sim.paramspec import ConfigError

    try:
        m = write_report(a.bag, a.out, a.config, a.eval_window, a.until)
    except ConfigError as exc:
        print(f'report: invalid config: {exc}', file=sys.stderr)
        return 2
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f'report: {exc}', file=sys.stderr)
        return 1
    for k in DESIGN_METRIC_KEYS:
        print(f'{k}: {_fmt(m.get(k))}')
    print(f"report: wrote {os.path.join(a.out, 'summary.md')}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
