"""
The simulated robot's sensors, sampled from the true state (DESIGN 15).

Pure Python on plain floats, no rclpy, no numpy on the per-step path. :class:`SensorSuite`
is called once per plant step with the true state and the model's evaluation there, and
returns the readings (:mod:`wmr_sim.sensors.readings`) whose release time has come:

- *Sampling.* Each sensor samples on its own grid ``t0 + n / rate_hz``, at the first plant
  step at or after each grid instant (1 ns tolerance); a rate that does not divide the step
  rate gives a jitter of up to one step and the exact mean rate. A reading is stamped with
  the step time at which it was measured.
- *Latency.* A reading measured at ``t_m`` is released by the first call with
  ``t >= t_m + latency_s`` (1 ns tolerance), in stamp order for each sensor. The readings of
  one call come sensor by sensor: wheels, wheel odometry, odom, IMU, fix.
- *Noise.* Gaussian, fresh at every sample, of standard deviation ``sigma * noise_scale``; a
  reading's variances are those of its noise (what is filled in the messages' covariances).
  Each sensor draws from its own ``random.Random`` stream, seeded from ``seed`` and its name,
  so switching one sensor on does not change another's noise. With ``noise_scale`` 0 nothing
  is drawn: the odometry and wheel speeds are the true values, bit for bit.
"""
from __future__ import annotations

from collections import deque
import math
import random
from typing import Deque, List, Sequence, Tuple

from wmr_sim.robot import RobotParams
from wmr_sim.sensors.params import SensorParams
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading, Reading,
                                      WheelOdomReading, WheelReading)
from wmr_sim.sensors.wheel_odometry import WheelOdometry

__all__ = ['SensorSuite', 'Schedule', 'TIME_TOLERANCE_S', 'quantise', 'stream']

TIME_TOLERANCE_S = 1e-9     # the stamps' resolution: instants this close are the same
_TWO_PI = 2.0 * math.pi


def stream(seed: int, sensor: str) -> random.Random:
    """Return the noise stream of ``sensor``: independent of every other sensor's."""
    return random.Random(f'wmr_sim.sensors/{seed}/{sensor}')


def quantise(phi: float, ticks_per_rev: int) -> float:
    """
    Return the wheel angle an encoder of ``ticks_per_rev`` counts: whole ticks, rounded down.

    ``ticks_per_rev`` 0: the angle itself.
    """
    if ticks_per_rev <= 0:
        return phi
    tick = _TWO_PI / ticks_per_rev
    return math.floor(phi / tick) * tick


class Schedule:
    """
    When one sensor samples, and its readings waiting out their latency.

    Parameters
    ----------
    rate_hz : float
        Sample rate [Hz].
    latency_s : float
        Delay [s] from measurement to release.
    t0 : float
        First sample instant [s].

    """

    __slots__ = ('period', 'latency', 't0', '_n', '_queue')

    def __init__(self, rate_hz: float, latency_s: float, t0: float) -> None:
        self.period = 1.0 / rate_hz
        self.latency = latency_s
        self.t0 = t0
        self._n = 0
        self._queue: Deque[Tuple[float, Reading]] = deque()

    def due(self, t: float) -> bool:
        """Tell whether the sensor samples at step time ``t``; move on to the next instant."""
        if t < self.t0 + self._n * self.period - TIME_TOLERANCE_S:
            return False
        self._n = int(math.floor((t - self.t0 + TIME_TOLERANCE_S) / self.period)) + 1
        return True

    def push(self, reading: Reading, out: List[Reading]) -> None:
        """Queue ``reading`` (measured now) for release, or release it at once without latency."""
        if self.latency <= 0.0:
            out.append(reading)
        else:
            self._queue.append((reading.stamp + self.latency, reading))

    def release(self, t: float, out: List[Reading]) -> None:
        """Move every queued reading whose release time has come at ``t`` to ``out``."""
        q = self._queue
        while q and q[0][0] <= t + TIME_TOLERANCE_S:
            out.append(q.popleft()[1])

    def pending(self) -> int:
        """Return the number of readings still waiting out their latency."""
        return len(self._queue)


class SensorSuite:
    """
    Every sensor of the robot, stateful and seeded.

    Parameters
    ----------
    params : SensorParams
        Which sensors, their rates, latencies and noise.
    robot : RobotParams
        The true robot (wheel radius and half axle, for the wheel odometry).
    initial_state : sequence of float
        Plant state at ``t0``; the wheel odometry starts at its pose and wheel angles.
    t0 : float
        Time [s] of ``initial_state``, the first sample instant of every sensor.

    """

    def __init__(self, params: SensorParams, robot: RobotParams,
                 initial_state: Sequence[float], t0: float = 0.0) -> None:
        self.params = p = params
        k = p.noise_scale
        self._noisy = k > 0.0
        self._odom = Schedule(p.odom.rate_hz, p.odom.latency_s, t0) if p.odom.publish else None
        self._odom_rng = stream(p.seed, 'odom')
        o = p.odom
        self._odom_sigma = (k * o.position_sigma, k * o.yaw_sigma, k * o.forward_sigma,
                            k * o.lateral_sigma, k * o.yaw_rate_sigma)
        sp, sy, sf, sl, sw = self._odom_sigma
        self._odom_var = ((sp * sp, sp * sp, sy * sy), (sf * sf, sl * sl, sw * sw))

        self._enc = Schedule(p.encoders.rate_hz, p.encoders.latency_s, t0)
        self._enc_rng = stream(p.seed, 'encoders')
        self._ticks = p.encoders.ticks_per_rev
        self._speed_sigma = k * p.encoders.speed_sigma
        self._speed_var = self._speed_sigma ** 2

        self._wodom = None
        if p.wheel_odometry.enabled:
            w = p.wheel_odometry
            x, y, psi, phi_R, phi_L = initial_state[:5]
            self._wodom = WheelOdometry(
                2.0 * robot.b, robot.r, robot.r, w.velocity_rolling_window_size, t0,
                quantise(phi_L, self._ticks), quantise(phi_R, self._ticks), x, y, psi)
            self._wodom_var = (tuple(s * s for s in w.pose_sigma),
                               (w.twist_sigma[0] ** 2, w.twist_sigma[0] ** 2,
                                w.twist_sigma[1] ** 2))
            self._wodom_sched = Schedule(p.encoders.rate_hz, p.encoders.latency_s, t0)

        self._imu = Schedule(p.imu.rate_hz, p.imu.latency_s, t0) if p.imu.enabled else None
        self._imu_rng = stream(p.seed, 'imu')
        i = p.imu
        self._gyro_sigma = k * i.gyro_sigma
        self._accel_sigma = k * i.accel_sigma
        self._gyro_walk = k * i.gyro_bias_walk
        self._accel_walk = k * i.accel_bias_walk
        self._imu_var = (self._gyro_sigma ** 2, self._accel_sigma ** 2)
        self._imu_last = None
        self.imu_bias = (0.0, 0.0, 0.0)     # (gyro [rad/s], ax, ay [m/s^2]), truth for tests

        self._fix = Schedule(p.fix.rate_hz, p.fix.latency_s, t0) if p.fix.enabled else None
        self._fix_rng = stream(p.seed, 'fix')
        self._fix_sigma = (k * p.fix.position_sigma, k * p.fix.yaw_sigma)
        fp, fy = self._fix_sigma
        self._fix_var = (fp * fp, fp * fp, fy * fy)

    def sample(self, t: float, state: Sequence[float], ev) -> Tuple[Reading, ...]:
        """
        Sample the sensors that are due at plant time ``t``; return what is released now.

        Parameters
        ----------
        t : float
            Plant time [s]; call once per plant step, with increasing times.
        state : sequence of float
            True state ``(x, y, psi, phi_R, phi_L, w_R, w_L, ...)`` at ``t``.
        ev : wmr_sim.model.PlantEval
            ``evaluate(t, state, ...)``: ``chi``, ``eta_dot``, ``omega`` and their rates.

        Returns
        -------
        tuple of Reading
            Readings whose release time ``stamp + latency`` is at most ``t``, sensor by
            sensor in the order wheels, wheel odometry, odom, IMU, fix, each in stamp order.

        """
        out: List[Reading] = []
        noisy = self._noisy
        sched = self._enc
        if sched.due(t):
            wheels = self._wheel_reading(t, state, noisy)
            sched.push(wheels, out)
            if self._wodom is not None:
                wo = self._wodom
                wo.update(wheels.phi_L, wheels.phi_R, t)
                pv, tv = self._wodom_var
                self._wodom_sched.push(WheelOdomReading(t, wo.x, wo.y, wo.heading, wo.linear,
                                                        wo.angular, pv, tv), out)
        sched.release(t, out)
        if self._wodom is not None:
            self._wodom_sched.release(t, out)
        sched = self._odom
        if sched is not None:
            if sched.due(t):
                sched.push(self._odom_reading(t, state, ev, noisy), out)
            sched.release(t, out)
        sched = self._imu
        if sched is not None:
            if sched.due(t):
                sched.push(self._imu_reading(t, ev, noisy), out)
            sched.release(t, out)
        sched = self._fix
        if sched is not None:
            if sched.due(t):
                x, y, psi = state[0], state[1], state[2]
                if noisy:
                    g = self._fix_rng.gauss
                    fp, fy = self._fix_sigma
                    x, y, psi = x + fp * g(0.0, 1.0), y + fp * g(0.0, 1.0), psi + fy * g(0.0, 1.0)
                sched.push(FixReading(t, x, y, psi, self._fix_var), out)
            sched.release(t, out)
        return tuple(out)

    # -- the sensors -----------------------------------------------------------------------------
    def _odom_reading(self, t: float, state, ev, noisy: bool) -> OdomReading:
        x, y, psi = state[0], state[1], state[2]
        chi, eta, omega = ev.chi, ev.eta_dot, ev.omega
        if noisy:
            g = self._odom_rng.gauss
            sp, sy, sf, sl, sw = self._odom_sigma
            x += sp * g(0.0, 1.0)
            y += sp * g(0.0, 1.0)
            psi += sy * g(0.0, 1.0)
            chi += sf * g(0.0, 1.0)
            eta += sl * g(0.0, 1.0)
            omega += sw * g(0.0, 1.0)
        pv, tv = self._odom_var
        return OdomReading(t, x, y, psi, chi, eta, omega, pv, tv)

    def _wheel_reading(self, t: float, state, noisy: bool) -> WheelReading:
        ticks = self._ticks
        phi_R, phi_L, w_R, w_L = state[3], state[4], state[5], state[6]
        if ticks:
            phi_R, phi_L = quantise(phi_R, ticks), quantise(phi_L, ticks)
        if noisy:
            g = self._enc_rng.gauss
            s = self._speed_sigma
            w_R += s * g(0.0, 1.0)
            w_L += s * g(0.0, 1.0)
        return WheelReading(t, phi_R, phi_L, w_R, w_L, self._speed_var)

    def _imu_reading(self, t: float, ev, noisy: bool) -> ImuReading:
        # Specific force of M in the body frame: d/dt (chi, eta_dot) + omega x (chi, eta_dot).
        omega = ev.omega
        ax = ev.chi_dot - omega * ev.eta_dot
        ay = ev.eta_ddot + omega * ev.chi
        if noisy:
            g = self._imu_rng.gauss
            bg, bx, by = self.imu_bias
            if self._imu_last is not None:
                root = math.sqrt(t - self._imu_last)
                bg += self._gyro_walk * root * g(0.0, 1.0)
                bx += self._accel_walk * root * g(0.0, 1.0)
                by += self._accel_walk * root * g(0.0, 1.0)
                self.imu_bias = (bg, bx, by)
            sg, sa = self._gyro_sigma, self._accel_sigma
            omega = omega + bg + sg * g(0.0, 1.0)
            ax += bx + sa * g(0.0, 1.0)
            ay += by + sa * g(0.0, 1.0)
        self._imu_last = t
        gv, av = self._imu_var
        return ImuReading(t, omega, ax, ay, gv, av)

    def pending(self) -> int:
        """Return the number of readings measured but not released yet (all sensors)."""
        scheds = (self._odom, self._enc, self._imu, self._fix,
                  self._wodom_sched if self._wodom is not None else None)
        return sum(s.pending() for s in scheds if s is not None)
