"""
The state estimator: fused odometry of M from IMU, wheel odometry and pose fixes (DESIGN 16).

Pure Python and numpy, no rclpy: the node feeds it readings as they arrive (late and out of
order) and asks it for the odometry at its own clock's time.
"""
from __future__ import annotations

import math
from typing import Dict, NamedTuple, Optional

from wmr_adp_control.estimation import model
from wmr_adp_control.estimation.filter import Ekf
from wmr_adp_control.estimation.history import History
from wmr_adp_control.estimation.params import EstimatorParams
from wmr_sim.geometry import wrap_angle
from wmr_sim.sensors.readings import FixReading, ImuReading, OdomReading, WheelOdomReading

__all__ = ['Estimator', 'Update', 'SENSORS', 'KIND_OF']

KIND_OF = {ImuReading: 'imu', WheelOdomReading: 'wheel_odom', FixReading: 'fix'}
SENSORS = tuple(KIND_OF.values())
PREDICTION_SOURCES = ('imu', 'wheel_odom')


class Update(NamedTuple):
    """The measurement update of the last accepted reading: its NIS and dimension."""

    kind: str
    stamp: float
    nis: float
    dim: int


_DIM = {'imu': 1, 'wheel_odom': 2, 'fix': 3}


def _variances(r):
    if isinstance(r, ImuReading):
        return (r.omega_var, r.accel_var)
    if isinstance(r, WheelOdomReading):
        return r.pose_var + r.twist_var
    return r.var


def _valid(r) -> bool:
    """Every number finite, every variance >= 0."""
    for v in r:
        for u in (v if isinstance(v, tuple) else (v,)):
            if not isinstance(u, (int, float)) or not math.isfinite(u):
                return False
    return all(v >= 0.0 for v in _variances(r))


class Estimator:
    """
    EKF of the pose and body twist of M, with a history for late readings.

    Parameters
    ----------
    params : EstimatorParams
        Tuning (defaults if omitted).

    Notes
    -----
    ``counts[sensor]`` holds ``accepted``, ``rejected`` (malformed: non-finite values or
    variances, negative variances, stamps too far in the future) and ``dropped`` (older than
    the history, or a duplicate) for each sensor of :data:`SENSORS`.

    """

    def __init__(self, params: Optional[EstimatorParams] = None) -> None:
        self.params = params if params is not None else EstimatorParams()
        self.reset()

    def reset(self) -> None:
        """Forget every reading, the state and the counters."""
        self._history: Optional[History] = None
        self.counts: Dict[str, Dict[str, int]] = {
            k: {'accepted': 0, 'rejected': 0, 'dropped': 0} for k in SENSORS}
        self.last_stamps: Dict[str, Optional[float]] = dict.fromkeys(SENSORS)
        self.last_update: Optional[Update] = None

    def add(self, reading, now: Optional[float] = None) -> bool:
        """
        Fuse one reading; return whether it was accepted.

        Parameters
        ----------
        reading : ImuReading, WheelOdomReading or FixReading
            Any arrival order; ``reading.stamp`` is its measurement time [s].
        now : float, optional
            The receiver's clock [s]: a stamp more than ``max_future_s`` ahead of it is
            rejected. Without it the newest accepted stamp is the reference (pass ``now`` so
            that readings after a long silence are accepted).

        Raises
        ------
        TypeError
            For a reading type the estimator does not fuse.

        """
        kind = KIND_OF.get(type(reading))
        if kind is None:
            raise TypeError(f'the estimator fuses no {type(reading).__name__}')
        count = self.counts[kind]
        h = self._history
        ref = now if now is not None else (h.newest_stamp if h is not None else None)
        if (not _valid(reading) or (now is not None and not math.isfinite(now))
                or (ref is not None and reading.stamp > ref + self.params.max_future_s)):
            count['rejected'] += 1
            return False
        if h is None:
            h = self._history = History(Ekf(self.params, reading.stamp))
        nis = h.insert(reading, self.params.variance_floor, self.params.history_s)
        if nis is None:
            count['dropped'] += 1
            return False
        count['accepted'] += 1
        last = self.last_stamps[kind]
        self.last_stamps[kind] = reading.stamp if last is None else max(last, reading.stamp)
        self.last_update = Update(kind, reading.stamp, nis, _DIM[kind])
        return True

    @property
    def replayed(self) -> int:
        """Count the readings re-applied because earlier-stamped ones arrived after them."""
        return self._history.replayed if self._history is not None else 0

    def filter_at(self, t: float) -> Optional[Ekf]:
        """Return a copy of the filter predicted to ``t`` [s]; None before any reading."""
        if self._history is None:
            return None
        ekf = self._history.at(t).copy()
        ekf.predict_to(t)
        return ekf

    def estimate(self, t: float) -> Optional[OdomReading]:
        """
        Return the odometry of M at ``t`` [s]; None before the first reading.

        The state of the newest reading at or before ``t``, predicted to ``t``; the variances
        are the covariance diagonal. Before the oldest kept state: that state, unpredicted.
        """
        ekf = self.filter_at(t)
        if ekf is None:
            return None
        x, d = ekf.x, ekf.P.diagonal()
        var = [max(0.0, float(d[i])) for i in range(model.N)]
        return OdomReading(
            stamp=float(t), x=float(x[model.X]), y=float(x[model.Y]),
            psi=float(wrap_angle(x[model.PSI])), chi=float(x[model.CHI]),
            eta_dot=float(x[model.ETA]), omega=float(x[model.OMEGA]),
            pose_var=(var[model.X], var[model.Y], var[model.PSI]),
            twist_var=(var[model.CHI], var[model.ETA], var[model.OMEGA]))

    def stale(self, t: float) -> bool:
        """
        Whether no prediction source (IMU, wheel odometry) was heard for ``timeout_s``.

        By their newest stamps, at time ``t`` [s]; True before the first one.
        """
        stamps = [self.last_stamps[k] for k in PREDICTION_SOURCES
                  if self.last_stamps[k] is not None]
        return not stamps or t - max(stamps) > self.params.timeout_s
