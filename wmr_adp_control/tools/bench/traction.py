"""
``bench traction``: every method over low-friction patches (DESIGN 13).

The friction-limited scenarios ``circle_low_friction`` and ``eight_low_friction``, the patch at
each ``mu`` of the sweep, 60 s per run (two crossings), the full controller of each method
(:func:`~wmr_adp_control.tools.bench.traction_sweep.run_crossings`). Per run: peak wheel slip,
worst ``|x1|`` from the first entry on, whether the robot was lost (``|x1|`` beyond 1 m), the
time the guard limited a torque, the longest return to the 10 mm band after leaving the patch,
the peak torque and the time at the torque limit. Writes ``traction.md`` and ``traction.json``.
"""
from __future__ import annotations

import math
import os
import time
from typing import Any, Dict, Tuple

from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools.bench.common import (command_line, fmt, machine_info, md_header,
                                                md_table, pool_map, Progress, text_table,
                                                write_outputs)
from wmr_adp_control.tools.bench.traction_sweep import run_crossings
from wmr_adp_control.tools.paths import scenario_dir

__all__ = ['traction', 'SCENARIOS', 'MUS', 'LOST_M']

SCENARIOS = ('circle_low_friction', 'eight_low_friction')
MUS = (0.3, 0.1, 0.05, 0.03, 0.02)
LOST_M = 1.0
HEADER = ['scenario', 'patch mu', 'method', 'peak slip [m/s]', 'worst |x1| [m]', 'lost',
          'guard limited [s]', 'max return [s]', 'peak torque [N m]', 'at limit [s]']


def _job(job: Tuple[str, str, float, float]) -> Dict[str, Any]:
    path, method, mu, duration = job
    row = run_crossings(path, method, mu, duration=duration)
    row['scenario'] = os.path.splitext(os.path.basename(path))[0]
    return row


def traction(args, argv=None) -> Dict[str, Any]:
    """Run ``bench traction``; print the table, write the outputs, return the JSON data."""
    methods = list(args.methods or METHODS)
    files = [os.path.join(scenario_dir(), f'{s}.yaml') for s in SCENARIOS]
    jobs = [(f, m, mu, args.duration) for f in files for mu in MUS for m in methods]
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), len(jobs)))
    info = machine_info()
    wall0 = time.perf_counter()
    prog = Progress('bench traction', len(jobs))
    results = pool_map(_job, jobs, n_jobs, prog,
                       lambda row: f"{row['scenario']}/{row['mu']}/{row['method']}")
    prog.close()
    wall = time.perf_counter() - wall0
    by = {(r['scenario'], r['mu'], r['method']): r for r in results}
    rows = []
    for s in SCENARIOS:
        for mu in MUS:
            for m in methods:
                r = by[(s, mu, m)]
                ret = max(r['returns_s']) if r['returns_s'] else None
                rows.append([s, mu, m, fmt(r['peak_slip_mps'], 3), fmt(r['worst_m'], 3),
                             'yes' if not r['worst_m'] < LOST_M else 'no',
                             fmt(r['limited_s'], 3),
                             ('not back' if ret is not None and not math.isfinite(ret)
                              else fmt(ret, 3)),
                             fmt(r['peak_torque_Nm'], 3), fmt(r['at_limit_s'], 3)])
    cmd = command_line(argv)
    md = [md_header('Traction: every method over low-friction patches', cmd, info),
          f'\n`circle_low_friction` and `eight_low_friction` (friction-limited tyres, floor mu '
          f'0.8) with the patch at mu {", ".join(f"{m:g}" for m in MUS)}; {args.duration:g} s '
          'offline runs of each method under the supervisor and the wheel-spin guard. Worst '
          f'|x1| from the first entry on; lost: beyond {LOST_M:g} m. Return: from leaving the '
          'patch (both contact points off its friction transition) until |x1| is back within '
          '10 mm for good, the longest over the crossings ("not back": not before the next '
          f'crossing). {len(jobs)} runs in {wall:.0f} s on {n_jobs} processes.\n',
          md_table(HEADER, rows)]
    print(text_table(HEADER, rows))
    data = {'command': cmd, 'machine': info, 'duration_s': args.duration, 'wall_s': wall,
            'runs': [dict(r, returns_s=[x if math.isfinite(x) else None
                                        for x in r['returns_s']]) for r in results]}
    write_outputs(args.out, 'traction', '\n'.join(md) + '\n', data)
    return data
