"""
Statistical oracles of the state estimator (DESIGN 16) on an independent truth.

The truth and the readings come from ``estimation_truth``: a rigid body with a smooth body
twist and lateral slip, sensors generated as the readings' docstrings state. Consistency:
the Monte Carlo averages of NEES and NIS lie in their two-sided 95 % chi-square bands.
Accuracy: with slip-blind wheel odometry, IMU and 10 Hz fixes 50 ms late, the estimate stays
within a centimetre while raw wheel odometry drifts by decimetres, and the lateral slip
velocity is recovered.
"""
import math

import estimation_truth as truth
import numpy as np
import pytest
from scipy.stats import chi2

from wmr_adp_control.estimation.estimator import Estimator
from wmr_adp_control.estimation.model import N
from wmr_adp_control.estimation.params import EstimatorParams

RUNS = 25
DURATION_S = 20.0
BURN_IN_S = 5.0
POSE_TWIST = [0, 1, 2, 3, 4, 5]
# The process model the filter assumes, matched by the truth: omega = smooth + random walk.
YAW_ACCEL_PSD = 1e-3
MATCHED = EstimatorParams(process_angular_accel_psd=YAW_ACCEL_PSD)
SENSORS = truth.Sensors(yaw_accel_psd=YAW_ACCEL_PSD)


def _band(dof: int, runs: int):
    return chi2.ppf(0.025, dof * runs) / runs, chi2.ppf(0.975, dof * runs) / runs


@pytest.fixture(scope='module')
def monte_carlo():
    """NEES (full and pose + twist) at each fix time, NIS of each update, for every run."""
    nees_full, nees_pt = [], []
    nis = {'imu': [], 'wheel_odom': [], 'fix': []}
    for seed in range(RUNS):
        run = truth.simulate(DURATION_S, seed, SENSORS)
        est = Estimator(MATCHED)
        full, pt = [], []
        per = {k: [] for k in nis}
        for _, _, reading in run.events:
            assert est.add(reading)
            u = est.last_update
            if u.stamp >= BURN_IN_S:
                per[u.kind].append(u.nis)
            if u.kind == 'fix' and u.stamp >= BURN_IN_S:
                f = est.filter_at(u.stamp)
                e = truth.error(f.x, run.state(u.stamp))
                full.append(e @ np.linalg.solve(f.P, e))
                ept = e[POSE_TWIST]
                pt.append(ept @ np.linalg.solve(f.P[np.ix_(POSE_TWIST, POSE_TWIST)], ept))
        nees_full.append(full)
        nees_pt.append(pt)
        for k in nis:
            nis[k].append(per[k])
    return (np.array(nees_full), np.array(nees_pt),
            {k: np.array(v) for k, v in nis.items()})


def _check(samples: np.ndarray, dof: int, label: str):
    """Per-time averages over the runs inside the band at least 90 % of the time."""
    lo, hi = _band(dof, samples.shape[0])
    avg = samples.mean(axis=0)
    inside = float(np.mean((avg >= lo) & (avg <= hi)))
    overall = float(avg.mean())
    print(f'{label}: mean {overall:.3f} (dof {dof}), band [{lo:.3f}, {hi:.3f}] over '
          f'{samples.shape[0]} runs, inside {100 * inside:.1f} % of {avg.size} times')
    assert lo <= overall <= hi, (label, overall, lo, hi)
    assert inside >= 0.9, (label, inside)


def test_nees_of_the_full_state_is_consistent(monte_carlo):
    _check(monte_carlo[0], N, 'NEES full')


def test_nees_of_pose_and_twist_is_consistent(monte_carlo):
    _check(monte_carlo[1], len(POSE_TWIST), 'NEES pose+twist')


@pytest.mark.parametrize('kind,dim', [('imu', 1), ('wheel_odom', 2), ('fix', 3)])
def test_nis_of_each_measurement_is_consistent(monte_carlo, kind, dim):
    _check(monte_carlo[2][kind], dim, f'NIS {kind}')


def test_a_mistuned_filter_fails_the_band():
    """The oracle can fail: a filter that trusts wheel odometry 30x too much is overconfident."""
    nees = []
    for seed in range(8):
        run = truth.simulate(8.0, 100 + seed, SENSORS)
        est = Estimator(EstimatorParams(process_angular_accel_psd=YAW_ACCEL_PSD,
                                        wheel_odom_slip_speed=0.001,
                                        wheel_odom_slip_yaw_rate=0.001))
        per = []
        for _, _, reading in run.events:
            est.add(reading)
            u = est.last_update
            if u.kind == 'fix' and u.stamp >= 3.0:
                f = est.filter_at(u.stamp)
                e = truth.error(f.x, run.state(u.stamp))
                per.append(e @ np.linalg.solve(f.P, e))
        nees.append(per)
    lo, hi = _band(N, 8)
    assert np.mean(nees) > hi


def _slip(t):
    """Wheels that spin forward (0.01-0.05 m/s) and a yaw-rate slip of 0.02 rad/s."""
    return 0.03 + 0.02 * math.sin(0.3 * t), 0.02 * math.sin(0.2 * t + 1.0)


def test_fusion_beats_wheel_odometry_and_recovers_the_lateral_slip():
    sensors = truth.Sensors(fix_latency_s=0.05, slip_fn=_slip)
    duration = 60.0
    run = truth.simulate(duration, 7, sensors)
    est = Estimator()
    pos, eta, times = [], [], []
    events = iter(run.events)
    pending = next(events)
    for k in range(1, int(duration * 10) + 1):
        t = k * 0.1
        while pending is not None and pending[0] <= t + 1e-9:
            est.add(pending[2], now=t)
            pending = next(events, None)
        o = est.estimate(t)
        s = run.state(t)
        times.append(t)
        pos.append(math.hypot(o.x - s[0], o.y - s[1]))
        eta.append(o.eta_dot - s[4])
    times, pos, eta = np.array(times), np.array(pos), np.array(eta)
    keep = times >= 2.0
    rms = float(np.sqrt(np.mean(pos[keep] ** 2)))
    wp = run.wheel_pose
    idx = np.round(wp[:, 0] / truth.DT).astype(int)
    drift = np.hypot(wp[:, 1] - run.truth[idx, 0], wp[:, 2] - run.truth[idx, 1])
    eta_true = run.truth[::100, 4]
    eta_rms = float(np.sqrt(np.mean(eta[keep] ** 2)))
    print(f'position RMS {100 * rms:.2f} cm (max {100 * pos[keep].max():.2f} cm); wheel '
          f'odometry drift {100 * drift[-1]:.1f} cm at {duration:.0f} s (RMS '
          f'{100 * np.sqrt(np.mean(drift ** 2)):.1f} cm); eta_dot RMS error {eta_rms:.4f} m/s '
          f'vs std of eta_dot {eta_true.std():.4f} m/s; dropped {est.counts}')
    assert rms < 0.01
    assert drift[-1] > 0.10
    assert eta_rms < 0.3 * eta_true.std()
    assert all(c['dropped'] == 0 and c['rejected'] == 0 for c in est.counts.values())
