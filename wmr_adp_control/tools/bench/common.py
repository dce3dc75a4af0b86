"""
Helpers every benchmark shares (DESIGN 11).

The machine description, nearest-rank percentiles, markdown and terminal tables, number
formatting, the report header, the ``DIR/<name>.md`` and ``.json`` writer, a progress line
with an ETA, and the recording of a closed-loop run's controller inputs for replay.
"""
from __future__ import annotations

import datetime
import json
import math
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import TrackingController

__all__ = ['BENCH_COMMAND', 'pool_map', 'machine_info', 'machine_line', 'percentiles',
           'md_table', 'text_table', 'fmt', 'write_outputs', 'md_header', 'command_line',
           'Progress', 'record_replay']

# The bench's own processes (ping, pong, probe, driver): this interpreter, this package.
BENCH_COMMAND = [sys.executable, '-m', 'wmr_adp_control.tools.bench']


def machine_info() -> Dict[str, Any]:
    """Describe the machine the figures were measured on."""
    cpu = platform.processor() or ''
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as fh:
            for line in fh:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return {'cpu': cpu, 'cpus': os.cpu_count(), 'platform': platform.platform(),
            'python': platform.python_version(),
            'implementation': platform.python_implementation(),
            'numpy': np.__version__, 'load_average_1_5_15': _loadavg()}


def _loadavg() -> Optional[List[float]]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def machine_line(info: Dict[str, Any]) -> str:
    """Return :func:`machine_info` as one line of text."""
    return (f"{info['cpu']} ({info['cpus']} CPUs), {info['platform']}, "
            f"{info['implementation']} {info['python']}, numpy {info['numpy']}; "
            'load average at start '
            f"{', '.join(str(v) for v in info.get('load_average_1_5_15') or [])}")


def percentiles(values: Sequence[float],
                qs: Sequence[float] = (50, 90, 99)) -> Dict[str, float]:
    """Return nearest-rank percentiles ``p<q>`` plus mean, min and max of ``values``."""
    data = sorted(values)
    n = len(data)
    out: Dict[str, float] = {}
    for q in qs:
        k = min(n - 1, max(0, int(math.ceil(q / 100.0 * n)) - 1))
        out[f'p{q:g}'] = float(data[k])
    out['mean'] = float(statistics.fmean(data))
    out['min'] = float(data[0])
    out['max'] = float(data[-1])
    return out


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]],
             align: Optional[str] = None) -> str:
    """Format a GitHub markdown table; ``align``: l/r per column (default: first l, others r)."""
    align = align or 'l' + 'r' * (len(header) - 1)
    sep = ['---:' if a == 'r' else ':---' for a in align]
    lines = ['| ' + ' | '.join(str(h) for h in header) + ' |', '|' + '|'.join(sep) + '|']
    for row in rows:
        lines.append('| ' + ' | '.join(str(c) for c in row) + ' |')
    return '\n'.join(lines)


def text_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Format the same table for a terminal (aligned columns)."""
    cells = [[str(h) for h in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = []
    for k, r in enumerate(cells):
        lines.append('  '.join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths))))
        if k == 0:
            lines.append('  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def fmt(v: Any, digits: int = 3, scale: float = 1.0) -> str:
    """Format ``v * scale`` with ``digits`` significant digits ('–' for None or non-finite)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '–'
    x = float(v) * scale
    if x == 0.0:
        return '0'
    if abs(x) >= 100:
        return f'{x:.0f}'
    return f'{x:.{digits}g}'


def write_outputs(out_dir: str, name: str, markdown: str,
                  data: Dict[str, Any]) -> Tuple[str, str]:
    """Write ``name.md`` and ``name.json`` (atomically) and return their paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for ext, text in (('md', markdown.rstrip() + '\n'),
                      ('json', json.dumps(data, indent=2) + '\n')):
        path = os.path.join(out_dir, f'{name}.{ext}')
        tmp = path + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            fh.write(text)
        os.replace(tmp, path)
        paths.append(path)
    return paths[0], paths[1]


def md_header(title: str, command: str, info: Dict[str, Any]) -> str:
    """Return the markdown title block: command, machine and date."""
    stamp = datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')
    return (f'# {title}\n\nCommand: `{command}`  \nMachine: {machine_line(info)}  \n'
            f'Date: {stamp}\n')


def command_line(argv: Optional[Sequence[str]]) -> str:
    """Return the ``bench ...`` command as typed (``argv`` None: ``sys.argv``)."""
    args = list(sys.argv[1:] if argv is None else argv)
    return ' '.join(['bench'] + args)


class Progress:
    """
    done/total with an ETA: one updating line on a tty, plain lines otherwise.

    Plain lines come at most every ``every_s`` seconds, or, with ``every_fraction``, each time
    another such fraction of the total is done (and at the first and the last).
    """

    def __init__(self, label: str, total: int, stream=None, every_s: float = 5.0,
                 every_fraction: Optional[float] = None) -> None:
        self.label, self.total = label, total
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = 0
        self.every_s = every_s
        self.every_fraction = every_fraction
        self._last_plain = -1e9
        self._last_step = -1

    def update(self, done: int, note: str = '') -> None:
        """Report ``done`` of the total (plain lines at most every ``every_s`` s)."""
        self.done = done
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (self.total - done) if done else float('nan')
        eta_s = '?' if not math.isfinite(eta) else _duration(eta)
        line = (f'{self.label}: {done}/{self.total} done, {_duration(elapsed)} elapsed, '
                f'ETA {eta_s}' + (f'  [{note}]' if note else ''))
        if self.tty:
            print('\r' + line[:150].ljust(150), end='', file=self.stream, flush=True)
            return
        if self.every_fraction:
            step = int(done / max(1, self.total) / self.every_fraction + 1e-9)
            due = step != self._last_step
            self._last_step = step
        else:
            due = elapsed - self._last_plain >= self.every_s
        if done == self.total or done == 1 or due:
            self._last_plain = elapsed
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        """End the updating line (tty)."""
        if self.tty:
            print(file=self.stream, flush=True)


def pool_map(fn: Callable[[Any], Dict[str, Any]], jobs: Sequence[Any], n_jobs: int,
             prog: Progress, label: Callable[[Dict[str, Any]], str],
             done: int = 0) -> List[Dict[str, Any]]:
    """
    Run ``fn`` on every job on ``n_jobs`` processes (in this one if 1), in completion order.

    ``prog`` is advanced from ``done`` with ``label(row)`` as its note; returns the rows.
    """
    rows: List[Dict[str, Any]] = []
    if n_jobs == 1:
        for row in map(fn, jobs):
            rows.append(row)
            prog.update(done + len(rows), label(row))
        return rows
    ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
    with ctx.Pool(n_jobs) as pool:
        for row in pool.imap_unordered(fn, jobs):
            rows.append(row)
            prog.update(done + len(rows), label(row))
    return rows


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f'{s:.0f}s'
    m, sec = divmod(int(round(s)), 60)
    return f'{m}m{sec:02d}s'


class _Recorder:
    """
    A controller that records every (t, meas, ref, tau) it is stepped with.

    Implements :class:`~wmr_adp_control.controllers.interface.TrackingController` by
    forwarding to the wrapped controller.
    """

    def __init__(self, inner: TrackingController) -> None:
        self.inner = inner
        self.rows: List[Tuple] = []

    @property
    def params(self):
        return self.inner.params

    @property
    def status(self):
        return self.inner.status

    @property
    def critic(self):
        return self.inner.critic

    @property
    def needs_true_disturbance(self) -> bool:
        return self.inner.needs_true_disturbance

    @property
    def true_disturbance(self) -> Tuple[float, float]:
        return self.inner.true_disturbance

    @true_disturbance.setter
    def true_disturbance(self, value: Tuple[float, float]) -> None:
        self.inner.true_disturbance = value

    @property
    def measurement_noise(self):
        return self.inner.measurement_noise

    @measurement_noise.setter
    def measurement_noise(self, value) -> None:
        self.inner.measurement_noise = value

    @property
    def adapt(self) -> bool:
        return self.inner.adapt

    @adapt.setter
    def adapt(self, value: bool) -> None:
        self.inner.adapt = value

    def applied(self, tau) -> None:
        """Pass the applied torque on to the wrapped controller."""
        self.inner.applied(tau)

    def step(self, t, meas, ref):
        """Step the wrapped controller and record the call."""
        tau = self.inner.step(t, meas, ref)
        self.rows.append((t, meas, ref, tau))
        return tau

    def reset(self) -> None:
        """Reset the wrapped controller."""
        self.inner.reset()

    def restart(self, weights=None) -> None:
        """Restart the wrapped controller."""
        self.inner.restart(weights)

    def set_params(self, params) -> None:
        """Set the wrapped controller's parameters."""
        self.inner.set_params(params)


def record_replay(config: str, duration: float,
                  overrides: Sequence[str] = ()) -> Dict[str, Any]:
    """
    Record a closed-loop run's controller inputs, for replay.

    Returns ``{'rows': [(t, Measurement, Reference, tau)], 'd_true': [(d1, d2)],
    'scenario': Scenario}``; ``d_true`` is the lumped disturbance [m/s^2] the simulator
    logged at each step (what the oracle gets).
    """
    sc = load_scenario(config, list(overrides))
    rec = _Recorder(make_controller(sc.controller.params))
    out = run_closed_loop(sc, duration, controller=rec)
    i1, i2 = LOG_FIELDS.index('d_true_1'), LOG_FIELDS.index('d_true_2')
    d_true = [(float(r[i1]), float(r[i2])) for r in out['log']]
    return {'rows': rec.rows, 'd_true': d_true, 'scenario': sc}
