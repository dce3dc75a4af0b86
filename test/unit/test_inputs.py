"""
The controller's input matching (wmr_adp_control.inputs) against DESIGN 8.3 and 8.4.

Without ROS: arrival orders, restarts, stale and never-received inputs, the real-time stamp
rule, the event-driven steps and the watchdog, and that a controller which never stepped
sends nothing.
"""
import itertools

import pytest

from wmr_adp_control.inputs import (LockstepInputs, RealtimeInputs, Restart, stamp_problem, Step,
                                    Wait, Zero)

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


def _offer_state(rt, ns, now, tag='', order=('odom', 'joint_states')):
    """Offer odom and joint_states stamped ``ns``; the events of on_state after each."""
    out = []
    for topic in order:
        assert rt.offer(topic, ns, topic + tag, now) is None
        out.append(rt.on_state(now))
    return out


@pytest.mark.parametrize('order', [('odom', 'joint_states'), ('joint_states', 'odom')])
def test_real_time_the_later_of_odom_and_its_joint_states_steps_once(order):
    rt = RealtimeInputs(0.1, P * 1e-9)
    now = 100 * P
    assert rt.offer('reference', now, 'reference', now) is None
    assert _offer_state(rt, now, now, order=order) == [
        None, Step(now, 'odom', 'joint_states', 'reference', 0.0)]
    # Nothing more for that state: the same messages again, the reference, the watchdog.
    assert _offer_state(rt, now, now, order=order) == [None, None]
    assert rt.tick(now + P // 2) is None and rt.tick(now + P) is None
    # The next state, 10 ms later, steps with the real interval.
    events = _offer_state(rt, now + P, now + P, '2', order=order)
    assert events == [None, Step(now + P, 'odom2', 'joint_states2', 'reference',
                                 pytest.approx(0.01))]
    assert rt.rate_limited == 0 and rt.unpaired_steps == 0


def test_real_time_joint_states_stamped_apart_pair_by_arrival():
    """A driver that stamps joint_states a little before its odom: the odom completes it."""
    rt = RealtimeInputs(0.1, P * 1e-9)
    now = 100 * P
    rt.offer('reference', now, 'r', now)
    rt.offer('joint_states', now - MS, 'j1', now)
    assert rt.on_state(now) is None                         # no odom yet
    rt.offer('odom', now, 'o1', now)
    assert rt.on_state(now) == Step(now, 'o1', 'j1', 'r', 0.0)
    rt.offer('odom', now + P, 'o2', now + P)                # its joint_states not in yet:
    assert rt.on_state(now + P) is None                     # j1 was used, and is older
    rt.offer('joint_states', now + P - MS, 'j2', now + P)
    assert rt.on_state(now + P) == Step(now + P, 'o2', 'j2', 'r', pytest.approx(0.01))


def test_real_time_watchdog_steps_an_odom_whose_joint_states_never_come():
    rt = RealtimeInputs(0.1, P * 1e-9)
    now = 100 * P
    rt.offer('reference', now, 'r', now)
    assert _offer_state(rt, now, now)[-1] == Step(now, 'odom', 'joint_states', 'r', 0.0)
    rt.offer('odom', now + P, 'o2', now + P)
    assert rt.on_state(now + P) is None
    assert rt.tick(now + P) is None                         # first seen pending: wait
    step = rt.tick(now + 2 * P)                             # still pending a tick later
    assert step == Step(now + P, 'o2', 'joint_states', 'r', pytest.approx(0.01))
    assert rt.unpaired_steps == 1
    rt.offer('joint_states', now + P, 'j2', now + 2 * P)    # its late joint_states: no step
    assert rt.on_state(now + 2 * P) is None and rt.tick(now + 3 * P) is None


def test_real_time_a_driver_faster_than_the_rate_is_stepped_at_most_every_half_period():
    rt = RealtimeInputs(1.0, P * 1e-9)
    now = 1000 * P
    rt.offer('reference', now, 'r', now)
    steps = []
    for k in range(40):                                     # a driver at 4x rate_hz
        ns = now + k * P // 4
        steps += [e.stamp_ns for e in _offer_state(rt, ns, ns) if e is not None]
    assert steps == [now + k * P // 4 for k in range(0, 40, 2)]     # every other state
    assert rt.rate_limited == 20
    # At the rate itself, and 3 % slower or 40 % faster, every state steps.
    for factor in (1.0, 1.03, 1 / 1.4):
        rt = RealtimeInputs(1.0, P * 1e-9)
        rt.offer('reference', now, 'r', now)
        n = sum(e is not None for k in range(50)
                for e in _offer_state(rt, now + round(k * P * factor),
                                      now + round(k * P * factor)))
        assert n == 50 and rt.rate_limited == 0, factor


def test_real_time_stale_inputs_give_the_watchdogs_zero_and_no_step():
    rt = RealtimeInputs(0.1, P * 1e-9)
    now = 100 * P
    assert rt.tick(now) == Wait('odom and joint_states and reference missing or older '
                                'than 0.1 s')
    rt.offer('reference', now, 'r', now)
    assert _offer_state(rt, now, now)[-1] == Step(now, 'odom', 'joint_states', 'r', 0.0)
    # Going back while the newest is current, and ahead of the clock: refused, not taken.
    assert 'went back' in rt.offer('odom', now - P, 'back', now + P)
    assert 'ahead' in rt.offer('joint_states', now + 30 * P, 'ahead', now + P)
    assert rt.latest['odom'] == (now, 'odom')
    # The state stops: nothing until the timeout, then zero torque at every watchdog tick.
    assert [rt.tick(now + k * P) for k in range(1, 11)] == [None] * 10
    for k in (11, 12, 30):
        assert rt.tick(now + k * P) == Zero(-1, 'odom and joint_states and reference missing '
                                                'or older than 0.1 s')
    # The reference alone stale: a new state is not stepped (the watchdog answers).
    rt.offer('reference', now + 20 * P, 'r2', now + 40 * P)    # 0.2 s old on arrival
    assert _offer_state(rt, now + 40 * P, now + 40 * P, '3') == [None, None]
    assert rt.tick(now + 40 * P) == Zero(-1, 'reference missing or older than 0.1 s')
    # A fresh reference: the pending state steps at the watchdog's next ticks, the next
    # state at once.
    rt.offer('reference', now + 40 * P, 'r3', now + 40 * P)
    assert rt.tick(now + 40 * P) is None
    assert rt.tick(now + 41 * P) == Step(now + 40 * P, 'odom3', 'joint_states3', 'r3',
                                         pytest.approx(0.4))
    assert _offer_state(rt, now + 42 * P, now + 42 * P, '4')[-1] == Step(
        now + 42 * P, 'odom4', 'joint_states4', 'r3', pytest.approx(0.42))


def test_real_time_before_the_first_step_nothing_is_sent():
    """Wait (publish nothing), never Zero, until the first step; Zero after it, as before."""
    rt = RealtimeInputs(0.1, P * 1e-9)
    now = 10**12
    for k in range(500):                       # 5 s of states without a reference
        assert _offer_state(rt, now + k * P, now + k * P) == [None, None]
        assert rt.tick(now + k * P) == Wait('reference missing or older than 0.1 s')
    rt.offer('reference', now + 500 * P, 'r', now + 500 * P)
    events = _offer_state(rt, now + 500 * P, now + 500 * P)
    assert events[0] is None and isinstance(events[1], Step)    # with its own joint_states
    assert isinstance(rt.tick(now + 520 * P), Zero)


def test_real_time_a_single_stale_input_stops_the_steps():
    rt = RealtimeInputs(0.05, P * 1e-9)
    now = 10**12
    rt.offer('reference', now, 'r', now)
    assert isinstance(_offer_state(rt, now, now)[-1], Step)
    assert _offer_state(rt, now + 6 * P, now + 6 * P) == [None, None]
    assert rt.tick(now + 6 * P) == Zero(-1, 'reference missing or older than 0.05 s')
    rt.set_timeout(1.0)
    assert rt.tick(now + 6 * P) is None                     # pending, seen once
    assert isinstance(rt.tick(now + 7 * P), Step)
