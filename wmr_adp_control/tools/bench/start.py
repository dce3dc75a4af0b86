"""
``bench start``: the start-anywhere table of every method (DESIGN 14.5).

Seeded starts within 3 m of the path, any heading, up to 1 m/s and 1 rad/s
(:func:`~wmr_adp_control.tools.bench.start_grid.start_states`), on the circle and the
figure-eight; each method's outcome counts (converged / bounded / diverged, judged against the
same method's run from the scenario's own start), its time to converge p50 / p95 / max, its peak
torque and its longest time at the torque limit. Writes ``start.md`` and ``start.json``.
"""
from __future__ import annotations

import math
import os
import time
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools.bench.common import (command_line, fmt, machine_info, md_header,
                                                md_table, pool_map, Progress, text_table,
                                                write_outputs)
from wmr_adp_control.tools.bench.start_grid import (BAND_M, band_of, classify, run_start,
                                                    start_states)
from wmr_adp_control.tools.paths import default_config, scenario_dir

__all__ = ['start', 'paths', 'outcome_rows', 'DURATION', 'WINDOW', 'OVERRIDES']
DURATION = 60.0
WINDOW = (40.0, 60.0)
OVERRIDES = ('plant.integration_rate_hz=100.0',)
HEADER = ['path', 'method', 'converged', 'bounded', 'diverged', 't_conv p50 [s]',
          't_conv p95 [s]', 't_conv max [s]', 'peak torque [N m]', 'max time at limit [s]',
          'critic vs W* (max rel. error)']


def paths() -> Dict[str, str]:
    """Return the two paths of the grid: name -> scenario file (circle: the default one)."""
    return {'circle': default_config(),
            'eight': os.path.join(scenario_dir(), 'eight_combined.yaml')}


def _job(job: Tuple[str, str, Any, float]) -> Dict[str, Any]:
    path, method, st, band = job
    row = run_start(path, method, st, DURATION, WINDOW, OVERRIDES, band)
    row['path'] = path
    return row


def outcome_rows(results: Sequence[Dict[str, Any]], nominal: Dict[Tuple[str, str], float],
                 names: Dict[str, str], methods: Sequence[str]) -> List[List[Any]]:
    """One table row per (path, method): counts, times to converge, torque figures."""
    rows = []
    for path, name in names.items():
        for m in methods:
            rs = [r for r in results if r['path'] == path and r['method'] == m]
            if not rs:
                continue
            kinds = [classify(r, nominal[(path, m)]) for r in rs]
            t = np.array([r['t_converge_s'] for r, k in zip(rs, kinds) if k == 'converged'])
            p50, p95, top = (np.percentile(t, [50, 95]).tolist() + [float(t.max())]
                             if len(t) else [None, None, None])
            werr = [r['weight_error'] for r in rs if r['weight_error'] is not None]
            rows.append([name, m, kinds.count('converged'), kinds.count('bounded'),
                         kinds.count('diverged'), fmt(p50, 3), fmt(p95, 3), fmt(top, 3),
                         fmt(max(r['peak_torque_Nm'] for r in rs), 3),
                         fmt(max(r['at_limit_s'] for r in rs), 3),
                         fmt(max(werr), 3) if werr else '-'])
    return rows


def start(args, argv=None) -> Dict[str, Any]:
    """Run ``bench start``; print the table, write the outputs, return the JSON data."""
    methods = list(args.methods or METHODS)
    names = {f: n for n, f in paths().items()}
    first = [(p, m, None, BAND_M) for p in names for m in methods]   # the nominal runs
    starts = {p: start_states(p, args.starts, args.seed) for p in names}
    total = len(first) + sum(len(v) for v in starts.values()) * len(methods)
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), total))
    info = machine_info()
    wall0 = time.perf_counter()
    prog = Progress('bench start', total)
    label = (lambda row: f"{names[row['path']]}/{row['method']}")
    results = pool_map(_job, first, n_jobs, prog, label)
    nominal = {(r['path'], r['method']): r['rms_m'] for r in results}
    runs = pool_map(_job, [(p, m, s, band_of(nominal[(p, m)])) for p in names
                           for s in starts[p] for m in methods],
                    n_jobs, prog, label, done=len(results))
    prog.close()
    wall = time.perf_counter() - wall0
    jobs = first + runs
    rows = outcome_rows(runs, nominal, names, methods)
    cmd = command_line(argv)
    md = [md_header('Start anywhere: every method from seeded starts', cmd, info),
          f'\n{args.starts} starts per path (seed {args.seed}) within 3 m of the path, any '
          'heading, forward speed up to 1 m/s, yaw rate up to 1 rad/s; '
          f'{DURATION:g} s offline runs (RK4 at 100 Hz). Converged: RMS |x1| over '
          f'{WINDOW[0]:g}-{WINDOW[1]:g} s within 10 % of the same method from the '
          "scenario's own start; diverged: |p_d - M| beyond 10 m or a non-finite state; "
          'bounded: neither. '
          'Time to converge: the first instant after which |x1| stays within 10 mm (or three '
          "times the method's nominal RMS, if larger) to the end (converged runs). "
          f'{len(jobs)} runs in {wall:.0f} s on {n_jobs} processes.\n',
          md_table(HEADER, rows)]
    print(text_table(HEADER, rows))
    data = {'command': cmd, 'machine': info, 'starts': args.starts, 'seed': args.seed,
            'duration_s': DURATION, 'window_s': list(WINDOW), 'wall_s': wall,
            'nominal_rms_m': {f'{names[p]}/{m}': v for (p, m), v in nominal.items()},
            'runs': [dict(r, path=names[r['path']],
                          t_converge_s=(r['t_converge_s'] if math.isfinite(r['t_converge_s'])
                                        else None)) for r in runs]}
    write_outputs(args.out, 'start', '\n'.join(md) + '\n', data)
    return data
