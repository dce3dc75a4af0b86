"""
Oracles for the slip and disturbance models (DESIGN 2.4).

* disturbance: constant, step at its time, sinusoid (closed form), seeded band-limited noise
  (reproducible, seed-dependent, RMS and band as configured);
* slip: logistic helpers against their definitions and finite differences, the patch inside /
  outside / on its edges and at the right contact points, the lateral skid law, the exogenous
  sinusoids, and the affine-in-v_dot derivatives against finite differences along the motion.
"""

import math

import numpy as np
import pytest
from scipy.special import expit

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.model import derivative, PlantParams
from wmr_sim.slip import evaluate_slip, logistic, patch_factor, SlipParams, time_window

R, B = 0.15, 0.3      # wheel radius and half axle of Table 1


# --------------------------------------------------------------------------------------------
# Disturbance torque
# --------------------------------------------------------------------------------------------

def test_zero_by_default():
    p = DisturbanceParams()
    for t in (0.0, 1.0, 123.4):
        assert disturbance_torque(t, p) == (0.0, 0.0)


def test_constant():
    p = DisturbanceParams(constant=(0.7, -1.2))
    for t in (0.0, 0.5, 1e4):
        assert disturbance_torque(t, p) == pytest.approx((0.7, -1.2), abs=1e-15)


@pytest.mark.parametrize('t, expected', [
    (0.0, (0.1, 0.2)), (2.4999, (0.1, 0.2)), (2.5, (1.1, -0.8)), (2.5001, (1.1, -0.8)),
    (100.0, (1.1, -0.8))])
def test_step_switches_on_at_its_time(t, expected):
    p = DisturbanceParams(constant=(0.1, 0.2), step_time_s=2.5, step_value=(1.0, -1.0))
    assert disturbance_torque(t, p) == pytest.approx(expected, abs=1e-15)


def test_sinusoid_closed_form():
    p = DisturbanceParams(sine_amplitude=(1.5, -0.4), sine_frequency_hz=0.35,
                          sine_phase=(0.2, -1.0))
    for t in np.linspace(0.0, 10.0, 37):
        w = 2 * math.pi * 0.35 * t
        assert disturbance_torque(t, p) == pytest.approx(
            (1.5 * math.sin(w + 0.2), -0.4 * math.sin(w - 1.0)), abs=1e-14)


def test_components_add_up():
    kw = {'constant': (0.3, -0.1), 'step_time_s': 1.0, 'step_value': (0.2, 0.5),
          'sine_amplitude': (1.0, 2.0), 'sine_frequency_hz': 0.5, 'sine_phase': (0.1, 0.2),
          'noise_rms': 0.3, 'noise_seed': 9}
    full = DisturbanceParams(**kw)
    parts = [DisturbanceParams(constant=kw['constant']),
             DisturbanceParams(step_time_s=1.0, step_value=kw['step_value']),
             DisturbanceParams(sine_amplitude=kw['sine_amplitude'], sine_frequency_hz=0.5,
                               sine_phase=kw['sine_phase']),
             DisturbanceParams(noise_rms=0.3, noise_seed=9)]
    for t in (0.0, 0.7, 1.0, 3.3):
        total = np.sum([disturbance_torque(t, q) for q in parts], axis=0)
        assert disturbance_torque(t, full) == pytest.approx(tuple(total), abs=1e-13)


def _noise(seed, rms=0.7, bw=1.0, n=16, T=1000.0, dt=0.02):
    p = DisturbanceParams(noise_rms=rms, noise_bandwidth_hz=bw, noise_components=n,
                          noise_seed=seed)
    t = np.arange(0.0, T, dt)
    return t, np.array([disturbance_torque(tt, p) for tt in t])


def test_noise_same_seed_same_profile_and_different_seed_differs():
    t, a = _noise(4, T=50.0)
    _, b = _noise(4, T=50.0)
    _, c = _noise(5, T=50.0)
    assert np.array_equal(a, b)
    assert np.sqrt(np.mean((a - c) ** 2)) > 0.3          # comparable to the RMS itself
    assert np.sqrt(np.mean((a[:, 0] - a[:, 1]) ** 2)) > 0.3   # the wheels are independent


@pytest.mark.parametrize('seed, bw, n', [(0, 1.0, 16), (1, 1.0, 16), (2, 5.0, 64), (3, 0.5, 8)])
def test_noise_rms_and_band(seed, bw, n):
    """
    RMS over a long window close to the configured one; no power above the bandwidth.

    A sum of n sinusoids of equal amplitude rms sqrt(2/n) has RMS ``rms`` when the window is
    long against the beat periods; over 1000 s the seeds here come within 6 % (measured
    0.987-1.054 over 2000 s for seeds 0-5), so 10 % is the bound.
    """
    rms = 0.7
    dt = 0.25 / bw / 4         # 16 samples per period of the highest frequency
    t, d = _noise(seed, rms=rms, bw=bw, n=n, T=1000.0 / bw, dt=dt)
    assert np.sqrt(np.mean(d ** 2, axis=0)) == pytest.approx([rms, rms], rel=0.10)
    assert np.abs(d.mean(axis=0)).max() < 0.05 * rms
    for k in range(2):
        power = np.abs(np.fft.rfft(d[:, k])) ** 2
        f = np.fft.rfftfreq(len(t), dt)
        # Leakage of a rectangular window only: measured < 3e-4.
        assert power[f > 1.02 * bw].sum() < 1e-3 * power.sum()


@pytest.mark.parametrize('kw, match', [
    ({'noise_rms': -0.1}, 'noise.rms'),
    ({'noise_rms': 0.1, 'noise_bandwidth_hz': 0.0}, 'noise'),
    ({'noise_rms': 0.1, 'noise_components': 0}, 'noise'),
])
def test_invalid_disturbance_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        DisturbanceParams(**kw)


# --------------------------------------------------------------------------------------------
# Logistic helpers
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('u', [-800.0, -30.0, -1.3, 0.0, 0.4, 25.0, 800.0])
def test_logistic_definition_and_overflow_safety(u):
    assert logistic(u) == pytest.approx(float(expit(u)), rel=1e-12, abs=1e-300)
    assert logistic(u) + logistic(-u) == pytest.approx(1.0, abs=1e-15)


PATCH = {'patch_enabled': True, 'patch_x': (1.0, 3.0), 'patch_y': (-1.0, 1.0),
         'patch_edge_width': 0.05, 'patch_ratio': 0.3}


def ref_patch(x, y, p):
    """Return the patch indicator from its definition: four logistic edges of width w."""
    w = p.patch_edge_width
    return float(expit((x - p.patch_x[0]) / w) * expit((p.patch_x[1] - x) / w)
                 * expit((y - p.patch_y[0]) / w) * expit((p.patch_y[1] - y) / w))


def ref_window(t, p):
    tr = p.patch_time_ramp_s
    return float(expit((t - p.patch_active_from_s) / tr)
                 * expit((p.patch_active_until_s - t) / tr))


def ref_ratios(t, x, y, psi, p):
    """
    Return the slip ratios of the right and left wheel, with the patch at the contact points.

    The patch is evaluated at the wheels' contact points, the right wheel at -b along the
    body y axis (REP-103).
    """
    c, s = math.cos(psi), math.sin(psi)
    win = ref_window(t, p) if p.patch_enabled else 0.0
    sR = p.ratio_R + p.patch_ratio * ref_patch(x + B * s, y - B * c, p) * win
    sL = p.ratio_L + p.patch_ratio * ref_patch(x - B * s, y + B * c, p) * win
    return sR, sL


def test_patch_factor_inside_outside_edges():
    p = SlipParams(**PATCH)
    assert patch_factor(2.0, 0.0, p)[0] == pytest.approx(1.0, abs=1e-7)      # centre
    for x, y in [(0.0, 0.0), (4.0, 0.0), (2.0, 2.0), (2.0, -2.0), (-10.0, 7.0)]:
        assert patch_factor(x, y, p)[0] < 1e-8                               # outside
    # On one edge, far from the others: half-way.
    for x, y in [(1.0, 0.0), (3.0, 0.0), (2.0, 1.0), (2.0, -1.0)]:
        assert patch_factor(x, y, p)[0] == pytest.approx(0.5, abs=1e-7)
    # At a corner: a quarter.
    assert patch_factor(1.0, 1.0, p)[0] == pytest.approx(0.25, abs=1e-7)
    # One edge width inside the edge: the logistic value 1 / (1 + e^-1).
    assert patch_factor(1.05, 0.0, p)[0] == pytest.approx(1.0 / (1.0 + math.exp(-1.0)), abs=1e-7)
    rng = np.random.default_rng(1)
    for x, y in zip(rng.uniform(0.5, 3.5, 50), rng.uniform(-1.5, 1.5, 50)):
        assert patch_factor(x, y, p)[0] == pytest.approx(ref_patch(x, y, p), rel=1e-12, abs=1e-300)


def test_patch_edge_is_smooth_and_monotone():
    p = SlipParams(**PATCH)
    xs = np.linspace(0.5, 1.5, 2001)
    vals = np.array([patch_factor(x, 0.0, p)[0] for x in xs])
    assert np.all(np.diff(vals) > 0.0)
    # No jump: the largest step is the slope times the spacing, slope max = 1/(4 w).
    assert np.abs(np.diff(vals)).max() <= (xs[1] - xs[0]) / (4 * 0.05) * 1.001


def test_patch_factor_gradient_matches_finite_differences():
    p = SlipParams(**PATCH)
    rng = np.random.default_rng(0)
    h = 1e-6
    for _ in range(40):
        x, y = rng.uniform(0.8, 3.2), rng.uniform(-1.2, 1.2)
        _, gx, gy = patch_factor(x, y, p)
        fx = (patch_factor(x + h, y, p)[0] - patch_factor(x - h, y, p)[0]) / (2 * h)
        fy = (patch_factor(x, y + h, p)[0] - patch_factor(x, y - h, p)[0]) / (2 * h)
        assert (gx, gy) == pytest.approx((fx, fy), abs=1e-6)


def test_time_window_values_and_derivative():
    p = SlipParams(patch_active_from_s=2.0, patch_active_until_s=5.0, patch_time_ramp_s=0.2,
                   **PATCH)
    assert time_window(0.0, p)[0] < 1e-4
    assert time_window(3.5, p)[0] == pytest.approx(1.0, abs=2e-3)
    assert time_window(9.0, p)[0] < 1e-8
    assert time_window(2.0, p)[0] == pytest.approx(0.5, abs=1e-6)
    assert time_window(5.0, p)[0] == pytest.approx(0.5, abs=1e-6)
    h = 1e-6
    for t in np.linspace(1.0, 6.0, 41):
        assert time_window(t, p)[0] == pytest.approx(ref_window(t, p), rel=1e-12, abs=1e-300)
        fd = (time_window(t + h, p)[0] - time_window(t - h, p)[0]) / (2 * h)
        assert time_window(t, p)[1] == pytest.approx(fd, abs=1e-6)


# --------------------------------------------------------------------------------------------
# Slip velocities
# --------------------------------------------------------------------------------------------

def slip_at(t, x, y, psi, wR, wL, p):
    return evaluate_slip(t, x, y, psi, wR, wL, R, B, p)


@pytest.mark.parametrize('psi', [0.0, 0.7, -2.0])
def test_patch_ratio_inside_and_outside(psi):
    p = SlipParams(ratio_R=0.1, ratio_L=0.05, **PATCH)
    wR, wL = 3.0, 2.0
    inside = slip_at(0.0, 2.0, 0.0, psi, wR, wL, p)
    outside = slip_at(0.0, -3.0, 0.0, psi, wR, wL, p)
    assert inside[:2] == pytest.approx((-(0.1 + 0.3) * R * wR, -(0.05 + 0.3) * R * wL), abs=1e-5)
    assert outside[:2] == pytest.approx((-0.1 * R * wR, -0.05 * R * wL), abs=1e-12)
    assert inside[3:5] == pytest.approx((-0.4 * R, -0.35 * R), abs=1e-5)      # A_i = -s_i r
    assert outside[3:5] == pytest.approx((-0.1 * R, -0.05 * R), abs=1e-12)
    rng = np.random.default_rng(2)
    for _ in range(30):
        t, x, y = rng.uniform(-1, 1), rng.uniform(0.5, 3.5), rng.uniform(-1.5, 1.5)
        sR, sL = ref_ratios(t, x, y, psi, p)
        out = slip_at(t, x, y, psi, wR, wL, p)
        assert out[:2] == pytest.approx((-sR * R * wR, -sL * R * wL), rel=1e-12, abs=1e-15)
        assert out[3:5] == pytest.approx((-sR * R, -sL * R), rel=1e-12, abs=1e-15)


def test_patch_uses_the_wheel_contact_points():
    """
    The patch is evaluated at the wheels' contact points, not at M.

    Right wheel at -b along the body y axis (REP-103): with M at y = -1 - b heading +x, the
    right contact point is 2b outside the y = -1 edge, the left one exactly on it.
    """
    p = SlipParams(**dict(PATCH, patch_edge_width=0.01))
    wR = wL = 2.0
    dd_R, dd_L = slip_at(0.0, 2.0, -1.0 + B, 0.0, wR, wL, p)[:2]
    assert dd_L == pytest.approx(-1.0 * 0.3 * R * wL, abs=1e-9)      # left wheel deep inside
    assert dd_R == pytest.approx(-0.5 * 0.3 * R * wR, abs=1e-9)      # right wheel on the edge
    # Turned by pi: the wheels swap sides.
    dd_R, dd_L = slip_at(0.0, 2.0, -1.0 + B, math.pi, wR, wL, p)[:2]
    assert dd_L == pytest.approx(-0.5 * 0.3 * R * wL, abs=1e-9)
    assert dd_R == pytest.approx(-1.0 * 0.3 * R * wR, abs=1e-9)


def test_patch_time_window_switches_the_slip():
    p = SlipParams(patch_active_from_s=10.0, patch_active_until_s=20.0, patch_time_ramp_s=0.1,
                   **PATCH)
    wR, wL = 3.0, 3.0
    assert slip_at(5.0, 2.0, 0.0, 0.0, wR, wL, p)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)
    assert slip_at(15.0, 2.0, 0.0, 0.0, wR, wL, p)[:2] == pytest.approx(
        (-0.3 * R * 3, -0.3 * R * 3), abs=1e-5)
    assert slip_at(25.0, 2.0, 0.0, 0.0, wR, wL, p)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)
    for t in np.linspace(9.5, 10.5, 11):
        sR, sL = ref_ratios(t, 2.0, 0.0, 0.0, p)
        assert slip_at(t, 2.0, 0.0, 0.0, wR, wL, p)[:2] == pytest.approx(
            (-sR * R * 3, -sL * R * 3), rel=1e-12)


def test_lateral_skid_law():
    """eta_dot = -c_lat chi omega, with chi, omega from the ground speeds; plus the patch gain."""
    p = SlipParams(ratio_R=0.2, lateral_gain=0.3, patch_lateral_gain=0.5, **PATCH)
    wR, wL = 4.0, 2.0
    for x, y in [(2.0, 0.0), (1.0, 0.3), (2.5, 0.98)]:
        sR, sL = ref_ratios(0.0, x, y, 0.0, p)
        gR, gL = R * wR * (1 - sR), R * wL * (1 - sL)
        chi, omega = 0.5 * (gR + gL), (gR - gL) / (2 * B)
        c_lat = 0.3 + 0.5 * ref_patch(x, y, p)       # patch gain at M
        assert slip_at(0.0, x, y, 0.0, wR, wL, p)[2] == pytest.approx(-c_lat * chi * omega,
                                                                      rel=1e-12)
    sR, sL = R * wR * 0.8, R * wL
    chi, omega = 0.5 * (sR + sL), (sR - sL) / (2 * B)
    assert slip_at(0.0, -5.0, 0.0, 0.0, wR, wL, p)[2] == pytest.approx(-0.3 * chi * omega,
                                                                       rel=1e-10)
    # Outward in a left turn (omega > 0, chi > 0): eta_dot < 0 (to the right).
    assert omega > 0 and chi > 0 and slip_at(0.0, -5.0, 0.0, 0.0, wR, wL, p)[2] < 0


def test_exogenous_profiles_closed_form():
    p = SlipParams(exo_delta_amplitude=(0.03, -0.02), exo_delta_frequency_hz=0.7,
                   exo_delta_phase=(0.3, 1.1), exo_eta_amplitude=0.02, exo_eta_frequency_hz=0.4,
                   exo_eta_phase=0.2)
    for t in np.linspace(0.0, 5.0, 11):
        dd_R, dd_L, eta = slip_at(t, 0.0, 0.0, 0.0, 0.0, 0.0, p)[:3]
        w = 2 * math.pi * 0.7 * t
        assert (dd_R, dd_L) == pytest.approx((0.03 * math.sin(w + 0.3), -0.02 * math.sin(w + 1.1)),
                                             abs=1e-15)
        assert eta == pytest.approx(0.02 * math.sin(2 * math.pi * 0.4 * t + 0.2), abs=1e-15)


@pytest.mark.parametrize('amp', [(0.03, 0.0), (0.0, -0.02)])
def test_exogenous_slip_at_zero_frequency_is_a_constant_offset(amp):
    """At frequency 0: delta_dot_i = A_i sin(phase_i), constant, so its derivative b_i is zero."""
    p = SlipParams(exo_delta_amplitude=amp, exo_delta_frequency_hz=0.0,
                   exo_delta_phase=(0.5, -1.2))
    for t in (0.0, 3.0):
        out = slip_at(t, 0.0, 0.0, 0.0, 2.0, 2.0, p)
        assert out[:2] == pytest.approx((-0.0 + amp[0] * math.sin(0.5), amp[1] * math.sin(-1.2)),
                                        abs=1e-15)
        assert out[5:7] == (0.0, 0.0)


@pytest.mark.parametrize('p', [SlipParams(), SlipParams(patch_enabled=True)],
                         ids=['default', 'inert-patch'])
def test_default_floor_does_not_slip(p):
    """Defaults: no slip ratio, no skid, no exogenous slip; a patch without a ratio is inert."""
    rng = np.random.default_rng(9)
    for _ in range(20):
        t, x, y, psi = (rng.uniform(-5, 5), rng.uniform(-2, 2), rng.uniform(-2, 2),
                        rng.uniform(-3, 3))
        out = slip_at(t, x, y, psi, rng.uniform(-5, 5), rng.uniform(-5, 5), p)
        assert out == pytest.approx((0.0,) * 10, abs=0.0)


def test_default_patch_is_the_square_around_the_origin():
    p = SlipParams(patch_enabled=True, patch_ratio=0.3)
    assert (p.patch_x, p.patch_y) == ((-1.0, 1.0), (-1.0, 1.0))
    assert slip_at(0.0, 0.0, 0.0, 0.0, 2.0, 2.0, p)[0] == pytest.approx(-0.3 * R * 2.0, rel=1e-6)


SLIPS = {
    'ratio': SlipParams(ratio_R=0.25, ratio_L=0.4),
    'patch-edges': SlipParams(ratio_R=0.05, patch_enabled=True, patch_x=(-0.3, 0.4),
                              patch_y=(-0.2, 0.5), patch_edge_width=0.1, patch_ratio=0.5,
                              patch_active_from_s=0.5, patch_active_until_s=3.0,
                              patch_time_ramp_s=0.3),
    'lateral': SlipParams(lateral_gain=0.3, patch_enabled=True, patch_x=(-0.3, 0.4),
                          patch_y=(-0.2, 0.5), patch_edge_width=0.1, patch_ratio=0.2,
                          patch_lateral_gain=0.6, patch_active_from_s=0.5,
                          patch_active_until_s=3.0, patch_time_ramp_s=0.3),
    'exogenous': SlipParams(ratio_L=0.1, lateral_gain=0.2, exo_delta_amplitude=(0.03, -0.02),
                            exo_delta_frequency_hz=0.7, exo_delta_phase=(0.3, 1.1),
                            exo_eta_amplitude=0.02, exo_eta_frequency_hz=0.4, exo_eta_phase=0.2),
}


@pytest.mark.parametrize('name', list(SLIPS))
def test_affine_slip_derivatives_match_finite_differences(name):
    """
    The slip accelerations are affine in the wheel accelerations, as finite differences show.

    delta_ddot_i = A_i w_dot_i + b_i and eta_ddot = a_R w_dot_R + a_L w_dot_L + c_eta along any
    motion: the pose moves with the slip kinematics, the wheel accelerations are arbitrary.
    """
    p = SLIPS[name]
    plant = PlantParams(slip=p)
    rng = np.random.default_rng(len(name))
    h = 1e-5
    for _ in range(30):
        t = rng.uniform(0.0, 4.0)
        state = (rng.uniform(-0.6, 0.7), rng.uniform(-0.5, 0.8), rng.uniform(-math.pi, math.pi),
                 0.0, 0.0, rng.uniform(-8, 8), rng.uniform(-8, 8))
        w_dot = rng.uniform(-20, 20, 2)
        sd = np.array(derivative(t, state, (0.0, 0.0), plant))
        sd[5:7] = w_dot            # the slip model is kinematic: any v_dot must do

        def vel(tt, ss):
            return np.array(evaluate_slip(tt, ss[0], ss[1], ss[2], ss[5], ss[6], R, B, p)[:3])

        s = np.array(state)
        fd = (vel(t + h, s + h * sd) - vel(t - h, s - h * sd)) / (2 * h)
        _, _, _, A_R, A_L, b_R, b_L, a_R, a_L, c = evaluate_slip(t, *state[:3], state[5], state[6],
                                                                 R, B, p)
        assert A_R * w_dot[0] + b_R == pytest.approx(fd[0], abs=1e-7)
        assert A_L * w_dot[1] + b_L == pytest.approx(fd[1], abs=1e-7)
        assert a_R * w_dot[0] + a_L * w_dot[1] + c == pytest.approx(fd[2], abs=1e-7)


@pytest.mark.parametrize('kw, match', [
    ({'ratio_R': 1.2}, 'ratio_R'),
    ({'ratio_L': -0.1}, 'ratio_L'),
    ({'patch_enabled': True, 'ratio_R': 0.8, 'patch_ratio': 0.3},
     r'slip\.ratio \+ slip\.patch\.ratio'),
    ({'patch_enabled': True, 'ratio_L': 0.8, 'patch_ratio': 0.3},
     r'slip\.ratio \+ slip\.patch\.ratio'),
    ({'patch_enabled': True, 'patch_ratio': 1.1}, r'slip\.patch\.ratio must lie in \[0, 1\]'),
    ({'patch_enabled': True, 'patch_ratio': -0.1}, r'slip\.patch\.ratio must lie in \[0, 1\]'),
    ({'patch_enabled': True, 'patch_edge_width': 0.0}, 'edge_width'),
    ({'patch_enabled': True, 'patch_time_ramp_s': 0.0}, 'time_ramp_s'),
    ({'patch_enabled': True, 'patch_x': (2.0, 1.0)}, 'patch.x'),
])
def test_invalid_slip_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        SlipParams(**kw)
