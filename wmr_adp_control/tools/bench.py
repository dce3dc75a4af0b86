"""
``bench``: accuracy, compute, offline-simulation and ROS benchmarks (DESIGN 11).

    bench [--out DIR] accuracy [--scenarios GLOB] [--methods M ...] [--duration S] [--jobs N]
    bench [--out DIR] compute  [--steps N] [--config FILE]
    bench [--out DIR] sim      [--duration S] [--rates HZ ...]
    bench [--out DIR] ros      [--duration S] [--realtime-duration S] [--pings N]
    bench [--out DIR] all      (every one above with its defaults; also ``bench`` alone)

Each subcommand prints its tables and writes ``DIR/<name>.md`` and ``DIR/<name>.json``
(default DIR: docs/bench). Timing on a shared machine is noisy: the figures and their
ratios are measured in one run and reported as they are; nothing here asserts on time.
"""
from __future__ import annotations

import argparse
import datetime
import fnmatch
import gc
import glob
import json
import math
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

__all__ = ['main', 'scenario_dir', 'record_replay', 'machine_info', 'percentiles',
           'accuracy', 'compute', 'sim', 'ros']

COMBINED = ('circle_combined', 'eight_combined')
FLOOR_M = 1e-6   # both errors below 1 um: the ratio compares round-off, not tracking

# -- shared helpers ---------------------------------------------------------------------------


def _source_config_dir() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', 'config'))


def config_dir() -> str:
    """config/ of the source tree, else share/wmr_adp_control/config of the install."""
    source = _source_config_dir()
    if os.path.isdir(source):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return os.path.join(get_package_share_directory('wmr_adp_control'), 'config')
    except Exception:  # noqa: BLE001 - no ament index: report the source layout
        return source


def scenario_dir() -> str:
    return os.path.join(config_dir(), 'scenarios')


def default_config() -> str:
    return os.path.join(config_dir(), 'wmr.yaml')


def scenario_files(pattern: str) -> List[str]:
    """Scenario YAML files matching ``pattern``: a path glob, or a glob on the names in scenarios/."""
    if os.sep in pattern or pattern.startswith('.'):
        files = glob.glob(pattern)
    else:
        files = [f for f in glob.glob(os.path.join(scenario_dir(), '*.yaml'))
                 if fnmatch.fnmatch(os.path.basename(f), pattern)
                 or fnmatch.fnmatch(os.path.splitext(os.path.basename(f))[0], pattern)]
    return sorted(files)


def machine_info() -> Dict[str, Any]:
    """What the figures were measured on."""
    import numpy as np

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
            'python': platform.python_version(), 'implementation': platform.python_implementation(),
            'numpy': np.__version__, 'load_average_1_5_15': _loadavg()}


def _loadavg() -> Optional[List[float]]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def machine_line(info: Dict[str, Any]) -> str:
    return (f"{info['cpu']} ({info['cpus']} CPUs), {info['platform']}, "
            f"{info['implementation']} {info['python']}, numpy {info['numpy']}; load average at start "
            f"{', '.join(str(v) for v in info.get('load_average_1_5_15') or [])}")


def percentiles(values: Sequence[float], qs: Sequence[float] = (50, 90, 99)) -> Dict[str, float]:
    """Nearest-rank percentiles plus mean, min and max."""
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


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]], align: Optional[str] = None) -> str:
    """A GitHub markdown table; ``align`` one of l/r per column (default: first l, others r)."""
    align = align or 'l' + 'r' * (len(header) - 1)
    sep = ['---:' if a == 'r' else ':---' for a in align]
    lines = ['| ' + ' | '.join(str(h) for h in header) + ' |', '|' + '|'.join(sep) + '|']
    for row in rows:
        lines.append('| ' + ' | '.join(str(c) for c in row) + ' |')
    return '\n'.join(lines)


def text_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """The same table for a terminal (aligned columns)."""
    cells = [[str(h) for h in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = []
    for k, r in enumerate(cells):
        lines.append('  '.join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
        if k == 0:
            lines.append('  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def _fmt(v: Any, digits: int = 3, scale: float = 1.0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '–'
    x = float(v) * scale
    if x == 0.0:
        return '0'
    if abs(x) >= 100:
        return f'{x:.0f}'
    return f'{x:.{digits}g}'


def write_outputs(out_dir: str, name: str, markdown: str, data: Dict[str, Any]) -> Tuple[str, str]:
    """Write ``name.md`` and ``name.json`` (atomically) and return their paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for ext, text in (('md', markdown.rstrip() + '\n'), ('json', json.dumps(data, indent=2) + '\n')):
        path = os.path.join(out_dir, f'{name}.{ext}')
        tmp = path + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            fh.write(text)
        os.replace(tmp, path)
        paths.append(path)
    return paths[0], paths[1]


def _header(title: str, command: str, info: Dict[str, Any]) -> str:
    stamp = datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')
    return (f'# {title}\n\nCommand: `{command}`  \nMachine: {machine_line(info)}  \nDate: {stamp}\n')


def _command(argv: Optional[Sequence[str]]) -> str:
    args = list(sys.argv[1:] if argv is None else argv)
    return ' '.join(['bench'] + args)


class Progress:
    """done/total with an ETA: one updating line on a tty, plain lines otherwise."""

    def __init__(self, label: str, total: int, stream=None, every_s: float = 5.0) -> None:
        self.label, self.total = label, total
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = 0
        self.every_s = every_s
        self._last_plain = -1e9

    def update(self, done: int, note: str = '') -> None:
        self.done = done
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (self.total - done) if done else float('nan')
        eta_s = '?' if not math.isfinite(eta) else _duration(eta)
        line = (f'{self.label}: {done}/{self.total} done, {_duration(elapsed)} elapsed, '
                f'ETA {eta_s}' + (f'  [{note}]' if note else ''))
        if self.tty:
            print('\r' + line[:150].ljust(150), end='', file=self.stream, flush=True)
        elif done == self.total or done == 1 or elapsed - self._last_plain >= self.every_s:
            self._last_plain = elapsed
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f'{s:.0f}s'
    m, sec = divmod(int(round(s)), 60)
    return f'{m}m{sec:02d}s'


class _Recorder:
    """Wraps a controller and records every (t, meas, ref, tau) it is stepped with."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.rows: List[Tuple] = []

    def step(self, t, meas, ref):
        tau = self.inner.step(t, meas, ref)
        self.rows.append((t, meas, ref, tau))
        return tau

    def __getattr__(self, name):
        return getattr(self.inner, name)


def record_replay(config: str, duration: float, overrides: Sequence[str] = ()) -> Dict[str, Any]:
    """
    A closed-loop run's controller inputs, for replay.

    Returns ``{'rows': [(t, Measurement, Reference, tau)], 'd_true': [(d1, d2)], 'scenario': Scenario}``;
    ``d_true`` is the lumped disturbance the simulator logged at each step (what the oracle gets).
    """
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.controllers.factory import make_controller

    sc = load_scenario(config, list(overrides))
    rec = _Recorder(make_controller(sc.controller.params))
    out = run_closed_loop(sc, duration, controller=rec)
    i1, i2 = LOG_FIELDS.index('d_true_1'), LOG_FIELDS.index('d_true_2')
    d_true = [(float(r[i1]), float(r[i2])) for r in out['log']]
    return {'rows': rec.rows, 'd_true': d_true, 'scenario': sc}


# -- accuracy ---------------------------------------------------------------------------------

ACCURACY_METRICS = (
    # key, title, unit scale, unit
    ('rms_control_point_error_m', 'RMS control-point error |x1|', 1e3, 'mm'),
    ('max_control_point_error_m', 'Max control-point error |x1|', 1e3, 'mm'),
    ('rms_position_error_m', 'RMS position error |p_d - M|', 1e3, 'mm'),
    ('max_position_error_m', 'Max position error |p_d - M|', 1e3, 'mm'),
    ('rms_heading_error_rad', 'RMS heading error', 180.0 / math.pi, 'deg'),
    ('max_heading_error_rad', 'Max heading error', 180.0 / math.pi, 'deg'),
    ('mean_abs_torque_Nm', 'Mean |torque| (control effort)', 1.0, 'N m'),
    ('critic_convergence_time_s', 'Critic convergence time (weights within 5 % of final)', 1.0, 's'),
    ('rms_d_hat_error', 'RMS disturbance-estimate error |d_hat - d|', 1.0, 'm/s^2'),
)

KEPT_KEYS = tuple(k for k, *_ in ACCURACY_METRICS) + (
    'critic_wstar_relative_error_final', 'critic_time_to_5pct_of_wstar_s', 'eval_window_s',
    'duration_s', 'samples_in_window', 'critic_weights_final')


def _accuracy_job(job: Tuple[str, str, Optional[float]]) -> Dict[str, Any]:
    """One (scenario, method) run in a worker process."""
    path, method, duration = job
    from wmr_adp_control.closed_loop import run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.tools.simulate import log_metrics

    overrides = [f'controller.method={method}']
    sc = load_scenario(path, overrides)
    d = sc.simulation.duration_s if duration is None else duration
    lo, hi = sc.simulation.eval_window_s
    if hi > d + 1e-9:   # a shortened run: evaluate its second half
        overrides.append(f'simulation.eval_window_s=[{d / 2.0!r}, {d!r}]')
        sc = load_scenario(path, overrides)
    wall0 = time.perf_counter()
    out = run_closed_loop(sc, d)
    wall = time.perf_counter() - wall0
    m = log_metrics(sc, out)
    row = {k: m.get(k) for k in KEPT_KEYS}
    row.update(scenario=os.path.splitext(os.path.basename(path))[0], method=method,
               simulated_s=d, wall_s=wall, steps=int(len(out['log'])),
               completed=bool(len(out['log']) == int(round(d * sc.controller.params.rate_hz))))
    return row


def _ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    if a is None or b is None or b == 0.0:
        return None
    return float(a) / float(b)


def accuracy(args, argv=None) -> Dict[str, Any]:
    from wmr_adp_control.controllers.params import METHODS

    files = scenario_files(args.scenarios)
    if not files:
        raise SystemExit(f'bench accuracy: no scenario matches {args.scenarios!r} in {scenario_dir()}')
    methods = list(args.methods or METHODS)
    jobs = [(f, m, args.duration) for f in files for m in methods]
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), len(jobs)))
    info = machine_info()
    prog = Progress('bench accuracy', len(jobs))
    results: List[Dict[str, Any]] = []
    wall0 = time.perf_counter()
    if n_jobs == 1:
        for k, job in enumerate(jobs, 1):
            results.append(_accuracy_job(job))
            prog.update(k, f"{results[-1]['scenario']}/{results[-1]['method']}")
    else:
        ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
        with ctx.Pool(n_jobs) as pool:
            for k, row in enumerate(pool.imap_unordered(_accuracy_job, jobs), 1):
                results.append(row)
                prog.update(k, f"{row['scenario']}/{row['method']}")
    prog.close()
    wall = time.perf_counter() - wall0
    scen = [os.path.splitext(os.path.basename(f))[0] for f in files]
    by = {(r['scenario'], r['method']): r for r in results}
    rows_sorted = [by[(s, m)] for s in scen for m in methods]

    tables_md, tables_txt = [], []
    for key, title, scale, unit in ACCURACY_METRICS:
        header = ['scenario'] + methods
        rows = [[s] + [_fmt(by[(s, m)].get(key), 3, scale) for m in methods] for s in scen]
        tables_md.append(f'### {title} [{unit}]\n\n' + md_table(header, rows))
        tables_txt.append(f'{title} [{unit}]\n' + text_table(header, rows))

    ratio_rows, ratios = [], {}
    if 'dob_adp' in methods:
        for s in scen:
            ref = by[(s, 'dob_adp')]['rms_control_point_error_m']
            entry = {o: _ratio(ref, by[(s, o)]['rms_control_point_error_m'])
                     for o in ('pid', 'backstepping', 'oracle') if o in methods}
            floor = {o: max(ref, by[(s, o)]['rms_control_point_error_m']) < FLOOR_M for o in entry}
            ratios[s] = entry
            ratio_rows.append([s + (' *' if s in COMBINED else '')]
                              + [_fmt(entry.get(o), 3) + (' †' if floor.get(o) else '')
                                 for o in ('pid', 'backstepping', 'oracle')])
    verdict = []
    for s in COMBINED:
        e = ratios.get(s)
        if not e:
            continue
        for o in ('pid', 'backstepping'):
            if e.get(o) is not None:
                verdict.append(f'{s}: dob_adp / {o} = {e[o]:.3f} '
                               f"({'meets' if e[o] <= 0.1 else 'misses'} the target <= 0.1, "
                               f'i.e. {1 / e[o]:.1f}x smaller)' if e[o] > 0 else f'{s}: dob_adp / {o} = 0')
        if e.get('oracle') is not None:
            verdict.append(f"{s}: dob_adp / oracle = {e['oracle']:.3f} (the gap observer lag leaves)")
    incomplete = [f"{r['scenario']}/{r['method']}" for r in rows_sorted if not r['completed']]
    cmd = _command(argv)
    dur_note = ('scenario durations (120 s) and evaluation windows (60-120 s)' if args.duration is None
                else f"{args.duration:g} s runs (evaluation window: second half unless the scenario's fits)")
    md = [_header('Accuracy: method x scenario', cmd, info),
          f'\nOffline closed loop (`run_closed_loop`, RK4 plant) of every method on every scenario, '
          f'{dur_note}; metrics from `tools.simulate.log_metrics`. {len(jobs)} runs on {n_jobs} '
          f'processes, {wall:.0f} s wall.\n']
    if ratio_rows:
        md.append("### Ratio of dob_adp's RMS control-point error to other methods'\n\n"
                  'Target for the combined scenarios (*): <= 0.1 against pid and backstepping; the ratio '
                  'to the oracle (true d instead of d_hat) is the gap observer lag leaves.\n\n'
                  + md_table(['scenario', 'dob_adp / pid', 'dob_adp / backstepping', 'dob_adp / oracle'],
                             ratio_rows) + '\n\n† both errors below 1 um (converged to round-off): the ratio '
                  'is not meaningful.\n\n' + '\n'.join(f'- {v}' for v in verdict) + '\n')
    md.extend(t + '\n' for t in tables_md)
    if incomplete:
        md.append('Runs stopped early (plant state went non-finite): ' + ', '.join(incomplete) + '\n')
    data = {'command': cmd, 'machine': info, 'wall_s': wall, 'processes': n_jobs,
            'duration_s': args.duration, 'methods': methods, 'scenarios': scen,
            'runs': rows_sorted, 'ratios_rms_control_point': ratios, 'verdict': verdict,
            'incomplete': incomplete}
    md_path, json_path = write_outputs(args.out, 'accuracy', '\n'.join(md), data)
    print('\n\n'.join(tables_txt[:1] + tables_txt[2:3] + tables_txt[4:5]))
    if ratio_rows:
        print("\nRatio of dob_adp's RMS control-point error (* = combined; † = both below 1 um)\n"
              + text_table(['scenario', '/pid', '/backstepping', '/oracle'], ratio_rows))
        print('\n'.join(verdict))
    if incomplete:
        print('stopped early:', ', '.join(incomplete))
    print(f'\n{len(jobs)} runs, {wall:.0f} s wall on {n_jobs} processes; wrote {md_path}, {json_path}')
    return data


# -- compute ----------------------------------------------------------------------------------


def _time_steps(step: Callable, rows: Sequence[Tuple], start: int, count: int, dt: float,
                before: Optional[Callable] = None) -> List[int]:
    """Wall time [ns] of ``step(t, meas, ref)`` for ``count`` replayed rows from ``start``."""
    pc = time.perf_counter_ns
    n = len(rows)
    times = [0] * count
    for i in range(count):
        k = start + i
        _, meas, ref, _ = rows[k % n]
        t = k * dt
        if before is not None:
            before(k % n)
        t0 = pc()
        step(t, meas, ref)
        times[i] = pc() - t0
    return times


def _timer_overhead(count: int = 20000) -> float:
    pc = time.perf_counter_ns
    ts = []
    for _ in range(count):
        t0 = pc()
        ts.append(pc() - t0)
    return percentiles(ts)['p50']


def compute(args, argv=None) -> Dict[str, Any]:
    from dataclasses import replace

    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.controllers.params import METHODS
    from wmr_adp_control.reference_numpy import NumpyDobAdp

    if args.steps < 1:
        raise SystemExit('bench compute: --steps must be >= 1')
    info = machine_info()
    config = args.config or default_config()
    replay_s = args.replay
    print(f'bench compute: recording a {replay_s:g} s closed-loop replay of {config} ...',
          file=sys.stderr, flush=True)
    rep = record_replay(config, replay_s)
    rows, d_true = rep['rows'], rep['d_true']
    cp = rep['scenario'].controller.params
    dt = 1.0 / cp.rate_hz
    other_law = 'gradient' if cp.critic.update_law == 'concurrent' else 'concurrent'

    def params(method: str, law: Optional[str] = None):
        crit = cp.critic if law is None else replace(cp.critic, update_law=law)
        return replace(cp, method=method, critic=crit)

    entries: List[Tuple[str, str, Any, Optional[Callable]]] = []
    for m in METHODS:
        ctrl = make_controller(params(m))
        before = None
        if ctrl.needs_true_disturbance:
            def before(k, c=ctrl):
                c.true_disturbance = d_true[k]
        entries.append((m, f'{m} ({cp.critic.update_law})' if m in ('dob_adp', 'adp', 'oracle') else m,
                        ctrl, before))
    entries.append(('dob_adp_' + other_law, f'dob_adp ({other_law})',
                    make_controller(params('dob_adp', other_law)), None))
    entries.append(('numpy_reference', f'numpy reference DOB+ADP ({cp.critic.update_law})',
                    NumpyDobAdp(params('dob_adp')), None))
    entries.append(('numpy_reference_' + other_law, f'numpy reference DOB+ADP ({other_law})',
                    NumpyDobAdp(params('dob_adp', other_law)), None))

    warm = min(args.warmup, len(rows))
    rounds = max(1, min(args.rounds, args.steps))
    per_round = [args.steps // rounds + (1 if r < args.steps % rounds else 0) for r in range(rounds)]
    samples: Dict[str, List[int]] = {key: [] for key, *_ in entries}
    cpu_ns: Dict[str, int] = {key: 0 for key, *_ in entries}
    for key, _, ctrl, before in entries:     # warm-up: first rows of the replay, untimed
        _time_steps(ctrl.step, rows, 0, warm, dt, before)
    gc.collect()
    prog = Progress('bench compute', rounds * len(entries))
    done = 0
    pos = {key: warm for key, *_ in entries}
    for r in range(rounds):                  # interleaved rounds: machine drift hits every method alike
        for key, label, ctrl, before in entries:
            c0 = time.thread_time_ns()
            samples[key].extend(_time_steps(ctrl.step, rows, pos[key], per_round[r], dt, before))
            cpu_ns[key] += time.thread_time_ns() - c0
            pos[key] += per_round[r]
            done += 1
            prog.update(done, label)
    prog.close()
    overhead_ns = _timer_overhead()
    results = {}
    split_rows = []
    for key, label, ctrl, _ in entries:
        st = percentiles([v / 1000.0 for v in samples[key]])
        st.update(label=label, steps=len(samples[key]), steps_per_s=1e6 / st['mean'] if st['mean'] else None,
                  cpu_mean=cpu_ns[key] / 1000.0 / len(samples[key]))
        every = getattr(ctrl, 'check_every', 0) or 0
        if every:   # the critic's Lyapunov check runs on step numbers divisible by `every`
            checked = [v / 1000.0 for i, v in enumerate(samples[key]) if (warm + i + 1) % every == 0]
            other = [v / 1000.0 for i, v in enumerate(samples[key]) if (warm + i + 1) % every != 0]
            st['safety_check_every'] = every
            st['with_safety_check'] = percentiles(checked) if checked else None
            st['without_safety_check'] = percentiles(other) if other else None
            if key == 'dob_adp' and checked and other:
                split_rows.append((label, every, st['without_safety_check'], st['with_safety_check']))
        results[key] = st
    law = cp.critic.update_law
    ratio = {law: results['numpy_reference']['p50'] / results['dob_adp']['p50'],
             other_law: results['numpy_reference_' + other_law]['p50'] / results['dob_adp_' + other_law]['p50']}
    p50 = results['dob_adp']['p50']
    verdict = [
        f"DOB+ADP ({law}) step p50 = {p50:.1f} us ({'meets' if p50 <= 20.0 else 'misses'} the target <= 20 us)",
        f'numpy reference / DOB+ADP ({law}) p50 = {ratio[law]:.1f}x '
        f"({'meets' if ratio[law] >= 5.0 else 'misses'} the target >= 5x)",
        f'numpy reference / DOB+ADP ({other_law}) p50 = {ratio[other_law]:.1f}x',
    ]
    header = ['controller', 'p50 [us]', 'p90 [us]', 'p99 [us]', 'mean [us]', 'max [us]', 'CPU mean [us]',
              'steps/s']
    trows = [[results[k]['label'], f"{results[k]['p50']:.1f}", f"{results[k]['p90']:.1f}",
              f"{results[k]['p99']:.1f}", f"{results[k]['mean']:.1f}", f"{results[k]['max']:.0f}",
              f"{results[k]['cpu_mean']:.1f}", f"{results[k]['steps_per_s']:.0f}"] for k, *_ in entries]
    for label, every, other, checked in split_rows:
        trows.append([f'{label}: the {every - 1} of {every} steps without the Lyapunov check',
                      f"{other['p50']:.1f}", f"{other['p90']:.1f}", f"{other['p99']:.1f}", f"{other['mean']:.1f}",
                      f"{other['max']:.0f}", '', ''])
        trows.append([f'{label}: the 1 of {every} steps with the Lyapunov check (numpy eig)',
                      f"{checked['p50']:.1f}", f"{checked['p90']:.1f}", f"{checked['p99']:.1f}",
                      f"{checked['mean']:.1f}", f"{checked['max']:.0f}", '', ''])
        verdict.append(f"DOB+ADP ({law}) without / with the critic's Lyapunov check: p50 {other['p50']:.1f} / "
                       f"{checked['p50']:.1f} us (the check runs every {every} steps, so it sets the p90 and p99)")
    cmd = _command(argv)
    note = (f'`ctrl.step(t, meas, ref)` timed with `time.perf_counter_ns` in-process, {args.steps} steps per '
            f'controller in {rounds} interleaved rounds after {warm} warm-up steps, along the inputs of a '
            f'{replay_s:g} s closed-loop run of `{os.path.basename(config)}` (cycled; controllers run open '
            f'loop on the replay). Timer overhead (back-to-back `perf_counter_ns`): {overhead_ns:.0f} ns, '
            f'included. The garbage collector is on, as in a node. CPU mean = thread CPU time per step over the '
            f'timed batches (includes the timer calls; insensitive to time the process spent descheduled '
            f'on a busy machine, unlike the wall-clock percentiles).')
    md = '\n'.join([_header('Compute: controller step time', cmd, info), '\n' + note + '\n',
                    md_table(header, trows), '', *(f'- {v}' for v in verdict)])
    data = {'command': cmd, 'machine': info, 'steps': args.steps, 'rounds': rounds, 'warmup': warm,
            'replay_s': replay_s, 'config': config, 'timer_overhead_ns': overhead_ns,
            'results_us': results, 'ratio_numpy_over_scalar_p50': ratio, 'verdict': verdict}
    md_path, json_path = write_outputs(args.out, 'compute', md, data)
    print(text_table(header, trows))
    print('\n'.join(verdict))
    print(f'timer overhead {overhead_ns:.0f} ns per measurement (included); wrote {md_path}, {json_path}')
    return data


# -- sim --------------------------------------------------------------------------------------


def _per_call_us(fn: Callable, inputs: Sequence[Tuple], repeat: int) -> float:
    """
    Least over ``repeat`` passes of the mean wall time [us] of ``fn(*args)`` over ``inputs``.

    The least pass is the cost with the least interference from the rest of the machine.
    """
    pc = time.perf_counter_ns
    means = []
    for _ in range(repeat):
        t0 = pc()
        for a in inputs:
            fn(*a)
        means.append((pc() - t0) / 1000.0 / len(inputs))
    return float(min(means))


def sim(args, argv=None) -> Dict[str, Any]:
    from wmr_adp_control.closed_loop import run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.tracking import lumped_disturbance
    from wmr_adp_control.trajectories import reference
    from wmr_sim.integrator import rk4_step
    from wmr_sim.disturbance import disturbance_torque
    from wmr_sim.model import derivative, evaluate
    from wmr_sim.slip import evaluate_slip

    info = machine_info()
    config = args.config or default_config()
    runs = []
    prog = Progress('bench sim', len(args.rates) + 1)
    for k, rate in enumerate(args.rates, 1):
        sc = load_scenario(config, [f'plant.integration_rate_hz={rate!r}'])
        dt = 1.0 / sc.controller.params.rate_hz
        sub = sc.plant.substeps(dt)
        t0, c0 = time.perf_counter(), time.process_time()
        run_closed_loop(sc, args.duration)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        runs.append({'integration_rate_hz': rate, 'substeps': sub, 'derivatives_per_control_step': 4 * sub,
                     'simulated_s': args.duration, 'wall_s': wall, 'real_time_factor': args.duration / wall,
                     'cpu_s': cpu, 'real_time_factor_cpu': args.duration / cpu if cpu > 0 else None,
                     'us_per_control_step': wall / (args.duration / dt) * 1e6,
                     'cpu_us_per_control_step': cpu / (args.duration / dt) * 1e6})
        prog.update(k, f'{rate:g} Hz: {args.duration / wall:.0f}x')

    # Component costs along a replay of the default scenario.
    rep = record_replay(config, min(args.duration, 20.0))
    sc = rep['scenario']
    plant = sc.plant.params
    cp = sc.controller.params
    tp = sc.trajectory.params
    rows = rep['rows']
    states = [(m.x, m.y, m.psi, 0.0, 0.0, m.w_R, m.w_L) for _, m, _, _ in rows]
    calls_t = [(t, s, tau, plant) for (t, _, _, tau), s in zip(rows, states)]
    h = 1.0 / sc.plant.integration_rate_hz
    rb = plant.robot
    evs = [evaluate(t, s, tau, plant) for t, s, tau, _ in calls_t]
    ctrl = make_controller(cp)
    comps = {
        'derivative': (derivative, calls_t),
        'evaluate': (evaluate, calls_t),
        'rk4_step': (lambda t, s, tau, p: rk4_step(t, s, tau, h, p), calls_t),
        'slip_model': (evaluate_slip, [(t, s[0], s[1], s[2], s[5], s[6], rb.r, rb.b, plant.slip)
                                       for t, s, _, _ in calls_t]),
        'disturbance': (disturbance_torque, [(t, plant.disturbance) for t, *_ in calls_t]),
        'reference': (lambda t: reference(t, tp), [(r[0],) for r in rows]),
        'lumped_disturbance': (
            lambda m, ev, tau, ref: lumped_disturbance(m.x, m.y, m.psi, ev.chi, ev.eta_dot, ev.omega,
                                                       ev.chi_dot, ev.eta_ddot, ev.omega_dot, tau, ref,
                                                       cp.tracking),
            [(m, ev, tau, ref) for (_, m, ref, tau), ev in zip(rows, evs)]),
        'controller_step_dob_adp': (ctrl.step, [(t, m, ref) for t, m, ref, _ in rows]),
    }
    loop_s = 2.0
    loop_steps = int(round(loop_s * cp.rate_hz))
    comps['closed_loop_control_step'] = (lambda: run_closed_loop(sc, loop_s), [()])
    best = {k: float('inf') for k in comps}
    for _ in range(args.repeat):        # interleaved passes, least per component
        for k, (fn, inputs) in comps.items():
            best[k] = min(best[k], _per_call_us(fn, inputs, 1))
    best['closed_loop_control_step'] /= loop_steps
    c_deriv, c_eval, c_rk4 = best['derivative'], best['evaluate'], best['rk4_step']
    c_slip, c_dist, c_ref = best['slip_model'], best['disturbance'], best['reference']
    c_lump, c_ctrl = best['lumped_disturbance'], best['controller_step_dob_adp']
    prog.update(len(args.rates) + 1, 'component costs')
    prog.close()
    default_rate = sc.plant.integration_rate_hz
    sub = sc.plant.substeps(1.0 / cp.rate_hz)
    default_run = next((r for r in runs if r['integration_rate_hz'] == default_rate), None)
    per_step = best['closed_loop_control_step']
    comp = [  # name, calls per control step, us per call
        ('plant derivative (in RK4)', 4 * sub, c_deriv),
        ('RK4 bookkeeping (tuples, zip)', sub, c_rk4 - 4 * c_deriv),
        ('evaluate() for measurement + logging', 2, c_eval),
        ('controller step (dob_adp)', 1, c_ctrl),
        ('lumped disturbance (evaluation only)', 1, c_lump),
        ('reference(t)', 1, c_ref),
    ]
    accounted = sum(n * c for _, n, c in comp)
    crows = [[name, n, f'{c:.2f}', f'{n * c:.1f}',
              f'{100 * n * c / per_step:.0f} %' if per_step else '–'] for name, n, c in comp]
    if per_step:
        crows.append(['rest (log row, finiteness check, loop; < 0 = timing noise)', 1, '–',
                      f'{per_step - accounted:.1f}', f'{100 * (per_step - accounted) / per_step:.0f} %'])
        crows.append([f'total: one control step of run_closed_loop ({loop_s:g} s runs)', '', '',
                      f'{per_step:.1f}', '100 %'])
    budget_300 = 1e6 / cp.rate_hz / 300.0
    plant_part = 4 * sub * c_deriv + sub * (c_rk4 - 4 * c_deriv)
    rtf_plant_only = 1e6 / cp.rate_hz / plant_part
    fastest = max(runs, key=lambda r: r['real_time_factor']) if runs else None
    d_rtf = default_run['real_time_factor'] if default_run else float('nan')
    d_cpu = (default_run or {}).get('real_time_factor_cpu') or float('nan')
    verdict = [
        f'real-time factor at the default {default_rate:g} Hz RK4: {d_rtf:.0f}x wall, {d_cpu:.0f}x CPU '
        f"({'meets' if max(d_rtf, d_cpu) >= 300 else 'misses'} the target >= 300x)",
        f'at 300x one 10 ms control period may cost {budget_300:.1f} us; the plant alone costs '
        f'{plant_part:.0f} us ({4 * sub} derivatives x {c_deriv:.2f} us + RK4 bookkeeping), so the RK4 '
        f'plant at {default_rate:g} Hz caps the factor at {rtf_plant_only:.0f}x even with a free controller',
        f'one derivative = {c_deriv:.2f} us, of which the slip model {c_slip:.2f} us (floor patch: 3 contact '
        f'points x 4 logistic edges + the time window) and the disturbance {c_dist:.2f} us; the rest is the '
        f'2x2 solve and tuple building in pure Python',
    ]
    if fastest is not None:
        verdict.append(f"fastest: {fastest['integration_rate_hz']:g} Hz RK4 ({fastest['substeps']} substep(s)) "
                       f"at {fastest['real_time_factor']:.0f}x")
    header = ['RK4 rate [Hz]', 'substeps / 10 ms', 'derivatives / step', 'sim s', 'wall s', 'real-time factor',
              'us / control step', 'CPU s', 'real-time factor (CPU)']
    rrows = [[f"{r['integration_rate_hz']:g}", r['substeps'], r['derivatives_per_control_step'],
              f"{r['simulated_s']:g}", f"{r['wall_s']:.2f}", f"{r['real_time_factor']:.0f}x",
              f"{r['us_per_control_step']:.0f}", f"{r['cpu_s']:.2f}",
              f"{r['real_time_factor_cpu']:.0f}x" if r['real_time_factor_cpu'] else '–'] for r in runs]
    cheader = ['component', 'calls / control step', 'us / call', 'us / control step',
               f'share at {default_rate:g} Hz']
    cmd = _command(argv)
    md = '\n'.join([
        _header('Offline simulation speed', cmd, info),
        f'\n`run_closed_loop` on `{os.path.basename(config)}` ({cp.method}, control at {cp.rate_hz:g} Hz, '
        f'full run log kept) for {args.duration:g} simulated seconds per RK4 rate; real-time factor = '
        'simulated seconds per wall second.\n',
        md_table(header, rrows), '',
        f'Cost per control step at {default_rate:g} Hz: each component timed in-process along a replay of the '
        f'same scenario, and the whole loop as short `run_closed_loop` runs, in {args.repeat} interleaved passes; '
        f"the least pass of each is shown (the machine's speed drifts between passes):\n",
        md_table(cheader, crows), '', *(f'- {v}' for v in verdict)])
    data = {'command': cmd, 'machine': info, 'config': config, 'runs': runs,
            'components_us_per_call': best,
            'us_per_control_step_default_rate': per_step, 'budget_us_at_300x': budget_300,
            'rtf_cap_plant_only_default_rate': rtf_plant_only, 'verdict': verdict}
    md_path, json_path = write_outputs(args.out, 'sim', md, data)
    print(text_table(header, rrows))
    print()
    print(text_table(cheader, crows))
    print('\n'.join(verdict))
    print(f'wrote {md_path}, {json_path}')
    return data


# -- ros --------------------------------------------------------------------------------------

NODE_MODULES = ('wmr_sim.plant_node', 'wmr_adp_control.ros.trajectory_node',
                'wmr_adp_control.ros.controller_node')
PING_TOPIC, PONG_TOPIC = 'bench_ping', 'bench_pong'


def ros_environment() -> Dict[str, str]:
    """The environment for ROS processes: localhost discovery and a private domain unless set."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 101)   # 101..200, not tests' 1..100
    return env


def nodes_available() -> Tuple[bool, str]:
    """Whether the plant, trajectory and controller nodes exist (importable modules)."""
    import importlib.util

    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        return False, f'rclpy is not importable ({exc})'
    missing = [m for m in NODE_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        return False, 'missing ' + ', '.join(missing)
    return True, ''


def _pong_main() -> int:
    """Echo process of the ping-pong: republish every message of PING_TOPIC on PONG_TOPIC."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node('bench_pong')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, PONG_TOPIC, qos)
    node.create_subscription(Float64MultiArray, PING_TOPIC, pub.publish, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - SIGINT / context shut down: leave quietly
        pass
    finally:
        try:
            node.destroy_node()
            rclpy.try_shutdown()
        except Exception:  # noqa: BLE001
            pass
    return 0


def _ping_main(count: int, warmup: int, timeout_s: float) -> int:
    """Ping process: ``count`` sequential round trips; prints one JSON line of RTTs [us]."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node('bench_ping')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, PING_TOPIC, qos)
    got: List[float] = []
    node.create_subscription(Float64MultiArray, PONG_TOPIC, lambda m: got.append(m.data[0]), qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    result: Dict[str, Any] = {}
    try:
        deadline = time.monotonic() + timeout_s
        while (pub.get_subscription_count() == 0 or node.count_publishers(PONG_TOPIC) == 0) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        msg = Float64MultiArray()
        # [seq, stamp, then the payload size of a command + a little]
        msg.data = [0.0] * 4
        rtts: List[float] = []
        lost = 0
        k = 0
        # Discovery done does not mean the echo path is matched both ways: resend until one comes back.
        while not got and time.monotonic() < deadline:
            msg.data[0] = -1.0
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.05)
        got.clear()
        t_start = time.perf_counter()
        while k < warmup + count and time.monotonic() < deadline + 60.0:
            seq = float(k)
            msg.data[0] = seq
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            wait_until = time.monotonic() + 1.0
            while not (got and got[-1] == seq) and time.monotonic() < wait_until:
                ex.spin_once(timeout_sec=0.5)
            t1 = time.perf_counter_ns()
            if got and got[-1] == seq:
                if k >= warmup:
                    rtts.append((t1 - t0) / 1000.0)
            else:
                lost += 1
            got.clear()
            k += 1
            if k == warmup:
                t_start = time.perf_counter()
        wall = time.perf_counter() - t_start
        result = {'round_trips': len(rtts), 'lost': lost, 'wall_s': wall,
                  'round_trips_per_s': len(rtts) / wall if wall > 0 else None,
                  'rtt_us': percentiles(rtts) if rtts else None}
    finally:
        print(json.dumps(result), flush=True)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if result.get('round_trips') else 1


class _Procs:
    """Child processes started by this bench, each in its own process group; all ended on exit."""

    def __init__(self) -> None:
        self.procs: List[Any] = []

    def start(self, cmd: Sequence[str], env: Dict[str, str], **kw):
        import subprocess

        p = subprocess.Popen(list(cmd), env=env, start_new_session=True, **kw)
        self.procs.append(p)
        return p

    def stop_all(self, grace_s: float = 5.0) -> None:
        import signal

        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - still running: kill its group
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        self.procs.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()


def ping_pong(count: int, env: Dict[str, str], timeout_s: float = 30.0) -> Dict[str, Any]:
    """Bare rclpy ping-pong between two processes (the echo and the pinger)."""
    import subprocess

    me = [sys.executable, '-m', 'wmr_adp_control.tools.bench']
    with _Procs() as procs:
        procs.start(me + ['_pong'], env, stdout=subprocess.DEVNULL)
        ping = procs.start(me + ['_ping', '--count', str(count), '--timeout', str(timeout_s)], env,
                           stdout=subprocess.PIPE, text=True)
        out, _ = ping.communicate(timeout=timeout_s + 120.0)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    return json.loads(lines[-1]) if lines else {}


def _executables() -> Tuple[Optional[Dict[str, str]], str]:
    """Installed plant, trajectory and controller executables (ament index), or why not."""
    try:
        from ament_index_python.packages import get_package_prefix

        prefix = get_package_prefix('wmr_adp_control')
    except Exception as exc:  # noqa: BLE001 - not installed / no ament index
        return None, f'wmr_adp_control is not in the ament index ({exc}); run `make build`'
    exes = {n: os.path.join(prefix, 'lib', 'wmr_adp_control', n) for n in ('plant', 'trajectory', 'controller')}
    missing = [p for p in exes.values() if not os.access(p, os.X_OK)]
    if missing:
        return None, 'not installed: ' + ', '.join(missing)
    return exes, ''


def _probe_main(duration: float, wall_limit: float, reliable: bool = False) -> int:
    """
    Observer of the graph; prints one JSON line of what it saw.

    Records, from the middleware's message info (system clock, ns, the same on one host), the
    source (publish) and reception timestamps of ``odom`` and of the command, and the sim time
    of ``/clock``, so the figures do not depend on how quickly this process ran its callbacks.
    Stops when ``/clock`` (lockstep) or the wall clock (real time, no ``/clock``) has advanced
    ``duration`` s since the first command, or after ``wall_limit`` s.
    """
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock as ClockMsg
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node('bench_probe')
    odom: List[Tuple[int, int, float]] = []
    cmds: List[Tuple[int, int]] = []
    clock: List[Tuple[int, int, float]] = []
    # Reliable in lockstep (every sample counts; the graph's publishers are reliable there), best
    # effort in real time (matches either kind of publisher).
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE if reliable
                     else ReliabilityPolicy.BEST_EFFORT)

    def on_odom(m, info):
        odom.append((info['source_timestamp'], info['received_timestamp'],
                     m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec))

    def on_cmd(m, info):
        cmds.append((info['source_timestamp'], info['received_timestamp']))

    def on_clock(m, info):
        clock.append((info['source_timestamp'], info['received_timestamp'], m.clock.sec + 1e-9 * m.clock.nanosec))

    node.create_subscription(Odometry, 'odom', on_odom, qos)
    node.create_subscription(Float64MultiArray, 'wheel_effort_controller/commands', on_cmd, qos)
    node.create_subscription(ClockMsg, '/clock', on_clock, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + wall_limit
    first_cmd_wall = None
    try:
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
            if cmds and first_cmd_wall is None:
                first_cmd_wall = time.monotonic()
            if first_cmd_wall is not None:
                if clock and clock[-1][2] - clock[0][2] >= duration:
                    break
                if not clock and time.monotonic() - first_cmd_wall >= duration:
                    break
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({'odom': odom, 'commands': cmds, 'clock': clock}), flush=True)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def lockstep_statistics(odom: Sequence[Sequence[float]], cmds: Sequence[Sequence[int]],
                        clock: Sequence[Sequence[float]], period_s: float) -> Dict[str, Any]:
    """
    Lockstep loop figures from the probe's records.

    ``odom``: (source ns, received ns, stamp s); ``cmds``: (source ns, received ns); ``clock``:
    (source ns, received ns, sim s). Each state is paired with the first command published after
    it and before the next state. Round trip = state published -> command received (at the probe,
    a subscriber on the same host like the plant); controller turnaround = state published ->
    command published. A state without a command before the next one is a step the controller missed.
    """
    import bisect

    res: Dict[str, Any] = {'states': len(odom), 'commands': len(cmds)}
    odom = sorted(odom)
    cmds = sorted(cmds)
    src = [c[0] for c in cmds]
    rtts, turn, missed = [], [], 0
    for i, o in enumerate(odom):
        nxt = odom[i + 1][0] if i + 1 < len(odom) else None
        j = bisect.bisect_left(src, o[0])
        if j < len(cmds) and (nxt is None or cmds[j][0] < nxt):
            rtts.append((cmds[j][1] - o[0]) / 1000.0)
            turn.append((cmds[j][0] - o[0]) / 1000.0)
        elif nxt is not None:
            missed += 1
    res['round_trip_us'] = percentiles(rtts) if rtts else None
    res['controller_turnaround_us'] = percentiles(turn) if turn else None
    res['states_without_command'] = missed
    if len(odom) > 1:
        res['step_wall_us'] = percentiles([(b[0] - a[0]) / 1000.0 for a, b in zip(odom, odom[1:])])
    if len(clock) > 1:
        clock = sorted(clock)
        sim = clock[-1][2] - clock[0][2]
        wall = (clock[-1][0] - clock[0][0]) / 1e9
        res['simulated_s'], res['wall_s'] = sim, wall
        res['real_time_factor'] = sim / wall if wall > 0 else None
    return res


def realtime_statistics(odom: Sequence[Sequence[float]], cmds: Sequence[Sequence[int]],
                        period_s: float, skip_s: float = 0.0) -> Dict[str, Any]:
    """
    Real-time loop figures: free-running plant and controller timers at ``1/period_s``.

    Command latency = command received - publication of the newest state before the command
    (the age of the freshest state when the command lands). A deadline miss is an interval
    between successive publications longer than 1.5 periods (states: plant; commands: controller).
    The first ``skip_s`` seconds after the first state (start-up) are left out.
    """
    import bisect

    odom = sorted(odom)
    cmds = sorted(cmds)
    if odom and skip_s > 0.0:
        t0 = odom[0][0] + int(skip_s * 1e9)
        odom = [o for o in odom if o[0] >= t0]
        cmds = [c for c in cmds if c[0] >= t0]
    res: Dict[str, Any] = {'states': len(odom), 'commands': len(cmds), 'period_s': period_s}
    o_src = [o[0] for o in odom]
    lat = []
    for c_src, c_recv in cmds:
        j = bisect.bisect_right(o_src, c_src) - 1
        if j >= 0:
            lat.append((c_recv - o_src[j]) / 1000.0)
    res['command_latency_us'] = percentiles(lat) if lat else None
    for name, series in (('state', o_src), ('command', [c[0] for c in cmds])):
        if len(series) > 1:
            gaps = [(b - a) / 1e6 for a, b in zip(series, series[1:])]
            res[f'{name}_interval_ms'] = percentiles(gaps)
            res[f'{name}_deadline_misses'] = sum(1 for g in gaps if g > 1.5 * period_s * 1e3)
            res[f'{name}_rate_hz'] = (len(series) - 1) / ((series[-1] - series[0]) / 1e9)
        else:
            res[f'{name}_deadline_misses'] = None
    return res


def ros(args, argv=None) -> Dict[str, Any]:
    info = machine_info()
    env = ros_environment()
    cmd = _command(argv)
    data: Dict[str, Any] = {'command': cmd, 'machine': info,
                            'ROS_DOMAIN_ID': env['ROS_DOMAIN_ID'],
                            'ROS_AUTOMATIC_DISCOVERY_RANGE': env['ROS_AUTOMATIC_DISCOVERY_RANGE']}
    ok, why = nodes_available()
    exes = None
    if ok:
        exes, why = _executables()
        ok = exes is not None
    if not ok:
        print(f'skipped: nodes not available ({why})')
        data.update(skipped='nodes not available', reason=why)
        md = [_header('ROS graph', cmd, info), f'\nskipped: nodes not available ({why})\n']
        try:
            import rclpy  # noqa: F401
        except ImportError:
            pp = None
        else:   # the middleware baseline is still worth having
            print(f'bench ros: bare rclpy ping-pong ({args.pings} round trips) ...', file=sys.stderr, flush=True)
            pp = ping_pong(args.pings, env)
            data['ping_pong'] = pp
            r = pp.get('rtt_us') or {}
            line = (f"bare rclpy ping-pong between two processes: {pp.get('round_trips', 0)} round trips, "
                    f"p50 {_fmt(r.get('p50'))} us, p99 {_fmt(r.get('p99'))} us, "
                    f"{pp.get('round_trips_per_s') or 0:.0f} round trips/s")
            print(line)
            md.append(f'Measured anyway: {line}.\n')
        write_outputs(args.out, 'ros', '\n'.join(md), data)
        return data
    return _ros_graph(args, env, exes, data, info, cmd)


def _run_graph(exes: Dict[str, str], config: str, env: Dict[str, str], extra: Sequence[str],
               duration: float, wall_limit: float, log_dir: str, tag: str, reliable: bool) -> Dict[str, Any]:
    """Start the probe, then plant, trajectory and controller; return the probe's records."""
    import subprocess

    me = [sys.executable, '-m', 'wmr_adp_control.tools.bench']
    with _Procs() as procs:
        probe = procs.start(me + ['_probe', '--duration', str(duration), '--wall-limit', str(wall_limit)]
                            + (['--reliable'] if reliable else []), env, stdout=subprocess.PIPE, text=True)
        time.sleep(1.0)    # the probe subscribes before the plant publishes step 0
        for name in ('trajectory', 'controller', 'plant'):
            log = open(os.path.join(log_dir, f'{tag}_{name}.log'), 'w', encoding='utf-8')
            procs.start([exes[name], '--ros-args', '--params-file', config, *extra], env,
                        stdout=log, stderr=subprocess.STDOUT)
            log.close()
        out, _ = probe.communicate(timeout=wall_limit + 60.0)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    return json.loads(lines[-1]) if lines else {'odom': [], 'commands': [], 'clock': []}


def _ros_graph(args, env, exes, data, info, cmd) -> Dict[str, Any]:
    config = args.config or default_config()
    import tempfile

    log_dir = tempfile.mkdtemp(prefix='bench_ros_')
    print(f'bench ros: node logs in {log_dir}', file=sys.stderr, flush=True)
    from wmr_adp_control.config import load_scenario

    period = 1.0 / load_scenario(config).controller.params.rate_hz
    print(f'bench ros: ping-pong ({args.pings} round trips) ...', file=sys.stderr, flush=True)
    pp = ping_pong(args.pings, env)
    print(f'bench ros: lockstep graph, {args.duration:g} simulated s ...', file=sys.stderr, flush=True)
    rec = _run_graph(exes, config, env, [], args.duration, args.duration * 20 + 60, log_dir, 'lockstep',
                     reliable=True)
    lock = lockstep_statistics(rec['odom'], rec['commands'], rec['clock'], period)
    try:   # the plant logs each step it had to take without a command (throttled: a lower bound)
        with open(os.path.join(log_dir, 'lockstep_plant.log'), encoding='utf-8', errors='replace') as fh:
            lock['plant_timeout_warnings'] = sum(1 for ln in fh if 'no command for t' in ln)
    except OSError:
        lock['plant_timeout_warnings'] = None
    print(f'bench ros: real-time graph at 100 Hz, {args.realtime_duration:g} s ...', file=sys.stderr, flush=True)
    rt_extra = ['-p', 'lockstep:=false', '-p', 'use_sim_time:=false']
    rec = _run_graph(exes, config, env, rt_extra, args.realtime_duration + 1.0, args.realtime_duration + 60,
                     log_dir, 'realtime', reliable=False)
    rt = realtime_statistics(rec['odom'], rec['commands'], period, skip_s=1.0)
    data.update(config=config, ping_pong=pp, lockstep=lock, realtime=rt)

    def p(d, k):
        return _fmt(d[k]) if d and d.get(k) is not None else '–'

    header = ['measurement', 'p50 [us]', 'p99 [us]', 'other']
    ppr = pp.get('rtt_us') or {}
    lr, lt, ls = (lock.get(k) or {} for k in ('round_trip_us', 'controller_turnaround_us', 'step_wall_us'))
    rr = rt.get('command_latency_us') or {}
    rows = [
        ['bare rclpy ping-pong (2 processes): publish -> echo received', p(ppr, 'p50'), p(ppr, 'p99'),
         f"{pp.get('round_trips_per_s') or 0:.0f} round trips/s, {pp.get('round_trips', 0)} round trips"],
        ['lockstep: state published -> command received', p(lr, 'p50'), p(lr, 'p99'),
         f"{lock.get('states', 0)} states seen; {lock.get('states_without_command', '–')} without a command seen "
         f"by the probe (plant timeout warnings: {lock.get('plant_timeout_warnings', '–')})"],
        ['lockstep: state published -> command published', p(lt, 'p50'), p(lt, 'p99'),
         'trajectory hop + controller step + publishes'],
        ['lockstep: one step (state to next state)', p(ls, 'p50'), p(ls, 'p99'),
         f"real-time factor {lock.get('real_time_factor') or 0:.2f}x over {lock.get('simulated_s') or 0:.1f} "
         'simulated s'],
        [f'real time {1 / period:g} Hz: command latency (state published -> command received)',
         p(rr, 'p50'), p(rr, 'p99'),
         f"deadline misses (interval > 1.5 periods): {rt.get('state_deadline_misses', '–')} of "
         f"{rt.get('states', 0)} states, {rt.get('command_deadline_misses', '–')} of {rt.get('commands', 0)} "
         f'commands over {args.realtime_duration:g} s'],
    ]
    ratio = (lr.get('p50') / ppr['p50']) if lr.get('p50') and ppr.get('p50') else None
    verdict = [f"lockstep real-time factor {lock.get('real_time_factor') or 0:.2f}x",
               f'lockstep round trip p50 / ping-pong p50 = {ratio:.1f}' if ratio else 'no round trips measured',
               f"real time: {rt.get('state_deadline_misses', '–')} plant and {rt.get('command_deadline_misses', '–')} "
               f"controller deadline misses; command latency p50 {p(rr, 'p50')} us, p99 {p(rr, 'p99')} us"]
    md = '\n'.join([_header('ROS graph', cmd, info),
                    f'\nInstalled plant, trajectory and controller executables with `{os.path.basename(config)}`, '
                    f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, ROS_AUTOMATIC_DISCOVERY_RANGE="
                    f"{env['ROS_AUTOMATIC_DISCOVERY_RANGE']}. A probe process subscribes `odom`, the command and "
                    "`/clock` and keeps the middleware's source (publish) and reception timestamps, so its own "
                    'callback delays do not enter the figures (on a busy machine it can still miss samples '
                    'a reliable writer drops from its history before the probe acknowledges them; pairs it '
                    'did not see are left out). Lockstep run: '
                    f'{args.duration:g} simulated s; real-time run: plant and controller timers at '
                    f'{1 / period:g} Hz (`lockstep:=false`, `use_sim_time:=false`), the first second after the first '
                    'state left out.\n',
                    md_table(header, rows, 'lrrl'), '', *(f'- {v}' for v in verdict)])
    data['verdict'] = verdict
    md_path, json_path = write_outputs(args.out, 'ros', md, data)
    print(text_table(header, rows))
    print('\n'.join(verdict))
    print(f'wrote {md_path}, {json_path}')
    return data


# -- command line -----------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    from wmr_adp_control.controllers.params import METHODS

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--out', default=argparse.SUPPRESS, help='output directory (default docs/bench)')
    ap = argparse.ArgumentParser(prog='bench', description=__doc__.strip().split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog='\n\n'.join(__doc__.strip().split('\n\n')[1:]))
    ap.add_argument('--out', default='docs/bench', help='output directory (default docs/bench)')
    sub = ap.add_subparsers(dest='command')
    a = sub.add_parser('accuracy', parents=[common], help='tracking accuracy: every method x scenario')
    a.add_argument('--scenarios', default='*', metavar='GLOB',
                   help='scenario names or a path glob (default: all of config/scenarios)')
    a.add_argument('--methods', nargs='+', choices=METHODS, default=None, help='default: all')
    a.add_argument('--duration', type=float, default=None, help="simulated seconds (default: the scenario's)")
    a.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    c = sub.add_parser('compute', parents=[common], help='controller step time p50/p99')
    c.add_argument('--steps', type=int, default=20000, help='timed steps per controller (default 20000)')
    c.add_argument('--config', default=None, help='scenario of the replay (default config/wmr.yaml)')
    c.add_argument('--replay', type=float, default=30.0, help='simulated seconds of the replay')
    c.add_argument('--rounds', type=int, default=4, help='interleaved rounds')
    c.add_argument('--warmup', type=int, default=500, help='untimed steps first')
    s = sub.add_parser('sim', parents=[common], help='offline simulation real-time factor')
    s.add_argument('--duration', type=float, default=30.0, help='simulated seconds per rate')
    s.add_argument('--rates', type=float, nargs='+', default=[100.0, 500.0, 1000.0], help='RK4 rates [Hz]')
    s.add_argument('--config', default=None, help='scenario (default config/wmr.yaml)')
    s.add_argument('--repeat', type=int, default=7, help='interleaved passes of the component timing')
    r = sub.add_parser('ros', parents=[common], help='ROS graph: lockstep and real-time loops, ping-pong')
    r.add_argument('--duration', type=float, default=30.0, help='simulated seconds of the lockstep run')
    r.add_argument('--realtime-duration', type=float, default=60.0, help='seconds of the 100 Hz real-time run')
    r.add_argument('--pings', type=int, default=4000, help='ping-pong round trips')
    r.add_argument('--config', default=None, help='scenario (default config/wmr.yaml)')
    sub.add_parser('all', parents=[common], help='every benchmark with its defaults')
    hp = sub.add_parser('_pong', help=argparse.SUPPRESS)
    hp.set_defaults(hidden=True)
    pi = sub.add_parser('_ping', help=argparse.SUPPRESS)
    pi.add_argument('--count', type=int, default=4000)
    pi.add_argument('--warmup', type=int, default=200)
    pi.add_argument('--timeout', type=float, default=30.0)
    pr = sub.add_parser('_probe', help=argparse.SUPPRESS)
    pr.add_argument('--duration', type=float, default=30.0)
    pr.add_argument('--wall-limit', type=float, default=600.0)
    pr.add_argument('--reliable', action='store_true')
    return ap


def main(argv: Optional[List[str]] = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    command = args.command or 'all'
    if command == '_pong':
        return _pong_main()
    if command == '_ping':
        return _ping_main(args.count, args.warmup, args.timeout)
    if command == '_probe':
        return _probe_main(args.duration, args.wall_limit, args.reliable)
    try:
        if command == 'all':
            for name in ('compute', 'sim', 'accuracy', 'ros'):
                sub_args = ap.parse_args(['--out', args.out, name])
                print(f'\n== bench {name} ==', flush=True)
                {'accuracy': accuracy, 'compute': compute, 'sim': sim, 'ros': ros}[name](
                    sub_args, [name] if argv is None else list(argv) + [name])
            return 0
        {'accuracy': accuracy, 'compute': compute, 'sim': sim, 'ros': ros}[command](args, argv)
    except KeyboardInterrupt:
        print('\nbench: interrupted', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
