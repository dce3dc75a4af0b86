"""
The series of a recorded run at its control instants, from a read rosbag2.

:func:`extract` turns a :class:`wmr_adp_control.bag.reader.Bag` into :class:`RunData`. Topics
are found by the suffix of their name (:meth:`~wmr_adp_control.bag.reader.Bag.find`), so a
namespace may precede them; labelled Float64MultiArray topics are read by the field names of
their layout label. Times in s, all other values SI.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.interfaces import (CONTROLLER_NODE, CRITIC_WEIGHT_FIELDS,
                                        CRITIC_WEIGHTS_TOPIC, DISTURBANCE_FIELDS,
                                        DISTURBANCE_TOPIC, REFERENCE_PATH_TOPIC, REFERENCE_TOPIC,
                                        TRACKING_ERROR_FIELDS, TRACKING_ERROR_TOPIC)
from wmr_adp_control.tools.report.physics import (GROUND_TRUTH_INPUTS, local_wstar,
                                                  tracking_errors, true_disturbance)
from wmr_adp_control.tracking import TrackingParams
from wmr_adp_control.trajectories import reference
from wmr_sim.geometry import wrap_angle, yaw_of_quaternion
from wmr_sim.interfaces import (COMMAND_FIELDS, COMMAND_TOPIC, fields_from_label,
                                GROUND_TRUTH_FIELDS, GROUND_TRUTH_TOPIC, ODOM_TOPIC, PLANT_NODE,
                                private_topic)
from wmr_sim.ros.stamps import stamp_to_seconds

__all__ = ['RunData', 'extract']

# Topic name suffixes (the names in the root namespace with the default node names).
_TRACKING_ERROR = private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC)
_CRITIC_WEIGHTS = private_topic(CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC)
_DISTURBANCE = private_topic(CONTROLLER_NODE, DISTURBANCE_TOPIC)
_GROUND_TRUTH = private_topic(PLANT_NODE, GROUND_TRUTH_TOPIC)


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


# -- series helpers ----------------------------------------------------------------------------

def _yaw(q) -> float:
    return yaw_of_quaternion(q.x, q.y, q.z, q.w)


def _table(bag, suffix: str, default_fields: Sequence[str]):
    """
    Return ``(receive stamps [s], {field: column}, rows)`` of a labelled Float64MultiArray topic.

    None when the topic is missing or empty. Messages whose fields differ from the first
    message's are skipped; without a usable label ``default_fields`` name the values.
    """
    topic = bag.find(suffix)
    if topic is None or not bag.messages.get(topic):
        return None
    stamps, rows, fields = [], [], None
    for t_ns, msg in bag.messages[topic]:
        data = np.asarray(msg.data, dtype=float)
        f = None
        if msg.layout.dim and msg.layout.dim[0].label:
            f = fields_from_label(msg.layout.dim[0].label)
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


def _lookup(src_t: np.ndarray, t: np.ndarray, tol: float) -> np.ndarray:
    """Return the index into sorted ``src_t`` nearest each ``t`` (-1 if none within ``tol``)."""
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
    Return the index of the sample received last at or before each ``t`` (sample and hold).

    The first sample where there is none before; of several samples with that same stamp, the
    first.
    """
    if len(src_t) == 0:
        return np.zeros(len(t), dtype=int)
    last = np.clip(np.searchsorted(src_t, t + eps, side='right') - 1, 0, len(src_t) - 1)
    return np.searchsorted(src_t, src_t[last], side='left')


def _reference_series(bag, t: np.ndarray, tol: float, sc,
                      notes: List[str]) -> Optional[np.ndarray]:
    """
    Return the (n, 9) reference rows at the control instants, or None.

    From the reference topic (stamp plus ``time_from_start`` of its point); where it has none,
    from the config's trajectory (simulated time only).
    """
    topic = bag.find(REFERENCE_TOPIC)
    out = np.full((len(t), 9), np.nan)
    if topic and bag.messages.get(topic):
        rt, rows = [], []
        for _t_ns, m in bag.messages[topic]:
            if not m.points or not m.points[0].transforms:
                continue
            p = m.points[0]
            tf = p.transforms[0]
            v = p.velocities[0] if p.velocities else None
            a = p.accelerations[0] if p.accelerations else None
            rt.append(stamp_to_seconds(m.header.stamp) + p.time_from_start.sec
                      + p.time_from_start.nanosec * 1e-9)
            rows.append((tf.translation.x, tf.translation.y, _yaw(tf.rotation),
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
            notes.append(f'{REFERENCE_TOPIC}: {int((~ok).sum())} control instants without a '
                         'reference message of the same stamp')
    if sc is not None and (len(t) == 0 or t[0] < 1e6):   # not for ROS (epoch) time stamps
        missing = np.isnan(out[:, 0])
        for i in np.nonzero(missing)[0]:
            out[i] = tuple(reference(float(t[i]), sc.trajectory.params))
        if missing.any():
            notes.append(f"{REFERENCE_TOPIC}: computed from the config's trajectory where the "
                         'bag has none')
        return out
    if np.isnan(out[:, 0]).all():
        notes.append(f"{REFERENCE_TOPIC}: no '{REFERENCE_TOPIC}' topic and no config; "
                     'reference plots skipped')
        return None
    return out


def _odom_series(bag, t: np.ndarray, tol: float):
    """Return the (n, 3) pose and (n, 3) twist of odometry at the control instants, or Nones."""
    topic = bag.find(ODOM_TOPIC)
    if topic is None or not bag.messages.get(topic):
        return None, None
    ot, pose, twist = [], [], []
    for _t_ns, m in bag.messages[topic]:
        ot.append(stamp_to_seconds(m.header.stamp))
        pose.append((m.pose.pose.position.x, m.pose.pose.position.y,
                     _yaw(m.pose.pose.orientation)))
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


def _model_commands(table, sc):
    """
    Return the command table with its rows as the model's ``[tau_R, tau_L]`` (DESIGN 17.1).

    The columns are taken by their labels (a left-first driver's command is labelled
    ``tau_L,tau_R``) and, with a scenario, its ``controller.wheels`` signs undo a mirrored
    motor's.
    """
    if table is None:
        return None
    stamps, cols, arr = table
    if set(cols) == set(COMMAND_FIELDS):
        wheels = sc.controller.wheels if sc is not None else None
        signs = (wheels.right_sign, wheels.left_sign) if wheels is not None else (1.0, 1.0)
        arr = np.column_stack([s * cols[f] for s, f in zip(signs, COMMAND_FIELDS)])
        cols = dict(zip(COMMAND_FIELDS, arr.T))
    return stamps, cols, arr


def _per_step(name: str, table, t: np.ndarray, dt: float, notes: List[str], width: int):
    """
    Return the values of a per-step topic without its own stamp at the control instants.

    Paired in order when the message count equals the number of control instants, otherwise
    sample and hold by receive time; (0, width) when the topic is missing or malformed.
    """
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


def _ground_truth_tau(bag, t: np.ndarray, tol: float, need: np.ndarray) -> Optional[np.ndarray]:
    """
    Return ``[tau_R, tau_L]`` the plant applied from each control instant on.

    None unless every control instant in ``need`` has its ground-truth row.
    """
    gt = _table(bag, _GROUND_TRUTH, GROUND_TRUTH_FIELDS)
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


def _true_disturbance(bag, t, tol, ref, sc, notes) -> Optional[np.ndarray]:
    """Return the true lumped disturbance at the control instants from the ground truth."""
    gt = _table(bag, _GROUND_TRUTH, GROUND_TRUTH_FIELDS)
    if gt is None or 't' not in gt[1]:
        notes.append(f'{_GROUND_TRUTH} missing: true disturbance not shown (a real robot has '
                     'none)')
        return None
    if ref is None:
        notes.append('true disturbance needs the reference; skipped')
        return None
    if sc is not None:
        tp = sc.controller.params.tracking
    else:
        tp = TrackingParams()
        notes.append('true disturbance computed with the default tracking parameters '
                     '(no config)')
    cols = gt[1]
    if any(k not in cols for k in GROUND_TRUTH_INPUTS):
        notes.append(f'{_GROUND_TRUTH} lacks fields for the true disturbance; skipped')
        return None
    order = np.argsort(cols['t'], kind='stable')
    idx = _lookup(cols['t'][order], t, tol)
    out = true_disturbance({k: cols[k][order] for k in GROUND_TRUTH_INPUTS}, idx, ref, tp)
    if np.isnan(out).all():
        notes.append(f'{_GROUND_TRUTH} stamps do not match the control instants')
        return None
    return out


# -- the run -----------------------------------------------------------------------------------

def extract(bag, sc=None, until: Optional[float] = None) -> RunData:
    """
    Build the run's series from a :class:`wmr_adp_control.bag.reader.Bag`.

    The control instants are the stamps ``t`` of ``controller/tracking_error`` (without that
    topic: the odometry stamps, errors from odom and the reference); a stamp that appears
    twice counts once (the first). Torques (command topic) and critic weights are paired with
    the control steps in order when their counts match; otherwise the torques come from
    ``plant/ground_truth`` (the torque applied from each control instant) when it covers every
    instant, and anything else is held from the last message received at or before the
    instant. Other series are matched by stamp (within a quarter step). A real-time run (ROS
    epoch stamps) has its times counted from the first control step. What was missing or
    approximated is listed in :attr:`RunData.notes`.

    Parameters
    ----------
    bag : wmr_adp_control.bag.reader.Bag
        The read bag.
    sc : wmr_adp_control.config.Scenario, optional
        The scenario the run used, if known: tracking parameters for the true disturbance and
        W*, the slippery patch, torque limits.
    until : float, optional
        Drop control instants at or after this time [s] (the scenario duration, so that a
        graph stopped a little late compares with ``simulate``).

    """
    notes: List[str] = []
    te = _table(bag, _TRACKING_ERROR, TRACKING_ERROR_FIELDS)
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
        notes.append(f'{_TRACKING_ERROR} missing: errors computed from odom and the '
                     'reference at the odometry stamps')
        topic = bag.find(ODOM_TOPIC)
        if topic is None:
            raise ValueError(f'the bag has neither {_TRACKING_ERROR} nor {ODOM_TOPIC}')
        t = np.unique([stamp_to_seconds(m.header.stamp) for _ts, m in bag.messages[topic]])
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
    cmd = _model_commands(_table(bag, COMMAND_TOPIC, COMMAND_FIELDS), sc)
    gt_tau = (_ground_truth_tau(bag, t, tol, keep)
              if cmd is None or len(cmd[2]) != len(t) else None)
    if gt_tau is not None:
        # The commands carry no stamp and do not pair one to one with the control steps (e.g.
        # watchdog commands while the plant was not stepping): the torque the plant applied
        # from each control instant on, from its ground truth, is exact.
        tau = gt_tau
        notes.append(f'commands: {0 if cmd is None else len(cmd[2])} messages for {len(t)} '
                     f'control steps; torques taken from {_GROUND_TRUTH} (tau applied from '
                     'each control instant)')
    else:
        tau = _per_step('commands', cmd, t, dt, notes, 2)
    W = _per_step('critic_weights', _table(bag, _CRITIC_WEIGHTS, CRITIC_WEIGHT_FIELDS), t,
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
        tp = sc.controller.params.tracking if sc is not None else TrackingParams()
        if ref is None or pose is None:
            raise ValueError('cannot compute tracking errors without reference and odom')
        cpe, pe, he = tracking_errors(pose, twist, ref, tp)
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

    dh = _table(bag, _DISTURBANCE, DISTURBANCE_FIELDS)
    if dh is not None and 't' in dh[1]:
        order = np.argsort(dh[1]['t'], kind='stable')
        idx = _lookup(dh[1]['t'][order], t, tol)
        run.d_hat = np.full((len(t), 2), np.nan)
        ok = idx >= 0
        run.d_hat[ok, 0] = dh[1]['d_hat_1'][order][idx[ok]]
        run.d_hat[ok, 1] = dh[1]['d_hat_2'][order][idx[ok]]
    else:
        notes.append(f'{_DISTURBANCE} missing')
    run.d_true = _true_disturbance(bag, t, tol, ref, sc, notes)

    path_topic = bag.find(REFERENCE_PATH_TOPIC)
    if path_topic and bag.messages.get(path_topic):
        last = bag.messages[path_topic][-1][1]
        run.path_ref = np.array([(p.pose.position.x, p.pose.position.y) for p in last.poses])

    if sc is not None:
        run.torque_limit = sc.controller.params.torque_limit
        run.max_effort = sc.sections.get('plant', {}).get('max_effort')
        slip = sc.plant.params.slip
        if slip.patch_enabled:
            run.patch = (tuple(slip.patch_x), tuple(slip.patch_y))
        run.w_star, run.w_star_note = local_wstar(sc, run.t, e12, run.twist)
    else:
        notes.append("no config: slippery patch, torque limit, W* and the controller's tracking "
                     'parameters unknown (pass --config)')
    return run
