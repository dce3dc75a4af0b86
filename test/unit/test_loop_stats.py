"""
Loop rate and jitter (DESIGN 17.3) against numpy on the same intervals.

The oracle is the definition: the rate is the number of intervals over their sum, the jitter
the population standard deviation of the intervals, the deadline misses the intervals over 1.5
nominal periods (counted since the start), each window starting where the last report ended.
"""
from __future__ import annotations

import numpy as np
import pytest

from wmr_sim.loop_stats import LoopStats


def test_one_window_matches_numpy():
    rng = np.random.default_rng(3)
    dt = 0.01 + rng.normal(0.0, 0.001, 500).clip(-0.009, None)
    dt[[100, 300]] = [0.02, 0.016]               # two late iterations (> 15 ms)
    times = np.concatenate([[5.0], 5.0 + np.cumsum(dt)])
    stats = LoopStats(nominal_period_s=0.01)
    for t in times:
        stats.tick(float(t))
    r = stats.report()
    assert float(r['loop_rate_hz']) == pytest.approx(len(dt) / dt.sum(), rel=1e-3)
    assert float(r['loop_jitter_ms']) == pytest.approx(1e3 * dt.std(), rel=1e-3)
    assert float(r['loop_interval_max_ms']) == pytest.approx(1e3 * dt.max(), rel=1e-3)
    assert int(r['loop_deadline_misses']) == int((dt > 0.015).sum())


def test_windows_follow_each_other_and_misses_accumulate():
    stats = LoopStats(nominal_period_s=0.1)
    for t in (0.0, 0.1, 0.2, 0.5):              # intervals 0.1, 0.1, 0.3 (one miss)
        stats.tick(t)
    first = stats.report()
    assert float(first['loop_rate_hz']) == pytest.approx(3 / 0.5)
    for t in (0.6, 0.7):                          # the interval 0.5 -> 0.6 belongs here
        stats.tick(t)
    second = stats.report()
    assert float(second['loop_rate_hz']) == pytest.approx(10.0)
    assert float(second['loop_jitter_ms']) == pytest.approx(0.0, abs=1e-6)
    assert first['loop_deadline_misses'] == second['loop_deadline_misses'] == '1'


def test_no_interval_reads_not_available_and_a_pause_is_no_interval():
    stats = LoopStats()
    assert stats.report()['loop_rate_hz'] == 'n/a'
    stats.tick(1.0)
    assert stats.report()['loop_jitter_ms'] == 'n/a'     # one tick: no interval yet
    assert 'loop_deadline_misses' not in stats.report()  # no nominal period (lockstep)
    stats.tick(2.0)                                      # interval 1.0 (from 1.0)
    stats.restart()                                      # e.g. deactivated in between
    stats.tick(50.0)                                     # the 48 s pause is no interval
    stats.tick(50.5)
    assert float(stats.report()['loop_rate_hz']) == pytest.approx(2 / 1.5, rel=1e-3)   # 4 digits
