"""
Receive time -> simulated time for a recorder following ``/clock`` (DESIGN 8.7).

With ``use_sim_time`` a message is stamped with the ``/clock`` value current when the
middleware received it. The ``/clock`` messages are kept with their reception stamps, and a
message is stamped only once it is :data:`HOLD_NS` old, so that every ``/clock`` received
before it has been taken (the middleware stamps a message a little before it queues it; under
CPU load the gap can be milliseconds). Pure logic on integer nanoseconds.
"""
from __future__ import annotations

import bisect
import struct
from typing import Any, Callable, List, Tuple

from wmr_sim.timebase import NS_PER_S

__all__ = ['HOLD_NS', 'ClockMap', 'clock_ns_of_cdr']

# How long a message waits for the /clock messages received before it [ns].
HOLD_NS = 50_000_000
# Clock samples kept; half are dropped when full.
KEEP = 200_000


def clock_ns_of_cdr(data: bytes) -> int:
    """Time of a serialized rosgraph_msgs/Clock (CDR: 4-byte encapsulation, int32, uint32)."""
    sec, nsec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * NS_PER_S + nsec


class ClockMap:
    """``/clock`` samples by reception time, and the messages waiting to be stamped."""

    def __init__(self) -> None:
        self._recv: List[int] = []     # reception stamps of /clock messages (system ns)
        self._sim: List[int] = []      # their simulated times (ns)
        self.latest_sim = 0
        self.pending: List[Tuple[Any, int, Any]] = []   # (item, reception ns, payload)

    def add_clock(self, received_ns: int, sim_ns: int) -> None:
        """Take a ``/clock`` of time ``sim_ns`` received at ``received_ns`` (0: unknown)."""
        if received_ns and (not self._recv or received_ns >= self._recv[-1]):
            self._recv.append(received_ns)
            self._sim.append(sim_ns)
            if len(self._recv) > KEEP:
                del self._recv[:KEEP // 2], self._sim[:KEEP // 2]
        self.latest_sim = sim_ns

    def sim_time(self, received_ns: int) -> int:
        """
        Return the simulated time current at reception time ``received_ns``.

        An unknown reception time (0) gets the latest ``/clock``; a time before the first
        ``/clock`` gets 0.
        """
        if received_ns and self._recv:
            i = bisect.bisect_right(self._recv, received_ns) - 1
            return self._sim[i] if i >= 0 else 0
        return self.latest_sim

    def hold(self, item: Any, received_ns: int, payload: Any) -> None:
        """Queue a message until it can be stamped."""
        self.pending.append((item, received_ns, payload))

    def release(self, now_ns: int, write: Callable[[Any, int, Any], None],
                everything: bool = False) -> int:
        """
        Write the queued messages whose ``/clock`` is known; return how many.

        ``write(item, sim_ns, payload)`` is called in order for each message received at least
        :data:`HOLD_NS` before ``now_ns`` (for all of them with ``everything``).
        """
        pending = self.pending
        if everything:
            cut = len(pending)
        else:
            limit = now_ns - HOLD_NS
            cut = 0
            for _item, received, _payload in pending:
                if received > limit:
                    break
                cut += 1
        for item, received, payload in pending[:cut]:
            write(item, self.sim_time(received), payload)
        del pending[:cut]
        return cut
