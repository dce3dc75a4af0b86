"""
The controller's input matching (wmr_adp_control.inputs) against DESIGN 8.3 and 8.4.

Without ROS: arrival orders, restarts, stale and never-received inputs, the real-time stamp
rule and the tick decisions, and that a controller which never stepped sends nothing.
"""
import itertools

import pytest

from wmr_adp_control.inputs import (Hold, LockstepInputs, RealtimeInputs, Restart, stamp_problem,
                                    Step, Wait, Zero)

MS = 1_000_000
P = 10 * MS           # control period [ns]


def feed(inputs, *items):
    """``(topic, ns)`` items with values naming them; the events, flattened."""
    out = []
    for topic, ns in items:
        out += inputs.add(topic, ns, (topic, ns))
    return out


@pytest.mark.parametrize('order', list(itertools.permutations(
    ['odom', 'joint_states', 'reference'])))
def test_a_step_needs_all_three_inputs_of_one_stamp_in_any_order(order):
    inputs = LockstepInputs(0.1)
    events = feed(inputs, *[(t, 3 * P) for t in order])
    assert events == [Step(3 * P, ('odom', 3 * P), ('joint_states', 3 * P),
                           ('reference', 3 * P), 3 * P * 1e-9)]
    # Nothing stays buffered up to the answered stamp, and it is never answered again.
    assert all(not buf for buf in inputs.buffers.values())
    assert feed(inputs, ('odom', 3 * P), ('joint_states', 3 * P), ('reference', 3 * P)) == []


def test_inputs_of_different_stamps_do_not_pair():
    inputs = LockstepInputs(0.1)
    assert feed(inputs, ('odom', P), ('joint_states', P), ('reference', 2 * P)) == []
    assert feed(inputs, ('reference', P)) == [
        Step(P, ('odom', P), ('joint_states', P), ('reference', P), 0.01)]
    assert list(inputs.buffers['reference']) == [2 * P]    # the next step's, kept


def test_an_input_never_received_in_this_run_is_waited_for():
    """
    A step waits for an input never received in this run; no zero torque is sent.

    Zero torque would let the plant run on uncontrolled; waiting leaves the pace to the
    plant's lockstep timeout.
    """
    inputs = LockstepInputs(0.1)
    for k in range(100):                       # 1 s of states, far past the timeout
        assert feed(inputs, ('odom', k * P), ('joint_states', k * P)) == []
    assert len(inputs.buffers['odom']) == inputs.depth    # bounded while waiting


def test_a_stale_input_answers_the_step_with_zero_torque_once():
    inputs = LockstepInputs(0.1)
    assert len(feed(inputs, ('odom', 0), ('joint_states', 0), ('reference', 0))) == 1
    events = []
    for k in range(1, 13):
        events += feed(inputs, ('odom', k * P), ('joint_states', k * P))
    # The reference is 0.1 s old at t = 0.1 s (not stale), older from 0.11 s on.
    assert events == [Zero(11 * P, 'no reference for more than 0.1 s at t = 0.110 s'),
                      Zero(12 * P, 'no reference for more than 0.1 s at t = 0.120 s')]
    assert feed(inputs, ('reference', 12 * P)) == []    # that step was answered already
    assert feed(inputs, ('reference', 13 * P), ('joint_states', 13 * P), ('odom', 13 * P)) == [
        Step(13 * P, ('odom', 13 * P), ('joint_states', 13 * P), ('reference', 13 * P), 0.13)]
    inputs.set_timeout(1.0)
    assert feed(inputs, ('odom', 30 * P), ('joint_states', 30 * P)) == []   # 0.17 s: waited


def test_before_the_first_step_a_stale_input_is_waited_for():
    """Zero torque is only for a controller that has controlled: it would arm the plant."""
    inputs = LockstepInputs(0.1)
    feed(inputs, ('reference', 0), ('joint_states', 0))        # no odom at 0
    for k in range(1, 30):                                     # the reference 0.29 s old
        assert feed(inputs, ('odom', k * P), ('joint_states', k * P)) == []
    assert not inputs.stepped and inputs.last_step_ns == -1
    n = 30 * P
    assert feed(inputs, ('reference', n), ('joint_states', n), ('odom', n)) == [
        Step(n, ('odom', n), ('joint_states', n), ('reference', n), n * 1e-9)]
    assert inputs.stepped
    assert feed(inputs, ('joint_states', 41 * P), ('odom', 41 * P)) == [
        Zero(41 * P, 'no reference for more than 0.1 s at t = 0.410 s')]
    # A new run (the plant restarted) of a controller that has controlled: as before.
    assert feed(inputs, ('odom', 0)) == [Restart(0)]
    assert inputs.stepped


def test_both_stale_inputs_are_named():
    inputs = LockstepInputs(0.05)
    feed(inputs, ('odom', 0), ('joint_states', 0), ('reference', 0))
    assert feed(inputs, ('odom', 6 * P)) == [
        Zero(6 * P, 'no joint_states or reference for more than 0.05 s at t = 0.060 s')]


def test_a_state_from_before_the_last_step_starts_a_new_run():
    inputs = LockstepInputs(0.1)
    for k in range(5):
        assert len(feed(inputs, ('reference', k * P), ('joint_states', k * P),
                        ('odom', k * P))) == 1
    feed(inputs, ('reference', 5 * P))                 # the old run, one period ahead
    # The new run's references and joint states come before its first state.
    assert feed(inputs, ('reference', 0), ('reference', P), ('joint_states', 0)) == []
    assert feed(inputs, ('odom', 0)) == [
        Restart(0), Step(0, ('odom', 0), ('joint_states', 0), ('reference', 0), 0.0)]
    assert inputs.restarts == 1
    assert list(inputs.buffers['reference']) == [P]    # old leftover gone, new one kept
    assert feed(inputs, ('joint_states', P), ('odom', P)) == [
        Step(P, ('odom', P), ('joint_states', P), ('reference', P), 0.01)]


def test_the_newest_of_a_restarted_run_dates_from_that_run():
    """After a restart, staleness is measured from the new run's inputs only."""
    inputs = LockstepInputs(0.1)
    for k in range(50):
        feed(inputs, ('reference', k * P), ('joint_states', k * P), ('odom', k * P))
    assert feed(inputs, ('odom', 0)) == [Restart(0)]   # no joint_states, reference yet
    # None came in the new run: waited for, not stale against the old run's 0.49 s.
    assert feed(inputs, ('odom', 20 * P)) == []


S = 1_000_000_000


@pytest.mark.parametrize('ns, newest, now, reason', [
    (10 * S, None, 10 * S, None),                     # the first message
    (10 * S, 9 * S, 10 * S, None),                    # in order
    (8 * S, 9 * S, 10 * S, None),                     # newest 1 s old (stale): taken again
    (10 * S + S // 10, None, 10 * S, None),           # 0.1 s ahead: within the timeout
    (10 * S + S // 10 + 1, None, 10 * S, 'ahead of the clock'),
    (8 * S, 10 * S - S // 20, 10 * S, 'went back by 1.950 s'),   # newest still current
    (8 * S, 10 * S - S // 10 - 1, 10 * S, None),      # newest stale: the source may restart
    (10 * S - 1, 10 * S, 10 * S, 'went back by 0.000 s'),
    (10 * S, 10 * S, 10 * S, None),                   # the same stamp again
])
def test_real_time_stamp_rule(ns, newest, now, reason):
    """Timeout 0.1 s."""
    got = stamp_problem(ns, newest, now, S // 10)
    if reason is None:
        assert got is None, got
    else:
        assert got is not None and reason in got, got


def test_real_time_ticks_step_once_per_state_sample():
    rt = RealtimeInputs(0.1)
    now = 100 * P
    assert rt.tick(now) == Wait('odom and joint_states and reference missing or older '
                                'than 0.1 s')
    for topic in ('odom', 'joint_states', 'reference'):
        assert rt.offer(topic, now - P, topic, now) is None
    assert rt.tick(now) == Step(now - P, 'odom', 'joint_states', 'reference', 0.0)
    assert rt.tick(now + P) == Hold(1)
    assert rt.tick(now + 2 * P) == Hold(2)
    assert rt.held_ticks == 2
    assert rt.offer('odom', now + 2 * P, 'odom2', now + 2 * P) is None
    step = rt.tick(now + 2 * P)
    assert step == Step(now + 2 * P, 'odom2', 'joint_states', 'reference', pytest.approx(0.03))
    # Going back while the newest is current, and ahead of the clock: refused, not taken.
    assert 'went back' in rt.offer('odom', now, 'back', now + 3 * P)
    assert 'ahead' in rt.offer('joint_states', now + 30 * P, 'ahead', now + 3 * P)
    assert rt.latest['odom'] == (now + 2 * P, 'odom2')
    assert rt.tick(now + 3 * P) == Hold(1)
    # The state and reference stop: zero torque, the held ticks said once.
    zero = rt.tick(now + 13 * P)
    assert zero.reason == ('odom and joint_states and reference missing or older than 0.1 s '
                           '(1 ticks held the last command)')
    assert rt.tick(now + 14 * P).reason.endswith('older than 0.1 s')
    for topic in ('odom', 'joint_states', 'reference'):
        assert rt.offer(topic, now + 20 * P, topic + '3', now + 20 * P) is None
    assert rt.tick(now + 20 * P) == Step(now + 20 * P, 'odom3', 'joint_states3', 'reference3',
                                         pytest.approx(0.21))
    assert rt.held_ticks == 3


def test_real_time_before_the_first_step_nothing_is_sent():
    """Wait (publish nothing), never Zero, until the first step; Zero after it, as before."""
    rt = RealtimeInputs(0.1)
    now = 10**12
    rt.offer('odom', now, 'o', now)
    rt.offer('joint_states', now, 'j', now)
    for k in range(500):                       # 5 s of ticks without a reference
        assert rt.tick(now + k * P) == Wait('reference missing or older than 0.1 s'
                                            if k <= 10 else
                                            'odom and joint_states and reference missing or '
                                            'older than 0.1 s')
    for topic in ('odom', 'joint_states', 'reference'):
        rt.offer(topic, now + 500 * P, topic, now + 500 * P)
    assert isinstance(rt.tick(now + 500 * P), Step)
    assert isinstance(rt.tick(now + 520 * P), Zero)
    assert rt.held_ticks == 0


def test_real_time_a_single_stale_input_stops_the_steps():
    rt = RealtimeInputs(0.05)
    now = 10**12
    for topic in ('odom', 'joint_states', 'reference'):
        rt.offer(topic, now, topic, now)
    assert isinstance(rt.tick(now), Step)
    rt.offer('odom', now + 6 * P, 'o', now + 6 * P)
    rt.offer('joint_states', now + 6 * P, 'j', now + 6 * P)
    zero = rt.tick(now + 6 * P)
    assert zero == Zero(-1, 'reference missing or older than 0.05 s (0 ticks held the last '
                            'command)')
    rt.set_timeout(1.0)
    assert isinstance(rt.tick(now + 6 * P), Step)
