"""
The plant, trajectory and controller composed in one process (``composed``, DESIGN 23).

The oracles are those of the separate processes: in lockstep the composed graph is the offline
simulator step for step (pose, applied torque, the controller's tracking error), started the
way ``demo`` starts it (controller unconfigured, configured, activated once the probe has
matched the topics), and SIGINT ends the process with exit code 0, the controller's zero
command the last one sent. A refused configuration ends it with code 2 naming the parameter.
Each test runs in its own ROS domain; waits are bounded, nothing is timed against the wall.
"""
from __future__ import annotations

import signal

from nodes_harness import data as _data, no_traceback as _no_traceback, params as _params
import numpy as np
import pytest

pytestmark = pytest.mark.integration

START_TIMEOUT = 30.0        # s: process start + discovery on a loaded 2-core machine
RUN = 6.0                   # simulated seconds compared with the offline run
WINDOW = (3.0, RUN)         # the controller's tracking error compared over this window
POSE_TOLERANCE = 1e-6       # m, rad: lockstep graph vs offline simulator (as test_nodes_*)


def _transition(probe, node: str, transition_id: int) -> bool:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    req = ChangeState.Request(transition=Transition(id=transition_id))
    return probe.call(ChangeState, f'/{node}/change_state', req, timeout=20.0).success


def test_composed_lockstep_graph_is_the_offline_run_and_stops_with_zero_torque(
        launcher, probe, config_file, record_property):
    from lifecycle_msgs.msg import Transition as T
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS

    gt, gt_sub = probe.subscribe(Float64MultiArray, '/plant/ground_truth', _data,
                                 transient_local=True)
    te, te_sub = probe.subscribe(Float64MultiArray, '/controller/tracking_error', _data,
                                 transient_local=True)
    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _data)
    graph = launcher.start('composed', '--nodes', 'plant', 'trajectory', 'controller',
                           '--param', 'controller:autostart:=false', *_params(config_file))
    # The demo's start order (DESIGN 23): the loop closes with the controller's activation,
    # once the probe has matched every stream it compares.
    assert _transition(probe, 'controller', T.TRANSITION_CONFIGURE), graph.output()[-3000:]
    assert probe.spin_until(lambda: gt_sub.get_publisher_count() > 0
                            and te_sub.get_publisher_count() > 0
                            and cmd_sub.get_publisher_count() > 0, START_TIMEOUT), \
        graph.output()[-3000:]
    assert gt == [] and cmds == [], 'the loop closed before the controller was active'
    assert _transition(probe, 'controller', T.TRANSITION_ACTIVATE)
    g = {name: i for i, name in enumerate(GROUND_TRUTH_FIELDS)}
    assert probe.spin_until(lambda: bool(gt) and gt[-1][1][g['t']] >= RUN
                            and bool(te) and te[-1][1][0] >= RUN, 120.0), graph.output()[-3000:]

    offline = run_closed_loop(load_scenario(str(config_file)), duration=RUN)['log']
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    rows = {round(r[g['t']], 6): r for _, r in gt}
    missing = [t for t in offline[:, f['t']] if round(t, 6) not in rows]
    assert not missing, f'{len(missing)} steps without ground truth, first at t = {missing[0]}'
    got = np.array([[rows[round(t, 6)][g[k]] for k in ('x', 'y', 'psi', 'tau_R', 'tau_L')]
                    for t in offline[:, f['t']]])
    want = offline[:, [f['x'], f['y'], f['psi'], f['tau_R'], f['tau_L']]]
    diff = np.abs(got - want).max(axis=0)
    record_property('max_pose_difference', float(diff[:3].max()))
    assert diff[:3].max() < POSE_TOLERANCE, diff
    assert diff[3:].max() < 1e-6, diff
    e = {name: i for i, name in enumerate(TRACKING_ERROR_FIELDS)}
    te_rows = {round(r[e['t']], 6): r for _, r in te}
    sel = offline[:, f['t']] >= WINDOW[0] - 1e-9
    for r in offline[sel]:
        mine = te_rows[round(r[f['t']], 6)]
        assert abs(mine[e['x1_1']] - r[f['x1_1']]) < POSE_TOLERANCE
        assert abs(mine[e['x1_2']] - r[f['x1_2']]) < POSE_TOLERANCE

    # SIGINT: every node shuts down (the controller's zero command goes out), exit code 0.
    probe.node.destroy_subscription(gt_sub)     # less for the probe to catch up with
    probe.node.destroy_subscription(te_sub)
    assert graph.stop(signal.SIGINT, timeout=20.0) == 0, graph.output()[-3000:]
    seen = -1
    for _ in range(60):         # until the probe has taken every command that came
        if len(cmds) == seen:
            break
        seen = len(cmds)
        probe.spin_for(0.5)
    assert cmds and cmds[-1][1] == [0.0, 0.0], cmds[-3:]
    assert any(c != [0.0, 0.0] for _, c in cmds)
    assert 'zero torque sent' in graph.output()
    _no_traceback(graph)


def test_composed_refuses_a_configuration_with_exit_code_2(launcher, config_file):
    graph = launcher.start('composed', '--param', 'plant:robot.m_G:=-1.0',
                           *_params(config_file))
    assert graph.wait(START_TIMEOUT) == 2, graph.output()[-3000:]
    assert 'robot.m_G' in graph.output()
    unknown = launcher.start('composed', '--nodes', 'plant', 'no_such_node')
    assert unknown.wait(START_TIMEOUT) == 2, unknown.output()[-3000:]
    assert 'no_such_node' in unknown.output()
    _no_traceback(graph, unknown)


def test_a_node_shut_down_leaves_and_the_last_one_ends_the_process(launcher, probe,
                                                                   config_file):
    from lifecycle_msgs.msg import Transition as T
    from lifecycle_msgs.srv import GetState

    graph = launcher.start('composed', '--nodes', 'plant', 'controller',
                           '--param', 'plant:autostart:=false',
                           '--param', 'controller:autostart:=false', *_params(config_file))
    assert _transition(probe, 'plant', T.TRANSITION_UNCONFIGURED_SHUTDOWN), graph.output()
    # The plant has left; the controller still answers, and the process runs on.
    state = probe.call(GetState, '/controller/get_state', GetState.Request(), timeout=20.0,
                       resend_s=2.0)
    assert state.current_state.label == 'unconfigured'
    assert graph.alive()
    assert _transition(probe, 'controller', T.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert graph.wait(START_TIMEOUT) == 0, graph.output()[-3000:]
    _no_traceback(graph)


def test_node_parameters_are_parsed_per_node():
    from wmr_adp_control.tools.composed import parse_node_params

    assert parse_node_params(['plant:integration_rate_hz:=100.0',
                              'controller:autostart:=false', 'plant:wheels.left_sign:=-1.0']) \
        == {'plant': {'integration_rate_hz': 100.0, 'wheels.left_sign': -1.0},
            'controller': {'autostart': False}}
    for bad in ('plant:=1.0', 'integration_rate_hz:=1.0', 'plant:x=1'):
        with pytest.raises(ValueError):
            parse_node_params([bad])
