"""
History of readings and filter states, for late and out-of-order readings (DESIGN 16).

The readings of the last ``history_s`` are kept in stamp order, each with the filter state
after it. A reading that sorts before newer ones rewinds the filter to the state before it
and re-applies it and every later reading in order, so the result does not depend on the
arrival order. Older than the history: refused (the caller counts it dropped).
"""
from __future__ import annotations

import bisect
from typing import List, NamedTuple, Optional, Tuple

from wmr_adp_control.estimation.filter import Ekf
from wmr_sim.sensors.readings import FixReading, ImuReading, WheelOdomReading

__all__ = ['History', 'key_of', 'RANK']

# Tie-break of equal stamps: the IMU (the prediction input) first, the fix last.
RANK = {ImuReading: 0, WheelOdomReading: 1, FixReading: 2}


def key_of(r) -> Tuple:
    """Return the total order of readings: stamp, kind, then the values themselves."""
    return (r.stamp, RANK[type(r)], tuple(r))


class Entry(NamedTuple):
    """One applied reading, the filter after it and its NIS."""

    key: Tuple
    reading: object
    after: Ekf
    nis: float


class History:
    """
    The filter states over the last ``history_s`` seconds.

    Parameters
    ----------
    prior : Ekf
        The prior: copied, re-anchored to the earliest reading while it is within the history.

    """

    def __init__(self, prior: Ekf) -> None:
        self.base = prior.copy()         # state before the first kept entry
        self.base_key: Optional[Tuple] = None   # None: the base is the prior
        self.entries: List[Entry] = []
        self._keys: List[Tuple] = []
        self.replayed = 0                # readings re-applied because of late ones

    @property
    def newest(self) -> Ekf:
        """Return the filter after the newest reading (the prior if none)."""
        return self.entries[-1].after if self.entries else self.base

    @property
    def newest_stamp(self) -> Optional[float]:
        """Return the stamp of the newest kept reading [s], None if none was kept."""
        return self.entries[-1].key[0] if self.entries else None

    def insert(self, r, floor: float, history_s: float) -> Optional[float]:
        """
        Apply reading ``r`` in stamp order; return its NIS, or None if it is refused.

        Refused: a reading older than ``history_s`` before the newest one, older than the
        oldest kept state, or a duplicate of a kept reading.
        """
        key = key_of(r)
        newest = self.newest_stamp
        if newest is not None and r.stamp < newest - history_s:
            return None
        if self.base_key is not None and key <= self.base_key:
            return None
        i = bisect.bisect_left(self._keys, key)
        if i < len(self._keys) and self._keys[i] == key:
            return None
        if self.base_key is None and r.stamp < self.base.t:
            self.base.t = r.stamp         # re-anchor the prior: nothing is baked in yet
        ekf = (self.entries[i - 1].after if i else self.base).copy()
        later = [e.reading for e in self.entries[i:]]
        del self.entries[i:]
        del self._keys[i:]
        nis = self._append(ekf, r, key, floor)
        self.replayed += len(later)
        for old in later:
            ekf = ekf.copy()
            self._append(ekf, old, key_of(old), floor)
        self._prune(history_s)
        return nis

    def _append(self, ekf: Ekf, r, key: Tuple, floor: float) -> float:
        nis = ekf.apply(r, floor)
        self.entries.append(Entry(key, r, ekf, nis))
        self._keys.append(key)
        return nis

    def _prune(self, history_s: float) -> None:
        horizon = self.entries[-1].key[0] - history_s
        n = 0
        while n < len(self.entries) - 1 and self.entries[n].key[0] < horizon:
            n += 1
        if n:
            last = self.entries[n - 1]
            self.base, self.base_key = last.after, last.key
            del self.entries[:n]
            del self._keys[:n]

    def at(self, t: float) -> Ekf:
        """Return the latest kept filter state at or before ``t`` (the base if none); shared."""
        i = bisect.bisect_right(self._keys, (t, len(RANK)))
        return self.entries[i - 1].after if i else self.base
