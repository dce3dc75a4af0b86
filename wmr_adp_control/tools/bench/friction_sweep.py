"""
Friction sweep on the MuJoCo plant: one run per (method, patch mu) and the centripetal limit.

:func:`run_friction` runs the default scenario (``config/wmr.yaml``: the 2 m circle at
0.5 m/s) on the physics-engine plant (DESIGN 24) with the friction of every floor patch
(``plant.mujoco.patches.rectangles``) set to ``mu``, and returns the tracking error over the
evaluation window, the peak slip speeds over the run, the torque against the controller's
limit and whether the plant halted or the robot was lost. :func:`centripetal_limit` derives
the patch friction below which the floor cannot hold the circle (``mu_c``), simple and
refined, with the wheels' share of the weight measured from the engine's contact forces at
rest. Used by ``bench friction`` and by ``test/unit/test_friction_sweep.py``.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario, Scenario
from wmr_adp_control.tools.paths import default_config
from wmr_adp_control.tools.simulate import log_metrics
from wmr_sim.mujoco_plant import MujocoPlant

__all__ = ['run_friction', 'friction_scenario', 'centripetal_limit', 'rest_loads',
           'LIMIT_FRACTION', 'LOST_M']

LIMIT_FRACTION = 0.999  # a torque within 0.1 % of the controller's limit counts as at the limit
LOST_M = 1.0            # |x1| beyond this in the window: the robot is lost (as bench traction)


def friction_scenario(method: str, mu: float, window: Optional[Tuple[float, float]] = None,
                      path: Optional[str] = None, overrides: Sequence[str] = ()) -> Scenario:
    """
    Load ``path`` (default ``config/wmr.yaml``) with ``method`` and every patch at ``mu``.

    ``window``: the evaluation window [s] (default: the scenario's).
    """
    path = path or default_config()
    base = load_scenario(path, list(overrides))
    flat = [float(v) for p in base.plant.mujoco.patches for v in (*p[:4], mu)]
    if not flat:
        raise ValueError(f'{path}: plant.mujoco.patches has no patch to set mu on')
    extra = [f'controller.method={method}',
             f'plant.mujoco.patches.rectangles=[{", ".join(repr(v) for v in flat)}]']
    if window is not None:
        extra.append(f'simulation.eval_window_s=[{window[0]!r}, {window[1]!r}]')
    return load_scenario(path, [*overrides, *extra])


def run_friction(method: str, mu: float, duration: Optional[float] = None,
                 window: Optional[Tuple[float, float]] = None, path: Optional[str] = None,
                 overrides: Sequence[str] = ()) -> Dict[str, Any]:
    """
    Run ``duration`` [s] (default: the scenario's) of ``method`` on the MuJoCo plant, patch ``mu``.

    Returns the control-point error ``|x1|`` over the evaluation window (RMS and max [m]), the
    peak slip speeds over the whole run [m/s] (longitudinal ``max |delta_dot_R|, |delta_dot_L|``,
    lateral ``max |eta_dot|`` and the larger of the two), the peak torque [N m], the time at
    the controller's torque limit over the run [s] (``saturated``: any), whether the plant
    halted (and why, at what time) and whether the robot was lost (``|x1|`` at least
    ``LOST_M`` in the window, or a halt before its end).
    """
    sc = friction_scenario(method, mu, window, path, overrides)
    duration = sc.simulation.duration_s if duration is None else duration
    dt = 1.0 / sc.controller.params.rate_hz
    steps = int(round(duration / dt))
    out = run_closed_loop(sc, duration, engine='mujoco')
    log = out['log']
    col = {name: log[:, i] for i, name in enumerate(LOG_FIELDS)}
    halted = len(log) < steps
    lo, hi = sc.simulation.eval_window_s
    try:
        m = log_metrics(sc, out)
        rms, mx = m['rms_control_point_error_m'], m['max_control_point_error_m']
    except ValueError:                          # halted before the window
        rms = mx = None
    lim = LIMIT_FRACTION * sc.controller.params.torque_limit
    tau = np.abs(np.column_stack([col['tau_R'], col['tau_L']]))
    at_limit = int(np.sum(np.any(tau >= lim, axis=1)))
    lon = float(max(np.max(np.abs(col['delta_dot_R'])), np.max(np.abs(col['delta_dot_L']))))
    lat = float(np.max(np.abs(col['eta_dot'])))
    lost = mx is None or not mx < LOST_M or not bool(np.all(np.isfinite(log)))
    return {'method': method, 'mu': mu, 'duration_s': duration, 'eval_window_s': [lo, hi],
            'rms_control_point_error_m': rms, 'max_control_point_error_m': mx,
            'peak_slip_mps': max(lon, lat), 'peak_longitudinal_slip_mps': lon,
            'peak_lateral_slip_mps': lat, 'peak_torque_Nm': float(np.max(tau)),
            'torque_limit_Nm': sc.controller.params.torque_limit,
            'at_limit_s': at_limit * dt, 'saturated': at_limit > 0,
            'halted': halted, 'halted_at_s': float(col['t'][-1]) if halted else None,
            'halt_reason': out['halt_reason'] or None, 'lost': bool(lost)}


def rest_loads(sc: Scenario) -> Dict[str, float]:
    """
    Measure the normal contact forces [N] at rest on the MuJoCo plant (after its settling).

    Keys ``right``, ``left`` (the wheels), ``front``, ``rear`` (the casters), ``total`` and
    ``weight`` (``m g``).
    """
    forces = MujocoPlant(sc.plant, 1.0 / sc.controller.params.rate_hz).contact_normal_forces()
    names = {'right_wheel': 'right', 'left_wheel': 'left', 'caster_front': 'front',
             'caster_rear': 'rear'}
    loads = {key: forces.get(geom, 0.0) for geom, key in names.items()}
    rb = sc.plant.params.robot
    loads['total'] = sum(loads.values())
    loads['weight'] = (rb.m_G + 2.0 * rb.m_W) * sc.plant.mujoco.gravity
    return loads


def _per_wheel_margin(mu: float, fx: Tuple[float, float], n: Tuple[float, float],
                      fy: float) -> float:
    """Lateral force the two wheels can still give at ``mu`` beyond ``fy`` [N] (< 0: short)."""
    room = 0.0
    for f, load in zip(fx, n):
        cap = mu * load
        if cap < abs(f):
            return -math.inf
        room += math.sqrt(cap * cap - f * f)
    return room - fy


def centripetal_limit(sc: Scenario, loads: Optional[Dict[str, float]] = None) -> Dict[str, Any]:
    """
    Derive the patch friction below which the floor cannot hold the circle (steady state).

    The casters are frictionless: the wheels' contacts alone supply the whole horizontal force
    ``m omega^2 (O - C)`` that keeps the mass centre C on its circle about the centre O, and the
    yaw moment about C must vanish (constant yaw rate). In the body frame at the axle midpoint
    M (x forward, y to the centre, M on the circle of radius R at speed v, omega = v / R), C is
    ``c = a m_G / m`` ahead of M. Forces: lateral sum ``F_y = m omega^2 R``, longitudinal sum
    ``F_x = -m omega^2 c``; moments about C: ``b (F_xR - F_xL) = c F_y``, so the outer (right)
    wheel pushes forward ``F_xR = (F_x + c F_y / b) / 2``, the inner pulls back ``F_xL = (F_x -
    c F_y / b) / 2``. The lateral split is free (both wheels sit on the axle). Normal loads:
    the static ones (``f m g`` on the wheels, ``f = (2 m_W + m_G (1 - a / x_front)) / m``) plus
    the turn's transfer to the outer wheel, ``(h F_y + omega I_W (w_R + w_L)) / (2 b)`` with h the
    height of C (roll moment of the ground force below C and the wheels' gyroscopic moment).

    Simple limit: ``mu_c = v^2 / (R g f)`` (the lateral force on the wheels' share of the
    weight). Refined: the least mu at which each wheel's resultant stays in its friction
    circle, ``sqrt((mu N_R)^2 - F_xR^2) + sqrt((mu N_L)^2 - F_xL^2) >= F_y`` (bisection).
    ``loads``: the measured rest loads (:func:`rest_loads`); the refined limit uses their wheel
    total (the formula's without).
    """
    rb = sc.plant.params.robot
    mp = sc.plant.mujoco
    tp = sc.trajectory.params
    if tp.kind != 'circle':
        raise ValueError(f'the centripetal limit is for a circle, not {tp.kind!r}')
    g, v, R = mp.gravity, tp.speed, tp.circle.radius
    m = rb.m_G + 2.0 * rb.m_W
    omega = v / R
    c = rb.a * rb.m_G / m
    h = rb.r + mp.com_height * rb.m_G / m
    f_formula = (2.0 * rb.m_W + rb.m_G * (1.0 - rb.a / mp.caster_x[0])) / m
    f_measured = (loads['right'] + loads['left']) / loads['weight'] if loads else None
    f = f_measured if f_measured is not None else f_formula
    k = m * omega * omega
    fy, fx = k * R, -k * c
    fxr, fxl = 0.5 * (fx + c * fy / rb.b), 0.5 * (fx - c * fy / rb.b)
    transfer = 0.5 * (h * fy + omega * rb.I_W * 2.0 * v / rb.r) / rb.b
    n_r, n_l = 0.5 * f * m * g + transfer, 0.5 * f * m * g - transfer
    lo, hi = max(abs(fxr) / n_r, abs(fxl) / n_l), 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _per_wheel_margin(mid, (fxr, fxl), (n_r, n_l), fy) >= 0.0:
            hi = mid
        else:
            lo = mid
    return {'m_kg': m, 'v_mps': v, 'R_m': R, 'omega_radps': omega, 'g_mps2': g,
            'c_m': c, 'h_m': h, 'f_formula': f_formula, 'f_measured': f_measured,
            'rest_loads_N': loads,
            'F_y_N': fy, 'F_x_N': fx, 'F_xR_N': fxr, 'F_xL_N': fxl,
            'N_R_N': n_r, 'N_L_N': n_l, 'load_transfer_N': transfer,
            'mu_c_simple_formula': v * v / (R * g * f_formula),
            'mu_c_simple': v * v / (R * g * f),
            'mu_c_refined': hi,
            'demand_R': math.hypot(fxr, 0.5 * fy) / n_r,
            'demand_L': math.hypot(fxl, 0.5 * fy) / n_l}
