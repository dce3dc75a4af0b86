"""
What the controller is given in the offline closed loop: the plant's sensors (DESIGN 15, 16).

The graph's wiring, without middleware: the plant's sensor suite samples the true state each
control step; the controller reads the ``odom`` reading and the wheel speeds, or, with
``simulation.estimator``, the estimator's fusion of wheel odometry, IMU and fixes predicted to
the step's time. Each measurement comes with the noise it reports (the covariance the
messages carry), which the controller's observer uses (DESIGN 4.4).

With perfect sensors (noise scale 0, no quantisation, no latency, no estimator) the suite is
not used at all: the measurement is the true state, as before sensors existed.
"""
from __future__ import annotations

from typing import Optional, Sequence, Tuple

from wmr_adp_control.config import Scenario
from wmr_adp_control.controllers.interface import Measurement, MeasurementNoise, NOISE_FREE
from wmr_adp_control.estimation.estimator import Estimator
from wmr_sim.sensors.params import SensorParams
from wmr_sim.sensors.readings import OdomReading, WheelReading
from wmr_sim.sensors.suite import SensorSuite

__all__ = ['Sensing', 'perfect_sensors', 'true_measurement']


def true_measurement(state: Sequence[float], ev) -> Measurement:
    """Return the measurement of a perfect fused odometry and perfect encoders."""
    return Measurement(state[0], state[1], state[2], ev.chi, ev.eta_dot, ev.omega, state[5],
                       state[6])


def perfect_sensors(p: SensorParams, step_rate_hz: float) -> bool:
    """Whether odom and the encoders report the true state at every step, bit for bit."""
    return (p.noise_scale == 0.0 and p.encoders.ticks_per_rev == 0
            and p.odom.latency_s == 0.0 and p.encoders.latency_s == 0.0
            and p.odom.rate_hz >= step_rate_hz and p.encoders.rate_hz >= step_rate_hz)


class Sensing:
    """
    The controller's measurement each control step, from the scenario's sensors.

    Parameters
    ----------
    sc : Scenario
        ``plant.sensors``, ``simulation.estimator`` and the ``estimator`` section.
    initial_state : sequence of float
        The plant's state at ``t = 0`` (the wheel odometry starts there).
    step_rate_hz : float
        The control rate [Hz].

    Attributes
    ----------
    estimator : Estimator or None
        The state estimator when ``simulation.estimator`` is set.

    """

    def __init__(self, sc: Scenario, initial_state: Sequence[float], step_rate_hz: float) -> None:
        p = sc.plant.sensors
        self.estimator = Estimator(sc.estimator) if sc.simulation.estimator else None
        self.perfect = self.estimator is None and perfect_sensors(p, step_rate_hz)
        self.suite = None if self.perfect else SensorSuite(p, sc.plant.params.robot,
                                                           initial_state)
        self._odom: Optional[OdomReading] = None
        self._wheels: Optional[WheelReading] = None

    def measure(self, t: float, state: Sequence[float], ev
                ) -> Optional[Tuple[Measurement, MeasurementNoise, float]]:
        """
        Return the newest measurement at ``t`` [s], its noise and its stamp [s].

        None before the first one. ``state`` and ``ev`` (:func:`wmr_sim.model.evaluate` there)
        are the truth the sensors sample; readings still under way (latency) are not yet seen.
        The stamp is the odom reading's (older than ``t`` with latency or a lower rate; the
        same stamp again: nothing new) or ``t`` for the estimator's prediction.
        """
        if self.perfect:
            return true_measurement(state, ev), NOISE_FREE, t
        est = self.estimator
        for r in self.suite.sample(t, state, ev):
            if isinstance(r, WheelReading):
                self._wheels = r
            elif isinstance(r, OdomReading):
                self._odom = r
            elif est is not None:
                est.add(r, now=t)
        od = self._odom if est is None else est.estimate(t)
        w = self._wheels
        if od is None or w is None:
            return None
        return (Measurement(od.x, od.y, od.psi, od.chi, od.eta_dot, od.omega, w.w_R, w.w_L),
                MeasurementNoise(od.pose_var, od.twist_var), od.stamp)
