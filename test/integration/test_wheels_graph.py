"""
A robot whose driver names, orders and turns its wheels otherwise (DESIGN 17.1), over DDS.

The plant plays a TurtleBot-style driver: joints ``wheel_left_joint`` and
``wheel_right_joint``, the left one listed first in ``joint_states`` and in the effort
command, and its motor mounted mirrored (a positive joint velocity and effort drive that side
backwards). The controller is told the same through ``wheels.*``. The oracle: the wheel map
changes the messages, not the physics, so the lockstep graph must give the offline
simulator's run on the default scenario, within the tolerance of the default graph test; and
the messages on the wire must be in the driver's convention.
"""
from __future__ import annotations

import math
import signal

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

START_TIMEOUT = 30.0
DURATION = 8.0              # simulated seconds
POSE_TOLERANCE = 1e-6       # m, rad: as test_nodes_integration
WHEELS = ('wheels.right_joint:=wheel_right_joint', 'wheels.left_joint:=wheel_left_joint',
          'wheels.left_sign:=-1.0',
          'wheels.command_joints:=[wheel_left_joint, wheel_right_joint]')


def _wheels_args():
    out = []
    for a in WHEELS:
        out += ['-p', a]
    return out


def test_turtlebot_style_driver_with_a_mirrored_motor_tracks_as_the_model(
        launcher, probe, config_file, record_property):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS
    from wmr_sim.ros import messages as rm

    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data)
    js, js_sub = probe.subscribe(JointState, '/joint_states',
                                 lambda m: (list(m.name), list(m.velocity), m.header.stamp))
    cmds, cmd_sub = probe.subscribe(
        Float64MultiArray, '/wheel_effort_controller/commands',
        lambda m: (rm.array_fields(m), list(m.data), rm.command_stamp(m)))
    plant = launcher.start('plant', *_params(config_file), *_wheels_args())
    ctrl = launcher.start('controller', *_params(config_file), *_wheels_args())
    # The probe matches every writer it compares before the loop can close (DESIGN 8.2).
    assert probe.spin_until(lambda: min(s.get_publisher_count()
                                        for s in (gt_sub, js_sub, cmd_sub)) > 0,
                            START_TIMEOUT), plant.output() + ctrl.output()
    traj = launcher.start('trajectory', *_params(config_file))
    last_t = DURATION - 0.01 - 1e-9
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][0] >= last_t, 120.0), \
        plant.output()[-2000:] + ctrl.output()[-2000:]
    probe.spin_for(0.5)
    for proc in (plant, traj, ctrl):
        assert proc.stop(signal.SIGINT) == 0, proc.output()[-2000:]
    _no_traceback(plant, traj, ctrl)

    # The physics: the offline run of the same scenario (which has no messages at all).
    offline = run_closed_loop(load_scenario(str(config_file)), duration=DURATION)['log']
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    rows = {round(r[g['t']], 6): r for _, r in gt}
    ts = [t for t in offline[:, f['t']] if round(t, 6) in rows]
    assert len(ts) == len(offline)
    keys = ('x', 'y', 'psi', 'tau_R', 'tau_L', 'w_R', 'w_L')
    graph = np.array([[rows[round(t, 6)][g[k]] for k in keys] for t in ts])
    pos = np.hypot(graph[:, 0] - offline[:, f['x']], graph[:, 1] - offline[:, f['y']])
    record_property('max_pose_difference_m', float(pos.max()))
    assert pos.max() < POSE_TOLERANCE
    assert np.abs(graph[:, 2] - offline[:, f['psi']]).max() < POSE_TOLERANCE
    assert np.abs(graph[:, 3:5] - offline[:, [f['tau_R'], f['tau_L']]]).max() < 1e-6
    cp = np.hypot(offline[:, f['x1_1']], offline[:, f['x1_2']])
    print(f'\nmax |p_graph - p_offline| = {pos.max():.3g} m; control-point error at '
          f'{DURATION} s: {cp[-1] * 1e3:.2f} mm')

    # The wire: joint_states in the driver's order and signs; the command likewise.
    names, vel, _ = js[-1][1]
    assert names == ['wheel_left_joint', 'wheel_right_joint']
    w_R, w_L = graph[-1, 5], graph[-1, 6]
    assert w_L > 1.0 and w_R > 1.0                       # driving forward
    last_js = {round(m[2].sec + m[2].nanosec * 1e-9, 6): m[1] for _, m in js}
    v = last_js[round(ts[-1], 6)]
    assert math.isclose(v[0], -w_L, rel_tol=1e-12) and math.isclose(v[1], w_R, rel_tol=1e-12)
    fields, data, _ = cmds[-1][1]
    assert fields == ('tau_L', 'tau_R')
    # Every command's effort is the torque the plant applied from the state it answers (its
    # stamp mark, DESIGN 8.3), with the driver's sign, in its order. The step-0 handshake's
    # re-sent state is answered again with the same command: those repeats must agree too.
    applied = {round(r[g['t']], 6): (r[g['tau_R']], r[g['tau_L']]) for _, r in gt}
    answers = {}
    for _, (fl, c, stamp) in cmds:
        if fl == ('tau_L', 'tau_R') and stamp is not None and stamp >= 0:
            answers.setdefault(round(stamp * 1e-9, 6), []).append(tuple(c))
    # The probe may have the plant's truth of the newest step but not yet the command, which
    # comes from another writer; one writer's samples arrive in order, so every step up to the
    # newest answered one must have its answers.
    newest = max(answers)
    assert newest >= DURATION and {t for t in applied if t <= newest} <= set(answers)
    for t, (tau_r, tau_l) in applied.items():
        if t <= newest:
            assert set(answers[t]) == {(-tau_l, tau_r)}, (t, answers[t])
