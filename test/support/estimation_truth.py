"""
Independent truth and sensor streams for the estimator tests (DESIGN 16).

A planar rigid body whose body twist of M is a given smooth function of time (lateral slip
included), its pose integrated with RK4 on a 1 ms grid, and the readings of
:mod:`wmr_sim.sensors.readings` generated from it exactly as their docstrings say: the IMU
with white noise and random-walk biases, wheel odometry as the no-slip projection (forward
speed plus a slip term, no lateral, its pose integrated from that) and pose fixes with
latency. Nothing here uses the estimator's code.
"""
from __future__ import annotations

import math
from typing import Callable, List, NamedTuple, Optional, Tuple

import numpy as np

from wmr_sim.geometry import wrap_angle
from wmr_sim.sensors.readings import FixReading, ImuReading, WheelOdomReading

DT_MS = 1
DT = DT_MS * 1e-3


def twist(t: float) -> Tuple[float, float, float, float, float]:
    """Return ``chi, eta_dot, omega, chi_dot, eta_ddot`` of the test path at ``t`` [s]."""
    chi = 0.5 + 0.1 * math.sin(0.7 * t)
    eta = 0.05 * math.sin(0.9 * t + 0.3)
    omega = 0.25 + 0.1 * math.sin(0.5 * t)
    return chi, eta, omega, 0.07 * math.cos(0.7 * t), 0.045 * math.cos(0.9 * t + 0.3)


def _pose_rate(t: float, psi: float, extra: float) -> Tuple[float, float, float]:
    chi, eta, omega = twist(t)[:3]
    c, s = math.cos(psi), math.sin(psi)
    return chi * c - eta * s, chi * s + eta * c, omega + extra


class Sensors(NamedTuple):
    """Noise and rates of the simulated sensors (variances as the readings carry them)."""

    imu_hz: int = 100
    wheel_hz: int = 50
    fix_hz: int = 10
    fix_latency_s: float = 0.0
    omega_var: float = 0.005 ** 2
    accel_var: float = 0.05 ** 2
    gyro_bias_psd: float = 1e-6
    accel_bias_psd: float = 1e-5
    gyro_bias_std: float = 0.02
    accel_bias_std: float = 0.1
    wheel_var: Tuple[float, float] = (0.005 ** 2, 0.005 ** 2)
    fix_var: Tuple[float, float, float] = (0.01 ** 2, 0.01 ** 2, 0.01 ** 2)
    # wheel-odometry slip terms: None = Gauss-Markov of (std_v, std_w, tau); else functions of t
    slip_gm: Tuple[float, float, float] = (0.03, 0.03, 0.5)
    slip_fn: Optional[Callable[[float], Tuple[float, float]]] = None
    # density of a random walk added to the smooth yaw rate [rad^2/s^3] (0: none)
    yaw_accel_psd: float = 0.0


class Run(NamedTuple):
    """One simulated run."""

    events: List[Tuple[float, int, object]]   # (arrival time, sequence, reading), by arrival
    truth: np.ndarray        # (steps + 1, 11): x y psi chi eta omega bg bax bay sv sw per ms
    wheel_pose: np.ndarray   # (wheel samples, 4): t, x, y, psi of raw wheel odometry

    def state(self, t: float) -> np.ndarray:
        """Return the true state at ``t`` [s] (a multiple of 1 ms)."""
        return self.truth[int(round(t / DT))]


def simulate(duration_s: float, seed: int, sensors: Sensors = Sensors()) -> Run:
    """Integrate the truth over ``duration_s`` and generate every reading (seeded)."""
    rng = np.random.default_rng(seed)
    steps = int(round(duration_s / DT))
    truth = np.zeros((steps + 1, 11))
    pose = [0.0, 0.0, 0.0]
    bias = [rng.normal(0.0, sensors.gyro_bias_std), rng.normal(0.0, sensors.accel_bias_std),
            rng.normal(0.0, sensors.accel_bias_std)]
    std_v, std_w, tau = sensors.slip_gm
    slip = [rng.normal(0.0, std_v), rng.normal(0.0, std_w)]
    phi = math.exp(-DT / tau)
    gm_std = (std_v * math.sqrt(1 - phi * phi), std_w * math.sqrt(1 - phi * phi))
    bias_std = (math.sqrt(sensors.gyro_bias_psd * DT), math.sqrt(sensors.accel_bias_psd * DT))
    extra, extra_std = 0.0, math.sqrt(sensors.yaw_accel_psd * DT)
    for k in range(steps + 1):
        t = k * DT
        chi, eta, omega = twist(t)[:3]
        s = sensors.slip_fn(t) if sensors.slip_fn is not None else slip
        truth[k] = pose + [chi, eta, omega + extra] + bias + list(s)
        # RK4 of the pose over one step (the random part of omega held over the step)
        psi = pose[2]
        k1 = _pose_rate(t, psi, extra)
        k2 = _pose_rate(t + DT / 2, psi + DT / 2 * k1[2], extra)
        k3 = _pose_rate(t + DT / 2, psi + DT / 2 * k2[2], extra)
        k4 = _pose_rate(t + DT, psi + DT * k3[2], extra)
        pose = [p + DT / 6 * (a + 2 * b + 2 * c + d) for p, a, b, c, d in
                zip(pose, k1, k2, k3, k4)]
        extra += rng.normal(0.0, extra_std) if extra_std else 0.0
        bias[0] += rng.normal(0.0, bias_std[0])
        bias[1] += rng.normal(0.0, bias_std[1])
        bias[2] += rng.normal(0.0, bias_std[1])
        slip = [phi * slip[0] + rng.normal(0.0, gm_std[0]),
                phi * slip[1] + rng.normal(0.0, gm_std[1])]
    events: List[Tuple[float, int, object]] = []
    wheel = [0.0, 0.0, 0.0]
    wheel_pose = []
    prev_w: Optional[Tuple[float, float, float]] = None
    a_sd, g_sd = math.sqrt(sensors.accel_var), math.sqrt(sensors.omega_var)
    for k in range(steps + 1):
        t = k * DT
        s = truth[k]
        if k % (1000 // sensors.imu_hz) == 0:
            chi, eta, omega = s[3], s[4], s[5]
            dchi, deta = twist(t)[3:]
            events.append((t, len(events), ImuReading(
                t, omega + s[6] + rng.normal(0.0, g_sd),
                dchi - omega * eta + s[7] + rng.normal(0.0, a_sd),
                deta + omega * chi + s[8] + rng.normal(0.0, a_sd),
                sensors.omega_var, sensors.accel_var)))
        if k % (1000 // sensors.wheel_hz) == 0:
            v = s[3] + s[9] + rng.normal(0.0, math.sqrt(sensors.wheel_var[0]))
            w = s[5] + s[10] + rng.normal(0.0, math.sqrt(sensors.wheel_var[1]))
            if prev_w is not None:       # integrated as diff_drive_controller does (midpoint)
                h = t - prev_w[0]
                mid = wheel[2] + 0.5 * h * prev_w[2]
                wheel = [wheel[0] + h * prev_w[1] * math.cos(mid),
                         wheel[1] + h * prev_w[1] * math.sin(mid),
                         wrap_angle(wheel[2] + h * prev_w[2])]
            prev_w = (t, v, w)
            wheel_pose.append([t] + wheel)
            events.append((t, len(events), WheelOdomReading(
                t, wheel[0], wheel[1], wheel[2], v, w, (1e-2, 1e-2, 1e-2),
                (sensors.wheel_var[0], 1e6, sensors.wheel_var[1]))))
        if k % (1000 // sensors.fix_hz) == 0 and k > 0:
            sd = [math.sqrt(v) for v in sensors.fix_var]
            events.append((t + sensors.fix_latency_s, len(events), FixReading(
                t, s[0] + rng.normal(0.0, sd[0]), s[1] + rng.normal(0.0, sd[1]),
                wrap_angle(s[2] + rng.normal(0.0, sd[2])), sensors.fix_var)))
    events.sort(key=lambda e: (e[0], e[1]))
    return Run(events, truth, np.array(wheel_pose))


def error(x: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Return the estimate minus the truth, the heading wrapped."""
    e = np.asarray(x, dtype=float) - truth
    e[2] = wrap_angle(e[2])
    return e
