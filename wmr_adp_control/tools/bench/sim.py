"""
``bench sim``: offline simulation speed and accuracy (DESIGN 11, DESIGN 20).

1. ``simulate`` end to end on the default scenario (a new process: interpreter start, imports,
   the compiled kernels' cache, the run, the outputs written) for ``--e2e-duration`` simulated
   seconds: the real-time factor the target is stated in.
2. ``run_closed_loop`` in process at each RK4 rate, and the accuracy of each against the
   1 kHz run: the largest distance between the two robots' paths and the change of the RMS
   control-point error.
   The same with ``--plant mujoco``: the physics-engine plant (DESIGN 24) against its own
   target.
3. The plain numpy prototype of plant + controller (:mod:`.prototype`) in the same run: the
   ratio of the simulator's speed to a first sketch's.
4. The cost [us] of each component of one control step, timed along a replay.

Writes ``sim.md`` and ``sim.json``.
"""
from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Sequence, Tuple

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.tools.bench.common import (command_line, machine_info, md_header, md_table,
                                                Progress, record_replay, text_table, write_outputs)
from wmr_adp_control.tools.bench.prototype import run_prototype
from wmr_adp_control.tools.paths import default_config
from wmr_adp_control.tools.simulate import log_metrics
from wmr_adp_control.tracking import lumped_disturbance
from wmr_adp_control.trajectories import reference
from wmr_sim.dynamics import dynamics_model
from wmr_sim.model import evaluate

__all__ = ['sim']

REFERENCE_RATE_HZ = 1000.0
TARGET_RTF = 300.0
TARGET_RTF_MUJOCO = 50.0      # simulate --plant mujoco (issue 14)
TARGET_PROTOTYPE_RATIO = 8.0


def _per_call_us(fn: Callable, inputs: Sequence[Tuple], repeat: int) -> float:
    """
    Return the least over ``repeat`` passes of the mean wall time [us] of ``fn(*args)``.

    ``args`` runs over ``inputs``. The least pass is the cost with the least interference
    from the rest of the machine.
    """
    pc = time.perf_counter_ns
    means = []
    for _ in range(repeat):
        t0 = pc()
        for a in inputs:
            fn(*a)
        means.append((pc() - t0) / 1000.0 / len(inputs))
    return float(min(means))


def _window(duration: float) -> str:
    """Return the override that evaluates a run of ``duration`` s over its second half."""
    return f'simulation.eval_window_s=[{0.5 * duration!r}, {duration!r}]'


def _rate_runs(config: str, rates: Sequence[float], duration: float, prog: Progress):
    """Return one timed ``run_closed_loop`` of ``duration`` s per RK4 rate, with its log."""
    runs = []
    for k, rate in enumerate(rates, 1):
        sc = load_scenario(config, [f'plant.integration_rate_hz={rate!r}', _window(duration)])
        dt = 1.0 / sc.controller.params.rate_hz
        sub = sc.plant.substeps(dt)
        t0, c0 = time.perf_counter(), time.process_time()
        out = run_closed_loop(sc, duration)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        runs.append({'integration_rate_hz': rate, 'substeps': sub,
                     'derivatives_per_control_step': 4 * sub,
                     'simulated_s': duration, 'wall_s': wall,
                     'real_time_factor': duration / wall,
                     'cpu_s': cpu, 'real_time_factor_cpu': duration / cpu if cpu > 0 else None,
                     'us_per_control_step': wall / (duration / dt) * 1e6,
                     'cpu_us_per_control_step': cpu / (duration / dt) * 1e6,
                     '_out': out, '_scenario': sc})
        prog.update(k, f'{rate:g} Hz: {duration / wall:.0f}x')
    return runs


def _accuracy(runs: List[Dict[str, Any]]) -> None:
    """Add each run's distance to the 1 kHz run (the reference) to the run's entry."""
    ref = next(r for r in runs if r['integration_rate_hz'] == REFERENCE_RATE_HZ)
    ix, iy = LOG_FIELDS.index('x'), LOG_FIELDS.index('y')
    ref_log = ref['_out']['log']
    ref_rms = log_metrics(ref['_scenario'], ref['_out'])['rms_control_point_error_m']
    for r in runs:
        log = r['_out']['log']
        n = min(len(log), len(ref_log))
        r['max_path_difference_to_1khz_m'] = float(np.max(np.hypot(
            log[:n, ix] - ref_log[:n, ix], log[:n, iy] - ref_log[:n, iy])))
        rms = log_metrics(r['_scenario'], r['_out'])['rms_control_point_error_m']
        r['rms_control_point_error_m'] = rms
        r['rms_error_change_to_1khz_m'] = (abs(rms - ref_rms) if rms is not None
                                           and ref_rms is not None else None)


def _end_to_end(config: str, duration: float, repeat: int,
                plant: str = 'analytic') -> List[Dict[str, Any]]:
    """Time ``simulate --plant plant`` as a new process, ``repeat`` times, start-up included."""
    here = os.path.dirname(os.path.abspath(sys.argv[0]))
    exe = os.path.join(here, 'simulate')
    cmd = ([exe] if os.path.isfile(exe) and os.access(exe, os.X_OK)
           else [sys.executable, '-m', 'wmr_adp_control.tools.simulate'])
    runs = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            proc = subprocess.run(cmd + ['--config', config, '--duration', repr(duration),
                                         '--set', _window(duration), '--plant', plant,
                                         '--out', out, '--quiet'],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                  check=False)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        if proc.returncode != 0:
            raise RuntimeError(f'simulate failed ({proc.returncode}): {proc.stderr[-2000:]}')
        runs.append({'plant': plant, 'simulated_s': duration, 'wall_s': wall,
                     'real_time_factor': duration / wall, 'cpu_s': cpu,
                     'real_time_factor_cpu': duration / cpu if cpu > 0 else None})
    return runs


def _component_costs(rep: Dict[str, Any], repeat: int, loop_s: float) -> Dict[str, float]:
    """Return the least mean cost [us] per call of each component along the replay ``rep``."""
    sc = rep['scenario']
    plant = sc.plant.params
    cp = sc.controller.params
    tp = sc.trajectory.params
    rows = rep['rows']
    states = [(m.x, m.y, m.psi, 0.0, 0.0, m.w_R, m.w_L) for _, m, _, _ in rows]
    calls_t = [(t, s, tau) for (t, _, _, tau), s in zip(rows, states)]
    period = 1.0 / cp.rate_hz
    sub = sc.plant.substeps(period)
    model = dynamics_model(plant)
    evs = [model.evaluate(*a) for a in calls_t]
    ctrl = make_controller(cp)
    comps = {
        'plant_period_compiled': (lambda t, s, tau: model.integrate(t, s, tau, period, sub),
                                  calls_t),
        'evaluate_compiled': (model.evaluate, calls_t),
        'evaluate_python': (lambda t, s, tau: evaluate(t, s, tau, plant), calls_t),
        'reference': (lambda t: reference(t, tp), [(r[0],) for r in rows]),
        'lumped_disturbance': (
            lambda m, ev, tau, ref: lumped_disturbance(m.x, m.y, m.psi, ev.chi, ev.eta_dot,
                                                       ev.omega, ev.chi_dot, ev.eta_ddot,
                                                       ev.omega_dot, tau, ref, cp.tracking),
            [(m, ev, tau, ref) for (_, m, ref, tau), ev in zip(rows, evs)]),
        'controller_step': (ctrl.step, [(t, m, ref) for t, m, ref, _ in rows]),
    }
    loop_steps = int(round(loop_s * cp.rate_hz))
    comps['closed_loop_control_step'] = (lambda: run_closed_loop(sc, loop_s), [()])
    best = {k: float('inf') for k in comps}
    for _ in range(repeat):        # interleaved passes, least per component
        for k, (fn, inputs) in comps.items():
            best[k] = min(best[k], _per_call_us(fn, inputs, 1))
    best['closed_loop_control_step'] /= loop_steps
    return best


def _fx(v) -> str:
    return f'{v:.0f}x' if v is not None and math.isfinite(v) else '–'


def sim(args, argv=None) -> Dict[str, Any]:
    """Run ``bench sim``; print the tables, write the outputs, return the JSON data."""
    info = machine_info()
    config = args.config or default_config()
    rates = sorted(set(args.rates) | {REFERENCE_RATE_HZ})
    prog = Progress('bench sim', len(rates) + 3)
    e2e = _end_to_end(config, args.e2e_duration, args.e2e_repeat)
    e2e_mj = _end_to_end(config, args.e2e_duration, args.e2e_repeat, 'mujoco')
    prog.update(1, f"simulate {args.e2e_duration:g} s: {e2e[-1]['real_time_factor']:.0f}x, "
                f"mujoco {e2e_mj[-1]['real_time_factor']:.0f}x")
    sc0 = load_scenario(config)
    proto = run_prototype(sc0, args.prototype_duration)
    prog.update(2, f"numpy prototype: {proto['real_time_factor']:.1f}x")
    runs = _rate_runs(config, rates, args.duration, Progress('bench sim: RK4 rates', len(rates)))
    _accuracy(runs)
    rep = record_replay(config, min(args.duration, 20.0))
    sc = rep['scenario']
    cp = sc.controller.params
    loop_s = 2.0
    best = _component_costs(rep, args.repeat, loop_s)
    prog.update(len(rates) + 3, 'component costs')
    prog.close()
    default_rate = sc.plant.integration_rate_hz
    sub = sc.plant.substeps(1.0 / cp.rate_hz)
    default_run = next((r for r in runs if r['integration_rate_hz'] == default_rate), None)
    best_e2e = max(r['real_time_factor'] for r in e2e)
    best_mj = max(r['real_time_factor'] for r in e2e_mj)
    ratio = best_e2e / proto['real_time_factor']
    ratio_in = (default_run['real_time_factor'] / proto['real_time_factor']
                if default_run else float('nan'))
    per_step = best['closed_loop_control_step']
    comp = [  # name, calls per control step, us per call
        (f'plant: one period, {sub} RK4 substeps (compiled)', 1, best['plant_period_compiled']),
        ('evaluate() for measurement + logging (compiled)', 2, best['evaluate_compiled']),
        (f'controller step ({cp.method}, {type(make_controller(cp)).__name__})', 1,
         best['controller_step']),
        ('lumped disturbance (evaluation only)', 1, best['lumped_disturbance']),
        ('reference(t)', 1, best['reference']),
    ]
    accounted = sum(n * c for _, n, c in comp)
    crows = [[name, n, f'{c:.2f}', f'{n * c:.1f}',
              f'{100 * n * c / per_step:.0f} %' if per_step else '–'] for name, n, c in comp]
    crows.append(['rest (sensing, tracking error and log row, weights copy, loop)', 1, '–',
                  f'{per_step - accounted:.1f}',
                  f'{100 * (per_step - accounted) / per_step:.0f} %'])
    crows.append([f'total: one control step of run_closed_loop ({loop_s:g} s runs)', '', '',
                  f'{per_step:.1f}', '100 %'])
    budget = 1e6 / cp.rate_hz / TARGET_RTF
    e2e_txt = ', '.join(f"{r['real_time_factor']:.0f}x ({r['wall_s']:.2f} s; "
                        f"{_fx(r['real_time_factor_cpu'])} per CPU second)" for r in e2e)
    verdict = [
        f'`simulate` end to end, {args.e2e_duration:g} s simulated, start-up and outputs '
        f"included: {e2e_txt} ({'meets' if best_e2e >= TARGET_RTF else 'misses'} the target "
        f'>= {TARGET_RTF:g}x)',
        '`simulate --plant mujoco` (the physics-engine plant, DESIGN 24) end to end: '
        + ', '.join(f"{r['real_time_factor']:.0f}x ({r['wall_s']:.2f} s)" for r in e2e_mj)
        + f" ({'meets' if best_mj >= TARGET_RTF_MUJOCO else 'misses'} the target >= "
        f'{TARGET_RTF_MUJOCO:g}x); {best_e2e / best_mj:.1f} times slower than the analytic plant',
        f'numpy prototype (plant in matrix form + NumpyDobAdp, {default_rate:g} Hz RK4): '
        f"{proto['real_time_factor']:.1f}x; simulate / prototype = {ratio:.1f} "
        f"({'meets' if ratio >= TARGET_PROTOTYPE_RATIO else 'misses'} the target >= "
        f'{TARGET_PROTOTYPE_RATIO:g}); in process {ratio_in:.1f}',
        f'at {TARGET_RTF:g}x one {1e3 / cp.rate_hz:g} ms control period may cost {budget:.1f} us '
        f'all in; one control step costs {per_step:.1f} us, of which the controller step '
        f"{best['controller_step']:.1f} us and the compiled plant "
        f"{best['plant_period_compiled'] + 2 * best['evaluate_compiled']:.1f} us "
        f"(the Python model's evaluate alone: {best['evaluate_python']:.1f} us per call)",
    ]
    if default_run is not None:
        verdict.append(
            f'accuracy at the default {default_rate:g} Hz RK4 against {REFERENCE_RATE_HZ:g} Hz: '
            f"paths within {default_run['max_path_difference_to_1khz_m']:.2g} m, RMS "
            f"control-point error changed by {default_run['rms_error_change_to_1khz_m']:.2g} m")
    header = ['RK4 rate [Hz]', 'substeps / 10 ms', 'sim s', 'wall s', 'real-time factor',
              'us / control step', 'real-time factor (CPU)', 'max path diff. to 1 kHz [m]',
              'RMS error change [m]']
    rrows = [[f"{r['integration_rate_hz']:g}", r['substeps'], f"{r['simulated_s']:g}",
              f"{r['wall_s']:.2f}", _fx(r['real_time_factor']), f"{r['us_per_control_step']:.0f}",
              _fx(r['real_time_factor_cpu']), f"{r['max_path_difference_to_1khz_m']:.2g}",
              f"{r['rms_error_change_to_1khz_m']:.2g}"] for r in runs]
    eheader = ['run', 'simulated s', 'wall s', 'real-time factor', 'CPU s',
               'real-time factor (CPU)']
    erows = [[f'simulate (new process) #{i}', f"{r['simulated_s']:g}", f"{r['wall_s']:.2f}",
              _fx(r['real_time_factor']), f"{r['cpu_s']:.2f}", _fx(r['real_time_factor_cpu'])]
             for i, r in enumerate(e2e, 1)]
    erows += [[f'simulate --plant mujoco (new process) #{i}', f"{r['simulated_s']:g}",
               f"{r['wall_s']:.2f}", _fx(r['real_time_factor']), f"{r['cpu_s']:.2f}",
               _fx(r['real_time_factor_cpu'])] for i, r in enumerate(e2e_mj, 1)]
    erows.append(['numpy prototype (in process)', f"{proto['simulated_s']:g}",
                  f"{proto['wall_s']:.2f}", f"{proto['real_time_factor']:.1f}x",
                  f"{proto['cpu_s']:.2f}", f"{proto['real_time_factor_cpu']:.1f}x"])
    cheader = ['component', 'calls / control step', 'us / call', 'us / control step',
               f'share at {default_rate:g} Hz']
    cmd = command_line(argv)
    md = '\n'.join([
        md_header('Offline simulation speed', cmd, info),
        f'\nEnd to end: `simulate --config {os.path.basename(config)} --duration '
        f'{args.e2e_duration:g}` as a new process (interpreter, imports, compiled kernels from '
        'their cache, the run, `metrics.json` and `log.npz` written); the numpy prototype '
        f'for {args.prototype_duration:g} simulated seconds in the same run:\n',
        md_table(eheader, erows), '',
        f'`run_closed_loop` in process ({cp.method}, control at {cp.rate_hz:g} Hz, full run '
        f'log kept) for {args.duration:g} simulated seconds per RK4 rate; accuracy against the '
        f'{REFERENCE_RATE_HZ:g} Hz run:\n',
        md_table(header, rrows), '',
        f'Cost per control step at {default_rate:g} Hz: each component timed in-process along '
        'a replay of the same scenario, and the whole loop as short `run_closed_loop` runs, in '
        f"{args.repeat} interleaved passes; the least pass of each is shown (the machine's "
        'speed drifts between passes):\n',
        md_table(cheader, crows), '', *(f'- {v}' for v in verdict)])
    for r in runs:
        r.pop('_out')
        r.pop('_scenario')
    data = {'command': cmd, 'machine': info, 'config': config, 'end_to_end': e2e,
            'end_to_end_mujoco': e2e_mj,
            'prototype': proto, 'simulate_over_prototype': ratio,
            'in_process_over_prototype': ratio_in, 'runs': runs,
            'components_us_per_call': best, 'us_per_control_step_default_rate': per_step,
            'budget_us_at_target': budget, 'verdict': verdict}
    md_path, json_path = write_outputs(args.out, 'sim', md, data)
    print(text_table(eheader, erows))
    print()
    print(text_table(header, rrows))
    print()
    print(text_table(cheader, crows))
    print('\n'.join(verdict))
    print(f'wrote {md_path}, {json_path}')
    return data
