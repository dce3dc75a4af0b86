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

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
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


def _diag(msg):
    """Return ``[{key: value, plus 'name' and 'level'}]`` of a DiagnosticArray."""
    out = []
    for s in msg.status:
        d = {kv.key: kv.value for kv in s.values}
        d['name'], d['level'] = s.name, s.level
        out.append(d)
    return out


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
    probe.spin_for(1.5)     # the last odom and one more diagnostics round
    status = {n: _latest(diags, n) for n in ('plant', 'estimator', 'controller')}
    for proc in (plant, traj, ctrl, est):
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
    assert int(e['accepted_fix']) >= 10 * (DURATION - 1.0), e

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
