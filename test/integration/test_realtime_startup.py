"""
A real-time graph whose trajectory or controller comes up late (DESIGN 8.4, 14).

The robot waits, then converges. The installed plant and one of the trajectory and the
controller start in real time; the other starts 5 s later. A late trajectory finds the robot at
the start of its path; a late controller finds the reference about 2 m along it, so the
supervisor's recovery law brings the robot there (DESIGN 14). Until
the controller has all its inputs it publishes nothing, and until the plant takes its first
command it is not armed: zero torque, no exogenous disturbance. The oracles:

* no command on the command topic before the late node starts;
* every ground-truth sample of the plant stamped before the controller's first step has the
  configured initial pose exactly, zero torque and zero disturbance torque (the default
  scenario's 1 N m sinusoid would move the robot by centimetres in those seconds);
* after the first step the disturbance acts (the plant armed), and the control-point error
  comes into the band of the real-time tests (3x the nominal RMS + 1 mm; nominal: the offline
  run of the same scenario) within 15 s of the first step and stays there for 10 s.

Assertions are on stamps and samples, none on wall-clock time. A machine too loaded to run
the graph in real time (controller steps more than ``state_timeout_s`` apart in the compared
window) skips, as the other real-time graph tests do.
"""
from __future__ import annotations

import math
import signal

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

LATE_S = 5.0             # the late node starts this long after the plant and the other [s]
CONVERGE_S = 15.0        # from the first step, by when the error is in the band (issue 15) [s]
TAIL_S = 10.0            # how long it then stays there [s]
NOMINAL_WINDOW_S = (8.0, 20.0)   # the nominal run's window (test_lossy_state.py) [s]
START_TIMEOUT = 30.0
WALL = ['-p', 'use_sim_time:=false']
RT = ['-p', 'lockstep:=false']


def _nominal_rms(config_file) -> float:
    """RMS control-point error of the offline run of the scenario over NOMINAL_WINDOW_S [m]."""
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario

    log = run_closed_loop(load_scenario(str(config_file)), duration=NOMINAL_WINDOW_S[1])['log']
    f = {k: i for i, k in enumerate(LOG_FIELDS)}
    t = log[:, f['t']]
    sel = (t >= NOMINAL_WINDOW_S[0]) & (t <= NOMINAL_WINDOW_S[1])
    return float(np.sqrt(np.mean(log[sel, f['x1_1']] ** 2 + log[sel, f['x1_2']] ** 2)))


@pytest.mark.parametrize('late', ['trajectory', 'controller'])
def test_late_node_robot_waits_unarmed_then_converges(late, launcher, probe, config_file,
                                                      record_property):
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    sc = load_scenario(str(config_file))
    timeout_s = sc.controller.state_timeout_s
    g = {k: i for i, k in enumerate(GROUND_TRUTH_FIELDS)}
    e = {k: i for i, k in enumerate(TRACKING_ERROR_FIELDS)}
    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data)
    te, te_sub = probe.subscribe(Float64MultiArray, '/controller/tracking_error', _data)
    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _data)
    args = {'controller': (*_params(config_file), *RT, *WALL),
            'trajectory': (*_params(config_file), *WALL)}
    early = 'controller' if late == 'trajectory' else 'trajectory'
    plant = launcher.start('plant', *_params(config_file), *RT)
    first_up = launcher.start(early, *args[early])
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0
                            and (late == 'controller' or (te_sub.get_publisher_count() > 0
                                                          and cmd_sub.get_publisher_count() > 0)),
                            START_TIMEOUT), plant.output() + first_up.output()
    # LATE_S counts from the plant's first sample at the probe (discovery can take seconds on a
    # loaded machine), so that the seconds before the late node are observed, not only waited.
    assert probe.spin_until(lambda: len(gt) > 0, START_TIMEOUT), plant.output()
    probe.spin_for(LATE_S)
    assert cmds == [] and te == [], f'{len(cmds)} commands before the {late} started'
    n_gt = len(gt)
    second = launcher.start(late, *args[late])
    ctrl, traj = (first_up, second) if late == 'trajectory' else (second, first_up)
    run_s = CONVERGE_S + TAIL_S
    assert probe.spin_until(lambda: len(te) > 0 and te[-1][1][e['t']] - te[0][1][e['t']] >= run_s,
                            run_s * 4 + START_TIMEOUT), \
        '\n'.join(p.output()[-1500:] for p in (plant, ctrl, traj))
    for p in (traj, ctrl, plant):
        assert p.stop(signal.SIGINT) == 0, p.output()[-2000:]
    _no_traceback(plant, ctrl, traj)

    # Before the first command: not armed, the robot stands exactly where it was put. The first
    # command is read off the plant's own ground truth (the first sample with a torque or a
    # disturbance): the probe may miss a late controller's first tracking-error messages while
    # discovery completes, so te[0] can be later than the controller's first step.
    acted = [r[g['t']] for _, r in gt
             if any(r[g[k]] != 0.0 for k in ('tau_R', 'tau_L', 'tau_d_R', 'tau_d_L'))]
    assert acted, 'the plant never applied a torque'
    first = acted[0]
    before = [r for _, r in gt if r[g['t']] < first]
    pose = tuple(sc.plant.initial_pose)
    record_property('samples_before_first_step', len(before))
    print(f'\n{len(before)} ground-truth samples before the first command ({n_gt} before the '
          f'{late} started), over {before[-1][g["t"]] - before[0][g["t"]]:.2f} s of stamps')
    # Nothing acted before the late node was up (the first n_gt samples) ...
    assert len(before) >= n_gt >= 100, (len(before), n_gt)
    # ... and until the first command the robot did not move at all.
    moved = [r for r in before if (r[g['x']], r[g['y']], r[g['psi']]) != pose]
    assert not moved, f'{len(moved)} samples off the initial pose {pose}, first {moved[0][:4]}'
    # Armed by the first command: the disturbance torque acts from then on.
    assert any(r[g['tau_d_R']] != 0.0 for _, r in gt if r[g['t']] > first)
    assert 'armed at t = ' in plant.stderr(), plant.stderr()[-2000:]

    # After it: into the nominal band within CONVERGE_S, and there for TAIL_S.
    rows = [r for _, r in te]
    t = np.array([r[e['t']] for r in rows]) - first
    cp = np.hypot([r[e['x1_1']] for r in rows], [r[e['x1_2']] for r in rows])
    in_tail = (t >= CONVERGE_S) & (t <= CONVERGE_S + TAIL_S)
    starved = (np.diff(t) > timeout_s) & in_tail[1:]
    if starved.any():
        pytest.skip(f'the machine did not run the graph in real time: {int(starved.sum())} '
                    f'controller steps more than {timeout_s} s apart in the compared window')
    nominal = _nominal_rms(config_file)
    band = 3.0 * nominal + 1e-3
    tail = cp[in_tail]
    rms_tail = float(np.sqrt(np.mean(tail ** 2)))
    outside = np.nonzero(cp > band)[0]
    settle = float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else (
        math.inf if outside.size else 0.0)
    record_property('first_step_control_point_error_m', float(cp[0]))
    record_property('rms_tail_m', rms_tail)
    record_property('time_into_band_s', settle)
    print(f'first step: |x1| {cp[0]:.3f} m, position error {rows[0][e["position_error"]]:.3f} '
          f'm; |x1| last outside the band ({band * 1e3:.2f} mm) at {settle:.2f} s; RMS |x1| '
          f'over [{CONVERGE_S:g}, {CONVERGE_S + TAIL_S:g}] s {rms_tail * 1e3:.2f} mm (nominal '
          f'offline {nominal * 1e3:.2f} mm); max |x1| there {tail.max() * 1e3:.2f} mm')
    assert tail.size > 100
    assert rms_tail <= band
