"""
Oracles for the sensor models (DESIGN 15): statistics, timing and truth.

Each expected value comes from outside ``wmr_sim.sensors.suite``:

* the configured sigmas: sample means and variances of the noise (reading minus the true value)
  within z and chi-square bounds (5 standard errors, fixed seeds, so deterministic);
* the random walk's law ``Var b(t) = q^2 t`` over many independent seeds;
* the specific force against central differences of the true velocity of M in the odom frame,
  rotated into the body;
* time: a reading's stamp against the plant time of the call that released it;
* the encoder's resolution ``2 pi / ticks``.
"""

import dataclasses
import math

import pytest

from wmr_sim.model import evaluate, PlantParams
from wmr_sim.paramspec import ConfigError
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config
from wmr_sim.robot import RobotParams
from wmr_sim.sensors.params import (EncoderParams, FixParams, ImuParams, OdomSensorParams,
                                    SensorParams, WheelOdometryParams)
from wmr_sim.sensors.readings import (FixReading, ImuReading, OdomReading, WheelOdomReading,
                                      WheelReading)
from wmr_sim.sensors.suite import SensorSuite

RB = RobotParams()
PERIOD = 0.01
# A state that moves: forward 0.6 m/s, turning, wheels at some angle.
STATE = (0.4, -1.2, 0.7, 3.0, 2.0, 4.5, 3.5)
EV = evaluate(0.0, STATE, (1.0, -0.5), PlantParams())
ALL_ON = {'imu': ImuParams(enabled=True), 'fix': FixParams(enabled=True, latency_s=0.0),
          'wheel_odometry': WheelOdometryParams(enabled=True)}


def _by_type(readings, kind):
    return [r for r in readings if isinstance(r, kind)]


def _run_fixed(params, n, state=STATE, ev=EV):
    """Sample ``n`` steps of a suite on a frozen true state; return every reading released."""
    suite = SensorSuite(params, RB, state)
    out = []
    for k in range(n):
        out.extend(suite.sample(k * PERIOD, state, ev))
    return out


def _moments(errors):
    n = len(errors)
    mean = sum(errors) / n
    var = sum((e - mean) ** 2 for e in errors) / (n - 1)
    return mean, var


def _assert_gaussian(errors, sigma):
    """Mean within 5 standard errors of 0; variance / sigma^2 within 5 of chi-square's."""
    n = len(errors)
    mean, var = _moments(errors)
    assert abs(mean) < 5.0 * sigma / math.sqrt(n), (mean, sigma)
    assert abs(var / sigma ** 2 - 1.0) < 5.0 * math.sqrt(2.0 / (n - 1)), (var, sigma ** 2)


def test_noise_has_the_configured_sigma_and_the_reading_says_so():
    scale = 2.0
    params = SensorParams(seed=7, noise_scale=scale, **ALL_ON)
    n = 20000
    readings = _run_fixed(params, n)
    odom = _by_type(readings, OdomReading)
    assert len(odom) == n
    o = params.odom
    truth = (STATE[0], STATE[1], STATE[2], EV.chi, EV.eta_dot, EV.omega)
    sigmas = (o.position_sigma, o.position_sigma, o.yaw_sigma, o.forward_sigma, o.lateral_sigma,
              o.yaw_rate_sigma)
    for i, (true, sigma) in enumerate(zip(truth, sigmas)):
        _assert_gaussian([r[1 + i] - true for r in odom], scale * sigma)
    assert odom[0].pose_var == pytest.approx(tuple((scale * s) ** 2 for s in sigmas[:3]))
    assert odom[0].twist_var == pytest.approx(tuple((scale * s) ** 2 for s in sigmas[3:]))
    # x and y noise independent (the odom frame's axes): correlation within 5 / sqrt(n)
    ex = [r.x - STATE[0] for r in odom]
    ey = [r.y - STATE[1] for r in odom]
    norm = math.sqrt(sum(a * a for a in ex) * sum(b * b for b in ey))
    corr = sum(a * b for a, b in zip(ex, ey)) / norm
    assert abs(corr) < 5.0 / math.sqrt(n)

    wheels = _by_type(readings, WheelReading)
    s = scale * params.encoders.speed_sigma
    _assert_gaussian([r.w_R - STATE[5] for r in wheels], s)
    _assert_gaussian([r.w_L - STATE[6] for r in wheels], s)
    assert wheels[0].speed_var == pytest.approx(s ** 2)
    assert all(r.phi_R == STATE[3] and r.phi_L == STATE[4] for r in wheels)  # no ticks: exact

    fixes = _by_type(readings, FixReading)
    assert len(fixes) == n // 10                                   # 10 Hz of 100 Hz steps
    f = params.fix
    for i, (true, sigma) in enumerate(zip(STATE[:3], (f.position_sigma, f.position_sigma,
                                                      f.yaw_sigma))):
        _assert_gaussian([r[1 + i] - true for r in fixes], scale * sigma)
    assert fixes[0].var == pytest.approx(((scale * f.position_sigma) ** 2,) * 2
                                         + ((scale * f.yaw_sigma) ** 2,))


def test_imu_white_noise_without_bias_walk():
    scale = 1.5
    imu = ImuParams(enabled=True, gyro_bias_walk=0.0, accel_bias_walk=0.0)
    readings = _by_type(_run_fixed(SensorParams(seed=3, noise_scale=scale, imu=imu), 20000),
                        ImuReading)
    ax = EV.chi_dot - EV.omega * EV.eta_dot
    ay = EV.eta_ddot + EV.omega * EV.chi
    _assert_gaussian([r.omega - EV.omega for r in readings], scale * imu.gyro_sigma)
    _assert_gaussian([r.ax - ax for r in readings], scale * imu.accel_sigma)
    _assert_gaussian([r.ay - ay for r in readings], scale * imu.accel_sigma)
    assert readings[0].omega_var == pytest.approx((scale * imu.gyro_sigma) ** 2)
    assert readings[0].accel_var == pytest.approx((scale * imu.accel_sigma) ** 2)


def test_bias_walk_variance_grows_as_q_squared_t():
    """
    Without white noise the IMU's error is its bias: over 1500 seeds ``Var b(t) = q^2 t``.

    At 30 Hz on 100 Hz steps the samples are irregular (0.03 or 0.04 s apart): the walk must
    scale with the real interval. Bound: 5 standard errors of a variance, 5 sqrt(2 / 1500).
    """
    q_g, q_a, scale = 2e-3, 5e-3, 2.0
    imu = ImuParams(enabled=True, rate_hz=30.0, gyro_sigma=0.0, accel_sigma=0.0,
                    gyro_bias_walk=q_g, accel_bias_walk=q_a)
    ax = EV.chi_dot - EV.omega * EV.eta_dot
    checks = (0.3, 1.0, 3.0)
    errors = {t: ([], []) for t in checks}
    for seed in range(1500):
        suite = SensorSuite(SensorParams(seed=seed, noise_scale=scale, imu=imu), RB, STATE)
        for k in range(int(round(checks[-1] / PERIOD)) + 1):
            for r in _by_type(suite.sample(k * PERIOD, STATE, EV), ImuReading):
                for t in checks:
                    if abs(r.stamp - t) < 1e-9:
                        errors[t][0].append(r.omega - EV.omega)
                        errors[t][1].append(r.ax - ax)
    bound = 5.0 * math.sqrt(2.0 / 1500)
    for t in checks:
        gyro, accel = errors[t]
        assert len(gyro) == 1500, t             # 0.3, 1.0 and 3.0 s are sample instants
        for e, q in ((gyro, q_g), (accel, q_a)):
            var = sum(v * v for v in e) / len(e)          # the bias starts at 0: mean 0
            assert abs(var / ((scale * q) ** 2 * t) - 1.0) < bound, (t, var)


def test_specific_force_is_the_acceleration_of_m_in_the_body_frame():
    """
    ``(ax, ay)`` against central differences of the odom-frame velocity, rotated by ``-psi``.

    A robot turning hard on a skidding floor (lateral slip ``eta_dot = -c chi omega``), so that
    every term of ``chi_dot - omega eta_dot`` and ``eta_ddot + omega chi`` counts. Plant steps of
    1 ms with constant torque; the difference error is O(h^2), below 1e-5 m/s^2 here.
    """
    cfg = plant_config({'slip.lateral_gain': 0.3, 'slip.patch.enabled': False,
                        'initial_velocity': [0.8, 1.0], 'control_period_s': 0.001,
                        'integration_rate_hz': 4000.0, 'sensors.imu.enabled': True,
                        'sensors.imu.rate_hz': 1000.0, 'sensors.odom.rate_hz': 1000.0,
                        'sensors.encoders.rate_hz': 1000.0})
    plant = Plant(cfg, cfg.control_period_s)
    plant.arm()
    suite = SensorSuite(cfg.sensors, cfg.params.robot, plant.state)
    tau = (3.0, -1.0)
    plant.tau = tau
    rows = []
    for _ in range(400):
        ev = plant.evaluate()
        imu = _by_type(suite.sample(plant.t, plant.state, ev), ImuReading)[0]
        rows.append((plant.state[2], ev.state_dot[0], ev.state_dot[1], imu, ev))
        plant.step(tau)
    h = cfg.control_period_s
    worst = 0.0
    for k in range(1, len(rows) - 1):
        psi, _, _, imu, ev = rows[k]
        axw = (rows[k + 1][1] - rows[k - 1][1]) / (2 * h)
        ayw = (rows[k + 1][2] - rows[k - 1][2]) / (2 * h)
        c, s = math.cos(psi), math.sin(psi)
        worst = max(worst, abs(c * axw + s * ayw - imu.ax), abs(-s * axw + c * ayw - imu.ay))
        assert imu.omega == ev.omega
    assert abs(rows[200][4].eta_dot) > 0.1             # the skid is there
    assert abs(rows[200][3].ay) > 0.5                  # and the centripetal term
    assert worst < 1e-5, worst


def test_noise_scale_zero_gives_the_truth_exactly():
    readings = _run_fixed(SensorParams(seed=5, noise_scale=0.0, **ALL_ON), 50)
    for r in _by_type(readings, OdomReading):
        assert r[1:7] == (STATE[0], STATE[1], STATE[2], EV.chi, EV.eta_dot, EV.omega)
        assert r.pose_var == (0.0, 0.0, 0.0) and r.twist_var == (0.0, 0.0, 0.0)
    for r in _by_type(readings, WheelReading):
        assert r[1:] == (STATE[3], STATE[4], STATE[5], STATE[6], 0.0)
    for r in _by_type(readings, FixReading):
        assert r[1:] == (STATE[0], STATE[1], STATE[2], (0.0, 0.0, 0.0))
    for r in _by_type(readings, ImuReading):
        assert r[1:] == (EV.omega, EV.chi_dot - EV.omega * EV.eta_dot,
                         EV.eta_ddot + EV.omega * EV.chi, 0.0, 0.0)
    # The wheel odometry's covariances are configured, not noise: they stay.
    wodom = _by_type(readings, WheelOdomReading)
    assert wodom[0].pose_var == pytest.approx((1e-4, 1e-4, 1e-4))
    assert wodom[0].twist_var == pytest.approx((4e-4, 4e-4, 4e-4))


def test_seeds_reproduce_and_differ():
    a = _run_fixed(SensorParams(seed=11, noise_scale=1.0, **ALL_ON), 300)
    b = _run_fixed(SensorParams(seed=11, noise_scale=1.0, **ALL_ON), 300)
    c = _run_fixed(SensorParams(seed=12, noise_scale=1.0, **ALL_ON), 300)
    assert a == b
    assert len(a) == len(c) and all(x != y for x, y in zip(a, c)
                                    if not isinstance(x, WheelOdomReading))


def test_one_sensor_stream_does_not_depend_on_another_being_on():
    base = SensorParams(seed=4, noise_scale=1.0)
    alone = _run_fixed(base, 500)
    with_all = _run_fixed(dataclasses.replace(base, **ALL_ON), 500)
    for kind in (OdomReading, WheelReading):
        assert _by_type(alone, kind) == _by_type(with_all, kind)
    imu_only = _run_fixed(dataclasses.replace(base, imu=ImuParams(enabled=True)), 500)
    assert _by_type(imu_only, ImuReading) == _by_type(with_all, ImuReading)


@pytest.mark.parametrize('latency', [0.05, 0.033, 0.0])
def test_a_reading_is_released_at_the_first_step_after_its_latency(latency):
    """
    Stamp = the step it was measured at; release = the first step at or after stamp + latency.

    Over 300 steps of 10 ms, a 10 Hz fix measures at 0, 0.1, ... 2.9 s (30 readings) and a
    30 Hz odometry on its own grid n / 30 s (90 readings, 0.03 or 0.04 s apart); what is
    not released yet is pending.
    """
    params = SensorParams(noise_scale=1.0, fix=FixParams(enabled=True, rate_hz=10.0,
                                                         latency_s=latency),
                          odom=OdomSensorParams(rate_hz=30.0, latency_s=latency))
    suite = SensorSuite(params, RB, STATE)
    released = []
    for k in range(300):
        t = k * PERIOD
        released.extend((t, r) for r in suite.sample(t, STATE, EV)
                        if isinstance(r, (FixReading, OdomReading)))
    last = 299 * PERIOD
    for kind, rate in ((FixReading, 10.0), (OdomReading, 30.0)):
        mine = [(t, r) for t, r in released if isinstance(r, kind)]
        stamps = [r.stamp for _, r in mine]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
        for t, r in mine:
            assert abs(r.stamp / PERIOD - round(r.stamp / PERIOD)) < 1e-6
            assert latency - 1e-9 <= t - r.stamp < latency + PERIOD - 1e-9, (t, r.stamp)
            grid = r.stamp * rate                 # the first step at or after n / rate
            assert 0.0 <= r.stamp - math.floor(grid + 1e-6) / rate < PERIOD - 1e-9
        # everything measured more than latency + one step before the end is out
        assert stamps[-1] >= last - latency - 1.0 / rate - PERIOD
    assert len(released) + suite.pending() == 30 + 90
    assert (suite.pending() == 0) == (latency == 0.0)


def test_encoder_positions_are_whole_ticks():
    ticks = 1000
    tick = 2.0 * math.pi / ticks
    cfg = plant_config({'sensors.encoders.ticks_per_rev': ticks,
                        'initial_velocity': [0.0, 1.5]})
    plant = Plant(cfg, PERIOD)
    suite = SensorSuite(cfg.sensors, cfg.params.robot, plant.state)
    seen = 0
    for _ in range(200):
        for r in _by_type(suite.sample(plant.t, plant.state, plant.evaluate()), WheelReading):
            for phi, true in ((r.phi_R, plant.state[3]), (r.phi_L, plant.state[4])):
                n = phi / tick
                assert abs(n - round(n)) < 1e-9
                assert 0.0 <= true - phi < tick + 1e-12     # a counter: rounded down
                seen += 1
            assert (r.w_R, r.w_L) == plant.state[5:7]       # speeds are not quantised
        plant.step((0.1, -0.1))          # turning on the spot
    assert seen == 400
    assert plant.state[4] < -1.0 < 1.0 < plant.state[3]   # both signs of angle were counted


def test_rates_above_the_step_rate_are_refused_naming_the_parameter():
    with pytest.raises(ConfigError, match=r'plant\.sensors\.imu\.rate_hz'):
        plant_config({'sensors.imu.enabled': True, 'sensors.imu.rate_hz': 200.0})
    with pytest.raises(ConfigError, match=r'plant\.sensors\.encoders\.rate_hz'):
        plant_config({'lockstep': False, 'publish_rate_hz': 50.0, 'sensors.odom.rate_hz': 50.0})
    # a sensor that is off is not checked; real time uses publish_rate_hz
    plant_config({'sensors.imu.rate_hz': 200.0})
    cfg = plant_config({'lockstep': False, 'publish_rate_hz': 200.0,
                        'sensors.fix.enabled': True, 'sensors.fix.rate_hz': 200.0})
    assert cfg.sensors.fix == FixParams(enabled=True, rate_hz=200.0)
    with pytest.raises(ConfigError, match=r'plant\.sensors\.noise_scale'):
        plant_config({'sensors.noise_scale': -1.0})
    with pytest.raises(ConfigError, match=r'plant\.sensors\.wheel_odometry\.pose_sigma'):
        plant_config({'sensors.wheel_odometry.pose_sigma': [0.1, 0.1]})


def test_the_defaults_are_perfect_sensors_at_every_step():
    cfg = plant_config({})
    assert cfg.sensors == SensorParams() and cfg.sensors.noise_scale == 0.0
    assert cfg.sensors.encoders == EncoderParams()
    assert not (cfg.sensors.imu.enabled or cfg.sensors.fix.enabled
                or cfg.sensors.wheel_odometry.enabled)
    readings = _run_fixed(cfg.sensors, 20)
    assert [type(r) for r in readings] == [WheelReading, OdomReading] * 20
    assert [r.stamp for r in readings[::2]] == [k * PERIOD for k in range(20)]
