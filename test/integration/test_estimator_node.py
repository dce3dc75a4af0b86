"""
The installed ``estimator`` executable (DESIGN 16.5): in the lockstep graph, and alone.

The graph: plant (wheel odometry, IMU, 10 Hz fixes 50 ms late, no odom), estimator, controller
and trajectory as separate processes over DDS, as ``config/scenarios/
eight_slippery_patch_sensors.yaml`` runs them. Alone: the estimator with a fake sensor publisher
in the test process (real time, wall clock). Each test runs in its own ROS domain
(conftest.py); every wait is bounded and the assertions are on the data, not on timing.
"""
from __future__ import annotations

import math
import signal

from nodes_harness import (data as _data, diagnostics as _diag, no_traceback as _no_traceback,
                           params as _params)
import numpy as np
import pytest

pytestmark = pytest.mark.integration

START_TIMEOUT = 30.0     # s: process start + discovery on a loaded 2-core machine
DURATION = 20.0          # simulated seconds of the graph run
SETTLED = 10.0           # s: the errors are checked from here on
# Estimate |odom - truth| of M after 10 s. The estimator's unit figures on a slipping path
# (DESIGN 16.4: 1 cm fixes at 10 Hz, 50 ms late): RMS 0.72 cm, max 1.8 cm. Here the fixes are
# 1 cm too and the plant slips on a 30 % patch; bounds with a margin of about 2.5.
ESTIMATE_RMS_BOUND = 0.02    # m
ESTIMATE_MAX_BOUND = 0.05    # m
# Tracking |p_d - M| (the true M) after 10 s. The controller tracks the estimate, so the true
# error is the estimation error plus the perfect-odom tracking error (simulate on
# eight_slippery_patch: max 0.83 mm over [10, 20] s) plus the response to the estimate's noise.
TRACKING_MAX_BOUND = 0.06    # m
SCENARIO = 'eight_slippery_patch_sensors.yaml'


def _latest(diags, node):
    """Return the newest status of ``node`` (the name before ':'), None if none."""
    for _, arr in reversed(diags):
        for d in arr:
            if d['name'].split(':')[0] == node:
                return d
    return None


def _odom(msg):
    """Return ``(stamp_ns, x, y, yaw, var_x, var_y, var_yaw, twist variances...)``."""
    from wmr_sim.ros.sensor_messages import odom_reading_from_msg
    from wmr_sim.ros.stamps import stamp_to_ns

    r = odom_reading_from_msg(msg)
    return (stamp_to_ns(msg.header.stamp), r.x, r.y, r.psi) + r.pose_var + r.twist_var


def _running_rates(diags, node, count_key, min_iterations=50):
    """
    Return the ``loop_rate_hz`` values of ``node``'s windows in which its loop ran throughout.

    At least ``min_iterations`` in the window and in the one before: not the start, whose
    window also holds the wait for the loop to close.
    """
    rows = [d for _, arr in diags for d in arr if d['name'].split(':')[0] == node]
    counts = [int(d[count_key]) for d in rows]
    return [float(rows[k]['loop_rate_hz']) for k in range(2, len(rows))
            if counts[k] - counts[k - 1] >= min_iterations
            and counts[k - 1] - counts[k - 2] >= min_iterations
            and rows[k].get('loop_rate_hz', 'n/a') != 'n/a']


@pytest.fixture
def scenario(install_prefix):
    path = install_prefix / 'share' / 'wmr_adp_control' / 'config' / 'scenarios' / SCENARIO
    assert path.is_file(), path
    return path


# --- the lockstep graph through the estimator ------------------------------------------------

def test_lockstep_graph_closes_through_the_estimator(launcher, probe, scenario, record_property):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.trajectories import reference
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data,
                                 transient_local=True)
    odom, odom_sub = probe.subscribe(Odometry, '/odom', _odom)
    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _data)
    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diag)
    plant = launcher.start('plant', *_params(scenario))
    est = launcher.start('estimator', *_params(scenario))
    ctrl = launcher.start('controller', *_params(scenario))
    # The loop cannot close before the first reference: match the probe first (DESIGN 8.2).
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0
                            and odom_sub.get_publisher_count() > 0
                            and cmd_sub.get_publisher_count() > 0, START_TIMEOUT), \
        plant.output() + est.output() + ctrl.output()
    traj = launcher.start('trajectory', *_params(scenario))
    last_t = DURATION - 0.01 - 1e-9
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][0] >= last_t, 120.0), \
        f'did not reach t = {DURATION} s:\n{plant.output()[-2000:]}\n{est.output()[-2000:]}'
    probe.spin_for(1.5)     # one more diagnostics round
    status = {n: _latest(diags, n) for n in ('plant', 'estimator', 'controller')}
    # The plant first: no truth after it stops. The probe takes truth, odom and commands from
    # three writers in whatever order DDS delivers them, so drain what is in flight before
    # counting (command k is sent before truth k, but may arrive after it).
    assert plant.stop(signal.SIGINT) == 0, plant.stderr()[-2000:]
    probe.spin_for(1.0)
    for proc in (traj, ctrl, est):
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()[-2000:]
    _no_traceback(plant, traj, ctrl, est)

    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    truth = {round(r[g['t']] * 1e9): r for _, r in gt}
    steps = sorted(truth)
    assert steps[0] == 0 and len(steps) >= round(DURATION / 0.01) - 1
    # One odom per plant step at the step's stamp (step 0 also once per handshake re-send).
    stamps = [o[0] for _, o in odom]
    assert stamps == sorted(stamps)
    assert set(steps) <= set(stamps)
    assert len(stamps) - len(set(stamps)) == stamps.count(0) - 1
    # The loop never timed out and the controller answered every step.
    assert status['plant'] is not None and status['plant']['lockstep_timeouts'] == '0', status
    assert len(cmds) >= len(steps)      # a step's truth is published once its command is taken
    ctl = status['controller']
    assert ctl is not None and ctl['zero_torque_steps'] == '0' and ctl['stale_events'] == '0'
    e = status['estimator']
    assert e is not None and e['stale'] == 'False' and e['nonfinite_estimates'] == '0', e
    assert all(e[f'rejected_{k}'] == '0' for k in ('imu', 'wheel_odom', 'fix')), e
    # Loop rate (DESIGN 17.3): in lockstep the plant's steps, the estimator's odom and the
    # controller's steps are one loop, measured by three nodes with their own clocks. Over
    # the run their median rates agree (a loop counted twice, or not at all, would not).
    rates = {node: _running_rates(diags, node, count) for node, count in (
        ('plant', 'steps'), ('controller', 'steps'), ('estimator', 'published'))}
    print('loop rates [Hz]: ' + '; '.join(f'{n} {np.median(r):.0f} ({len(r)} windows)'
                                          for n, r in rates.items()))
    assert all(len(r) >= 2 for r in rates.values()), rates
    for node in ('controller', 'estimator'):
        assert np.median(rates[node]) == pytest.approx(np.median(rates['plant']), rel=0.25), \
            rates
    # Every 10 Hz fix up to the newest one was fused (none dropped as too late, none lost).
    assert int(e['accepted_fix']) == round(10 * float(e['last_stamp_fix'])) + 1 > 10, e

    # The estimate against the truth, and its covariance.
    late = [o for _, o in odom if o[0] >= SETTLED * 1e9]
    est_err = np.array([math.hypot(o[1] - truth[o[0]][g['x']], o[2] - truth[o[0]][g['y']])
                        for o in late if o[0] in truth])
    var = np.array([o[4:] for _, o in odom])
    assert np.all(var > 0.0), 'zero variance in the fused odometry'
    pos_std = np.sqrt(np.array([max(o[4], o[5]) for o in late]))
    # The controller's reference and the true M.
    p = load_scenario(str(scenario)).trajectory.params
    track = np.array([math.hypot(reference(ns * 1e-9, p).x - truth[ns][g['x']],
                                 reference(ns * 1e-9, p).y - truth[ns][g['y']])
                      for ns in steps if ns >= SETTLED * 1e9])
    rms = float(np.sqrt(np.mean(est_err ** 2)))
    record_property('estimate_rms_m', rms)
    record_property('estimate_max_m', float(est_err.max()))
    record_property('tracking_max_m', float(track.max()))
    print(f'\nestimate |odom - truth| after {SETTLED} s: RMS {rms:.4f} m, max '
          f'{est_err.max():.4f} m; position std {pos_std.min():.4f}..{pos_std.max():.4f} m; '
          f'tracking |p_d - M| RMS {np.sqrt(np.mean(track ** 2)):.4f} m, max {track.max():.4f} m'
          f'; {len(stamps)} odom for {len(steps)} steps')
    assert rms < ESTIMATE_RMS_BOUND
    assert est_err.max() < ESTIMATE_MAX_BOUND
    assert track.max() < TRACKING_MAX_BOUND
    # The reported std is of the order of the actual error (not zero, not metres).
    assert 1e-4 < float(np.median(pos_std)) < 0.05


# --- the node alone, fed by the test ---------------------------------------------------------

class _Sensors:
    """Publishes a robot at rest at (1, 2, 0.5): wheel odometry, IMU and fixes, stamped now."""

    POSE = (1.0, 2.0, 0.5)

    def __init__(self, probe):
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Imu

        from wmr_sim.ros.qos import RELIABLE

        self.probe = probe
        node = probe.node
        self.pubs = {'wheel_odom': node.create_publisher(Odometry, 'wheel/odometry', RELIABLE),
                     'imu': node.create_publisher(Imu, 'imu/data', RELIABLE),
                     'fix': node.create_publisher(PoseWithCovarianceStamped, 'localization/pose',
                                                  RELIABLE)}
        self.sent = {k: [] for k in self.pubs}   # stamps [ns] of the valid messages

    def message(self, kind, stamp):
        from wmr_sim.ros import sensor_messages as sm
        from wmr_sim.sensors.readings import FixReading, ImuReading, WheelOdomReading

        x, y, psi = self.POSE
        if kind == 'wheel_odom':
            return sm.wheel_odom_msg(stamp, WheelOdomReading(0.0, x, y, psi, 0.0, 0.0,
                                                             (1e-4,) * 3, (4e-4,) * 3))
        if kind == 'imu':
            return sm.imu_msg(stamp, ImuReading(0.0, 0.0, 0.0, 0.0, 2.5e-5, 2.5e-3))
        return sm.fix_msg(stamp, FixReading(0.0, x, y, psi, (1e-4, 1e-4, 1e-4)))

    def pump(self, seconds, kinds, bad=None):
        """
        Publish ``kinds`` for ``seconds`` of wall time: IMU 100, wheel odometry 50, fix 10 Hz.

        ``bad``: ``{tick: (kind, spoil)}``, at that tick a message of ``kind`` spoiled by
        ``spoil(msg)`` instead of the valid one.
        """
        import time

        from wmr_sim.ros.stamps import stamp_to_ns

        every = {'imu': 1, 'wheel_odom': 2, 'fix': 10}
        start = time.monotonic()
        tick = 0
        while time.monotonic() - start < seconds:
            stamp = self.probe.node.get_clock().now().to_msg()
            for kind in kinds:
                if tick % every[kind]:
                    continue
                msg = self.message(kind, stamp)
                spoilt = bad.get(tick) if bad else None
                if spoilt is not None and spoilt[0] == kind:
                    spoilt[1](msg)
                else:
                    self.sent[kind].append(stamp_to_ns(stamp))
                self.pubs[kind].publish(msg)
            tick += 1
            end = start + tick * 0.01
            while time.monotonic() < end:
                self.probe.executor.spin_once(timeout_sec=max(0.0, end - time.monotonic()))


def _nan_position(msg):
    msg.pose.pose.position.x = float('nan')


def _negative_variance(msg):
    msg.pose.covariance[0] = -1e-4


def _nan_yaw_rate(msg):
    msg.angular_velocity.z = float('nan')


def test_estimator_node_alone(launcher, probe, record_property):
    """
    Feed the node alone in real time (wall clock) and check what it publishes.

    Fixes stop -> the position variance grows; a spoilt message is rejected and never
    reaches odom; IMU and wheel odometry stop -> odom stops and the node reports stale; a
    wheel-odometry message older than timeout_s at the node's clock is not published, a fresh
    one is again.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Odometry

    from wmr_sim.ros.stamps import ns_to_stamp

    odom, odom_sub = probe.subscribe(Odometry, '/odom', _odom)
    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diag)
    sensors = _Sensors(probe)
    est = launcher.start('estimator', '--ros-args', '-p', 'lockstep:=false',
                         '-p', 'use_sim_time:=false', '-p', 'timeout_s:=0.3')
    pubs = sensors.pubs.values()
    assert probe.spin_until(lambda: odom_sub.get_publisher_count() > 0
                            and all(p.get_subscription_count() > 0 for p in pubs),
                            START_TIMEOUT), est.output()
    every = ('imu', 'wheel_odom', 'fix')
    # 1. Everything, with spoilt messages among them (ticks are 10 ms).
    bad = {50: ('wheel_odom', _nan_position), 60: ('wheel_odom', _negative_variance),
           70: ('imu', _nan_yaw_rate), 80: ('fix', _negative_variance),
           90: ('fix', _nan_position)}
    sensors.pump(2.0, every, bad)
    # Best effort: wait for one of the last few wheel-odometry stamps (one may be lost).
    tail = set(sensors.sent['wheel_odom'][-5:])
    assert probe.spin_until(lambda: bool(odom) and odom[-1][1][0] in tail, 5.0), est.output()
    with_fixes = max(odom[-1][1][4:6])
    n_fused = len(odom)
    # 2. No fixes for 2 s: dead reckoning.
    sensors.pump(2.0, ('imu', 'wheel_odom'))
    tail = set(sensors.sent['wheel_odom'][-5:])
    assert probe.spin_until(lambda: odom[-1][1][0] in tail, 5.0)
    dead = [o for _, o in odom[n_fused:]]
    without = [max(o[4:6]) for o in dead]
    record_property('position_var_with_fixes_m2', with_fixes)
    record_property('position_var_after_2s_without_m2', without[-1])
    print(f'\nposition variance: {with_fixes:.3g} m^2 with fixes, {without[-1]:.3g} m^2 after '
          '2 s without')
    assert without[-1] > 5.0 * with_fixes
    assert without[-1] > without[len(without) // 2] > without[0]      # grows while they are out
    assert all(abs(o[1] - 1.0) < 0.1 and abs(o[2] - 2.0) < 0.1 for o in dead)   # at rest

    # Every odom is at the stamp of a valid wheel-odometry message, finite, in stamp order.
    stamps = [o[0] for _, o in odom]
    assert set(stamps) <= set(sensors.sent['wheel_odom']) and stamps == sorted(stamps)
    assert all(math.isfinite(v) for _, o in odom for v in o)
    assert len(stamps) >= 0.8 * len(sensors.sent['wheel_odom'])   # best effort on localhost

    # 3. IMU and wheel odometry stop: no odom after the last one; the node reports stale.
    n = len(odom)
    assert probe.spin_until(lambda: (lambda d: d is not None and d['stale'] == 'True')(
        _latest(diags, 'estimator')), 10.0), est.output()
    assert len(odom) == n
    d = _latest(diags, 'estimator')
    assert d['level'] == DiagnosticStatus.WARN, d
    # The spoilt messages that arrived are rejected: 2, 1 and 2 were sent, best effort.
    rejected = [int(d[f'rejected_{k}']) for k in ('wheel_odom', 'imu', 'fix')]
    assert all(r <= n_sent for r, n_sent in zip(rejected, (2, 1, 2))) and sum(rejected) >= 4, d
    assert 'not publishing odom' in est.output() and 'rejected a wheel_odom message' in \
        est.output()

    # 4. A wheel-odometry message 1 s old at the node's clock (> timeout_s): not published;
    # a fresh one: published.
    now_ns = probe.node.get_clock().now().nanoseconds
    sensors.pubs['wheel_odom'].publish(sensors.message('wheel_odom', ns_to_stamp(now_ns - 10**9)))
    probe.spin_for(1.0)
    assert len(odom) == n
    sensors.pump(0.2, ('imu', 'wheel_odom'))
    assert probe.spin_until(lambda: len(odom) > n, 5.0)
    assert odom[-1][1][0] in sensors.sent['wheel_odom']
    assert est.stop(signal.SIGINT) == 0, est.stderr()
    _no_traceback(est)
