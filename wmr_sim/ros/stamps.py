"""
builtin_interfaces/Time <-> integer nanoseconds, and the ``/clock`` rule (DESIGN 8.4).

Integer nanoseconds are the time base of :mod:`wmr_sim.timebase`.
"""
from __future__ import annotations

from typing import Optional

from builtin_interfaces.msg import Time

from wmr_sim.timebase import NS_PER_S

__all__ = ['ns_to_stamp', 'stamp_to_ns', 'stamp_to_seconds', 'clock_problem']


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (``ns >= 0``)."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nsec)


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact: use it to match stamps)."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_to_seconds(stamp) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_problem(stamp) -> Optional[str]:
    """
    Why a ``/clock`` time cannot be used (None when it can) (DESIGN 8.4).

    Negative (rclpy's time source raises on it, which ends the node), or ``nanosec`` not
    below 1e9 (not a normalised time).
    """
    if stamp.sec < 0:
        return f'negative time {stamp.sec} s'
    if stamp.nanosec >= NS_PER_S:
        return f'nanosec {stamp.nanosec} is not below 1e9'
    return None
