"""
``bench friction``: every method on the MuJoCo plant against the patch friction (DESIGN 24).

The default scenario (the 2 m circle at 0.5 m/s across the patch on the right) on the
physics-engine plant with the patch at each ``mu`` of the sweep, from the dry floor's 0.9
down past the centripetal limit ``mu_c`` (:func:`.friction_sweep.centripetal_limit`, the
wheels' share of the weight measured from the engine's contact forces at rest). Per run
(:func:`.friction_sweep.run_friction`): the control-point error over the evaluation window
(RMS, max), the peak slip speeds over the run, the peak torque, the time at the torque limit
and whether the plant halted or the robot was lost. Writes ``friction.md``, ``friction.json``
and ``friction.png`` (error and peak slip against mu, the limits marked).
"""
from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any, Dict, Optional, Tuple

from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools.bench.common import (command_line, fmt, machine_info, md_header,
                                                md_table, pool_map, Progress, text_table,
                                                write_outputs)
from wmr_adp_control.tools.bench.friction_sweep import (centripetal_limit, friction_scenario,
                                                        LIMIT_FRACTION, LOST_M, rest_loads,
                                                        run_friction)
from wmr_adp_control.tools.report.friction_figure import friction_figure

__all__ = ['friction', 'MUS', 'QUICK_MUS', 'QUICK_DURATION_S']

MUS = (0.9, 0.3, 0.1, 0.05, 0.04, 0.03, 0.025, 0.02, 0.0175, 0.015, 0.01, 0.005)
QUICK_MUS = (0.9, 0.03, 0.01)
QUICK_DURATION_S = 40.0
HOLD_FACTOR = 2.0       # a run within this factor of its dry-floor RMS still holds the circle
HEADER = ['patch mu', 'method', '|x1| RMS [mm]', '|x1| max [mm]', 'peak slip [m/s]',
          'long. slip [m/s]', 'lat. slip [m/s]', 'peak |tau| [N m]', 'at limit [s]',
          'saturated', 'lost', 'halted']


def _job(job: Tuple[str, float, Optional[float], Optional[Tuple[float, float]]]
         ) -> Dict[str, Any]:
    return run_friction(*job)


def _derivation(lim: Dict[str, Any]) -> str:
    ld = lim['rest_loads_N']
    return f"""
## The centripetal limit mu_c

The casters are frictionless (normal-only contacts), so the two driven wheels alone supply
the horizontal force that keeps the robot on the circle. Steady state on the circle of
radius R = {lim['R_m']:g} m (the path of the axle midpoint M) at v = {lim['v_mps']:g} m/s:
yaw rate omega = v / R = {lim['omega_radps']:g} rad/s, mass m = m_G + 2 m_W =
{lim['m_kg']:g} kg, its centre C a distance c = a m_G / m = {lim['c_m']:.4f} m ahead of M.

*Force.* C moves on a circle about the centre O, so the ground must give m omega^2 (O - C).
In the body frame at M (x forward, y towards O): lateral F_y = m omega^2 R = m v^2 / R =
{lim['F_y_N']:.4f} N, longitudinal F_x = -m omega^2 c = {lim['F_x_N']:.4f} N.

*Simple limit.* The wheels carry the share f of the weight, f = (wheel normal load) / (m g);
at rest, taking moments about the front caster at x_front, f = (2 m_W + m_G (1 - a /
x_front)) / m = {lim['f_formula']:.5f}. Measured from MuJoCo's contact forces at rest
(after the plant's settling): right {ld['right']:.3f} N, left {ld['left']:.3f} N, front caster
{ld['front']:.3f} N, rear caster {ld['rear']:.3f} N (sum {ld['total']:.3f} N against m g =
{ld['weight']:.3f} N), so f = {lim['f_measured']:.5f}. The lateral force alone on the wheels'
share of the weight: **mu_c = v^2 / (R g f) = {lim['mu_c_simple']:.5f}**.

*Yaw moment.* The lateral wheel forces act at the axle, c behind C; a constant yaw rate needs
zero moment about C, b (F_xR - F_xL) = c F_y, so with F_xR + F_xL = F_x the outer (right)
wheel must push forward and the inner (left) one pull back:
F_xR = (F_x + c F_y / b) / 2 = {lim['F_xR_N']:.4f} N, F_xL = (F_x - c F_y / b) / 2 =
{lim['F_xL_N']:.4f} N. *Loads in the turn*: the ground force acts h = {lim['h_m']:g} m below C
(roll moment h F_y) and the spinning wheels precess (gyroscopic moment omega I_W (w_R + w_L),
w_R + w_L = 2 v / r); both move (h F_y + omega I_W 2 v / r) / (2 b) =
{lim['load_transfer_N']:.4f} N to the outer wheel: N_R = {lim['N_R_N']:.3f} N,
N_L = {lim['N_L_N']:.3f} N.

*Per-wheel limit.* Both wheels sit on the axle, so only the sum of their lateral forces is
fixed; each wheel's resultant must stay inside its friction circle mu N_i. The floor holds the
circle while sqrt((mu N_R)^2 - F_xR^2) + sqrt((mu N_L)^2 - F_xL^2) >= F_y; the least such mu
(bisection) is the **refined limit mu_c = {lim['mu_c_refined']:.5f}**, {100.0 * (
        lim['mu_c_refined'] / lim['mu_c_simple'] - 1.0):.0f} % above the simple one. With the
lateral force split evenly the inner wheel's demand |F_L| / N_L = {lim['demand_L']:.5f} (outer
{lim['demand_R']:.5f}) is where the first wheel reaches its limit. Below mu_c the floor cannot
hold the steady turn: the robot slides outward while it is on the patch (backstepping at
0.0175, just under the refined mu_c, already slides at 0.035 m/s and keeps its error only
because it leaves the patch after a sixth of each lap). Both limits are the steady state's: the
disturbance torques (DESIGN 2.4) where a method does not cancel them and the transients of its
feedback add to the demand, so a method can lose the circle above mu_c.
"""


def _holds(runs, methods, mus, lim) -> str:
    """Tabulate the least mu down to which each method keeps its dry-floor error."""
    top = max(mus)
    rows = []
    for m in methods:
        by = {r['mu']: r for r in runs if r['method'] == m}
        ref = by[top]['rms_control_point_error_m']
        held, first_lost = top, None
        for mu in sorted(mus, reverse=True):
            r = by[mu]
            e = r['rms_control_point_error_m']
            if r['lost'] or r['halted'] or e is None or not e <= HOLD_FACTOR * ref:
                first_lost = r
                break
            held = mu
        rows.append([m, fmt(ref, 3, 1e3), f'{held:g}', fmt(held / lim['mu_c_refined'], 3),
                     f"{first_lost['mu']:g}" if first_lost else '–',
                     fmt(first_lost['rms_control_point_error_m'], 3, 1e3) if first_lost
                     else '–'])
    header = ['method', f'RMS at mu {top:g} [mm]', 'holds down to mu', '/ refined mu_c',
              'next mu down', 'its RMS [mm]']
    return (f'\n## Where each method loses the circle\n\nHolds: RMS |x1| at most '
            f'{HOLD_FACTOR:g} x its value at mu {top:g}, not lost, not halted, at this mu and at '
            'every larger one of the grid.\n\n' + md_table(header, rows) + '\n')


def friction(args, argv=None) -> Dict[str, Any]:
    """Run ``bench friction``; print the table, write the outputs, return the JSON data."""
    quick = getattr(args, 'quick', False)
    methods = list(args.methods or METHODS)
    mus = tuple(args.mus) if getattr(args, 'mus', None) else QUICK_MUS if quick else MUS
    duration = args.duration if args.duration is not None else (
        QUICK_DURATION_S if quick else None)
    window = None if duration is None else (0.5 * duration, duration)
    jobs = [(m, mu, duration, window) for mu in mus for m in methods]
    n_jobs = max(1, min(args.jobs or (os.cpu_count() or 1), len(jobs)))
    info = machine_info()
    sc = friction_scenario(methods[0], mus[0], window)
    lim = centripetal_limit(sc, rest_loads(sc))
    wall0 = time.perf_counter()
    prog = Progress('bench friction', len(jobs))
    results = pool_map(_job, jobs, n_jobs, prog, lambda r: f"{r['mu']:g}/{r['method']}")
    prog.close()
    wall = time.perf_counter() - wall0
    by = {(r['mu'], r['method']): r for r in results}
    runs = [by[(mu, m)] for mu in mus for m in methods]
    rows = []
    for r in runs:
        rows.append([f"{r['mu']:g}", r['method'], fmt(r['rms_control_point_error_m'], 3, 1e3),
                     fmt(r['max_control_point_error_m'], 3, 1e3), fmt(r['peak_slip_mps'], 3),
                     fmt(r['peak_longitudinal_slip_mps'], 3),
                     fmt(r['peak_lateral_slip_mps'], 3), fmt(r['peak_torque_Nm'], 3),
                     fmt(r['at_limit_s'], 3), 'yes' if r['saturated'] else 'no',
                     'yes' if r['lost'] else 'no',
                     f"at {r['halted_at_s']:.2f} s" if r['halted'] else 'no'])
    lo, hi = runs[0]['eval_window_s']
    d = runs[0]['duration_s']
    os.makedirs(args.out, exist_ok=True)
    limits = {'refined mu_c': lim['mu_c_refined'], 'simple mu_c': lim['mu_c_simple']}
    friction_figure(runs, methods, limits, Path(args.out) / 'friction.png',
                    f'MuJoCo plant, default circle: error and peak slip against the patch mu '
                    f'({d:g} s, window {lo:g}-{hi:g} s)')
    cmd = command_line(argv)
    limit = runs[0]['torque_limit_Nm']
    md = [md_header('Friction: every method on the MuJoCo plant against the patch friction',
                    cmd, info),
          f'\nThe default scenario (`config/wmr.yaml`: the 2 m circle at 0.5 m/s from 10 cm '
          'outside, the sinusoidal wheel-torque disturbance) on the MuJoCo plant (`engine='
          "'mujoco'`, DESIGN 24), dry floor mu 0.9, the patch x 1..3 m, y -1..1 m (the right "
          f'side of the circle) at each mu of {", ".join(f"{m:g}" for m in mus)} (0.9: the '
          f'patch as dry as the floor). {d:g} s runs of each method under the supervisor and '
          f'the guard. |x1| (the control-point error): RMS and max over the window '
          f'{lo:g}-{hi:g} s. Peak slip: the largest over the whole run of the longitudinal '
          'slip speeds |delta_dot_R|, |delta_dot_L| ("long.") and the lateral |eta_dot| '
          f'("lat."). At limit: time with a wheel torque at the controller\'s limit '
          f'({limit:g} N m, within {100 * (1 - LIMIT_FRACTION):g} %) over the run; saturated: '
          f'any. Lost: |x1| of {LOST_M:g} m or more in the window (or no window: halted). '
          f'Halted: the plant stopped (non-finite state, unstable acceleration, off the '
          f'floor). {len(jobs)} runs in {wall:.0f} s on {n_jobs} processes. Figure: '
          '`friction.png`.\n',
          _derivation(lim), _holds(runs, methods, mus, lim) if len(mus) > 1 else '',
          '\n## Results\n', md_table([h.replace('|', '\\|') for h in HEADER], rows),
          '\n![error and peak slip against mu](friction.png)\n']
    print(f"mu_c: simple {lim['mu_c_simple']:.5f}, refined {lim['mu_c_refined']:.5f} "
          f"(f measured {lim['f_measured']:.5f}, formula {lim['f_formula']:.5f})")
    print(text_table(HEADER, rows))
    data = {'command': cmd, 'machine': info, 'duration_s': d, 'eval_window_s': [lo, hi],
            'mus': list(mus), 'methods': methods, 'wall_s': wall, 'centripetal_limit': lim,
            'runs': runs}
    write_outputs(args.out, 'friction', '\n'.join(md) + '\n', data)
    return data
