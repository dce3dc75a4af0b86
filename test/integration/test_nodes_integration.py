"""
The installed plant, trajectory and controller executables as a ROS graph (DESIGN 8, 10).

Each test starts the executables that ``ros2 run wmr_adp_control <exe>`` would start, as
separate processes talking DDS on localhost, and ends them in teardown. Each test runs its
graph in a ROS domain of its own outside the 1..100 that conftest/Makefile hand out per run
(a second plant on the same domain, e.g. another run's, would break lockstep); the fixtures
(domain, launcher, probe, config_file) are in conftest.py. All waits are bounded.
"""
from __future__ import annotations

import json
import math
import signal
import time

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

DURATION = 15.0          # simulated seconds of the lockstep comparison
WINDOW = (5.0, DURATION)  # tracking metrics after the transient
POSE_TOLERANCE = 1e-6    # m: lockstep graph vs offline simulator
START_TIMEOUT = 30.0     # s: process start + discovery on a loaded 2-core machine


# --- lockstep: the graph is the offline simulator ---------------------------------------------

def test_lockstep_graph_reproduces_offline_run(launcher, probe, config_file, record_property):
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    # Transient local: the evaluation streams keep their start for a probe that matches late.
    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data,
                                 transient_local=True)
    te, te_sub = probe.subscribe(Float64MultiArray, '/controller/tracking_error', _data,
                                 transient_local=True)
    cmds, _ = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands', _data)
    # Start order: Fast DDS does not always deliver transient-local history to a reader that
    # matched late (eProsima/Fast-DDS#3822; seen here: tracking_error from t = 7.63 s only).
    # The loop cannot close before the trajectory's first reference, so the plant and the
    # controller start first, the probe is matched to both, and the trajectory starts last.
    plant = launcher.start('plant', *_params(config_file))
    ctrl = launcher.start('controller', *_params(config_file))
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0
                            and te_sub.get_publisher_count() > 0, START_TIMEOUT), \
        plant.output() + ctrl.output()
    traj = launcher.start('trajectory', *_params(config_file))
    last_t = DURATION - 0.01 - 1e-9
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][0] >= last_t, 120.0), \
        f'lockstep run did not reach t = {DURATION} s:\n{plant.output()[-2000:]}'
    assert probe.spin_until(lambda: bool(te) and te[-1][1][0] >= last_t, 10.0)
    # Real-time factor over the last 5 s (rows that arrived live, not in the late-join burst).
    live = [(a, r[0]) for a, r in gt if r[0] >= DURATION - 5.0]
    wall = live[-1][0] - live[0][0]
    sim = live[-1][1] - live[0][1]
    rtf = sim / wall
    record_property('lockstep_real_time_factor', rtf)
    print(f'\nlockstep: {sim:.2f} s simulated in {wall:.2f} s wall: {rtf:.1f}x real time')

    offline = run_closed_loop(load_scenario(str(config_file)), duration=DURATION)['log']
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    rows = {round(r[g['t']], 6): r for _, r in gt}
    missing = [t for t in offline[:, f['t']] if round(t, 6) not in rows]
    assert not missing, f'{len(missing)} steps without ground truth, first at t = {missing[0]}'
    graph = np.array([[rows[round(t, 6)][g[k]] for k in ('x', 'y', 'psi', 'tau_R', 'tau_L')]
                      for t in offline[:, f['t']]])
    pos_err = np.hypot(graph[:, 0] - offline[:, f['x']], graph[:, 1] - offline[:, f['y']])
    record_property('max_pose_difference_m', float(pos_err.max()))
    print(f'max |p_graph - p_offline| = {pos_err.max():.3g} m, '
          f"max |psi diff| = {np.abs(graph[:, 2] - offline[:, f['psi']]).max():.3g} rad")
    assert pos_err.max() < POSE_TOLERANCE
    assert np.abs(graph[:, 2] - offline[:, f['psi']]).max() < POSE_TOLERANCE
    assert np.abs(graph[:, 3:] - offline[:, [f['tau_R'], f['tau_L']]]).max() < 1e-6

    # Tracking: control-point error |x1| from the controller's own topic over the window.
    e = {name: i for i, name in enumerate(TRACKING_ERROR_FIELDS)}
    te_rows = {round(r[e['t']], 6): r for _, r in te}
    sel = (offline[:, f['t']] >= WINDOW[0] - 1e-9) & (offline[:, f['t']] <= WINDOW[1])
    got = np.array([round(t, 6) in te_rows for t in offline[:, f['t']]])
    lost = int((sel & ~got).sum())
    assert lost == 0, (f'tracking_error missing at {lost} of {int(sel.sum())} steps of the '
                       f'window; {len(te_rows)} samples from t = {min(te_rows, default=None)}')
    ts = offline[sel, f['t']]
    cp_graph = np.array([math.hypot(te_rows[round(t, 6)][e['x1_1']],
                                    te_rows[round(t, 6)][e['x1_2']]) for t in ts])
    cp_off = np.hypot(offline[sel, f['x1_1']], offline[sel, f['x1_2']])
    assert np.abs(cp_graph - cp_off).max() < POSE_TOLERANCE   # the controller's x1 is the same
    rms_graph = float(np.sqrt(np.mean(cp_graph ** 2)))
    rms_off = float(np.sqrt(np.mean(cp_off ** 2)))
    record_property('rms_control_point_error_m', rms_graph)
    print(f'RMS control-point error over {WINDOW}: graph {rms_graph:.4f} m, '
          f'offline {rms_off:.4f} m')
    assert abs(rms_graph - rms_off) <= 0.01 * rms_off
    assert rms_graph < 0.05  # sanity bound: offline gives 3.2 mm on config/wmr.yaml (2026-12)

    # Plant gone -> the controller publishes zero torque (lockstep watchdog, wall time).
    assert plant.stop(signal.SIGTERM) == 0, plant.stderr()
    n = len(cmds)
    assert probe.spin_until(lambda: any(c == [0.0, 0.0] for _, c in cmds[n:]), 10.0), \
        ctrl.stderr()[-2000:]
    assert traj.stop(signal.SIGINT) == 0, traj.stderr()
    assert ctrl.stop(signal.SIGINT) == 0, ctrl.stderr()
    _no_traceback(plant, traj, ctrl)


# --- watchdogs ----------------------------------------------------------------------------------

def test_plant_applies_zero_torque_when_the_controller_stops(launcher, probe, config_file,
                                                             tmp_path):
    """
    Lockstep: a controller stopped by SIGTERM leaves zero torque from the next step on.

    Its lifecycle shutdown answers the next step with zero (DESIGN 17.2); the plant then steps
    on its lockstep timeout with that zero held. (A controller that dies without shutting
    down, kill -9, leaves the last command held for command_timeout_s: test_faults.) Also:
    the controller checkpoints its weights periodically and on SIGTERM.
    """
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.weights_io import load_weights

    weights_file = tmp_path / 'weights.json'
    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data,
                                 transient_local=True)
    w, w_sub = probe.subscribe(Float64MultiArray, '/controller/critic_weights', _data,
                               transient_local=True)
    plant = launcher.start('plant', *_params(config_file), '-p', 'lockstep_timeout_s:=0.2',
                           '-p', 'command_timeout_s:=0.05')
    launcher.start('trajectory', *_params(config_file))
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0, START_TIMEOUT)
    ctrl = launcher.start('controller', *_params(config_file), '-p',
                          f'weights_file:={weights_file}', '-p', 'weights_save_period_s:=0.2')
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][0] >= 3.0 and len(w) > 100, 60.0), \
        plant.output()
    assert probe.spin_until(weights_file.exists, 5.0), 'no periodic weights checkpoint'
    assert any(abs(r[11]) > 1e-3 or abs(r[12]) > 1e-3 for _, r in gt), 'no torque applied'
    t_sigterm = time.time()
    assert ctrl.stop(signal.SIGTERM) == 0, ctrl.stderr()
    t_stop = gt[-1][1][0]
    # On shutdown the controller saved its last weights (newer than any checkpoint).
    assert weights_file.stat().st_mtime >= t_sigterm - 0.01
    assert 'saved critic weights' in ctrl.stderr()
    saved, meta = load_weights(str(weights_file))
    assert any(abs(v) > 0.0 for v in saved), 'weights never learned'
    probe.spin_for(1.0)   # drain what the controller published before it died
    received = [tuple(x) for _, x in w]
    assert meta['controller_steps'] >= len(received) > 100
    # The last published weights are the saved ones, unless the probe lost the tail
    # (the controller's DDS writer is gone before a lagging reader got everything).
    assert received[-1] == saved or saved not in received[:-1], (saved, received[-3:])
    # The plant goes on stepping with timeouts, at exactly zero torque from the next step.
    assert probe.spin_until(lambda: sum(r[0] > t_stop for _, r in gt) >= 15, 30.0), \
        plant.output()[-2000:]
    taus = [(r[11], r[12]) for _, r in gt if r[0] > t_stop - 1.0]
    first_zero = next(i for i, tau in enumerate(taus) if tau == (0.0, 0.0))
    assert all(tau == (0.0, 0.0) for tau in taus[first_zero:])
    # Before it: the last fresh command, once (not held: the zero answered the next step).
    assert first_zero > 0 and taus[first_zero - 1] != taus[first_zero - 2], \
        taus[max(0, first_zero - 10):first_zero + 2]
    assert 'zero torque sent' in ctrl.stderr()
    assert plant.stop(signal.SIGINT) == 0
    _no_traceback(plant, ctrl)

    # A new controller loads the checkpoint at start-up.
    ctrl2 = launcher.start('controller', *_params(config_file), '-p',
                           f'weights_file:={weights_file}')
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline and 'weights from' not in ctrl2.stderr():
        time.sleep(0.1)
    assert 'weights from' in ctrl2.stderr(), ctrl2.output()
    assert ctrl2.stop(signal.SIGINT) == 0
    _no_traceback(ctrl2)


def test_real_time_mode_and_controller_zero_torque_when_the_plant_stops(launcher, probe,
                                                                        config_file):
    """
    Real time (wall clock, no /clock): the graph runs; without a plant the torque is zero.

    Stopping the plant makes the controller publish zero torque after state_timeout_s.
    """
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    wall = ['-p', 'use_sim_time:=false']
    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _data, reliable=False)
    odom, _ = probe.subscribe(Odometry, '/odom', lambda m: m.pose.pose.position.x,
                              reliable=False)
    plant = launcher.start('plant', *_params(config_file), '-p', 'lockstep:=false')
    traj = launcher.start('trajectory', *_params(config_file), *wall)
    ctrl = launcher.start('controller', *_params(config_file), '-p', 'lockstep:=false', *wall)
    assert probe.spin_until(lambda: sum(c != [0.0, 0.0] for _, c in cmds) >= 50, 60.0), \
        ctrl.output()[-2000:]
    assert probe.spin_until(lambda: len({round(x, 9) for _, x in odom}) > 5, 30.0), \
        'robot not moving'
    # Malformed commands are rejected by the plant (counted, throttled warning).
    bad_pub = probe.node.create_publisher(Float64MultiArray, '/wheel_effort_controller/commands',
                                          10)
    assert probe.spin_until(lambda: bad_pub.get_subscription_count() > 0, START_TIMEOUT)
    # Best effort: a sample sent before the plant's reader has matched this writer is lost
    # (seen under load), so send them again until the plant reports both rejections (its
    # warning is throttled to one a second: the second reason can come a second later).
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not ('rejected command' in plant.stderr()
                                               and 'expected 2 efforts' in plant.stderr()):
        for data in ([1.0, 2.0, 3.0], [float('nan'), 0.0]):
            bad_pub.publish(Float64MultiArray(data=data))
        probe.spin_for(0.2)
    assert 'rejected command' in plant.stderr() and 'expected 2 efforts' in plant.stderr()
    assert plant.stop(signal.SIGTERM) == 0, plant.stderr()
    t0 = time.monotonic()
    assert probe.spin_until(
        lambda: [c for a, c in cmds if a > t0 + 0.5][-5:] == [[0.0, 0.0]] * 5, 10.0), \
        ctrl.stderr()[-2000:]
    assert 'zero torque' in ctrl.stderr()
    assert traj.stop(signal.SIGTERM) == 0
    assert ctrl.stop(signal.SIGINT) == 0
    _no_traceback(plant, traj, ctrl)


# --- parameters ----------------------------------------------------------------------------

def test_runtime_parameter_changes_and_diagnostics(launcher, probe, config_file):
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from wmr_adp_control.ros import adapters as ad
    from wmr_sim.ros import stamps
    from wmr_adp_control.trajectories import Reference

    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics',
                               lambda m: {kv.key: kv.value for kv in m.status[0].values})
    ctrl = launcher.start('controller', *_params(config_file))
    ok = probe.set_parameters('/controller', {'observer.gain': 20.0})
    assert [r.successful for r in ok] == [True], ok
    assert probe.get_parameters('/controller', ['observer.gain']) == [20.0]
    ok = probe.set_parameters('/controller', {'lambda': 2})  # an int for a float: accepted
    assert ok[0].successful, ok[0].reason

    bad = probe.set_parameters('/controller', {'e1_min': 0.5})   # > lookahead 0.2
    assert not bad[0].successful
    assert 'controller.e1_min' in bad[0].reason and 'lookahead' in bad[0].reason
    bad = probe.set_parameters('/controller', {'critic.R': [1.0, 0.0, 0.0, -1.0]})
    assert not bad[0].successful and 'critic.R' in bad[0].reason, bad[0].reason
    bad = probe.set_parameters('/controller', {'lambda': -1.0})
    assert not bad[0].successful and 'lambda' in bad[0].reason, bad[0].reason
    bad = probe.set_parameters('/controller', {'method': 'adp'})
    assert not bad[0].successful and 'controller.method' in bad[0].reason, bad[0].reason
    assert probe.get_parameters('/controller', ['e1_min', 'method', 'lambda']) == \
        [0.05, 'dob_adp', 2]
    # A reference for the wrong joint is rejected and counted in /diagnostics (~1 Hz).
    ref_pub = probe.node.create_publisher(MultiDOFJointTrajectory, '/reference', 10)
    assert probe.spin_until(lambda: ref_pub.get_subscription_count() > 0, START_TIMEOUT)
    bad_ref = ad.reference_msg(stamps.ns_to_stamp(0), Reference(0, 0, 0, 0, 0, 0, 0, 0, 0))
    bad_ref.joint_names = ['base_footprint']
    ref_pub.publish(bad_ref)
    assert probe.spin_until(lambda: bool(diags) and diags[-1][1]['rejected_reference'] == '1',
                            10.0), diags[-1:]
    assert {'saturated_steps', 'e1_clamped_steps', 'stale_events', 'weight_norm',
            'hjb_residual', 'rejected_odom', 'rejected_joint_states'} <= set(diags[-1][1])
    assert 'joint_names must be' in ctrl.stderr()
    assert ctrl.stop(signal.SIGINT) == 0
    assert 'parameters updated: observer.gain=20.0' in ctrl.stderr()
    _no_traceback(ctrl)


def _edit(src, dst, replace):
    text = src.read_text()
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new, 1)
    dst.write_text(text)
    return dst


def test_bad_configuration_stops_the_node_naming_the_parameter(launcher, config_file,
                                                               tmp_path):
    bad_weights = tmp_path / 'bad_weights.json'
    bad_weights.write_text(json.dumps({'format': 'something else'}))
    cases = {
        'out_of_range': ('plant', _edit(config_file, tmp_path / 'range.yaml',
                                        [('m_G: 10.0', 'm_G: -1.0')]), [], 'plant.robot.m_G'),
        'unknown_key': ('controller', _edit(config_file, tmp_path / 'unknown.yaml',
                                            [('lambda: 1.0', 'lambda: 1.0\n    lamda: 2.0')]),
                        [], 'controller.lamda: unknown parameter'),
        'malformed_yaml': ('trajectory', _edit(config_file, tmp_path / 'malformed.yaml',
                                               [('speed: 0.5', 'speed: [0.5')]), [],
                           'malformed.yaml'),
        'inconsistent': ('controller', _edit(config_file, tmp_path / 'e1.yaml',
                                             [('e1_min: 0.05', 'e1_min: 0.5')]), [],
                         'controller.e1_min'),
        'wrong_type': ('plant', config_file, ['-p', 'max_effort:=high'], 'plant.max_effort'),
        'bad_weights': ('controller', config_file, ['-p', f'weights_file:={bad_weights}'],
                        'controller.weights_file'),
        'offline_only_method': ('controller', config_file, ['-p', 'method:=oracle'],
                                "controller.method: 'oracle'"),
    }
    procs = {name: launcher.start(exe, *_params(cfg), *extra)
             for name, (exe, cfg, extra, _) in cases.items()}
    for name, proc in procs.items():
        rc = proc.wait(60.0)
        text = proc.output()
        assert rc == 2, f'{name}: exit code {rc}\n{text}'
        assert cases[name][3] in text, f'{name}:\n{text}'
        assert 'Traceback' not in text, f'{name}:\n{text}'


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signals_end_nodes_cleanly(launcher, config_file, sig):
    procs = [launcher.start(exe, *_params(config_file))
             for exe in ('plant', 'trajectory', 'controller')]
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline and not all(
            '[INFO]' in p.stderr() for p in procs):  # each logged its start-up line
        time.sleep(0.1)
    time.sleep(0.5)
    for p in procs:
        p.send(sig)
    for p in procs:
        assert p.wait(20.0) == 0, p.output()
    _no_traceback(*procs)
