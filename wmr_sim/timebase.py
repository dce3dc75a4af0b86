"""
Time as exact integer nanoseconds (DESIGN 8.3): how every node names an instant.

The plant stamps step k with ``seconds_to_ns(k * period)``; stamps are compared as these
integers, never as floats, so a stamp matches exactly or not at all.
"""
from __future__ import annotations

__all__ = ['NS_PER_S', 'MAX_STAMP_NS', 'seconds_to_ns']

NS_PER_S = 1_000_000_000

# Latest time a builtin_interfaces/Time can hold (int32 seconds).
MAX_STAMP_NS = (2 ** 31 - 1) * NS_PER_S + NS_PER_S - 1


def seconds_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds, rounded to the nearest nanosecond."""
    return int(round(t * NS_PER_S))
