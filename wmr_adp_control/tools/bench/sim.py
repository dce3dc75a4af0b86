"""
``bench sim``: offline simulation speed (DESIGN 11).

``run_closed_loop`` of one scenario at each RK4 rate: real-time factor (simulated seconds
per wall second, and per CPU second). Then the cost [us] of each component of one control
step at the default rate, timed along a replay of the same scenario. Writes ``sim.md`` and
``sim.json``.
"""
from __future__ import annotations

import os
import time
from typing import Any, Callable, Dict, Sequence, Tuple

from wmr_adp_control.closed_loop import run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.tools.bench.common import (command_line, machine_info, md_header, md_table,
                                                Progress, record_replay, text_table, write_outputs)
from wmr_adp_control.tools.paths import default_config
from wmr_adp_control.tracking import lumped_disturbance
from wmr_adp_control.trajectories import reference
from wmr_sim.disturbance import disturbance_torque
from wmr_sim.integrator import rk4_step
from wmr_sim.model import derivative, evaluate
from wmr_sim.slip import evaluate_slip

__all__ = ['sim']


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


def _rate_runs(config: str, rates: Sequence[float], duration: float, prog: Progress):
    """Return one ``run_closed_loop`` of ``duration`` s per RK4 rate, timed."""
    runs = []
    for k, rate in enumerate(rates, 1):
        sc = load_scenario(config, [f'plant.integration_rate_hz={rate!r}'])
        dt = 1.0 / sc.controller.params.rate_hz
        sub = sc.plant.substeps(dt)
        t0, c0 = time.perf_counter(), time.process_time()
        run_closed_loop(sc, duration)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        runs.append({'integration_rate_hz': rate, 'substeps': sub,
                     'derivatives_per_control_step': 4 * sub,
                     'simulated_s': duration, 'wall_s': wall,
                     'real_time_factor': duration / wall,
                     'cpu_s': cpu, 'real_time_factor_cpu': duration / cpu if cpu > 0 else None,
                     'us_per_control_step': wall / (duration / dt) * 1e6,
                     'cpu_us_per_control_step': cpu / (duration / dt) * 1e6})
        prog.update(k, f'{rate:g} Hz: {duration / wall:.0f}x')
    return runs


def _component_costs(rep: Dict[str, Any], repeat: int, loop_s: float) -> Dict[str, float]:
    """Return the least mean cost [us] per call of each component along the replay ``rep``."""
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
            lambda m, ev, tau, ref: lumped_disturbance(m.x, m.y, m.psi, ev.chi, ev.eta_dot,
                                                       ev.omega, ev.chi_dot, ev.eta_ddot,
                                                       ev.omega_dot, tau, ref, cp.tracking),
            [(m, ev, tau, ref) for (_, m, ref, tau), ev in zip(rows, evs)]),
        'controller_step_dob_adp': (ctrl.step, [(t, m, ref) for t, m, ref, _ in rows]),
    }
    loop_steps = int(round(loop_s * cp.rate_hz))
    comps['closed_loop_control_step'] = (lambda: run_closed_loop(sc, loop_s), [()])
    best = {k: float('inf') for k in comps}
    for _ in range(repeat):        # interleaved passes, least per component
        for k, (fn, inputs) in comps.items():
            best[k] = min(best[k], _per_call_us(fn, inputs, 1))
    best['closed_loop_control_step'] /= loop_steps
    return best


def sim(args, argv=None) -> Dict[str, Any]:
    """Run ``bench sim``; print the tables, write the outputs, return the JSON data."""
    info = machine_info()
    config = args.config or default_config()
    prog = Progress('bench sim', len(args.rates) + 1)
    runs = _rate_runs(config, args.rates, args.duration, prog)

    # Component costs along a replay of the default scenario.
    rep = record_replay(config, min(args.duration, 20.0))
    sc = rep['scenario']
    cp = sc.controller.params
    loop_s = 2.0
    best = _component_costs(rep, args.repeat, loop_s)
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
                      f'{per_step - accounted:.1f}',
                      f'{100 * (per_step - accounted) / per_step:.0f} %'])
        crows.append([f'total: one control step of run_closed_loop ({loop_s:g} s runs)', '', '',
                      f'{per_step:.1f}', '100 %'])
    budget_300 = 1e6 / cp.rate_hz / 300.0
    plant_part = 4 * sub * c_deriv + sub * (c_rk4 - 4 * c_deriv)
    rtf_plant_only = 1e6 / cp.rate_hz / plant_part
    fastest = max(runs, key=lambda r: r['real_time_factor']) if runs else None
    d_rtf = default_run['real_time_factor'] if default_run else float('nan')
    d_cpu = (default_run or {}).get('real_time_factor_cpu') or float('nan')
    verdict = [
        f'real-time factor at the default {default_rate:g} Hz RK4: {d_rtf:.0f}x wall, '
        f"{d_cpu:.0f}x CPU ({'meets' if max(d_rtf, d_cpu) >= 300 else 'misses'} the target "
        '>= 300x)',
        f'at 300x one 10 ms control period may cost {budget_300:.1f} us; the plant alone costs '
        f'{plant_part:.0f} us ({4 * sub} derivatives x {c_deriv:.2f} us + RK4 bookkeeping), so '
        f'the RK4 plant at {default_rate:g} Hz caps the factor at {rtf_plant_only:.0f}x even '
        'with a free controller',
        f'one derivative = {c_deriv:.2f} us, of which the slip model {c_slip:.2f} us (floor '
        'patch: 3 contact points x 4 logistic edges + the time window) and the disturbance '
        f'{c_dist:.2f} us; the rest is the 2x2 solve and tuple building in pure Python',
    ]
    if fastest is not None:
        verdict.append(f"fastest: {fastest['integration_rate_hz']:g} Hz RK4 "
                       f"({fastest['substeps']} substep(s)) at "
                       f"{fastest['real_time_factor']:.0f}x")
    header = ['RK4 rate [Hz]', 'substeps / 10 ms', 'derivatives / step', 'sim s', 'wall s',
              'real-time factor', 'us / control step', 'CPU s', 'real-time factor (CPU)']
    rrows = [[f"{r['integration_rate_hz']:g}", r['substeps'], r['derivatives_per_control_step'],
              f"{r['simulated_s']:g}", f"{r['wall_s']:.2f}", f"{r['real_time_factor']:.0f}x",
              f"{r['us_per_control_step']:.0f}", f"{r['cpu_s']:.2f}",
              f"{r['real_time_factor_cpu']:.0f}x" if r['real_time_factor_cpu'] else '–']
             for r in runs]
    cheader = ['component', 'calls / control step', 'us / call', 'us / control step',
               f'share at {default_rate:g} Hz']
    cmd = command_line(argv)
    md = '\n'.join([
        md_header('Offline simulation speed', cmd, info),
        f'\n`run_closed_loop` on `{os.path.basename(config)}` ({cp.method}, control at '
        f'{cp.rate_hz:g} Hz, full run log kept) for {args.duration:g} simulated seconds per '
        'RK4 rate; real-time factor = simulated seconds per wall second.\n',
        md_table(header, rrows), '',
        f'Cost per control step at {default_rate:g} Hz: each component timed in-process along '
        'a replay of the same scenario, and the whole loop as short `run_closed_loop` runs, in '
        f"{args.repeat} interleaved passes; the least pass of each is shown (the machine's "
        'speed drifts between passes):\n',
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
