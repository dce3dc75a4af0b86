"""
Which reference instants the trajectory publishes for each ``/clock`` instant (DESIGN 8.3).

Pure logic on integer-nanosecond instants. The references lie on a grid of period
``1 / rate_hz`` anchored at the first clock instant: on instant ``t_k`` the trajectory
publishes the reference of ``t_k`` (unless already sent) and, one period ahead, that of
``t_k + period``, so in lockstep the reference of each control instant waits at the controller
before the state of that instant arrives. A re-sent instant (the plant's start handshake) gets
both re-sent; an instant more than two periods before the expected one starts a new run.
"""
from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

from wmr_sim.timebase import MAX_STAMP_NS

__all__ = ['GridStep', 'ReferenceGrid']


class GridStep(NamedTuple):
    """What one clock instant asks for."""

    publish: Tuple[int, ...]    # reference instants to publish, in order [ns]
    restart: bool = False       # the clock went back: a new run
    off_grid: bool = False      # the instant is not on the grid
    rejected: str = ''          # why the instant cannot be used ('' when it can)


class ReferenceGrid:
    """
    The reference grid of one trajectory node.

    Parameters
    ----------
    period_ns : int
        Grid period [ns] (``1 / rate_hz``; in lockstep the plant's control period).

    """

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.current_ns: Optional[int] = None    # last clock instant served
        self.ahead_ns: Optional[int] = None      # instant published one period ahead

    def on_clock(self, ns: int) -> GridStep:
        """Take the clock instant ``ns``; return what to publish."""
        period = self.period_ns
        if ns + period > MAX_STAMP_NS:
            return GridStep((), rejected=f'instant {ns * 1e-9:.3f} s: the next reference '
                                         'instant cannot be stamped (int32 seconds)')
        ahead = self.ahead_ns
        restart = ahead is not None and ns < ahead - 2 * period
        if restart:
            ahead = None
        if ahead is None or ns == self.current_ns:
            # First instant, or the same instant re-sent: (re-)send it and the next one.
            self._serve(ns)
            return GridStep((ns, ns + period), restart=restart)
        if ns >= ahead - period // 100:
            # The predicted instant (or later, e.g. after a clock with a coarser step).
            self._serve(ns)
            if ns != ahead:
                return GridStep((ns, ns + period), off_grid=True)
            return GridStep((ns + period,))
        return GridStep((), off_grid=True)      # between grid instants: nothing due

    def _serve(self, ns: int) -> None:
        self.current_ns = ns
        self.ahead_ns = ns + self.period_ns
