"""
``bench compute``: controller step time (DESIGN 11).

Every method's ``ctrl.step(t, meas, ref)``, the DOB + ADP step under the other critic law,
and the numpy reference of DOB + ADP, timed in-process [us] along the recorded inputs of a
closed-loop run (controllers run open loop on the replay), in interleaved rounds. Writes
``compute.md`` and ``compute.json``: percentiles, thread CPU time per step, steps per second,
the numpy / scalar ratio, and the DOB + ADP steps with and without the critic's Lyapunov check.
"""
from __future__ import annotations

from dataclasses import replace
import gc
import os
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from wmr_adp_control.controllers.dob_adp import DobAdpController
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import TrackingController
from wmr_adp_control.controllers.params import CRITIC_METHODS, METHODS
from wmr_adp_control.reference_numpy import NumpyDobAdp
from wmr_adp_control.tools.bench.common import (command_line, machine_info, md_header, md_table,
                                                percentiles, Progress, record_replay, text_table,
                                                write_outputs)
from wmr_adp_control.tools.paths import default_config

__all__ = ['compute']


def _time_steps(step: Callable, rows: Sequence[Tuple], start: int, count: int, dt: float,
                before: Optional[Callable] = None) -> List[int]:
    """Return the wall time [ns] of ``step(t, meas, ref)`` for ``count`` rows from ``start``."""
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


def _true_disturbance_feed(ctrl: TrackingController,
                           d_true: Sequence[Tuple[float, float]]) -> Callable[[int], None]:
    """Return ``before(k)``: hand ``ctrl`` the true disturbance of replay row ``k``."""
    def before(k: int) -> None:
        ctrl.true_disturbance = d_true[k]
    return before


def _check_every(ctrl: Any) -> int:
    """Return the steps between two Lyapunov checks of ``ctrl``'s critic (0: none, no critic)."""
    if isinstance(ctrl, DobAdpController):
        return ctrl.check_every
    return 0


def compute(args, argv=None) -> Dict[str, Any]:
    """Run ``bench compute``; print the table, write the outputs, return the JSON data."""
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
    law = cp.critic.update_law
    other_law = 'gradient' if law == 'concurrent' else 'concurrent'

    def params(method: str, update_law: Optional[str] = None):
        crit = cp.critic if update_law is None else replace(cp.critic, update_law=update_law)
        return replace(cp, method=method, critic=crit)

    entries: List[Tuple[str, str, Any, Optional[Callable]]] = []
    for m in METHODS:
        ctrl = make_controller(params(m))
        before = _true_disturbance_feed(ctrl, d_true) if ctrl.needs_true_disturbance else None
        entries.append((m, f'{m} ({law})' if m in CRITIC_METHODS else m, ctrl, before))
    entries.append(('dob_adp_' + other_law, f'dob_adp ({other_law})',
                    make_controller(params('dob_adp', other_law)), None))
    entries.append(('numpy_reference', f'numpy reference DOB+ADP ({law})',
                    NumpyDobAdp(params('dob_adp')), None))
    entries.append(('numpy_reference_' + other_law, f'numpy reference DOB+ADP ({other_law})',
                    NumpyDobAdp(params('dob_adp', other_law)), None))

    warm = min(args.warmup, len(rows))
    rounds = max(1, min(args.rounds, args.steps))
    per_round = [args.steps // rounds + (1 if r < args.steps % rounds else 0)
                 for r in range(rounds)]
    samples: Dict[str, List[int]] = {key: [] for key, *_ in entries}
    cpu_ns: Dict[str, int] = {key: 0 for key, *_ in entries}
    for key, _, ctrl, before in entries:     # warm-up: first rows of the replay, untimed
        _time_steps(ctrl.step, rows, 0, warm, dt, before)
    gc.collect()
    prog = Progress('bench compute', rounds * len(entries))
    done = 0
    pos = {key: warm for key, *_ in entries}
    for r in range(rounds):   # interleaved rounds: machine drift hits every method alike
        for key, label, ctrl, before in entries:
            c0 = time.thread_time_ns()
            samples[key].extend(_time_steps(ctrl.step, rows, pos[key], per_round[r], dt,
                                            before))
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
        st.update(label=label, steps=len(samples[key]),
                  steps_per_s=1e6 / st['mean'] if st['mean'] else None,
                  cpu_mean=cpu_ns[key] / 1000.0 / len(samples[key]))
        every = _check_every(ctrl)
        if every:   # the critic's Lyapunov check runs on step numbers divisible by `every`
            checked = [v / 1000.0 for i, v in enumerate(samples[key])
                       if (warm + i + 1) % every == 0]
            other = [v / 1000.0 for i, v in enumerate(samples[key])
                     if (warm + i + 1) % every != 0]
            st['safety_check_every'] = every
            st['with_safety_check'] = percentiles(checked) if checked else None
            st['without_safety_check'] = percentiles(other) if other else None
            if key == 'dob_adp' and checked and other:
                split_rows.append((label, every, st['without_safety_check'],
                                   st['with_safety_check']))
        results[key] = st
    ratio = {law: results['numpy_reference']['p50'] / results['dob_adp']['p50'],
             other_law: (results['numpy_reference_' + other_law]['p50']
                         / results['dob_adp_' + other_law]['p50'])}
    p50 = results['dob_adp']['p50']
    verdict = [
        f'DOB+ADP ({law}) step p50 = {p50:.1f} us '
        f"({'meets' if p50 <= 20.0 else 'misses'} the target <= 20 us)",
        f'numpy reference / DOB+ADP ({law}) p50 = {ratio[law]:.1f}x '
        f"({'meets' if ratio[law] >= 5.0 else 'misses'} the target >= 5x)",
        f'numpy reference / DOB+ADP ({other_law}) p50 = {ratio[other_law]:.1f}x',
    ]
    header = ['controller', 'p50 [us]', 'p90 [us]', 'p99 [us]', 'mean [us]', 'max [us]',
              'CPU mean [us]', 'steps/s']
    trows = [[results[k]['label'], f"{results[k]['p50']:.1f}", f"{results[k]['p90']:.1f}",
              f"{results[k]['p99']:.1f}", f"{results[k]['mean']:.1f}",
              f"{results[k]['max']:.0f}", f"{results[k]['cpu_mean']:.1f}",
              f"{results[k]['steps_per_s']:.0f}"] for k, *_ in entries]
    for label, every, other, checked in split_rows:
        trows.append([f'{label}: the {every - 1} of {every} steps without the Lyapunov check',
                      f"{other['p50']:.1f}", f"{other['p90']:.1f}", f"{other['p99']:.1f}",
                      f"{other['mean']:.1f}", f"{other['max']:.0f}", '', ''])
        trows.append([f'{label}: the 1 of {every} steps with the Lyapunov check (numpy eig)',
                      f"{checked['p50']:.1f}", f"{checked['p90']:.1f}", f"{checked['p99']:.1f}",
                      f"{checked['mean']:.1f}", f"{checked['max']:.0f}", '', ''])
        verdict.append(f"DOB+ADP ({law}) without / with the critic's Lyapunov check: p50 "
                       f"{other['p50']:.1f} / {checked['p50']:.1f} us (the check runs every "
                       f'{every} steps, so it sets the p90 and p99)')
    cmd = command_line(argv)
    note = (f'`ctrl.step(t, meas, ref)` timed with `time.perf_counter_ns` in-process, '
            f'{args.steps} steps per controller in {rounds} interleaved rounds after {warm} '
            f'warm-up steps, along the inputs of a {replay_s:g} s closed-loop run of '
            f'`{os.path.basename(config)}` (cycled; controllers run open loop on the replay). '
            f'Timer overhead (back-to-back `perf_counter_ns`): {overhead_ns:.0f} ns, included. '
            'The garbage collector is on, as in a node. CPU mean = thread CPU time per step '
            'over the timed batches (includes the timer calls; insensitive to time the process '
            'spent descheduled on a busy machine, unlike the wall-clock percentiles).')
    md = '\n'.join([md_header('Compute: controller step time', cmd, info), '\n' + note + '\n',
                    md_table(header, trows), '', *(f'- {v}' for v in verdict)])
    data = {'command': cmd, 'machine': info, 'steps': args.steps, 'rounds': rounds,
            'warmup': warm, 'replay_s': replay_s, 'config': config,
            'timer_overhead_ns': overhead_ns, 'results_us': results,
            'ratio_numpy_over_scalar_p50': ratio, 'verdict': verdict}
    md_path, json_path = write_outputs(args.out, 'compute', md, data)
    print(text_table(header, trows))
    print('\n'.join(verdict))
    print(f'timer overhead {overhead_ns:.0f} ns per measurement (included); wrote {md_path}, '
          f'{json_path}')
    return data
