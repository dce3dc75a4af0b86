"""
The start-anywhere supervisor's pure parts (DESIGN 14): regions, mode machine, recovery law.

The recovery law is checked on an independent kinematic unicycle (Euler, fine step) against its
Lyapunov function and its bounds; the mode machine against the hand-over rules step by step.
"""
import math

import numpy as np
import pytest

from wmr_adp_control.controllers.params import ControllerParams
from wmr_adp_control.recovery import recovery_twist, RecoveryParams, WheelSpeedLoop
from wmr_adp_control.supervisor import (BLEND, in_region, ModeMachine, RECOVER, Region,
                                        SupervisorParams, TRACK)
from wmr_adp_control.tracking import TrackingParams
from wmr_adp_control.trajectories import reference, TrajectoryParams

BOX = Region(radius=0.2, speed=0.3, heading=0.5, lead=0.1)
DT = 0.01


@pytest.mark.parametrize('x, heading, e1, inside', [
    ((0.12, 0.16, 0.0, 0.0), 0.0, 0.2, True),             # |x1| = 0.2 exactly: on the bound
    ((0.12, 0.17, 0.0, 0.0), 0.0, 0.2, False),            # |x1| just beyond
    ((0.0, 0.0, 0.18, 0.24), 0.0, 0.2, True),             # |x2| = 0.3 exactly
    ((0.0, 0.0, 0.18, 0.25), 0.0, 0.2, False),
    ((0.0, 0.0, 0.0, 0.0), -0.5, 0.2, True),              # |e_th| = 0.5
    ((0.0, 0.0, 0.0, 0.0), 0.51, 0.2, False),
    ((0.0, 0.0, 0.0, 0.0), 0.0, 0.1, True),               # e1 = lead
    ((0.0, 0.0, 0.0, 0.0), 0.0, 0.099, False),            # target too close to the axle
])
def test_region_bounds_are_inclusive_and_each_excludes(x, heading, e1, inside):
    assert in_region(x, heading, e1, BOX) is inside


def _params(**kw):
    return SupervisorParams(**kw)


def test_first_step_decides_without_blend():
    m = ModeMachine(_params())
    assert m.update(True, True, DT) == TRACK and m.weight == 1.0 and m.handovers == 0
    m = ModeMachine(_params())
    assert m.update(False, True, DT) == RECOVER and m.weight == 0.0


def test_hand_over_needs_the_dwell_then_blends_linearly():
    p = _params(dwell_s=0.2, blend_s=0.5)
    m = ModeMachine(p)
    m.update(False, False, DT)
    modes = [m.update(True, True, DT) for _ in range(19)]
    assert set(modes) == {RECOVER}                       # 19 steps = 0.19 s < dwell
    m.update(False, True, DT)                            # leaves R_in: the dwell restarts
    modes = [m.update(True, True, DT) for _ in range(19)]
    assert set(modes) == {RECOVER}
    assert m.update(True, True, DT) == BLEND and m.weight == 0.0 and m.handovers == 1
    weights = []
    while m.update(True, True, DT) == BLEND:
        weights.append(m.weight)
    assert m.mode == TRACK and m.weight == 1.0
    assert len(weights) == 49                             # 0.5 s at 10 ms: steps 1..49
    assert np.allclose(np.diff(weights), DT / 0.5)


def test_hysteresis_keeps_the_local_law_between_the_regions_and_falls_back_outside():
    m = ModeMachine(_params())
    m.update(True, True, DT)
    assert all(m.update(False, True, DT) == TRACK for _ in range(500))   # in R_out, not R_in
    assert m.fallbacks == 0
    assert m.update(False, False, DT) == RECOVER and m.fallbacks == 1
    m.update(True, True, DT)
    m = ModeMachine(_params(dwell_s=0.0, blend_s=0.5))
    m.update(False, False, DT)
    assert m.update(True, True, DT) == BLEND
    assert m.update(True, False, DT) == RECOVER and m.fallbacks == 1    # out during the blend


@pytest.mark.parametrize('kw', [
    {'enter': Region(0.4, 0.3, 0.5, 0.1)},               # R_in wider than R_out
    {'leave': Region(0.3, 0.6, 1.6, 0.07)},              # heading beyond pi/2
    {'enter': Region(0.2, 0.3, 0.5, 0.05)},              # enter.lead below leave.lead
    {'dwell_s': -1.0},
])
def test_inconsistent_regions_are_refused(kw):
    with pytest.raises(ValueError, match='supervisor'):
        SupervisorParams(**kw)


def test_the_local_region_must_keep_the_model_exact():
    with pytest.raises(ValueError, match='e1_min'):
        ControllerParams(tracking=TrackingParams(e1_min=0.1))     # leave.lead 0.07 < 0.1


def _unicycle(pose, ref_params, p, duration, h=1e-3):
    """Euler-integrate the kinematic unicycle under the recovery law; yield (t, pose, |z|)."""
    x, y, psi = pose
    ll = p.lookahead
    for k in range(int(round(duration / h))):
        t = k * h
        ref = reference(t, ref_params)
        zx = ref.x + ll * math.cos(ref.theta) - x - ll * math.cos(psi)
        zy = ref.y + ll * math.sin(ref.theta) - y - ll * math.sin(psi)
        yield t, (x, y, psi), math.hypot(zx, zy), ref
        v, w = recovery_twist(x, y, psi, ref, p)
        x += h * v * math.cos(psi)
        y += h * v * math.sin(psi)
        psi += h * w


@pytest.mark.parametrize('seed', range(6))
def test_recovery_law_decreases_its_lyapunov_function_from_anywhere(seed):
    """|z| never grows, falls at about v_max far away, and M ends on the reference, aligned."""
    rng = np.random.default_rng(seed)
    p = RecoveryParams()
    tp = TrajectoryParams()                              # the default circle, 0.5 m/s
    pose = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
    z_prev = math.inf
    for t, (x, y, psi), z, ref in _unicycle(pose, tp, p, 25.0):
        if z_prev > 1e-4:    # below, the Euler step's own error (O(h |T_ddot| / k)) dominates
            assert z <= z_prev, (t, z, z_prev)
        z_prev = z
    assert z < 1e-3
    assert math.hypot(ref.x - x, ref.y - y) < 5e-3
    assert abs(math.remainder(ref.theta - psi, 2 * math.pi)) < 5e-3


def test_recovery_law_approaches_at_its_speed_bound_when_far():
    p = RecoveryParams()
    tp = TrajectoryParams(ramp_time_s=0.0)
    samples = list(_unicycle((10.0, 0.0, math.pi / 2), tp, p, 2.0))
    rate = (samples[0][2] - samples[-1][2]) / samples[-1][0]
    # z_dot = -v_max z / |z| while k |z| > v_max (the feed-forward cancels the target's motion);
    # 1e-3: the Euler step's error.
    assert rate == pytest.approx(p.speed, rel=1e-3)


def test_recovery_twist_is_bounded_for_every_pose():
    rng = np.random.default_rng(4)
    p = RecoveryParams()
    tp = TrajectoryParams()
    for _ in range(2000):
        ref = reference(rng.uniform(0, 60), tp)
        v, w = recovery_twist(rng.uniform(-50, 50), rng.uniform(-50, 50),
                              rng.uniform(-4, 4), ref, p)
        ll = p.lookahead
        t_dot = math.hypot(ref.vx - ll * ref.omega * math.sin(ref.theta),
                           ref.vy + ll * ref.omega * math.cos(ref.theta))
        assert abs(v) <= t_dot + p.speed + 1e-9
        assert abs(w) <= (t_dot + p.speed) / ll + 1e-9


def test_wheel_loop_anti_windup_and_preload():
    loop = WheelSpeedLoop(3.0, 20.0)
    for _ in range(500):                                 # a large error held against the limit
        tau = loop.output((50.0, -50.0), DT, 20.0)
    assert tau == (20.0, -20.0)
    # The integrators did not wind up: the torque leaves the limit as soon as the error drops.
    assert abs(loop.output((1.0, -1.0), DT, 20.0)[0]) < 20.0
    loop.preload((0.5, -0.2), (7.0, -3.0))
    assert loop.output((0.5, -0.2), 0.0, 20.0) == pytest.approx((7.0, -3.0), abs=1e-12)
