"""
The estimator's bookkeeping (DESIGN 16): arrival order, history, sensor loss, faults.

Readings come from the independent truth of ``estimation_truth``.
"""
import math

import estimation_truth as truth
import numpy as np
import pytest

from wmr_adp_control.config import estimator_config
from wmr_adp_control.estimation.estimator import Estimator
from wmr_adp_control.estimation.params import ESTIMATOR_SPECS, EstimatorParams
from wmr_sim.paramspec import ConfigError
from wmr_sim.sensors.readings import FixReading, ImuReading, WheelOdomReading

LATE = truth.Sensors(fix_latency_s=0.05)


@pytest.fixture(scope='module')
def run():
    return truth.simulate(6.0, 3, LATE)


def _feed(readings, params=None):
    est = Estimator(params)
    for r in readings:
        est.add(r)
    return est


def _final(est, t):
    f = est.filter_at(t)
    return f.x, f.P


def test_any_arrival_order_within_the_history_gives_the_sorted_result(run):
    readings = [e[2] for e in run.events]
    by_stamp = sorted(readings, key=lambda r: r.stamp)
    x0, P0 = _final(_feed(by_stamp), 6.0)
    rng = np.random.default_rng(11)
    for _ in range(3):      # arrivals delayed by up to 0.6 s (history 1 s), any order
        arrival = [e[0] + rng.uniform(0.0, 0.6) for e in run.events]
        shuffled = [readings[i] for i in np.argsort(arrival, kind='stable')]
        est = _feed(shuffled)
        x, P = _final(est, 6.0)
        assert est.replayed > 1000
        assert all(c['dropped'] == 0 and c['rejected'] == 0 for c in est.counts.values())
        np.testing.assert_allclose(x, x0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(P, P0, rtol=1e-9, atol=1e-15)
    x1, _ = _final(_feed(readings), 6.0)       # the natural arrival (fixes 50 ms late)
    np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-9)


def test_the_order_property_can_fail_with_a_short_history(run):
    readings = [e[2] for e in run.events]
    x0, _ = _final(_feed(sorted(readings, key=lambda r: r.stamp)), 6.0)
    delay = np.random.default_rng(11).uniform(0.0, 0.6, len(run.events))
    arrival = [e[0] + d for e, d in zip(run.events, delay)]
    est = _feed([readings[i] for i in np.argsort(arrival, kind='stable')],
                EstimatorParams(history_s=0.1))
    assert sum(c['dropped'] for c in est.counts.values()) > 0
    assert np.max(np.abs(_final(est, 6.0)[0] - x0)) > 1e-6


def test_a_fix_older_than_the_history_is_dropped_and_counted(run):
    readings = [e[2] for e in run.events]
    est = _feed(readings)
    before = est.estimate(6.0)
    s = run.state(4.5)
    old = FixReading(4.5, s[0] + 0.5, s[1], s[2], (1e-4, 1e-4, 1e-4))   # 1.5 s old
    assert not est.add(old)
    assert est.counts['fix']['dropped'] == 1
    assert est.estimate(6.0) == before
    recent = FixReading(5.5, s[0] + 0.5, s[1], s[2], (1e-4, 1e-4, 1e-4))
    assert est.add(recent)                        # 0.5 s old: rewinds and moves the estimate
    assert est.estimate(6.0).x != before.x


def test_position_variance_grows_while_the_fixes_are_gone_and_stale_after_the_timeout():
    r = truth.simulate(20.0, 5)
    p = EstimatorParams()
    est = Estimator(p)
    var = []
    for _, _, reading in r.events:
        if isinstance(reading, FixReading) and reading.stamp > 8.0:
            continue
        if reading.stamp > 15.0:
            break
        est.add(reading)
        if isinstance(reading, ImuReading) and reading.stamp >= 8.5 \
                and round(reading.stamp * 100) % 50 == 0:
            o = est.estimate(reading.stamp)
            var.append(o.pose_var[0] + o.pose_var[1])
    assert len(var) == 14
    assert np.all(np.diff(var) > 0), var
    assert var[-1] > 10 * var[0]
    last = est.last_stamps['imu']
    assert not est.stale(last + 0.9 * p.timeout_s)
    assert est.stale(last + 1.1 * p.timeout_s)
    grow = [sum(est.estimate(last + dt).pose_var[:2]) for dt in (0.0, 0.5, 1.0, 2.0, 5.0)]
    assert np.all(np.diff(grow) > 0)
    assert Estimator().stale(0.0)


def _finite(o):
    return all(math.isfinite(v) for v in (o.x, o.y, o.psi, o.chi, o.eta_dot, o.omega)
               + o.pose_var + o.twist_var)


def test_no_sensor_fault_puts_nan_in_the_state(run):
    est = Estimator()
    nan, inf = math.nan, math.inf
    bad = [ImuReading(1.0, nan, 0.0, 0.0, 1e-4, 1e-3),
           ImuReading(1.0, 0.1, inf, 0.0, 1e-4, 1e-3),
           ImuReading(1.0, 0.1, 0.0, 0.0, -1e-4, 1e-3),
           ImuReading(1.0, 0.1, 0.0, 0.0, 1e-4, nan),
           WheelOdomReading(1.0, 0.0, 0.0, 0.0, 0.5, 0.1, (0.0, 0.0, 0.0), (inf, 0.0, 1e-4)),
           FixReading(nan, 0.0, 0.0, 0.0, (1e-4, 1e-4, 1e-4)),
           FixReading(1.0, 0.0, 0.0, 0.0, (1e-4, -1.0, 1e-4))]
    faults = 0
    for k, (_, _, reading) in enumerate(run.events):
        assert est.add(reading) or isinstance(reading, FixReading) and reading.stamp < 0.1
        if k % 97 == 0:
            b = bad[faults % len(bad)]._replace(stamp=reading.stamp) if faults % len(bad) != 5 \
                else bad[5]
            assert not est.add(b)
            faults += 1
        if k % 211 == 0:       # zero variances: floored, accepted
            s = run.state(round(reading.stamp, 3))
            assert est.add(FixReading(reading.stamp, s[0], s[1], s[2], (0.0, 0.0, 0.0)))
            assert est.add(ImuReading(reading.stamp + 1e-4, s[5] + s[6], 0.0, 0.0, 0.0, 0.0))
        if k == 300:           # a stamp jump backwards (older than the history), a huge stamp
            assert not est.add(reading._replace(stamp=reading.stamp - 5.0))
            assert not est.add(reading._replace(stamp=1e12))
    assert sum(c['rejected'] for c in est.counts.values()) == faults + 1
    assert sum(c['dropped'] for c in est.counts.values()) == 1
    o = est.estimate(6.0)
    assert _finite(o)
    s = run.state(6.0)
    assert math.hypot(o.x - s[0], o.y - s[1]) < 0.05
    assert _finite(est.estimate(1e9))


def test_a_reading_after_a_long_silence_is_accepted_with_the_clock(run):
    est = _feed([e[2] for e in run.events])
    later = ImuReading(60.0, 0.2, 0.0, 0.0, 1e-4, 1e-3)
    assert not est.add(later)                  # 54 s ahead of the newest stamp
    assert est.add(later, now=60.0)            # the receiver's clock says it is now
    assert not est.add(later._replace(stamp=70.0), now=60.0)
    assert _finite(est.estimate(60.0))


def test_reset_forgets_everything(run):
    est = _feed([e[2] for e in run.events][:100])
    est.reset()
    assert est.estimate(1.0) is None and est.stale(1.0)
    assert all(v is None for v in est.last_stamps.values())
    assert all(sum(c.values()) == 0 for c in est.counts.values())


def test_the_parameters_are_validated_by_name():
    with pytest.raises(ValueError, match=r'^estimator\.history_s'):
        EstimatorParams(history_s=0.0)
    with pytest.raises(ValueError, match=r'^estimator\.wheel_odom\.slip_speed'):
        EstimatorParams(wheel_odom_slip_speed=math.inf)
    with pytest.raises(ConfigError, match=r'^estimator\.process\.angular_accel_psd'):
        estimator_config({'process.angular_accel_psd': -1.0})
    assert estimator_config({}) == EstimatorParams()
    assert estimator_config({'imu.rate_hz': 200.0}).imu_rate_hz == 200.0
    defaults = EstimatorParams()
    for spec in ESTIMATOR_SPECS:
        assert getattr(defaults, spec.name.replace('.', '_')) == spec.default
        assert '[' in spec.description, spec.name          # units stated
