"""
``bench ros``'s real-time runs (DESIGN 22): the controller against a driver on its own clock.

:func:`run_driver` starts the driver process (``bench _driver``, :mod:`.probes`), then the
installed trajectory and controller in real time; :func:`driver_statistics` turns the driver's
records into latency, answers and deadline misses.
"""
from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Sequence

from wmr_adp_control.tools.bench.common import BENCH_COMMAND, percentiles
from wmr_adp_control.tools.processes import Process, stop_all

__all__ = ['DRIVER_RUNS', 'driver_statistics', 'run_driver']

# The real-time runs: (controller rate_hz, driver rate [Hz]); the driver's clock is its own,
# 3 % slow at 100 Hz so that its phase drifts through the controller's watchdog.
DRIVER_RUNS = ((100.0, 97.0), (500.0, 500.0))
# The probes are hidden subcommands of bench (``python -m`` of the package).
# stop_all's waits [s]: SIGINT and a 5 s grace, then SIGKILL (the SIGTERM step cut to nothing).
_STOP_WAITS = (5.0, 0.0, 5.0)


def driver_statistics(states: Sequence[int], cmds: Sequence[Sequence[Any]], period_s: float,
                      driver_period_s: float, skip_s: float = 0.0) -> Dict[str, Any]:
    """
    Compute the real-time figures of a driver run (DESIGN 22).

    ``states``: the driver's publication times = the stamps of its states [ns]; ``cmds``:
    ``(for_stamp_ns mark or None, received ns, source ns)``. Latency = reception of the
    command marked with a state's stamp - that state's publication (both the driver's host
    clock). A state is answered when a command carries its stamp; unmarked commands are the
    watchdog's zero. Deadline misses: successive answering commands (controller, by source
    time) more than 1.5 ``period_s`` apart, successive states more than 1.5
    ``driver_period_s`` apart (the driver's own). The first ``skip_s`` s after the first
    command are left out.
    """
    states = sorted(states)
    cmds = sorted(cmds, key=lambda c: c[2])
    if cmds and skip_s > 0.0:
        t0 = cmds[0][2] + int(skip_s * 1e9)
        states = [t for t in states if t >= t0]
        cmds = [c for c in cmds if c[2] >= t0]
    sent = set(states)
    marked = [c for c in cmds if c[0] is not None and c[0] in sent]
    marks = [c[0] for c in marked]
    res: Dict[str, Any] = {'states': len(states), 'commands': len(cmds),
                           'answered': len(set(marks)),
                           'answered_twice': len(marks) - len(set(marks)),
                           'unmarked_commands': sum(1 for c in cmds if c[0] is None),
                           'period_s': period_s, 'driver_period_s': driver_period_s}
    lat = [(c[1] - c[0]) / 1000.0 for c in marked]
    res['latency_us'] = percentiles(lat) if lat else None
    for name, series, per in (('controller', [c[2] for c in marked], period_s),
                              ('driver', states, driver_period_s)):
        if len(series) > 1:
            gaps = [(b - a) / 1e6 for a, b in zip(series, series[1:])]
            res[f'{name}_interval_ms'] = percentiles(gaps)
            res[f'{name}_deadline_misses'] = sum(1 for g in gaps if g > 1.5 * per * 1e3)
            res[f'{name}_rate_hz'] = (len(series) - 1) / ((series[-1] - series[0]) / 1e9)
        else:
            res[f'{name}_deadline_misses'] = None
    return res


def run_driver(exes: Dict[str, str], config: str, env: Dict[str, str], rate_hz: float,
               driver_hz: float, duration: float, log_dir: str) -> Dict[str, Any]:
    """Start the driver, then trajectory and controller in real time; return its records."""
    procs: List[Process] = []
    tag = f'driver_{rate_hz:g}'
    wall_limit = duration + 60.0
    try:
        driver = Process('bench_driver',
                         BENCH_COMMAND + ['_driver', '--config', config, '--rate', str(driver_hz),
                                          '--duration', str(duration),
                                          '--wall-limit', str(wall_limit)],
                         env=env, pipe=True)
        procs.append(driver)
        extra = {'trajectory': [], 'controller': ['-p', 'lockstep:=false']}
        for name in ('trajectory', 'controller'):
            procs.append(Process(name, [exes[name], '--ros-args', '--params-file', config,
                                        '-p', 'use_sim_time:=false', '-p', f'rate_hz:={rate_hz}',
                                        *extra[name]],
                                 log=os.path.join(log_dir, f'{tag}_{name}.log'), env=env))
        out = driver.communicate(timeout=wall_limit + 60.0)
    finally:
        stop_all(procs, waits=_STOP_WAITS)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    return json.loads(lines[-1]) if lines else {'states': [], 'commands': []}
