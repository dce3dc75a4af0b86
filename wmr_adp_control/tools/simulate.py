"""
``simulate``: the offline closed loop (DESIGN 9).

    simulate --config FILE [--set section.key=value ...] [--duration S] [--plant ENGINE]
             --out DIR

Runs plant + trajectory + controller with the objects the nodes use, writes
``DIR/metrics.json`` (DESIGN 9 keys), ``DIR/log.npz`` (the run log, uncompressed: float logs
shrink by only a fifth and compressing them took longer than the run, DESIGN 20) and
``DIR/config.yaml`` (the sections as run, overrides applied). An invalid configuration stops
it before it runs: message naming the parameter, exit 2. ``--plant mujoco`` runs the
physics-engine plant (DESIGN 24) in place of the analytic one; the metrics keep their keys
(and name the plant). A run whose plant halts (the state went non-finite, the MuJoCo robot
left its floor) before the evaluation window writes its log, no metrics, and exits 1; one that
halts inside it writes the metrics of what ran (``plant_halted_at_s``) and exits 1 too.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Dict, List, Optional

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario, Scenario
from wmr_adp_control.metrics import compute_metrics, tracking_cost
from wmr_adp_control.riccati import wstar_at
from wmr_adp_control.tools.paths import default_config
from wmr_adp_control.tracking import model_terms
from wmr_sim.paramspec import ConfigError
from wmr_sim.plants import PLANT_ENGINES

import yaml

__all__ = ['main', 'log_metrics']


def _beyond_true_d(col: Dict[str, np.ndarray], sel: np.ndarray, tp) -> np.ndarray:
    """Return ``tau + N^-1 d`` [N m] at the selected samples: N of the true e, omega."""
    u = np.empty((int(sel.sum()), 2))
    for i, k in enumerate(np.nonzero(sel)[0]):
        ni = model_terms(col['e1'][k], col['e2'][k], col['omega'][k], tp).N_inv
        d1, d2 = col['d_true_1'][k], col['d_true_2'][k]
        u[i] = (col['tau_R'][k] + ni[0] * d1 + ni[1] * d2, col['tau_L'][k] + ni[2] * d1
                + ni[3] * d2)
    return u


def log_metrics(sc: Scenario, out: Dict[str, np.ndarray]) -> Dict[str, Any]:
    """DESIGN 9 metrics of a run log, plus the distance of the weights to the local W*."""
    log = out['log']
    col = {name: log[:, i] for i, name in enumerate(LOG_FIELDS)}
    t = col['t']
    window = sc.simulation.eval_window_s
    metrics = compute_metrics(
        t, np.hypot(col['x1_1'], col['x1_2']), col['position_error'], col['heading_error'],
        np.column_stack([col['tau_R'], col['tau_L']]), out['weights'], window,
        sc.simulation.convergence_tolerance)
    sel = (t >= window[0]) & (t <= window[1])
    cp = sc.controller.params
    if sel.any():
        wstar = np.array(wstar_at(cp, float(np.mean(col['e1'][sel])),
                                  float(np.mean(col['e2'][sel])),
                                  float(np.mean(col['omega'][sel]))))
        W = out['weights']
        err = np.linalg.norm(W - wstar, axis=1) / np.linalg.norm(wstar)
        within = np.nonzero(err > 0.05)[0]
        metrics['critic_local_wstar'] = [float(w) for w in wstar]
        metrics['critic_wstar_relative_error_final'] = float(err[-1])
        metrics['critic_time_to_5pct_of_wstar_s'] = (
            None if err[-1] > 0.05 else float(t[within[-1] + 1]) if len(within) else float(t[0]))
    metrics['method'] = cp.method
    # The critic's cost J over the window (DESIGN 11): the true x, the method's u_op, cp's Q, R;
    # and J with every method's u = tau + N^-1 d (the torque beyond cancelling the true d).
    x = np.column_stack([col['x1_1'], col['x1_2'], col['x2_1'], col['x2_2']])
    if sel.sum() >= 2:      # a trapezoid needs two samples (else the keys are absent)
        metrics.update(tracking_cost(t, x, np.column_stack([col['u_op_1'], col['u_op_2']]),
                                     cp.critic.Q, cp.critic.R, window))
        true = tracking_cost(t[sel], x[sel], _beyond_true_d(col, sel, cp.tracking),
                             cp.critic.Q, cp.critic.R, window)
        metrics['cost_J_true_d'] = true['cost_J']
        metrics['cost_J_true_d_control'] = true['cost_J_control']
    # What the controller was given against the truth: the sensors' (or estimator's) error.
    mx, my = col['meas_x'][sel], col['meas_y'][sel]
    seen = np.isfinite(mx)
    metrics['rms_measured_position_error_m'] = float(np.sqrt(np.mean(
        (mx[seen] - col['x'][sel][seen]) ** 2 + (my[seen] - col['y'][sel][seen]) ** 2))
    ) if seen.any() else None
    metrics['rms_d_hat_error'] = float(np.sqrt(np.mean(
        (col['d_hat_1'][sel] - col['d_true_1'][sel]) ** 2
        + (col['d_hat_2'][sel] - col['d_true_2'][sel]) ** 2))) if sel.any() else None
    return metrics


def _arrays(out: Dict[str, Any]) -> Dict[str, np.ndarray]:
    """Return the run's arrays for ``log.npz``: the log, the weights and the field names."""
    return {k: out[k] for k in ('log', 'weights', 'fields')}


def _progress(duration: float):
    tty = sys.stderr.isatty()
    state = {'last': -1}

    def show(t: float, wall: float) -> None:
        pct = int(100 * t / duration) if duration > 0 else 100
        if not tty and pct // 10 == state['last'] // 10:
            return
        state['last'] = pct
        rtf = t / wall if wall > 0 else float('inf')
        end = '\r' if tty else '\n'
        print(f'simulate: {t:7.1f} / {duration:.1f} s simulated ({pct:3d} %), '
              f'{rtf:6.1f}x real time', end=end, file=sys.stderr, flush=True)

    return show


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='simulate', description=__doc__.strip().split('\n\n')[0])
    parser.add_argument('--config', default=None, help='scenario YAML (default: config/wmr.yaml)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='SECTION.KEY=VALUE', help='override a parameter (repeatable)')
    parser.add_argument('--duration', type=float, default=None, help='simulated seconds')
    parser.add_argument('--out', required=True, help='output directory')
    parser.add_argument('--plant', choices=tuple(PLANT_ENGINES), default='analytic',
                        help='the simulated plant: the analytic slip model (default) or the '
                        'MuJoCo physics engine (DESIGN 24)')
    parser.add_argument('--quiet', action='store_true', help='no progress display')
    args = parser.parse_args(argv)
    path = args.config or default_config()
    try:
        sc = load_scenario(path, args.overrides)
        if args.duration is not None and not args.duration > 0:
            raise ConfigError('--duration must be > 0')
        duration = sc.simulation.duration_s if args.duration is None else args.duration
        start = sc.simulation.eval_window_s[0]
        if start >= duration:
            raise ConfigError(
                f'the run ({duration:g} s) ends before simulation.eval_window_s starts '
                f'({start:g} s): nothing to evaluate; set a window inside the run, e.g. '
                f'--set simulation.eval_window_s=[{0.5 * duration:g},{duration:g}]')
    except ConfigError as exc:
        print(f'simulate: invalid configuration: {exc}', file=sys.stderr)
        return 2
    try:
        out = run_closed_loop(sc, duration, progress=None if args.quiet else _progress(duration),
                              engine=args.plant)
    except ConfigError as exc:      # what only the chosen plant refuses (DESIGN 24.1)
        print(f'simulate: invalid configuration: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('\nsimulate: interrupted; nothing written', file=sys.stderr)
        return 130
    if not args.quiet:
        print(file=sys.stderr)
    os.makedirs(args.out, exist_ok=True)
    log = out['log']
    end = float(log[-1, 0]) if len(log) else 0.0
    if end < sc.simulation.eval_window_s[0]:
        # The plant halted (its reason is on stderr) before the window: keep the log.
        np.savez(os.path.join(args.out, 'log.npz'), **_arrays(out))
        print(f'simulate: the run ended at t = {end:.2f} s, before the evaluation window '
              f'starts ({sc.simulation.eval_window_s[0]:g} s): no metrics; the log is in '
              f"{os.path.join(args.out, 'log.npz')}", file=sys.stderr)
        return 1
    metrics = log_metrics(sc, out)
    metrics['config'] = os.path.abspath(path)
    metrics['plant'] = args.plant
    halted = len(log) < int(round(duration * sc.controller.params.rate_hz))
    metrics['plant_halted_at_s'] = end if halted else None
    if halted:
        print(f'simulate: the plant halted at t = {end:.2f} s, inside the evaluation window: '
              'the metrics cover what ran (plant_halted_at_s)', file=sys.stderr)
    np.savez(os.path.join(args.out, 'log.npz'), **_arrays(out))
    with open(os.path.join(args.out, 'config.yaml'), 'w', encoding='utf-8') as fh:
        yaml.safe_dump({name: {'ros__parameters': values} for name, values in sc.sections.items()},
                       fh,
                       sort_keys=False)
    with open(os.path.join(args.out, 'metrics.json'), 'w', encoding='utf-8') as fh:
        json.dump(metrics, fh, indent=2)
    print(json.dumps({k: v for k, v in metrics.items() if not isinstance(v, list)}, indent=2))
    return 1 if halted else 0


if __name__ == '__main__':
    sys.exit(main())
