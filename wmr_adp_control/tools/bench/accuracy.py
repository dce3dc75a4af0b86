"""
``bench accuracy``: tracking accuracy of every method on every scenario (DESIGN 11).

Offline closed loops (``run_closed_loop``) in worker processes, on each plant of ``--plants``
(:data:`wmr_sim.plants.PLANT_ENGINES`: the analytic RK4 slip model and the MuJoCo physics
engine, DESIGN 24); metrics from :func:`wmr_adp_control.tools.simulate.log_metrics` (errors in
m and rad, shown in mm and deg; the cost J of DESIGN 11). Writes ``accuracy.md`` and
``accuracy.json``: one table per metric (a column per method and plant), the ratio of
``dob_adp``'s RMS control-point error to the other methods' with the targets of the combined
scenarios, and ``dob_adp`` against ``dob_pd``: cost J, error, torque (those two per plant).
The scenarios are ``config/scenarios/`` and, as ``default``, ``config/wmr.yaml``.

The JSON's top-level ``runs``, ``ratios_rms_control_point``, ``verdict``,
``dob_adp_against_dob_pd`` and ``incomplete`` are those of the first plant (``plant``; the
analytic one when it ran), as before there were plants; ``by_plant`` holds the same keys for
every plant, and each run names its ``plant``. A run the plant refuses (a ``ConfigError`` at
its start, e.g. an inertia MuJoCo cannot build) is kept with ``refused`` and no metrics.
"""
from __future__ import annotations

import fnmatch
import json
import math
import os
import time
from typing import Any, Dict, List, Optional, Tuple

from wmr_adp_control.closed_loop import run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools.bench.common import (command_line, fmt, machine_info, md_header,
                                                md_table, pool_map, Progress, text_table,
                                                write_outputs)
from wmr_adp_control.tools.paths import default_config, scenario_dir, scenario_files
from wmr_adp_control.tools.simulate import log_metrics
from wmr_sim.paramspec import ConfigError

__all__ = ['accuracy', 'ACCURACY_METRICS', 'COMBINED']

COMBINED = ('circle_combined', 'eight_combined')
FLOOR_M = 1e-6   # both errors below 1 um: the ratio compares round-off, not tracking

ACCURACY_METRICS = (
    # key, title, unit scale, unit
    ('rms_control_point_error_m', 'RMS control-point error |x1|', 1e3, 'mm'),
    ('max_control_point_error_m', 'Max control-point error |x1|', 1e3, 'mm'),
    ('rms_position_error_m', 'RMS position error |p_d - M|', 1e3, 'mm'),
    ('max_position_error_m', 'Max position error |p_d - M|', 1e3, 'mm'),
    ('rms_heading_error_rad', 'RMS heading error', 180.0 / math.pi, 'deg'),
    ('max_heading_error_rad', 'Max heading error', 180.0 / math.pi, 'deg'),
    ('mean_abs_torque_Nm', 'Mean |torque| (control effort)', 1.0, 'N m'),
    ('cost_J', "Cost J = int (x'Qx + u_op'R u_op) dt, u_op the method's torque beyond its own "
     'disturbance compensation (DESIGN 11)', 1.0, '-'),
    ('cost_J_true_d', 'Cost J with u = tau + N^-1 d, the torque beyond cancelling the true d '
     '(the same for every method; DESIGN 11)', 1.0, '-'),
    ('critic_convergence_time_s', 'Critic convergence time (weights within 5 % of final)', 1.0,
     's'),
    ('rms_d_hat_error', 'RMS disturbance-estimate error |d_hat - d|', 1.0, 'm/s^2'),
)

KEPT_KEYS = tuple(k for k, *_ in ACCURACY_METRICS) + (
    'cost_J_state', 'cost_J_control', 'cost_J_true_d_control',
    'critic_wstar_relative_error_final', 'critic_time_to_5pct_of_wstar_s', 'eval_window_s',
    'duration_s', 'samples_in_window', 'critic_weights_final')


DEFAULT = 'default'   # the name of config/wmr.yaml among the scenarios
DEFAULT_PLANTS = ('analytic', 'mujoco')   # bench accuracy's --plants


def scenario_name(path: str) -> str:
    """Return the row name of a scenario file (``default`` for ``config/wmr.yaml``)."""
    if os.path.abspath(path) == os.path.abspath(default_config()):
        return DEFAULT
    return os.path.splitext(os.path.basename(path))[0]


def accuracy_scenarios(pattern: str) -> List[str]:
    """Return the files ``pattern`` selects: ``config/wmr.yaml`` first if it matches 'default'."""
    files = scenario_files(pattern)
    if os.sep not in pattern and fnmatch.fnmatch(DEFAULT, os.path.splitext(pattern)[0]):
        files.insert(0, default_config())
    return files


def _floor(sc) -> Dict[str, Any]:
    """Return the MuJoCo floor a scenario configures (``plant.mujoco.*``)."""
    mj = sc.plant.mujoco
    return {'mu': mj.floor_mu, 'patches': [list(p) for p in mj.patches]}


def _accuracy_job(job: Tuple[str, str, Optional[float], str]) -> Dict[str, Any]:
    """Run one (scenario, method, plant) in a worker process."""
    path, method, duration, plant = job
    overrides = [f'controller.method={method}']
    sc = load_scenario(path, overrides)
    d = sc.simulation.duration_s if duration is None else duration
    lo, hi = sc.simulation.eval_window_s
    if hi > d + 1e-9:   # a shortened run: evaluate its second half
        overrides.append(f'simulation.eval_window_s=[{d / 2.0!r}, {d!r}]')
        sc = load_scenario(path, overrides)
    row: Dict[str, Any] = {'plant': plant}
    if plant == 'mujoco':
        row['mujoco_floor'] = _floor(sc)
    wall0 = time.perf_counter()
    try:
        out = run_closed_loop(sc, d, engine=plant)
    except ConfigError as exc:        # what only this plant refuses (DESIGN 24.1)
        row.update(dict.fromkeys(KEPT_KEYS))
        row.update(scenario=scenario_name(path), method=method, simulated_s=d, wall_s=0.0,
                   steps=0, completed=False, refused=str(exc))
        return row
    wall = time.perf_counter() - wall0
    log = out['log']
    if not len(log) or log[-1, 0] < sc.simulation.eval_window_s[0]:
        m = {}          # the plant halted before the window: no metrics (completed: false)
    else:
        m = log_metrics(sc, out)
    row.update({k: m.get(k) for k in KEPT_KEYS})
    row.update(scenario=scenario_name(path), method=method,
               simulated_s=d, wall_s=wall, steps=int(len(out['log'])),
               completed=bool(len(out['log']) == int(round(d * sc.controller.params.rate_hz))))
    return row


def _ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    if a is None or b is None or b == 0.0:
        return None
    return float(a) / float(b)


def _run_jobs(jobs: List[Tuple[str, str, Optional[float], str]],
              n_jobs: int) -> List[Dict[str, Any]]:
    """Run ``jobs`` on ``n_jobs`` processes (in this one if 1), with a progress line."""
    prog = Progress('bench accuracy', len(jobs))
    results = pool_map(_accuracy_job, jobs, n_jobs, prog,
                       lambda row: f"{row['scenario']}/{row['method']}/{row['plant']}")
    prog.close()
    return results


PLANT_TITLES = {'analytic': 'analytic plant (RK4, the slip model of DESIGN 2)',
                'mujoco': 'MuJoCo plant (the physics engine, DESIGN 24)'}
PLANT_NAMES = {'analytic': 'analytic plant', 'mujoco': 'MuJoCo plant'}


def _column(method: str, plant: str, plants: List[str]) -> str:
    """Return a table column's name: the method, and the plant unless it is the first."""
    return method if plant == plants[0] else f'{method} ({plant})'


def _plant_results(by: Dict[Tuple[str, str], Dict[str, Any]], scen: List[str],
                   methods: List[str]) -> Dict[str, Any]:
    """Return one plant's ratios, verdict, dob_adp-against-dob_pd rows and data, failures."""
    ratio_rows, ratios = [], {}
    if 'dob_adp' in methods:
        for s in scen:
            ref = by[(s, 'dob_adp')]['rms_control_point_error_m']
            others = [o for o in ('pid', 'backstepping', 'oracle') if o in methods]
            entry = {o: _ratio(ref, by[(s, o)]['rms_control_point_error_m']) for o in others}
            floor = {o: (ref is not None and by[(s, o)]['rms_control_point_error_m'] is not None
                         and max(ref, by[(s, o)]['rms_control_point_error_m']) < FLOOR_M)
                     for o in entry}
            ratios[s] = entry
            ratio_rows.append([s + (' *' if s in COMBINED else '')]
                              + [fmt(entry.get(o), 3) + (' †' if floor.get(o) else '')
                                 for o in ('pid', 'backstepping', 'oracle')])
    cost_rows, cost_data, cost_lines = _against_dob_pd(by, scen, methods)
    rows = [by[(s, m)] for s in scen for m in methods]
    return {'ratio_rows': ratio_rows, 'ratios': ratios, 'verdict': _verdict(ratios),
            'cost_rows': cost_rows, 'cost_data': cost_data, 'cost_lines': cost_lines,
            'runs': rows,
            'incomplete': [f"{r['scenario']}/{r['method']}" for r in rows
                           if not r['completed'] and not r.get('refused')],
            'refused': [f"{r['scenario']}/{r['method']}" for r in rows if r.get('refused')]}


def _floor_note(results: List[Dict[str, Any]], scen: List[str]) -> str:
    """Describe the MuJoCo floors the scenarios ran (one sentence when they share one)."""
    floors = {}
    for r in results:
        if r['plant'] == 'mujoco':
            floors.setdefault(r['scenario'], r['mujoco_floor'])

    def text(f):
        patches = '; '.join(f'mu {p[4]:g} on x {p[0]:g} to {p[1]:g} m, y {p[2]:g} to {p[3]:g} m'
                            for p in f['patches'])
        return f"floor mu {f['mu']:g}" + (f', patches: {patches}' if patches else ', no patch')

    default = _floor(load_scenario(default_config()))
    distinct = {json.dumps(f, sort_keys=True) for f in floors.values()}
    if len(distinct) == 1:
        f = next(iter(floors.values()))
        return ('Every scenario ran the same MuJoCo floor, ' + text(f)
                + (' (the default of `config/wmr.yaml`: that patch is ice across the '
                   "circle's right-hand side, where the circle runs through it from x = 1 "
                   'to 2 m)' if f == default else '') + '.')
    return 'MuJoCo floors: ' + '; '.join(f'{s}: {text(floors[s])}' for s in scen
                                         if s in floors) + '.'


def _refused_note(results: List[Dict[str, Any]]) -> List[str]:
    seen, lines = set(), []
    for r in results:
        if r.get('refused') and (r['plant'], r['scenario']) not in seen:
            seen.add((r['plant'], r['scenario']))
            lines.append(f"{r['scenario']} on {r['plant']}: {r['refused']}")
    return lines


def accuracy(args, argv=None) -> Dict[str, Any]:
    """Run ``bench accuracy``; print the tables, write the outputs, return the JSON data."""
    files = accuracy_scenarios(args.scenarios)
    if not files:
        raise SystemExit(f'bench accuracy: no scenario matches {args.scenarios!r} in '
                         f'{scenario_dir()}')
    methods = list(args.methods or METHODS)
    plants = list(dict.fromkeys(getattr(args, 'plants', None) or DEFAULT_PLANTS))
    if 'analytic' in plants:        # the first plant's results are the JSON's top level
        plants.insert(0, plants.pop(plants.index('analytic')))
    jobs = [(f, m, args.duration, p) for p in plants for f in files for m in methods]
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), len(jobs)))
    info = machine_info()
    wall0 = time.perf_counter()
    results = _run_jobs(jobs, n_jobs)
    wall = time.perf_counter() - wall0
    scen = [scenario_name(f) for f in files]
    by = {(r['plant'], r['scenario'], r['method']): r for r in results}
    per = {p: _plant_results({(s, m): r for (q, s, m), r in by.items() if q == p}, scen,
                             methods) for p in plants}
    first = per[plants[0]]

    tables_md, tables_txt = [], []
    columns = [(m, p) for m in methods for p in plants]
    for key, title, scale, unit in ACCURACY_METRICS:
        header = ['scenario'] + [_column(m, p, plants) for m, p in columns]
        rows = [[s] + [('refused' if by[(p, s, m)].get('refused')
                        else fmt(by[(p, s, m)].get(key), 3, scale)) for m, p in columns]
                for s in scen]
        tables_md.append(f'### {title} [{unit}]\n\n' + md_table(header, rows))
        tables_txt.append(f'{title} [{unit}]\n' + text_table(header, rows))

    cmd = command_line(argv)
    dur_note = ('scenario durations (120 s) and evaluation windows (60-120 s)'
                if args.duration is None
                else f'{args.duration:g} s runs (evaluation window: second half unless the '
                     "scenario's fits)")
    plant_note = ' and '.join(PLANT_TITLES.get(p, p) for p in plants)
    md = [md_header('Accuracy: method x scenario', cmd, info),
          f'\nOffline closed loop (`run_closed_loop`) of every method on every scenario on the '
          f'{plant_note}, {dur_note}; metrics from `tools.simulate.log_metrics`. {len(jobs)} '
          f'runs on {n_jobs} processes, {wall:.0f} s wall.\n']
    if 'mujoco' in plants:
        md.append('**The MuJoCo plant** (columns `(mujoco)`' + (')' if len(plants) > 1 else
                                                                ', the only plant)')
                  + ' takes its floor from `plant.mujoco.*` and ignores the analytic '
                  '`plant.slip.*` models: its wheels slip only where the traction they need '
                  'exceeds the contact friction. So a scenario that configures slip '
                  '(`*_slippery_patch`, `*_lateral_skid`, `*_low_friction`, the combined ones) '
                  'runs, on MuJoCo, the MuJoCo floor of its file, not its own slip; the robot, '
                  'payload, torque disturbance, sensors, start and controller are the '
                  "file's on both plants. " + _floor_note(results, scen) + '\n')
    for p in plants:
        r = per[p]
        where = '' if len(plants) == 1 else f', {PLANT_NAMES.get(p, p)}'
        if r['ratio_rows']:
            md.append("### Ratio of dob_adp's RMS control-point error to other methods'"
                      + where + '\n\n'
                      'Target for the combined scenarios (*): <= 0.1 against pid and '
                      'backstepping; the ratio to the oracle (true d instead of d_hat) is the gap '
                      'observer lag leaves.\n\n'
                      + md_table(['scenario', 'dob_adp / pid', 'dob_adp / backstepping',
                                  'dob_adp / oracle'], r['ratio_rows'])
                      + '\n\n† both errors below 1 um (converged to round-off): the ratio '
                      'is not meaningful.\n\n' + '\n'.join(f'- {v}' for v in r['verdict'])
                      + '\n')
    for p in plants:
        r = per[p]
        where = '' if len(plants) == 1 else f', {PLANT_NAMES.get(p, p)}'
        if r['cost_rows']:
            md.append('### dob_adp against dob_pd: cost J, error, torque' + where + '\n\n'
                      "J over the evaluation window with the controller's Q, R; u_op the torque "
                      "beyond the observer's compensation, `tau + N^-1 d_hat` (DESIGN 11). "
                      'J = state part + control part; ratios dob_adp / dob_pd (of J, and of the '
                      'RMS control-point error |x1|); torque: mean |tau|.\n\n'
                      + md_table(COST_HEADER, r['cost_rows'])
                      + '\n\n† both RMS errors below 1 um (round-off).\n\n'
                      + '\n'.join(f'- {v}' for v in r['cost_lines']) + '\n')
    md.extend(t + '\n' for t in tables_md)
    incomplete = [f'{name} ({p})' for p in plants for name in per[p]['incomplete']]
    if incomplete:
        md.append('Runs stopped early (plant state went non-finite, or the plant halted): '
                  + ', '.join(incomplete) + '\n')
    refused = _refused_note(results)
    if refused:
        md.append('Refused by the plant (no run; `refused` in the tables):\n\n'
                  + '\n'.join(f'- {v}' for v in refused) + '\n')

    def plant_data(r):
        return {'runs': r['runs'], 'ratios_rms_control_point': r['ratios'],
                'verdict': r['verdict'], 'dob_adp_against_dob_pd': r['cost_data'],
                'incomplete': r['incomplete'], 'refused': r['refused']}

    data = {'command': cmd, 'machine': info, 'wall_s': wall, 'processes': n_jobs,
            'duration_s': args.duration, 'methods': methods, 'scenarios': scen,
            'plant': plants[0], 'plants': plants, **plant_data(first),
            'by_plant': {p: plant_data(per[p]) for p in plants}}
    md_path, json_path = write_outputs(args.out, 'accuracy', '\n'.join(md), data)
    print('\n\n'.join(tables_txt[:1] + tables_txt[2:3] + tables_txt[4:5]))
    for p in plants:
        r = per[p]
        where = '' if len(plants) == 1 else f' [{p}]'
        if r['cost_rows']:
            print(f'\ndob_adp against dob_pd{where}: cost J (state + control), RMS |x1|, mean '
                  '|torque|; ratios dob_adp / dob_pd\n' + text_table(COST_HEADER, r['cost_rows']))
            print('\n'.join(r['cost_lines']))
        if r['ratio_rows']:
            print(f"\nRatio of dob_adp's RMS control-point error{where} (* = combined; † = both "
                  'below 1 um)\n'
                  + text_table(['scenario', '/pid', '/backstepping', '/oracle'], r['ratio_rows']))
            print('\n'.join(r['verdict']))
    if incomplete:
        print('stopped early:', ', '.join(incomplete))
    if refused:
        print('refused:', '; '.join(refused))
    print(f'\n{len(jobs)} runs, {wall:.0f} s wall on {n_jobs} processes; wrote {md_path}, '
          f'{json_path}')
    return data


COST_HEADER = ['scenario', 'J dob_adp', 'J dob_pd', 'J ratio', 'RMS x1 dob_adp [mm]',
               'RMS x1 dob_pd [mm]', 'RMS ratio', 'torque dob_adp [N m]', 'torque dob_pd [N m]']


def _group(scenario: str) -> str:
    """Return the scenario's group for the ranges: traction model, sensor noise, or neither."""
    # Neither: the kinematic slip and disturbance scenarios, and the nominal figure-eight (its
    # d varies along the path: the target's acceleration).
    if 'low_friction' in scenario:
        return 'the traction model (low_friction)'
    if 'sensors' in scenario:
        return 'sensor noise'
    return 'exact measurements, no traction model'


def _span(values: Dict[str, float]) -> str:
    lo, hi = min(values, key=values.get), max(values, key=values.get)
    return (f'{values[lo]:.3g}-{values[hi]:.3g} ({lo} - {hi})' if lo != hi
            else f'{values[lo]:.3g} ({lo})')


def _against_dob_pd(by: Dict[Tuple[str, str], Dict[str, Any]], scen: List[str],
                    methods: List[str]) -> Tuple[List[List[str]], Dict[str, Any], List[str]]:
    """Return the table rows, data and ranges of dob_adp against dob_pd (cost, error, torque)."""
    if 'dob_adp' not in methods or 'dob_pd' not in methods:
        return [], {}, []
    rows, data = [], {}
    groups: Dict[str, Dict[str, Dict[str, float]]] = {}
    for s in scen:
        a, b = by[(s, 'dob_adp')], by[(s, 'dob_pd')]
        ea, eb = a['rms_control_point_error_m'], b['rms_control_point_error_m']
        floor = ea is not None and eb is not None and max(ea, eb) < FLOOR_M
        e = {'cost_J_ratio': _ratio(a.get('cost_J'), b.get('cost_J')),
             'rms_control_point_ratio': _ratio(ea, eb), 'round_off': floor}
        data[s] = e
        if not floor and e['cost_J_ratio'] is not None and e['rms_control_point_ratio']:
            g = groups.setdefault(_group(s), {'J': {}, 'rms': {}})
            g['J'][s] = e['cost_J_ratio']
            g['rms'][s] = e['rms_control_point_ratio']

        def cost(r):
            return (f"{fmt(r.get('cost_J'))} ({fmt(r.get('cost_J_state'))} + "
                    f"{fmt(r.get('cost_J_control'))})")
        rows.append([s, cost(a), cost(b), fmt(e['cost_J_ratio']), fmt(ea, 3, 1e3),
                     fmt(eb, 3, 1e3), fmt(e['rms_control_point_ratio'])
                     + (' †' if floor else ''), fmt(a['mean_abs_torque_Nm']),
                     fmt(b['mean_abs_torque_Nm'])])
    lines = []
    for name, g in groups.items():
        n = len(g['rms'])
        lines.append(f"{name}, {n} scenario{'s' if n > 1 else ''}: dob_adp's RMS |x1| is "
                     f"{_span(g['rms'])} times dob_pd's; dob_adp's J is "
                     f"{_span(g['J'])} of dob_pd's")
    return rows, data, lines


def _verdict(ratios: Dict[str, Dict[str, Optional[float]]]) -> List[str]:
    """Return the combined scenarios' ratios against their targets, one line each."""
    verdict = []
    for s in COMBINED:
        e = ratios.get(s)
        if not e:
            continue
        for o in ('pid', 'backstepping'):
            if e.get(o) is not None:
                verdict.append(f'{s}: dob_adp / {o} = {e[o]:.3f} '
                               f"({'meets' if e[o] <= 0.1 else 'misses'} the target <= 0.1, "
                               f'i.e. {1 / e[o]:.1f}x smaller)' if e[o] > 0
                               else f'{s}: dob_adp / {o} = 0')
        if e.get('oracle') is not None:
            verdict.append(f"{s}: dob_adp / oracle = {e['oracle']:.3f} (the gap observer lag "
                           'leaves)')
    return verdict
