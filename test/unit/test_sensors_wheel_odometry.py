"""
Oracles for the wheel odometry (diff_drive_controller's, DESIGN 15), in closed form.

* Rolling without slip at a constant twist ``(v, omega)`` M moves on the circle of radius
  ``v / omega``: the exact arc, which the controller's exact integration reproduces to rounding.
* A uniform slip ratio ``S`` makes each wheel turn ``1 / (1 - S)`` times what the floor
  moved: the odometry's distance over the true one is exactly ``1 / (1 - S)``.
* A constant lateral skid ``eta_dot``: the true M moves on the circle of the body velocity
  ``(v, eta_dot)``, the odometry on that of ``(v, 0)``; they part by
  ``2 |eta_dot / omega| |sin(omega t / 2)|``.
"""

import math

import pytest

from wmr_sim.model import evaluate, PlantParams
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config
from wmr_sim.robot import RobotParams
from wmr_sim.sensors.params import SensorParams, WheelOdometryParams
from wmr_sim.sensors.readings import WheelOdomReading
from wmr_sim.sensors.suite import SensorSuite
from wmr_sim.sensors.wheel_odometry import WheelOdometry

RB = RobotParams()


def _arc(x0, y0, psi0, vx, vy, omega, t):
    """Pose after ``t`` of a constant body velocity ``(vx, vy)`` turning at ``omega``."""
    psi = psi0 + omega * t
    if omega == 0.0:
        return (x0 + t * (vx * math.cos(psi0) - vy * math.sin(psi0)),
                y0 + t * (vx * math.sin(psi0) + vy * math.cos(psi0)), psi)
    return (x0 + (vx * (math.sin(psi) - math.sin(psi0)) + vy * (math.cos(psi) - math.cos(psi0)))
            / omega,
            y0 + (vx * (math.cos(psi0) - math.cos(psi)) + vy * (math.sin(psi) - math.sin(psi0)))
            / omega, psi)


@pytest.mark.parametrize('v, omega', [(0.5, 0.4), (0.8, 0.0), (-0.3, 1.2), (0.0, -0.7)])
def test_a_rolling_arc_is_integrated_exactly(v, omega):
    start = (1.0, -2.0, 0.3)
    w_R, w_L = (v + RB.b * omega) / RB.r, (v - RB.b * omega) / RB.r
    odo = WheelOdometry(2 * RB.b, RB.r, RB.r, 10, 0.0, -0.25, 0.5, *start)  # left, right
    rate = 100.0
    for k in range(1, 1001):
        t = k / rate
        assert odo.update(-0.25 + w_L * t, 0.5 + w_R * t, t)
        x, y, psi = _arc(*start, v, 0.0, omega, t)
        assert (odo.x, odo.y, odo.heading) == pytest.approx((x, y, psi), abs=1e-9)
    assert (odo.linear, odo.angular) == pytest.approx((v, omega), abs=1e-9)


def test_intervals_under_a_tenth_of_a_millisecond_are_refused():
    odo = WheelOdometry(0.6, 0.15, 0.15, 1)
    assert odo.update(1.0, 1.0, 0.01)
    assert not odo.update(2.0, 2.0, 0.01 + 5e-5)
    assert (odo.x, odo.timestamp) == (pytest.approx(0.15), 0.01)
    assert odo.update(2.0, 2.0, 0.02)          # the refused travel counts in the next one
    assert odo.x == pytest.approx(0.30) and odo.linear == pytest.approx(15.0)


def test_a_uniform_slip_ratio_stretches_the_odometry_by_one_over_one_minus_s():
    """The plant on a floor of slip ratio 0.2 drives 3 s straight: the odometry reads 1.25x."""
    cfg = plant_config({'slip.ratio': [0.2, 0.2], 'slip.patch.enabled': False,
                        'initial_pose': [0.0, 0.0, 0.0], 'sensors.wheel_odometry.enabled': True})
    plant = Plant(cfg, cfg.control_period_s)
    plant.arm()
    suite = SensorSuite(cfg.sensors, cfg.params.robot, plant.state)
    pairs = []
    for _ in range(301):
        for r in suite.sample(plant.t, plant.state, plant.evaluate()):
            if isinstance(r, WheelOdomReading):
                pairs.append((plant.state[0], r))
        plant.step((1.0, 1.0))
    true_x, last = pairs[-1]
    assert true_x > 1.0                                  # it drove
    for x, r in pairs[1:]:
        assert r.x / x == pytest.approx(1.0 / 0.8, rel=1e-9)
        assert r.y == 0.0 and r.psi == 0.0


def test_lateral_skid_makes_the_odometry_drift_by_the_closed_form():
    """
    ``v`` 0.5 m/s, ``omega`` 0.5 rad/s, skid ``eta_dot = -0.3 v omega`` = -0.075 m/s.

    The wheels roll at ``(v +- b omega) / r``; the odometry is blind to ``eta_dot``, and after
    half a turn (2 pi s) it is 2 * 0.075 / 0.5 = 0.30 m off the true M.
    """
    v, omega, eta = 0.5, 0.5, -0.3 * 0.5 * 0.5
    w_R, w_L = (v + RB.b * omega) / RB.r, (v - RB.b * omega) / RB.r
    start = (0.2, -1.0, 0.4)
    params = SensorParams(wheel_odometry=WheelOdometryParams(enabled=True))
    ev = evaluate(0.0, (*start, 0.0, 0.0, w_R, w_L), (0.0, 0.0), PlantParams())
    suite = SensorSuite(params, RB, (*start, 0.0, 0.0, w_R, w_L))
    worst = 0.0
    half_turn = None
    for k in range(0, 1300):
        t = k * 0.01
        state = (*_arc(*start, v, eta, omega, t), w_R * t, w_L * t, w_R, w_L)
        for r in suite.sample(t, state, ev):
            if isinstance(r, WheelOdomReading):
                drift = math.hypot(r.x - state[0], r.y - state[1])
                expected = 2.0 * abs(eta / omega) * abs(math.sin(omega * t / 2.0))
                worst = max(worst, abs(drift - expected))
                assert r.psi == pytest.approx(state[2], abs=1e-9)   # the heading is right
                if abs(t - math.pi / omega) < 0.005:
                    half_turn = drift
    assert worst < 1e-9, worst
    assert half_turn == pytest.approx(0.30, abs=1e-4)
