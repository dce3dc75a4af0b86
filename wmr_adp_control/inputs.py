"""
Which inputs the controller steps on: lockstep stamp matching and real-time sampling.

Pure logic on integer-nanosecond stamps and opaque values (the converted odom, joint_states
and reference); the controller node feeds it the messages that passed the input rules and
acts on the events it returns (DESIGN 8.3, 8.4).

- :class:`LockstepInputs`: one step per state stamp, once odom, joint_states and a
  reference with that exact stamp are all in; zero torque for a step whose missing input is
  stale in sim time; a state stamped before the last step is a new run.
- :class:`RealtimeInputs`: the latest sample of each input under the stamp rule
  (:func:`stamp_problem`); one step per new state, as it arrives (the later of odom and its
  joint_states), and a watchdog that gives zero torque while an input is missing or stale.

Zero torque is the answer of a controller that has controlled: until the first step, a
missing or stale input is waited for and nothing is published (:class:`Wait` in real time),
so a controller that never had its inputs cannot arm the plant (DESIGN 8.4).
"""
from __future__ import annotations

from typing import Any, Dict, List, NamedTuple, Optional, Tuple, Union

from wmr_sim.timebase import seconds_to_ns

__all__ = ['INPUTS', 'MIN_STEP_PERIODS', 'Step', 'Zero', 'Restart', 'Wait', 'Event',
           'stamp_problem', 'LockstepInputs', 'RealtimeInputs']

# The controller's inputs, in the order of the zero-torque reasons.
INPUTS = ('odom', 'joint_states', 'reference')
# Lockstep: messages kept per input while waiting for a match.
DEPTH = 50
# Real time: a state stamped less than this many nominal periods after the last step is
# skipped (a driver much faster than rate_hz would otherwise speed up the critic's learning).
MIN_STEP_PERIODS = 0.5


class Step(NamedTuple):
    """Step the controller on these inputs, stamped ``stamp_ns``, at time ``t`` [s]."""

    stamp_ns: int
    odom: Any
    wheels: Any
    ref: Any
    t: float


class Zero(NamedTuple):
    """Answer with zero torque (lockstep: the step ``stamp_ns``; real time: -1)."""

    stamp_ns: int
    reason: str


class Restart(NamedTuple):
    """The state time went back to ``stamp_ns``: a new run (the plant restarted)."""

    stamp_ns: int


class Wait(NamedTuple):
    """Real time: an input is missing and the controller has never stepped; publish nothing."""

    reason: str


Event = Union[Step, Zero, Restart, Wait]


def stamp_problem(ns: int, newest_ns: Optional[int], now_ns: int, timeout_ns: int
                  ) -> Optional[str]:
    """
    Why a real-time input stamped ``ns`` must not replace the newest one of its topic.

    ``newest_ns`` is the stamp of the newest accepted one (None if none), ``now_ns`` the node
    clock. None if it may. Rejected: a stamp more than ``timeout_ns`` ahead of the clock
    (garbage or clock skew; it would stay fresh for ever), and a stamp older than the newest
    while that one is still current (at most ``timeout_ns`` old): out of order or going back.
    Once the newest is stale any stamp not from the future is taken again, so a source whose
    clock was set back recovers after ``timeout_ns``.
    """
    if ns > now_ns + timeout_ns:
        return f'stamp {(ns - now_ns) * 1e-9:.3f} s ahead of the clock'
    if newest_ns is not None and ns < newest_ns and now_ns - newest_ns <= timeout_ns:
        return f'stamp went back by {(newest_ns - ns) * 1e-9:.3f} s'
    return None


class LockstepInputs:
    """
    Matches odom, joint_states and reference by exact stamp (DESIGN 8.3).

    :meth:`add` takes one accepted input and returns the events it causes, in order. A
    step's inputs may arrive in any order. A missing input is waited for, unless the newest
    one of its topic is older than ``timeout_s`` in sim time (the stamps), in which case
    that step is answered with zero torque; an input never received in this run is waited
    for (the plant's lockstep timeout paces the steps), and so is every missing input until
    the first step. No stamp is ever answered twice.

    Parameters
    ----------
    timeout_s : float
        ``state_timeout_s`` [s].
    depth : int
        Messages kept per input while waiting for a match.

    """

    def __init__(self, timeout_s: float, depth: int = DEPTH) -> None:
        self.depth = depth
        self.set_timeout(timeout_s)
        self.buffers: Dict[str, Dict[int, Any]] = {k: {} for k in INPUTS}
        self._newest: Dict[str, Optional[int]] = {'joint_states': None, 'reference': None}
        self.last_step_ns = -1
        self.restarts = 0
        self.stepped = False        # a step was taken (in any run)

    def set_timeout(self, timeout_s: float) -> None:
        """Change ``state_timeout_s`` [s]."""
        self.timeout_s = timeout_s
        self.timeout_ns = seconds_to_ns(timeout_s)

    def add(self, topic: str, ns: int, value: Any) -> List[Event]:
        """Take ``value`` of ``topic`` (one of :data:`INPUTS`) stamped ``ns``."""
        events: List[Event] = []
        if topic == 'odom' and ns < self.last_step_ns:
            self._restart()
            events.append(Restart(ns))
        buf = self.buffers[topic]
        buf[ns] = value
        if topic != 'odom':
            newest = self._newest[topic]
            if newest is None or ns > newest:
                self._newest[topic] = ns
        self._prune(buf)
        event = self._match(ns)
        if event is not None:
            events.append(event)
        return events

    def _restart(self) -> None:
        """
        Begin a new run: drop the old run's leftovers.

        The leftovers are everything stamped after its last step (what was stamped up to it
        was pruned when stepping). Inputs of the new run that came before this state (stamped
        earlier) are kept, so the restart does not depend on the order of arrival.
        """
        self.restarts += 1
        last = self.last_step_ns
        for buf in self.buffers.values():
            for k in [k for k in buf if k > last]:
                del buf[k]
        self._newest = {'joint_states': max(self.buffers['joint_states'], default=None),
                        'reference': max(self.buffers['reference'], default=None)}
        self.last_step_ns = -1

    def _age_ns(self, topic: str, ns: int) -> int:
        """
        Return the sim-time age at stamp ``ns`` of the newest ``topic`` input.

        0 while none came in this run: an input never received is waited for, not answered
        with zero torque, which would let the plant run ahead uncontrolled while, say, a
        restarted controller still discovers the trajectory.
        """
        newest = self._newest[topic]
        return max(0, ns - newest) if newest is not None else 0

    def _match(self, ns: int) -> Optional[Event]:
        if ns <= self.last_step_ns:
            return None
        odom = self.buffers['odom'].get(ns)
        if odom is None:
            return None
        wheels = self.buffers['joint_states'].get(ns)
        ref = self.buffers['reference'].get(ns)
        if wheels is not None and ref is not None:
            self._answered(ns)
            self.stepped = True
            return Step(ns, odom, wheels, ref, ns * 1e-9)
        stale = [k for k, v in (('joint_states', wheels), ('reference', ref))
                 if v is None and self._age_ns(k, ns) > self.timeout_ns]
        if stale and self.stepped:   # zero torque for this step: deterministic (stamp based)
            self._answered(ns)
            return Zero(ns, f"no {' or '.join(stale)} for more than {self.timeout_s} s "
                            f'at t = {ns * 1e-9:.3f} s')
        return None

    def _answered(self, ns: int) -> None:
        self.last_step_ns = ns
        for buf in self.buffers.values():
            self._prune(buf, ns)

    def _prune(self, buf: Dict[int, Any], upto: Optional[int] = None) -> None:
        if upto is not None:
            for k in [k for k in buf if k <= upto]:
                del buf[k]
        while len(buf) > self.depth:
            del buf[min(buf)]


class RealtimeInputs:
    """
    The latest accepted sample of each input, and when to step on them (DESIGN 8.4, 22).

    Event driven: :meth:`on_state`, called after each accepted ``odom`` or ``joint_states``,
    returns a :class:`Step` once the state is complete and new: an odom not yet decided on,
    and a joint_states as new, i.e. stamped no earlier than it (a driver that stamps the pair
    alike) or received since the last decision (one that stamps them apart); whichever of the
    two arrives second triggers the step. :meth:`tick`, the watchdog, gives :class:`Zero`
    while an input is missing or stale (:class:`Wait` until the first step), and steps an
    odom whose joint_states did not come by the tick after the one that first saw it (a
    driver whose joint_states are slower, or stamped later than they arrive). A state stamped
    less than :data:`MIN_STEP_PERIODS` nominal periods after the last step taken is skipped
    (a driver much faster than ``rate_hz``). Each odom stamp is stepped at most once.

    Parameters
    ----------
    timeout_s : float
        ``state_timeout_s`` [s]: older inputs (by their stamps, on the node clock) are stale.
    period_s : float
        The nominal control period ``1 / rate_hz`` [s].

    """

    def __init__(self, timeout_s: float, period_s: float) -> None:
        self.set_timeout(timeout_s)
        self.min_interval_ns = round(MIN_STEP_PERIODS * period_s * 1e9)
        self.latest: Dict[str, Optional[Tuple[int, Any]]] = dict.fromkeys(INPUTS)
        self._start_ns: Optional[int] = None     # stamp of the first state stepped
        self._stepped_ns: Optional[int] = None   # odom stamp of the last step
        self._decided_ns: Optional[int] = None   # odom stamp last stepped or skipped
        self._decided_js_ns: Optional[int] = None    # the joint_states stamp then
        self._waited_ns: Optional[int] = None    # odom pending at the last watchdog tick
        self.rate_limited = 0                    # states skipped: too soon after a step
        self.unpaired_steps = 0                  # steps the watchdog took (no matching js)

    def set_timeout(self, timeout_s: float) -> None:
        """Change ``state_timeout_s`` [s]."""
        self.timeout_s = timeout_s
        self.timeout_ns = seconds_to_ns(timeout_s)

    def offer(self, topic: str, ns: int, value: Any, now_ns: int) -> Optional[str]:
        """
        Take ``value`` of ``topic`` stamped ``ns`` as the latest, unless the stamp rule refuses.

        Returns the reason of a refusal (None when taken).
        """
        latest = self.latest[topic]
        reason = stamp_problem(ns, None if latest is None else latest[0], now_ns,
                               self.timeout_ns)
        if reason is None:
            self.latest[topic] = (ns, value)
        return reason

    def missing(self, now_ns: int) -> List[str]:
        """Return the inputs missing or older than ``timeout_s`` at node time ``now_ns``."""
        return [k for k, v in self.latest.items() if v is None or now_ns - v[0] > self.timeout_ns]

    def on_state(self, now_ns: int) -> Optional[Step]:
        """
        Decide after an accepted ``odom`` or ``joint_states``, at node time ``now_ns``.

        A :class:`Step` when the state is complete and new (see the class), its inputs all
        fresh and the rate limit passed; None otherwise (a stale input is the watchdog's).
        """
        odom, wheels = self.latest['odom'], self.latest['joint_states']
        if (odom is None or wheels is None or odom[0] == self._decided_ns
                or (wheels[0] < odom[0] and wheels[0] == self._decided_js_ns)):
            return None
        return self._step(now_ns)

    def tick(self, now_ns: int) -> Optional[Event]:
        """
        Decide a watchdog tick at node time ``now_ns``; None: nothing to send.

        :class:`Zero` while an input is missing or older than ``timeout_s`` (:class:`Wait`
        instead until the first step: a controller that never controlled publishes nothing);
        a :class:`Step` for an odom still undecided since the previous tick (its joint_states,
        stamped as new, did not come: stepped with the latest).
        """
        missing = self.missing(now_ns)
        if missing:
            self._waited_ns = None
            reason = f"{' and '.join(missing)} missing or older than {self.timeout_s} s"
            return Wait(reason) if self._start_ns is None else Zero(-1, reason)
        o_ns = self.latest['odom'][0]
        if o_ns == self._decided_ns:
            self._waited_ns = None
            return None
        if self._waited_ns != o_ns:
            self._waited_ns = o_ns      # pending: its joint_states may still be on the way
            return None
        step = self._step(now_ns)
        if step is not None:
            self.unpaired_steps += 1
        return step

    def _step(self, now_ns: int) -> Optional[Step]:
        """Step on the latest inputs, unless one is stale or the rate limit skips the state."""
        o_ns, odom = self.latest['odom']
        w_ns, wheels = self.latest['joint_states']
        self._decided_js_ns = w_ns      # it paired with this odom, stepped or not
        if self.missing(now_ns):
            return None                 # the odom stays pending; the watchdog says zero
        self._decided_ns = o_ns
        last = self._stepped_ns
        if last is not None and 0 <= o_ns - last < self.min_interval_ns:
            self.rate_limited += 1
            return None
        _, ref = self.latest['reference']
        if self._start_ns is None:
            self._start_ns = o_ns
        self._stepped_ns = o_ns
        # The step's time: the odom stamp from the first state stepped, so the observer
        # differences over the real interval.
        return Step(o_ns, odom, wheels, ref, (o_ns - self._start_ns) * 1e-9)
