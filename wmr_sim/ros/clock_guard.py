"""Keeps invalid ``/clock`` messages away from rclpy's time source (DESIGN 8.4)."""
from __future__ import annotations

from typing import Callable

from rclpy.time_source import TimeSource

from wmr_sim.interfaces import CLOCK_TOPIC
from wmr_sim.ros.stamps import clock_problem

__all__ = ['ClockGuard', 'guard_time_source']


class ClockGuard:
    """
    Filters the ``/clock`` messages that reach rclpy's time source of one node.

    rclpy's TimeSource raises (and the executor with it: the node dies) on a negative
    ``/clock`` time; this drops such messages (:func:`wmr_sim.ros.stamps.clock_problem`).
    Unless ``quiet`` (a node that counts and reports them from its own ``/clock``
    subscription), it counts them in ``rejected`` and warns at most once a second.
    """

    def __init__(self, node, quiet: bool = False) -> None:
        self.node = node
        self.quiet = quiet
        self.rejected = 0
        self.guarded = 0    # time-source subscriptions wrapped

    def wrap(self, callback: Callable) -> Callable:
        """Return ``callback`` behind the clock rule."""
        def guarded(msg):
            reason = clock_problem(msg.clock)
            if reason is None:
                callback(msg)
                return
            if not self.quiet:
                self.rejected += 1
                self.node.get_logger().warn(
                    f'ignored a /clock message ({self.rejected} so far): {reason}',
                    throttle_duration_sec=1.0)
        guarded.wmr_clock_guard = True
        return guarded


def guard_time_source(node, quiet: bool = False) -> ClockGuard:
    """
    Put a :class:`ClockGuard` before the node's sim-time ``/clock`` callback.

    That subscription is rclpy's TimeSource's, present with ``use_sim_time``. Call after the
    node is built.
    """
    guard = ClockGuard(node, quiet)
    for sub in node.subscriptions:
        cb = sub.callback
        if (sub.topic_name == CLOCK_TOPIC and isinstance(getattr(cb, '__self__', None), TimeSource)
                and not getattr(cb, 'wmr_clock_guard', False)):
            sub.callback = guard.wrap(cb)
            guard.guarded += 1
    return guard
