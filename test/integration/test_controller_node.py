"""
The controller node's input handling, tested in-process (no graph, no spinning).

The callbacks are called directly with messages, so the order of arrival is the test's.

- real time (event driven, DESIGN 22): each state answered once, as its later message
  arrives, marked with its stamp and equal to the controller stepped offline; the watchdog
  sends nothing while the inputs are fresh; the stamp rule (ahead of the clock, going back)
  and the frame rule; no command at all, not even zero torque, before the first step, and
  zero torque on stale inputs after it;
- lockstep: a state stamped before the last step restarts the run; the new run's inputs that
  came before its first state are kept, the old run's leftovers dropped.
"""
from __future__ import annotations

import pytest

pytest.importorskip('rclpy', reason='rclpy not importable')

pytestmark = pytest.mark.integration   # rclpy nodes (in-process)

S = 1_000_000_000


@pytest.fixture
def make_controller_node():
    import rclpy

    started = []

    def make(*overrides):
        args = ['controller', '--ros-args']
        for o in overrides:
            args += ['-p', o]
        rclpy.init(args=args)
        started.append(True)
        from wmr_adp_control.ros.controller_node import ControllerNode

        node = ControllerNode()
        node.start_up()         # autostart, as run_node does: configured and active
        return node

    yield make
    if started:
        rclpy.try_shutdown()


def _inputs(ns, x=0.0, ref_x=0.0):
    from wmr_adp_control.ros import adapters as ad
    from wmr_sim.ros import messages as rm
    from wmr_sim.ros import stamps
    from wmr_sim.interfaces import WHEEL_JOINTS
    from wmr_adp_control.trajectories import Reference

    stamp = stamps.ns_to_stamp(ns)
    odom = rm.odometry_msg(stamp, x, -2.1, 0.0, 0.1, 0.0, 0.0)
    js = rm.joint_state_msg(stamp, WHEEL_JOINTS, (0.0, 0.0), (0.6, 0.7), (0.0, 0.0))
    ref = ad.reference_msg(stamp, Reference(ref_x, -2.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    return odom, js, ref


def _record_commands(node):
    """Replace the command publisher's publish: ``[(for_stamp_ns mark, [tau])]``."""
    from wmr_sim.ros import messages as rm

    sent = []
    node._cmd_pub.publish = lambda msg: sent.append((rm.command_stamp(msg), list(msg.data)))
    return sent


def _offline_taus(params, states):
    """Return the torques of the controller object stepped offline on ``(odom, js, ref)``."""
    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.ros import adapters as ad
    from wmr_sim.interfaces import WHEEL_JOINTS
    from wmr_sim.ros import messages as rm
    from wmr_sim.ros import stamps

    ctrl = make_controller(params)
    first = stamps.stamp_to_ns(states[0][0].header.stamp)
    out = []
    for o, j, r in states:
        meas = ad.measurement_from(rm.pose_twist_from_odometry(o),
                                   rm.wheels_from_joint_state(j, WHEEL_JOINTS))
        tau = ctrl.step((stamps.stamp_to_ns(o.header.stamp) - first) * 1e-9, meas,
                        ad.reference_from_msg(r))
        out.append([float(v) for v in tau])
    return out


@pytest.mark.parametrize('order', ['odom_first', 'joint_states_first'])
def test_real_time_each_state_is_answered_once_on_arrival_with_its_stamp(make_controller_node,
                                                                         order):
    """
    Event driven (DESIGN 22): the later of odom and its joint_states steps, at once.

    Each state gets exactly one command, marked with its odom stamp, equal to the controller
    object stepped offline on the same inputs; the watchdog sends nothing while the inputs
    are fresh, and zero torque (unmarked) once they are stale.
    """
    # state_timeout_s 1.5 s: the states below stay fresh however slowly this process runs.
    node = make_controller_node('lockstep:=false', 'use_sim_time:=false', 'state_timeout_s:=1.5')
    sent = _record_commands(node)
    try:
        now = node.get_clock().now().nanoseconds - S // 10
        states = [_inputs(now + k * S // 100, x=0.01 * k, ref_x=0.005 * k) for k in range(6)]
        for k, (odom, js, ref) in enumerate(states):
            node._on_reference(ref)
            first, second = ((node._on_odom, odom), (node._on_joint_states, js))
            if order == 'joint_states_first':
                first, second = second, first
            first[0](first[1])
            assert node.steps == k, 'stepped before the state was complete'
            second[0](second[1])
            assert node.steps == k + 1 and len(sent) == k + 1       # answered at once
            for _ in range(3):
                node._on_watchdog()                 # fresh inputs: the watchdog sends nothing
            node._on_odom(odom), node._on_joint_states(js)      # the same state again: nothing
            assert len(sent) == k + 1
        from wmr_sim.ros import stamps
        assert [m for m, _ in sent] == [stamps.stamp_to_ns(o.header.stamp) for o, _, _ in states]
        assert [tau for _, tau in sent] == _offline_taus(node.cfg.params, states)
        assert node.rate_limited_states == 0 and node.unpaired_steps == 0
        # The loop statistics count the steps (17.3), not the watchdog's ticks.
        assert node.loop_stats.report()['loop_rate_hz'] != 'n/a'     # 5 intervals
        for _ in range(5):
            node._on_watchdog()
        assert node.loop_stats.report()['loop_rate_hz'] == 'n/a'     # no step since
        # Stale inputs: the watchdog's zero torque, unmarked, at each tick.
        node.realtime.set_timeout(0.0)
        node._on_watchdog(), node._on_watchdog()
        assert sent[-2:] == [(None, [0.0, 0.0])] * 2 and node.stale_events == 1
    finally:
        node.destroy_node()


def test_real_time_applies_the_stamp_and_frame_rules(make_controller_node):
    node = make_controller_node('lockstep:=false', 'use_sim_time:=false', 'state_timeout_s:=1.5')
    try:
        now = node.get_clock().now().nanoseconds
        odom, js, ref = _inputs(now - S // 100)
        node._on_reference(ref), node._on_odom(odom), node._on_joint_states(js)
        assert node.steps == 1
        odom2, js2, _ = _inputs(now)
        node._on_odom(odom2), node._on_joint_states(js2)
        assert node.steps == 2

        # Stamp rule: going back while the newest is current, or ahead of the clock.
        back, _, _ = _inputs(now - 2 * S, x=10.0)
        ahead, _, _ = _inputs(node.get_clock().now().nanoseconds + 3 * S, x=10.0)
        node._on_odom(back), node._on_odom(ahead)
        assert node.rejected['odom'] == 2 and node.realtime.latest['odom'][0] == now
        _, js_back, ref_back = _inputs(now - 2 * S)
        node._on_joint_states(js_back), node._on_reference(ref_back)
        assert node.rejected['joint_states'] == 1 and node.rejected['reference'] == 1
        assert node.steps == 2
        # Frame rule.
        wrong, _, _ = _inputs(now, x=10.0)
        wrong.header.frame_id = 'map'
        node._on_odom(wrong)
        assert node.rejected['odom'] == 3
        _, _, ref_map = _inputs(now)
        ref_map.header.frame_id = 'map'
        node._on_reference(ref_map)
        assert node.rejected['reference'] == 2
    finally:
        node.destroy_node()


def test_real_time_publishes_nothing_before_its_first_step(make_controller_node):
    """A zero command from a controller that never controlled would arm the plant."""
    node = make_controller_node('lockstep:=false', 'use_sim_time:=false', 'state_timeout_s:=1.5')
    sent = _record_commands(node)
    try:
        for _ in range(20):                      # nothing received yet
            node._on_watchdog()
        now = node.get_clock().now().nanoseconds
        odom, js, ref = _inputs(now - S // 100)
        node._on_odom(odom), node._on_joint_states(js)
        for _ in range(20):                      # state, but no reference
            node._on_watchdog()
        assert sent == [] and node.stale_events == 0 and node.steps == 0
        node._on_reference(ref)                  # the reference does not step ...
        assert sent == []
        node._on_watchdog(), node._on_watchdog()     # ... the watchdog steps the pending state
        assert node.steps == 1 and [tau for _, tau in sent] == [list(node.ctrl.status.tau)]
        assert node.unpaired_steps == 1
        # After it has controlled, stale inputs give zero torque as before.
        node.realtime.set_timeout(0.0)
        node._on_watchdog()
        assert sent[-1] == (None, [0.0, 0.0]) and node.stale_events == 1
    finally:
        node.destroy_node()


def test_lockstep_restart_keeps_the_new_runs_early_inputs(make_controller_node):
    node = make_controller_node('lockstep:=true', 'use_sim_time:=false')
    try:
        P = S // 100
        for k in range(5):                       # the old run: steps at 0 .. 0.04 s
            odom, js, ref = _inputs(k * P)
            node._on_reference(ref), node._on_joint_states(js), node._on_odom(odom)
        assert node.steps == 5
        _, _, ahead = _inputs(5 * P)             # the old run's reference one period ahead
        node._on_reference(ahead)
        W = list(node.ctrl.critic.W)
        # The new run: its first references and joint states arrive before its first state.
        odom0, js0, ref0 = _inputs(0)
        _, _, ref1 = _inputs(P)
        node._on_reference(ref0), node._on_reference(ref1), node._on_joint_states(js0)
        assert node.steps == 5
        node._on_odom(odom0)
        assert node.restarts == 1 and node.steps == 6        # answered at once
        # The old leftover is gone, the new one kept.
        assert (5 * P not in node.lockstep.buffers['reference']
                and P in node.lockstep.buffers['reference'])
        odom1, js1, _ = _inputs(P)
        node._on_joint_states(js1), node._on_odom(odom1)
        assert node.steps == 7
        # The controller restarted from the weights it had: as a fresh one with them.
        from wmr_adp_control.controllers.factory import make_controller
        from wmr_adp_control.ros import adapters as ad
        from wmr_sim.ros import messages as rm
        from wmr_sim.ros import stamps

        fresh = make_controller(node.cfg.params)
        fresh.restart(W)
        for o, j, r in (_inputs(0), _inputs(P)):
            fresh.step(stamps.stamp_to_ns(o.header.stamp) * 1e-9,
                       ad.measurement_from(rm.pose_twist_from_odometry(o),
                                           rm.wheels_from_joint_state(j, ('right_wheel_joint',
                                                                          'left_wheel_joint'))),
                       ad.reference_from_msg(r))
        assert list(fresh.critic.W) == list(node.ctrl.critic.W)
    finally:
        node.destroy_node()


def test_a_step_that_raises_goes_through_error_processing_to_zero_torque(
        make_controller_node, monkeypatch):
    """A bug in a step: ErrorProcessing publishes zero torque and leaves it unconfigured."""
    from rclpy.publisher import Publisher

    node = make_controller_node('lockstep:=false', 'use_sim_time:=false', 'state_timeout_s:=1.5')
    sent = []
    real_publish = Publisher.publish

    def record(pub, msg):
        if pub.topic_name.endswith('wheel_effort_controller/commands'):
            sent.append(list(msg.data))
        real_publish(pub, msg)

    monkeypatch.setattr(Publisher, 'publish', record)
    try:
        now = node.get_clock().now().nanoseconds
        odom, js, ref = _inputs(now - S // 100)
        node._on_reference(ref), node._on_odom(odom), node._on_joint_states(js)
        assert node.steps == 1 and len(sent) == 1 and sent[0] != [0.0, 0.0]

        def broken(*args):
            raise ZeroDivisionError('a bug')

        monkeypatch.setattr(node.ctrl, 'step', broken)
        odom2, js2, _ = _inputs(now)
        node._on_odom(odom2), node._on_joint_states(js2)
        assert node.lifecycle_state == 'unconfigured' and node.errors == 1
        assert sent[1:] == [[0.0, 0.0]]          # one zero command, from ErrorProcessing
        assert node.ctrl is None and not node.active
        # A configure after the error starts afresh; nothing is commanded until activated.
        from rclpy.lifecycle import TransitionCallbackReturn
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.lifecycle_state == 'inactive' and sent[1:] == [[0.0, 0.0]]
    finally:
        node.destroy_node()


def test_lockstep_a_step_that_raises_answers_its_step_with_zero_and_keeps_no_weights(
        make_controller_node, monkeypatch, tmp_path):
    """Lockstep: the plant takes only the answer to the step it waits on, so the zero is that."""
    from rclpy.publisher import Publisher

    from wmr_sim.ros import messages as rm

    weights = tmp_path / 'w.json'
    node = make_controller_node('lockstep:=true', 'use_sim_time:=false',
                                f'weights_file:={weights}')
    sent = []
    real_publish = Publisher.publish

    def record(pub, msg):
        if pub.topic_name.endswith('wheel_effort_controller/commands'):
            sent.append((rm.command_stamp(msg), list(msg.data)))
        real_publish(pub, msg)

    monkeypatch.setattr(Publisher, 'publish', record)
    try:
        for k in range(3):
            odom, js, ref = _inputs(k * S // 100)
            node._on_odom(odom), node._on_joint_states(js), node._on_reference(ref)
        assert [s for s, _ in sent] == [0, S // 100, 2 * S // 100]

        def broken(*args):
            raise FloatingPointError('a bug')

        monkeypatch.setattr(node.ctrl, 'step', broken)
        odom, js, ref = _inputs(3 * S // 100)
        node._on_odom(odom), node._on_joint_states(js), node._on_reference(ref)
        assert sent[3:] == [(3 * S // 100, [0.0, 0.0])]     # the waiting step's answer, zero
        assert node.lifecycle_state == 'unconfigured' and node.errors == 1
        assert not weights.exists()                         # a faulting critic is not kept
    finally:
        node.destroy_node()
