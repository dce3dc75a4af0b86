"""
Achieved rate and jitter of a node's loop (DESIGN 17.3): what ``/diagnostics`` reports.

Plain numbers, no rclpy. A node calls :meth:`LoopStats.tick` with the wall time [s] of each
iteration of its loop (a plant step, a controller step, a reference published, an estimate)
and, once per diagnostics period, :meth:`LoopStats.report`, which summarises the intervals
since the previous report and starts a new window. Four additions per tick: cheap on the hot
path.
"""
from __future__ import annotations

import math
from typing import Dict, Optional

__all__ = ['LoopStats']


class LoopStats:
    """
    Interval statistics of one loop over a reporting window.

    ``report()`` returns

    - ``loop_rate_hz``: iterations per second of wall time (intervals / their sum);
    - ``loop_jitter_ms``: the standard deviation of the intervals [ms];
    - ``loop_interval_max_ms``: the longest interval [ms];
    - ``loop_deadline_misses``: intervals longer than 1.5 nominal periods since the start, if
      a nominal period is given (a late iteration of a timed loop; lockstep has none).

    Values are ``'n/a'`` while the window holds fewer than two ticks (one interval).
    """

    def __init__(self, nominal_period_s: Optional[float] = None) -> None:
        self.nominal_period_s = nominal_period_s
        self._last: Optional[float] = None
        self._misses = 0
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._sum = 0.0
        self._sumsq = 0.0
        self._max = 0.0

    def tick(self, now: float) -> None:
        """Record one iteration at wall time ``now`` [s]."""
        last = self._last
        self._last = now
        if last is None:
            return
        dt = now - last
        self._n += 1
        self._sum += dt
        self._sumsq += dt * dt
        if dt > self._max:
            self._max = dt
        p = self.nominal_period_s
        if p is not None and dt > 1.5 * p:
            self._misses += 1

    def restart(self) -> None:
        """Forget the last tick (the loop paused on purpose: the gap is no interval)."""
        self._last = None

    def report(self) -> Dict[str, str]:
        """Return the window's figures as diagnostics values and start a new window."""
        n = self._n
        if n == 0:
            out = {'loop_rate_hz': 'n/a', 'loop_jitter_ms': 'n/a', 'loop_interval_max_ms': 'n/a'}
        else:
            mean = self._sum / n
            var = max(0.0, self._sumsq / n - mean * mean)
            out = {'loop_rate_hz': f'{1.0 / mean:.4g}' if mean > 0.0 else 'inf',
                   'loop_jitter_ms': f'{1e3 * math.sqrt(var):.4g}',
                   'loop_interval_max_ms': f'{1e3 * self._max:.4g}'}
        if self.nominal_period_s is not None:
            out['loop_deadline_misses'] = str(self._misses)
        self._reset()
        return out
