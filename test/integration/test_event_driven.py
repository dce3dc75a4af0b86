"""
The installed controller in real time steps on each state as it arrives (DESIGN 22).

The test plays the driver and the trajectory: it publishes a reference, then odom and
joint_states with one stamp, waits for the command marked with that stamp, and goes on. The
oracles count and compare, none is on wall-clock time:

* every command during the run answers a state the test sent (its ``for_stamp_ns`` mark),
  no state is answered twice, and nothing else is sent (no zero-order hold, no zero) while
  the inputs are fresh, however long the test waits between states;
* each command is the controller object stepped offline on the same inputs, to the bit;
* the steps came with the state, not with the watchdog: its diagnostics count (almost) no
  ``unpaired_steps`` (with the trigger disabled every step would be one);
* a state sent again (the same stamp) is not answered again;
* when the state stops, the watchdog's zero torque (unmarked) follows, and only that.
"""
from __future__ import annotations

import signal
import time

from nodes_harness import diagnostics as _diagnostics, no_traceback as _no_traceback, \
    params as _params
import pytest

pytestmark = pytest.mark.integration

STATES = 60              # states sent
TIMEOUT_S = 2.0          # state_timeout_s: fresh however slowly this machine runs the test
ANSWER_WAIT_S = 10.0     # longest wait for one answer (best effort can lose a state: counted)
START_TIMEOUT = 30.0
MS = 1_000_000


def _inputs(stamp_ns: int, k: int):
    from wmr_adp_control.ros import adapters as ad
    from wmr_adp_control.trajectories import Reference
    from wmr_sim.interfaces import WHEEL_JOINTS
    from wmr_sim.ros import messages as rm
    from wmr_sim.ros import stamps

    stamp = stamps.ns_to_stamp(stamp_ns)
    # The robot creeps along x behind a fixed reference point; the reference's values never
    # change, so which of its messages a step used does not matter to the comparison.
    odom = rm.odometry_msg(stamp, 0.004 * k, -2.1, 0.01 * k, 0.4, 0.0, 0.02)
    js = rm.joint_state_msg(stamp, WHEEL_JOINTS, (0.0, 0.0), (2.6 + 0.01 * k, 2.7), (0.0, 0.0))
    ref = ad.reference_msg(stamp, Reference(0.5, -2.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    return odom, js, ref


def _command(msg):
    from wmr_sim.ros import messages as rm
    return rm.command_stamp(msg), [float(v) for v in msg.data]


def test_each_state_is_answered_once_by_its_own_command(launcher, probe, config_file):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.ros import adapters as ad
    from wmr_sim.interfaces import WHEEL_JOINTS
    from wmr_sim.ros import messages as rm

    from diagnostic_msgs.msg import DiagnosticArray

    cmds, cmd_sub = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                                    _command)
    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diagnostics)
    node = probe.node
    pubs = {name: node.create_publisher(t, topic, 10) for name, t, topic in (
        ('odom', Odometry, '/odom'), ('js', JointState, '/joint_states'),
        ('ref', MultiDOFJointTrajectory, '/reference'))}
    ctrl = launcher.start('controller', *_params(config_file), '-p', 'lockstep:=false',
                          '-p', 'use_sim_time:=false', '-p', f'state_timeout_s:={TIMEOUT_S}')
    assert probe.spin_until(lambda: cmd_sub.get_publisher_count() > 0
                            and all(p.get_subscription_count() > 0 for p in pubs.values()),
                            START_TIMEOUT), ctrl.output()

    sent = {}                    # stamp -> k
    gaps = []                    # the test's own pauses between states [s]: stale or not

    def send(k):
        stamp = time.time_ns()
        odom, js, ref = _inputs(stamp, k)
        sent[stamp] = k
        pubs['ref'].publish(ref)
        if k % 2:                # both orders of the pair
            pubs['js'].publish(js), pubs['odom'].publish(odom)
        else:
            pubs['odom'].publish(odom), pubs['js'].publish(js)
        return stamp, odom, js

    # Warm-up: best effort loses what is sent before the controller's readers have matched
    # the test's writers, so states go out until the first is answered (they count below).
    k = 0
    deadline = time.monotonic() + START_TIMEOUT
    while not cmds and time.monotonic() < deadline:
        send(k)
        k += 1
        probe.spin_for(0.2)
    assert cmds, ctrl.output()
    first = k
    last = time.monotonic()
    for k in range(first, first + STATES):
        stamp, odom, js = send(k)
        probe.spin_until(lambda: any(m == stamp for _, (m, _) in cmds), ANSWER_WAIT_S)
        if k == first + STATES // 2:     # the same state again: not answered again
            pubs['odom'].publish(odom), pubs['js'].publish(js)
        probe.spin_for(0.03)     # time for anything unsolicited to show
        now = time.monotonic()
        gaps.append(now - last)
        last = now
    n_run = len(cmds)
    # The state stops: the watchdog's zero after state_timeout_s.
    assert probe.spin_until(lambda: sum(m is None for _, (m, _) in cmds[n_run:]) >= 3,
                            TIMEOUT_S + 20.0), ctrl.output()[-2000:]

    def status():
        return [d for _, ds in diags for d in ds if 'unpaired_steps' in d]

    n_diag = len(status())
    assert probe.spin_until(lambda: len(status()) > n_diag, 10.0)   # one after the run
    final = status()[-1]
    assert ctrl.stop(signal.SIGINT) == 0, ctrl.output()[-2000:]
    _no_traceback(ctrl)
    if max(gaps) > TIMEOUT_S:
        pytest.skip(f'the machine stalled the test for {max(gaps):.1f} s between two states '
                    f'(state_timeout_s {TIMEOUT_S} s): the inputs went stale mid-run')

    run = [c for _, c in cmds[:n_run]]
    marks = [m for m, _ in run]
    assert None not in marks, f'{marks.count(None)} unmarked commands while the state was fresh'
    assert set(marks) <= set(sent), 'a command answered a state that was not sent'
    assert len(marks) == len(set(marks)), 'a state answered twice'
    lost = len(sent) - len(marks)
    print(f'\n{len(marks)} of {len(sent)} states answered ({first} sent in the warm-up; best '
          f'effort lost {lost})')
    assert sum(sent[m] >= first for m in marks) >= STATES - 3
    assert marks == sorted(marks)
    # The offline controller on the answered states: the same torques, bit for bit.
    ctrl_offline = make_controller(load_scenario(str(config_file)).controller.params)
    for mark, tau in run:
        odom, js, ref = _inputs(mark, sent[mark])
        meas = ad.measurement_from(rm.pose_twist_from_odometry(odom),
                                   rm.wheels_from_joint_state(js, WHEEL_JOINTS))
        expect = ctrl_offline.step((mark - marks[0]) * 1e-9, meas, ad.reference_from_msg(ref))
        assert tau == [float(v) for v in expect], (sent[mark], tau, expect)
    # Stepped on arrival: the watchdog's fallback (an odom whose joint_states did not come
    # within a tick) took at most a few steps, under load.
    assert int(final['steps']) == len(marks), final
    assert int(final['unpaired_steps']) <= STATES // 10, final
    assert int(final['rate_limited_states']) == 0, final
    # After the stop: zero torque from the watchdog, unmarked, and nothing else.
    after = [c for _, c in cmds[n_run:]]
    assert after and all(c == (None, [0.0, 0.0]) for c in after), after[:5]
