"""
The managed nodes through their lifecycle services (DESIGN 17.2), as separate processes.

Every transition is driven by ``<node>/change_state`` and read back by ``<node>/get_state``,
as ``ros2 lifecycle set`` and Nav2's lifecycle manager do. The oracles: the offline simulator
(a controller activated at step 0 gives the very run ``simulate`` gives), and the plant's
ground truth (the torque it applied). Each test runs in its own ROS domain; waits are bounded.
"""
from __future__ import annotations

import signal

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

START_TIMEOUT = 30.0        # s: process start + discovery on a loaded 2-core machine
RUN = 4.0                   # simulated seconds compared with the offline run
POSE_TOLERANCE = 1e-6       # m, rad: lockstep graph vs offline simulator (as test_nodes_*)
QUIET_S = 2.5               # s of wall time in which nothing may be commanded


def _transition(probe, node: str, transition_id: int) -> bool:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    req = ChangeState.Request(transition=Transition(id=transition_id))
    return probe.call(ChangeState, f'/{node}/change_state', req, timeout=20.0).success


def _state(probe, node: str) -> str:
    from lifecycle_msgs.srv import GetState

    return probe.call(GetState, f'/{node}/get_state', GetState.Request(), timeout=20.0,
                      resend_s=2.0).current_state.label


def _offline(config_file, duration):
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario

    log = run_closed_loop(load_scenario(str(config_file)), duration=duration)['log']
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    return {round(r[f['t']], 6): (r[f['x']], r[f['y']], r[f['psi']]) for r in log}


def test_controller_waits_unconfigured_and_goes_through_every_transition(
        launcher, probe, config_file, record_property):
    from lifecycle_msgs.msg import Transition as T
    from std_msgs.msg import Float64MultiArray

    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data)
    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _data)
    plant = launcher.start('plant', *_params(config_file))
    ctrl = launcher.start('controller', *_params(config_file), '-p', 'autostart:=false')
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0, START_TIMEOUT), \
        plant.output()
    assert _state(probe, 'controller') == 'unconfigured'
    traj = launcher.start('trajectory', *_params(config_file))
    # Unconfigured: no command topic at all, nothing commanded, the plant never stepped.
    probe.spin_for(QUIET_S)
    assert cmd_sub.get_publisher_count() == 0 and cmds == [] and gt == []

    assert _transition(probe, 'controller', T.TRANSITION_CONFIGURE)
    assert _state(probe, 'controller') == 'inactive'
    assert probe.spin_until(lambda: cmd_sub.get_publisher_count() > 0, START_TIMEOUT)
    probe.spin_for(QUIET_S)             # inactive: the topic exists, nothing on it
    assert cmds == [] and gt == []

    # Active: the loop closes at step 0 and runs the offline simulator's run.
    assert _transition(probe, 'controller', T.TRANSITION_ACTIVATE)
    assert _state(probe, 'controller') == 'active'
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][g['t']] >= RUN, 120.0), \
        ctrl.output()[-2000:]
    offline = _offline(config_file, RUN)
    rows = {round(r[g['t']], 6): r for _, r in gt}
    common = sorted(set(rows) & set(offline))
    assert len(common) >= round(RUN / 0.01)
    diff = max(max(abs(rows[t][g['x']] - offline[t][0]), abs(rows[t][g['y']] - offline[t][1]),
                   abs(rows[t][g['psi']] - offline[t][2])) for t in common)
    record_property('max_pose_difference_m', diff)
    assert diff < POSE_TOLERANCE

    # Deactivate: one zero command, then nothing; the plant applies zero torque.
    assert _transition(probe, 'controller', T.TRANSITION_DEACTIVATE)
    assert _state(probe, 'controller') == 'inactive'
    probe.spin_for(QUIET_S)
    n_cmd, n_gt = len(cmds), len(gt)
    assert cmds[-1][1] == [0.0, 0.0], cmds[-3:]
    probe.spin_for(QUIET_S)
    assert len(cmds) == n_cmd, 'an inactive controller commanded'
    # The plant steps on its lockstep timeout (2 s) with the zero command it was given.
    assert probe.spin_until(lambda: len(gt) > n_gt + 1, 10.0)
    assert all(r[g['tau_R']] == 0.0 and r[g['tau_L']] == 0.0 for _, r in gt[n_gt:])

    # Again: active (resumes mid-run, the loop runs on), then every way back down.
    assert _transition(probe, 'controller', T.TRANSITION_ACTIVATE)
    t_resumed = gt[-1][1][g['t']]
    assert probe.spin_until(lambda: gt[-1][1][g['t']] > t_resumed + 1.0, 60.0), \
        ctrl.output()[-2000:]
    assert any(c != [0.0, 0.0] for _, c in cmds[n_cmd:])
    assert _transition(probe, 'controller', T.TRANSITION_DEACTIVATE)
    assert _transition(probe, 'controller', T.TRANSITION_CLEANUP)
    assert _state(probe, 'controller') == 'unconfigured'
    assert probe.spin_until(lambda: cmd_sub.get_publisher_count() == 0, 10.0)
    assert not _transition(probe, 'controller', T.TRANSITION_ACTIVATE)   # not from here
    assert _transition(probe, 'controller', T.TRANSITION_CONFIGURE)
    assert _transition(probe, 'controller', T.TRANSITION_INACTIVE_SHUTDOWN)
    # Finalized: the process ends by itself, cleanly.
    assert ctrl.wait(20.0) == 0, ctrl.output()[-2000:]
    for proc in (traj, plant):
        assert proc.stop(signal.SIGINT) == 0, proc.output()[-2000:]
    _no_traceback(plant, traj, ctrl)


def test_plant_configure_validates_and_deactivate_freezes_the_robot(launcher, probe,
                                                                    config_file):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition as T
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    from nodes_harness import diagnostics as _diag
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    gt, _ = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data)
    odom, odom_sub = probe.subscribe(Odometry, '/odom', lambda m: m.header.stamp.sec)
    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diag)
    plant = launcher.start('plant', *_params(config_file), '-p', 'autostart:=false')
    assert _state(probe, 'plant') == 'unconfigured'
    # A configuration the model refuses (slip ratio 0.8 + the 0.3 patch exceeds full slip):
    # the parameters take it while unconfigured, configure refuses it and stays there.
    assert all(r.successful for r in probe.set_parameters('plant', {'slip.ratio': [0.8, 0.8]}))
    assert not _transition(probe, 'plant', T.TRANSITION_CONFIGURE)
    assert _state(probe, 'plant') == 'unconfigured'

    def refused():
        return any(d['name'].startswith('plant')
                   and d.get('configure_error', '').startswith('plant.slip')
                   for _, arr in diags for d in arr)

    assert probe.spin_until(refused, 10.0), diags[-1:]
    assert all(r.successful for r in probe.set_parameters('plant', {'slip.ratio': [0.0, 0.0]}))
    assert _transition(probe, 'plant', T.TRANSITION_CONFIGURE)
    res = probe.set_parameters('plant', {'max_effort': 10.0})     # configured: refused
    assert not res[0].successful and 'configure' in res[0].reason

    ctrl = launcher.start('controller', *_params(config_file))
    assert probe.spin_until(lambda: odom_sub.get_publisher_count() > 0, START_TIMEOUT)
    traj = launcher.start('trajectory', *_params(config_file))
    probe.spin_for(QUIET_S)
    assert gt == [] and odom == []          # inactive: not integrating, nothing published
    assert _transition(probe, 'plant', T.TRANSITION_ACTIVATE)
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][g['t']] >= 2.0, 60.0), \
        plant.output()[-2000:]
    assert _transition(probe, 'plant', T.TRANSITION_DEACTIVATE)
    probe.spin_for(1.0)
    n_gt, t_stop = len(gt), gt[-1][1][g['t']]
    probe.spin_for(QUIET_S)
    assert len(gt) == n_gt, 'an inactive plant integrated'
    # Resumed: the same robot from where it stopped, one step at a time (no jump in time).
    assert _transition(probe, 'plant', T.TRANSITION_ACTIVATE)
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][g['t']] >= t_stop + 1.0, 60.0), \
        plant.output()[-2000:]
    ts = np.array([r[g['t']] for _, r in gt[n_gt - 1:]])
    np.testing.assert_allclose(np.diff(ts), 0.01, atol=1e-9)
    assert _transition(probe, 'plant', T.TRANSITION_ACTIVE_SHUTDOWN)
    assert plant.wait(20.0) == 0, plant.output()[-2000:]
    for proc in (traj, ctrl):
        assert proc.stop(signal.SIGINT) == 0, proc.output()[-2000:]
    _no_traceback(plant, traj, ctrl)


def test_an_unconfigured_controller_reports_itself_and_shuts_down_cleanly(
        launcher, probe, config_file):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition as T

    from nodes_harness import diagnostics as _diag

    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diag)
    ctrl = launcher.start('controller', *_params(config_file), '-p', 'autostart:=false')
    assert _state(probe, 'controller') == 'unconfigured'
    assert probe.spin_until(lambda: any(d.get('lifecycle') == 'unconfigured' and
                                        d['name'].startswith('controller')
                                        for _, arr in diags for d in arr), 10.0)
    assert not _transition(probe, 'controller', T.TRANSITION_DEACTIVATE)   # not from here
    assert _transition(probe, 'controller', T.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert ctrl.wait(20.0) == 0, ctrl.output()[-2000:]
    _no_traceback(ctrl)
