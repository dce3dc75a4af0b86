"""
Oracles for the reference trajectories (desired motion of M, DESIGN 3).

Velocities, accelerations, heading rate and heading acceleration against central finite
differences of the reported position / velocity / heading; the heading is the path tangent;
the start is from rest; circle radius and speed, lemniscate shape, line-turn geometry.
"""

import math

import numpy as np
import pytest

from wmr_adp_control.trajectories import (CircleParams, FigureEightParams, LineTurnParams,
                                          reference, time_law, TrajectoryParams)

CONFIGS = {
    'circle': TrajectoryParams(kind='circle', speed=0.5, ramp_time_s=2.0),
    'circle-offset': TrajectoryParams(kind='circle', speed=0.8, ramp_time_s=1.0,
                                      circle=CircleParams(center=(1.0, -2.0), radius=1.3,
                                                          start_angle=0.4)),
    'figure_eight': TrajectoryParams(kind='figure_eight', speed=0.6, ramp_time_s=2.0),
    'figure_eight-offset': TrajectoryParams(kind='figure_eight', speed=0.4, ramp_time_s=1.0,
                                            figure_eight=FigureEightParams(center=(1.5, -0.7),
                                                                           half_length=2.5,
                                                                           half_width=1.1)),
    'line_turn-left': TrajectoryParams(kind='line_turn', speed=0.5, ramp_time_s=2.0),
    'line_turn-right': TrajectoryParams(kind='line_turn', speed=0.7, ramp_time_s=1.5,
                                        line_turn=LineTurnParams(start=(1.0, 2.0), heading=0.6,
                                                                 first_length=1.5, turn_radius=0.8,
                                                                 turn_angle=-2.0)),
    'no-ramp': TrajectoryParams(kind='figure_eight', speed=0.4, ramp_time_s=0.0),
}


def _junction_times(p):
    """
    Return the times where the line-turn curvature jumps.

    There the acceleration is not differentiable.
    """
    if p.kind != 'line_turn':
        return []
    lt = p.line_turn
    out = []
    for s in (lt.first_length, lt.first_length + lt.turn_radius * abs(lt.turn_angle)):
        # s = speed * g(t), g(t) = t - ramp/2 after the ramp
        out.append(s / p.speed + 0.5 * p.ramp_time_s)
    return out


def _sample_times(p, rng, n=60):
    ts = list(rng.uniform(1e-3, 25.0, n)) + list(np.linspace(0.01, p.ramp_time_s + 0.5, 12))
    return [t for t in ts if all(abs(t - tj) > 1e-3 for tj in _junction_times(p))]


@pytest.mark.parametrize('name', list(CONFIGS))
def test_derivatives_match_finite_differences(name):
    p = CONFIGS[name]
    rng = np.random.default_rng(len(name))
    h = 1e-5
    for t in _sample_times(p, rng):
        r = reference(t, p)
        rp, rm = reference(t + h, p), reference(t - h, p)
        assert r.vx == pytest.approx((rp.x - rm.x) / (2 * h), abs=1e-8)
        assert r.vy == pytest.approx((rp.y - rm.y) / (2 * h), abs=1e-8)
        assert r.ax == pytest.approx((rp.vx - rm.vx) / (2 * h), abs=1e-7)
        assert r.ay == pytest.approx((rp.vy - rm.vy) / (2 * h), abs=1e-7)
        dtheta = math.remainder(rp.theta - rm.theta, 2 * math.pi)
        assert r.omega == pytest.approx(dtheta / (2 * h), abs=1e-7)
        assert r.alpha == pytest.approx((rp.omega - rm.omega) / (2 * h), abs=1e-6)


@pytest.mark.parametrize('name', list(CONFIGS))
def test_heading_is_the_path_tangent(name):
    p = CONFIGS[name]
    rng = np.random.default_rng(3)
    for t in rng.uniform(p.ramp_time_s * 0.5 + 0.01, 30.0, 40):
        r = reference(t, p)
        assert math.hypot(r.vx, r.vy) > 1e-3
        assert math.remainder(r.theta - math.atan2(r.vy, r.vx), 2 * math.pi) == pytest.approx(
            0.0, abs=1e-12)


@pytest.mark.parametrize('name', [n for n in CONFIGS if CONFIGS[n].ramp_time_s > 0])
def test_starts_from_rest(name):
    p = CONFIGS[name]
    start = reference(0.0, p)
    for t in (-1.0, 0.0):
        r = reference(t, p)
        assert (r.vx, r.vy, r.omega, r.ax, r.ay, r.alpha) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert (r.x, r.y, r.theta) == (start.x, start.y, start.theta)
    # The speed ramps up smoothly (C^1: zero acceleration at t = 0) and reaches the set speed.
    r = reference(1e-3, p)
    assert math.hypot(r.vx, r.vy) < 1e-4
    if p.kind != 'figure_eight':
        assert math.hypot(*reference(p.ramp_time_s, p)[3:5]) == pytest.approx(p.speed, rel=1e-12)
        speeds = [math.hypot(*reference(t, p)[3:5]) for t in np.linspace(0, p.ramp_time_s, 50)]
        assert np.all(np.diff(speeds) > 0)


def test_time_law():
    ramp = 2.0
    for t in np.linspace(0.01, 3.0, 30):
        g, g1, g2 = time_law(t, ramp)
        h = 1e-6
        assert g1 == pytest.approx((time_law(t + h, ramp)[0] - time_law(t - h, ramp)[0]) / (2 * h),
                                   abs=1e-8)
        assert g2 == pytest.approx((time_law(t + h, ramp)[1] - time_law(t - h, ramp)[1]) / (2 * h),
                                   abs=1e-7)
        u = min(t / ramp, 1.0)
        assert g1 == pytest.approx(3 * u ** 2 - 2 * u ** 3, abs=1e-14)     # smoothstep
    assert time_law(5.0, ramp)[0] == pytest.approx(5.0 - 1.0)     # integral of the smoothstep
    assert time_law(3.0, 0.0) == (3.0, 1.0, 0.0)


@pytest.mark.parametrize('name', ['circle', 'circle-offset'])
def test_circle_radius_speed_and_direction(name):
    p = CONFIGS[name]
    c = p.circle
    r0 = reference(0.0, p)
    assert (r0.x, r0.y) == pytest.approx((c.center[0] + c.radius * math.cos(c.start_angle),
                                          c.center[1] + c.radius * math.sin(c.start_angle)),
                                         abs=1e-12)
    for t in np.linspace(p.ramp_time_s, 40.0, 30):
        r = reference(t, p)
        dx, dy = r.x - c.center[0], r.y - c.center[1]
        assert math.hypot(dx, dy) == pytest.approx(c.radius, rel=1e-12)
        assert math.hypot(r.vx, r.vy) == pytest.approx(p.speed, rel=1e-12)
        assert r.omega == pytest.approx(p.speed / c.radius, rel=1e-12)      # counter-clockwise
        assert dx * r.vy - dy * r.vx > 0
        # Centripetal acceleration v^2 / R towards the centre.
        assert (r.ax, r.ay) == pytest.approx((-dx * p.speed ** 2 / c.radius ** 2,
                                              -dy * p.speed ** 2 / c.radius ** 2), abs=1e-12)
        assert r.alpha == pytest.approx(0.0, abs=1e-12)
    # Arc length after the ramp: speed (t - ramp/2).
    t = 7.0
    r = reference(t, p)
    angle = c.start_angle + p.speed * (t - 0.5 * p.ramp_time_s) / c.radius
    assert (r.x, r.y) == pytest.approx((c.center[0] + c.radius * math.cos(angle),
                                        c.center[1] + c.radius * math.sin(angle)), abs=1e-12)


@pytest.mark.parametrize('name', ['figure_eight', 'figure_eight-offset'])
def test_figure_eight_shape_and_crossing_speed(name):
    p = CONFIGS[name]
    f = p.figure_eight
    A, Bw = f.half_length, f.half_width
    for t in np.linspace(0.0, 60.0, 97):
        r = reference(t, p)
        u, w = (r.x - f.center[0]) / A, (r.y - f.center[1]) / Bw
        # Lemniscate of Gerono: (y/B)^2 = (x/A)^2 (1 - (x/A)^2)
        assert w ** 2 == pytest.approx(u ** 2 * (1 - u ** 2), abs=1e-12)
    # Crossing the centre after the ramp (phi = pi): the speed is the configured one.
    k = p.speed / math.hypot(A, Bw)
    t_cross = math.pi / k + 0.5 * p.ramp_time_s
    r = reference(t_cross, p)
    assert (r.x, r.y) == pytest.approx(f.center, abs=1e-12)
    assert math.hypot(r.vx, r.vy) == pytest.approx(p.speed, rel=1e-12)


@pytest.mark.parametrize('name', ['line_turn-left', 'line_turn-right'])
def test_line_turn_geometry(name):
    p = CONFIGS[name]
    lt = p.line_turn
    sign = 1.0 if lt.turn_angle >= 0 else -1.0
    t1, t2 = _junction_times(p)
    c0, s0 = math.cos(lt.heading), math.sin(lt.heading)
    centre = (lt.start[0] + lt.first_length * c0 - sign * lt.turn_radius * s0,
              lt.start[1] + lt.first_length * s0 + sign * lt.turn_radius * c0)
    for t in np.linspace(0.0, t1 - 1e-3, 15):       # first straight
        r = reference(t, p)
        along = (r.x - lt.start[0]) * c0 + (r.y - lt.start[1]) * s0
        across = -(r.x - lt.start[0]) * s0 + (r.y - lt.start[1]) * c0
        assert (across == pytest.approx(0.0, abs=1e-12)
                and -1e-12 <= along <= lt.first_length + 1e-9)
        assert r.theta == pytest.approx(lt.heading, abs=1e-12) and r.omega == 0.0
    for t in np.linspace(t1 + 1e-3, t2 - 1e-3, 15):  # the arc
        r = reference(t, p)
        assert math.hypot(r.x - centre[0], r.y - centre[1]) == pytest.approx(lt.turn_radius,
                                                                             rel=1e-12)
        assert r.omega == pytest.approx(sign * p.speed / lt.turn_radius, rel=1e-12)
        assert math.hypot(r.vx, r.vy) == pytest.approx(p.speed, rel=1e-12)
    end = reference(t2, p)
    for t in np.linspace(t2 + 1e-3, t2 + 10.0, 15):  # the last straight
        r = reference(t, p)
        assert math.remainder(r.theta - (lt.heading + lt.turn_angle),
                              2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert r.omega == 0.0 and (r.ax, r.ay) == (0.0, 0.0)
        dist = math.hypot(r.x - end.x, r.y - end.y)
        assert dist == pytest.approx(p.speed * (t - t2), rel=1e-9)


@pytest.mark.parametrize('kw, match', [
    ({'kind': 'spiral'}, 'trajectory.type'),
    ({'speed': 0.0}, 'trajectory.speed'),
    ({'ramp_time_s': -1.0}, 'ramp_time_s'),
    ({'circle': CircleParams(radius=0.0)}, 'circle.radius'),
    ({'figure_eight': FigureEightParams(half_width=0.0)}, 'figure_eight'),
    ({'line_turn': LineTurnParams(turn_radius=0.0)}, 'line_turn'),
])
def test_invalid_trajectory_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        TrajectoryParams(**kw)
