"""
``bench sensors``: tracking and chatter against sensor noise (DESIGN 4.4, 15, 16).

Two scenario families, offline (``run_closed_loop``), the scenario's duration and window:

- ``circle_sensors`` (the default scenario, the controller reading noisy ``odom`` directly) at
  noise scale 0, 1 and 3 (the encoders' noise scaled with it): DOB + ADP with the Kalman form
  of the observer (the default), with the lag observer (``observer.kalman.enabled: false``,
  the behaviour before it) and DOB + PD (lag observer).
- ``eight_slippery_patch_sensors`` (slip-blind wheel odometry, IMU and late 10 Hz fixes through
  the estimator) at noise scale 1 and 3, against the perfect state on the same scenario.

Per run the true (ground-truth) metrics of ``simulate`` plus the peak torque and the time at
the torque limit. Writes ``sensors.md``, ``sensors.json`` and ``sensors.png`` (torque and
``d_hat`` with and without noise).
"""
from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any, Dict, List, Tuple

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.tools.bench.common import (command_line, fmt, machine_info, md_header,
                                                md_table, pool_map, Progress, text_table,
                                                write_outputs)
from wmr_adp_control.tools.paths import scenario_dir
from wmr_adp_control.tools.report.noise_figure import noise_figure
from wmr_adp_control.tools.simulate import log_metrics

__all__ = ['sensors', 'cases', 'run_case', 'FIGURE_WINDOW_S']

FIGURE_WINDOW_S = (60.0, 75.0)
SCALES = (0.0, 1.0, 3.0)
ENCODER_SIGMA = 0.05       # [rad/s] at noise scale 1 (the sensors' default)
HEADER = ['scenario', 'state', 'noise', 'method', 'observer', '|x1| RMS [mm]',
          'position RMS [mm]', 'torque change RMS [N m/step]', 'mean |tau| [N m]',
          'peak |tau| [N m]', 'at limit [s]', 'critic 5 % of W* [s]']


def cases() -> List[Dict[str, Any]]:
    """Return the runs of the benchmark: scenario, labels and the overrides of each."""
    out = []
    for scale in SCALES:
        noise = [f'plant.sensors.noise_scale={scale:g}',
                 f'controller.encoder_speed_sigma={ENCODER_SIGMA * scale:g}']
        for method, observer in (('dob_adp', 'kalman'), ('dob_adp', 'lag'), ('dob_pd', 'lag')):
            if scale == 0.0 and observer == 'lag' and method == 'dob_adp':
                continue          # noise-free: the Kalman setting runs the lag observer
            extra = ['controller.observer.kalman.enabled=false'] if observer == 'lag' else []
            out.append({'scenario': 'circle_sensors', 'state': 'odom', 'scale': scale,
                        'method': method, 'observer': observer if scale else 'lag',
                        'overrides': noise + [f'controller.method={method}'] + extra})
    perfect = ['simulation.estimator=false', 'plant.sensors.odom.publish=true',
               'plant.sensors.noise_scale=0']
    out.append({'scenario': 'eight_slippery_patch_sensors', 'state': 'perfect', 'scale': 0.0,
                'method': 'dob_adp', 'observer': 'lag', 'overrides': perfect})
    for scale in SCALES[1:]:
        out.append({'scenario': 'eight_slippery_patch_sensors', 'state': 'estimator',
                    'scale': scale, 'method': 'dob_adp', 'observer': 'kalman',
                    'overrides': [f'plant.sensors.noise_scale={scale:g}',
                                  f'controller.encoder_speed_sigma={ENCODER_SIGMA * scale:g}']})
    return out


def run_case(case: Dict[str, Any], duration: float = None) -> Dict[str, Any]:
    """Run one case; return its metrics and, for the circle, the figure's window."""
    path = os.path.join(scenario_dir(), case['scenario'] + '.yaml')
    sc = load_scenario(path, case['overrides'])
    out = run_closed_loop(sc, duration)
    m = log_metrics(sc, out)
    log = out['log']
    col = {name: log[:, i] for i, name in enumerate(LOG_FIELDS)}
    t = col['t']
    lo, hi = sc.simulation.eval_window_s if duration is None else (duration / 2, duration)
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    tau = np.column_stack([col['tau_R'], col['tau_L']])[sel]
    lim = sc.controller.params.torque_limit
    dt = 1.0 / sc.controller.params.rate_hz
    row = dict(case, metrics={k: v for k, v in m.items() if not isinstance(v, list)},
               peak_torque_Nm=float(np.max(np.abs(tau))) if len(tau) else None,
               at_limit_s=float(np.sum(np.any(np.abs(tau) >= lim - 1e-9, axis=1)) * dt))
    if case['scenario'] == 'circle_sensors' and case['method'] == 'dob_adp':
        a, b = FIGURE_WINDOW_S
        w = (t >= a) & (t <= b)
        row['series'] = {k: col[k][w].tolist() for k in ('t', 'tau_R', 'd_hat_1', 'd_true_1')}
    return row


def _job(job: Tuple[Dict[str, Any], Any]) -> Dict[str, Any]:
    return run_case(*job)


def _label(r: Dict[str, Any]) -> str:
    return f"{r['scenario']}/{r['state']}/{r['scale']:g}/{r['method']}/{r['observer']}"


def sensors(args, argv=None) -> Dict[str, Any]:
    """Run ``bench sensors``; print the table, write the outputs, return the JSON data."""
    jobs = [(c, args.duration) for c in cases()]
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), len(jobs)))
    info = machine_info()
    wall0 = time.perf_counter()
    prog = Progress('bench sensors', len(jobs))
    results = pool_map(_job, jobs, n_jobs, prog, _label)
    prog.close()
    wall = time.perf_counter() - wall0
    rows = []
    for r in results:
        m = r['metrics']
        rows.append([r['scenario'], r['state'], f"{r['scale']:g}", r['method'], r['observer'],
                     fmt(m['rms_control_point_error_m'], 3, 1e3),
                     fmt(m['rms_position_error_m'], 3, 1e3),
                     fmt(m['rms_torque_change_per_step_Nm'], 3),
                     fmt(m['mean_abs_torque_Nm'], 3), fmt(r['peak_torque_Nm'], 3),
                     fmt(r['at_limit_s'], 3), fmt(m.get('critic_time_to_5pct_of_wstar_s'), 3)])
    series = [dict(r['series'], label=f"noise {r['scale']:g}, {r['observer']} observer")
              for r in results if 'series' in r and r['scale'] in (0.0, 1.0)]
    order = ('noise 1, lag observer', 'noise 1, kalman observer', 'noise 0, lag observer')
    series.sort(key=lambda s: order.index(s['label']) if s['label'] in order else -1)
    os.makedirs(args.out, exist_ok=True)
    if series:
        noise_figure(series, Path(args.out) / 'sensors.png',
                     'circle_sensors, DOB + ADP: torque and d_hat with and without noise')
    cmd = command_line(argv)
    md = [md_header('Sensors: tracking and chatter against noise', cmd, info),
          '\nOffline runs, true (ground-truth) errors over the evaluation window. `odom`: the '
          'controller reads the noisy odometry directly (`circle_sensors`, the default scenario '
          'with noise at the given scale on odom and the encoders). `estimator`: slip-blind '
          'wheel odometry + IMU + 10 Hz fixes (1 cm at scale 1) 50 ms late, fused by the '
          'estimator (`eight_slippery_patch_sensors`); `perfect`: the same scenario with the '
          'true state. Observer `kalman`: the Kalman form (DESIGN 4.4, the default); `lag`: '
          'the lag observer on the raw states (`observer.kalman.enabled: false`; with zero '
          f'noise the default runs it). {len(jobs)} runs in {wall:.0f} s on {n_jobs} '
          'processes. Figure: `sensors.png`.\n',
          md_table(HEADER, rows), '\n![torque and d_hat](sensors.png)\n']
    print(text_table(HEADER, rows))
    data = {'command': cmd, 'machine': info, 'wall_s': wall,
            'runs': [{k: v for k, v in r.items() if k != 'series'} for r in results]}
    write_outputs(args.out, 'sensors', '\n'.join(md) + '\n', data)
    return data
