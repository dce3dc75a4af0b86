"""
Oracles for the tracking formulation (DESIGN 3).

* e, x1 from the geometry (H(psi) (T - M), H(psi) (T - P));
* the e_dot formula (measured twist, slip included) against the finite difference of e along
  an RK4 run of the slipping plant;
* kappa against the Jacobian d(e_dot)/dv (no slip), det(kappa), the e1 clamp;
* N, N^-1 and K against numpy matrix algebra with Mbar and B written from DESIGN 2.3;
* the lumped disturbance against the finite difference of x2 along the true motion, and (no
  slip, exact model) against its closed form kappa_dot v + xi1_dot - K xi1 + lambda e_dot.
"""

import math

import numpy as np
import pytest

from wmr_adp_control.tracking import (lumped_disturbance, model_terms, target_point,
                                      tracking_state, TrackingParams)
from wmr_adp_control.trajectories import reference, TrajectoryParams
from wmr_sim.disturbance import DisturbanceParams
from wmr_sim.integrator import rk4_step
from wmr_sim.model import body_twist, evaluate, PlantParams
from wmr_sim.robot import RobotParams
from wmr_sim.slip import SlipParams

J = np.array([[0.0, 1.0], [-1.0, 0.0]])
ODD = RobotParams(m_G=12.5, m_W=1.7, I_G=3.3, I_W=0.08, I_D=0.04, a=0.15, b=0.27, r=0.12)
TRACK = TrackingParams(lookahead=0.25, lam=1.7, e1_min=0.05)
TRACK_ODD = TrackingParams(lookahead=0.3, lam=0.8, e1_min=0.02, nominal=ODD)
CIRCLE = TrajectoryParams(kind='circle', speed=0.5, ramp_time_s=2.0)
EIGHT = TrajectoryParams(kind='figure_eight', speed=0.6, ramp_time_s=1.0)

SLIP = SlipParams(ratio_R=0.05, lateral_gain=0.3, patch_enabled=True, patch_x=(-1.0, 1.0),
                  patch_y=(-3.0, -1.5), patch_edge_width=0.2, patch_ratio=0.3,
                  patch_lateral_gain=0.3, exo_delta_amplitude=(0.02, -0.01),
                  exo_delta_frequency_hz=0.5, exo_eta_amplitude=0.02, exo_eta_frequency_hz=0.7)
DIST = DisturbanceParams(constant=(0.2, -0.1), sine_amplitude=(0.5, 0.3), sine_frequency_hz=0.4)


def H(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s], [-s, c]])


def mbar(rb):
    m = rb.m_G + 2 * rb.m_W
    inertia = rb.I_G + rb.m_G * rb.a ** 2 + 2 * rb.m_W * rb.b ** 2 + 2 * rb.I_D
    k = rb.r ** 2 / (4 * rb.b ** 2)
    return np.array([[k * (m * rb.b ** 2 + inertia) + rb.I_W, k * (m * rb.b ** 2 - inertia)],
                     [k * (m * rb.b ** 2 - inertia), k * (m * rb.b ** 2 + inertia) + rb.I_W]])


def b_matrix(rb, omega):
    return rb.a * rb.m_G * rb.r ** 2 / (2 * rb.b) * omega * J


def kappa_np(e1, e2, rb):
    k = rb.r / (2 * rb.b)
    return k * np.array([[e2 - rb.b, -(e2 + rb.b)], [-e1, e1]])


def m2(t):
    return np.array(t, float).reshape(2, 2)


def pose_for_error(e, psi, ref, L):
    """Pose of M that gives the error e = H(psi) (T - M) at heading psi."""
    tx, ty = target_point(ref, L)[:2]
    m = np.array([tx, ty]) - H(psi).T @ np.asarray(e)
    return m[0], m[1]


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------

def test_target_point_and_its_velocity():
    rng = np.random.default_rng(0)
    h = 1e-6
    for t in rng.uniform(0.1, 20.0, 20):
        ref = reference(t, EIGHT)
        tx, ty, tvx, tvy = target_point(ref, 0.3)
        assert (tx, ty) == pytest.approx((ref.x + 0.3 * math.cos(ref.theta),
                                          ref.y + 0.3 * math.sin(ref.theta)), abs=1e-14)
        p_, m_ = (target_point(reference(t + h, EIGHT), 0.3),
                  target_point(reference(t - h, EIGHT), 0.3))
        assert (tvx, tvy) == pytest.approx(((p_[0] - m_[0]) / (2 * h), (p_[1] - m_[1]) / (2 * h)),
                                           abs=1e-7)


def test_error_coordinates_geometry():
    rng = np.random.default_rng(1)
    L, lam = TRACK.lookahead, TRACK.lam
    for _ in range(20):
        ref = reference(rng.uniform(0, 30), CIRCLE)
        px, py, psi = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        chi, eta, om = rng.uniform(-1, 1), rng.uniform(-0.2, 0.2), rng.uniform(-1, 1)
        ts = tracking_state(px, py, psi, chi, eta, om, ref, TRACK)
        T = np.array(target_point(ref, L)[:2])
        M = np.array([px, py])
        P = M + L * np.array([math.cos(psi), math.sin(psi)])
        e = H(psi) @ (T - M)
        assert (ts.e1, ts.e2) == pytest.approx(tuple(e), abs=1e-12)
        assert ts.x[:2] == pytest.approx(tuple(H(psi) @ (T - P)), abs=1e-12)     # x1 = H (T - P)
        # e_dot = omega J e + H T_dot - [chi, eta_dot]; x2 = e_dot + lambda x1
        Tdot = np.array(target_point(ref, L)[2:])
        edot = om * J @ e + H(psi) @ Tdot - np.array([chi, eta])
        assert (ts.e1_dot, ts.e2_dot) == pytest.approx(tuple(edot), abs=1e-12)
        assert ts.x[2:] == pytest.approx(tuple(edot + lam * (e - [L, 0.0])), abs=1e-12)


def _slipping_run(plant, traj, tau=(1.0, 0.6), T=3.0, dt=1e-3):
    state = (0.1, -2.2, 0.1, 0.0, 0.0, 3.0, 2.4)
    out = []
    for k in range(int(round(T / dt)) + 1):
        t = k * dt
        out.append((t, state))
        state = rk4_step(t, state, tau, dt, plant)
    return out


def test_error_rate_formula_matches_finite_differences_along_a_slipping_run():
    """
    The e_dot formula matches the finite difference of e along a slipping RK4 run.

    e_dot from the measured twist (lateral skid, exogenous slip, patch) equals the central
    difference of e along an RK4 run (dt = 1 ms: truncation ~dt^2 |e'''| / 6; measured 2.0e-7,
    bound 2e-6). The lateral slip velocity reaches 0.074 m/s here, so dropping it fails.
    """
    plant = PlantParams(slip=SLIP, disturbance=DIST)
    run = _slipping_run(plant, CIRCLE)
    dt = run[1][0] - run[0][0]
    es, edots, etas = [], [], []
    for t, s in run:
        chi, eta, om = body_twist(t, s, plant)
        ts = tracking_state(s[0], s[1], s[2], chi, eta, om, reference(t, CIRCLE), TRACK)
        es.append((ts.e1, ts.e2))
        edots.append((ts.e1_dot, ts.e2_dot))
        etas.append(eta)
    es, edots = np.array(es), np.array(edots)
    fd = (es[2:] - es[:-2]) / (2 * dt)
    assert np.abs(np.array(etas)).max() > 0.02
    assert np.abs(fd - edots[1:-1]).max() < 2e-6


# --------------------------------------------------------------------------------------------
# kappa, N, K
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('tp', [TRACK, TRACK_ODD], ids=['table1', 'odd'])
def test_kappa_is_the_jacobian_of_e_dot_in_the_wheel_speeds(tp):
    rb = tp.nominal
    rng = np.random.default_rng(2)
    for _ in range(20):
        ref = reference(rng.uniform(0, 30), EIGHT)
        e = np.array([rng.uniform(0.1, 0.6), rng.uniform(-0.3, 0.3)])
        psi = rng.uniform(-math.pi, math.pi)
        px, py = pose_for_error(e, psi, ref, tp.lookahead)
        v0 = rng.uniform(-5, 5, 2)

        def e_dot(v):      # no slip: chi = r (wR + wL)/2, omega = r (wR - wL)/2b, eta_dot = 0
            chi, om = rb.r * (v[0] + v[1]) / 2, rb.r * (v[0] - v[1]) / (2 * rb.b)
            ts = tracking_state(px, py, psi, chi, 0.0, om, ref, tp)
            return np.array([ts.e1_dot, ts.e2_dot])

        h = 1e-4
        jac = np.column_stack([(e_dot(v0 + h * d) - e_dot(v0 - h * d)) / (2 * h)
                               for d in np.eye(2)])
        mt = model_terms(e[0], e[1], 0.3, tp)
        assert not mt.clamped
        assert m2(mt.kappa) == pytest.approx(jac, abs=1e-9)
        assert np.linalg.det(m2(mt.kappa)) == pytest.approx(-e[0] * rb.r ** 2 / (2 * rb.b),
                                                            rel=1e-10)


@pytest.mark.parametrize('tp', [TRACK, TRACK_ODD], ids=['table1', 'odd'])
def test_model_matrices_against_numpy(tp):
    rb = tp.nominal
    Mb = mbar(rb)
    rng = np.random.default_rng(3)
    for _ in range(30):
        e1, e2, om = rng.uniform(tp.e1_min, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 1.5)
        mt = model_terms(e1, e2, om, tp)
        kap = kappa_np(e1, e2, rb)
        N = kap @ np.linalg.inv(Mb)
        K = -kap @ np.linalg.inv(Mb) @ b_matrix(rb, om) @ np.linalg.inv(kap)
        assert m2(mt.kappa) == pytest.approx(kap, abs=1e-14)
        assert m2(mt.N) == pytest.approx(N, rel=1e-12, abs=1e-14)
        assert m2(mt.N_inv) == pytest.approx(np.linalg.inv(N), rel=1e-10)
        assert m2(mt.N_inv) @ m2(mt.N) == pytest.approx(np.eye(2), abs=1e-12)
        assert m2(mt.K) == pytest.approx(K, rel=1e-10, abs=1e-13)
        assert not mt.clamped


def test_table1_numbers_at_steady_tracking():
    """
    Table 1 numbers at e = [L, 0]: kappa, K and N.

    kappa = (r/2b) [[-b, -b], [-L, L]] with r/2b = 0.25; K = 0 at omega = 0.
    """
    mt = model_terms(0.2, 0.0, 0.0, TrackingParams())
    assert m2(mt.kappa) == pytest.approx(np.array([[-0.075, -0.075], [-0.05, 0.05]]), abs=1e-15)
    assert m2(mt.K) == pytest.approx(np.zeros((2, 2)), abs=1e-15)
    # Mbar^-1 = [[m11, -m12], [-m12, m11]] / (m11^2 - m12^2) with m11 = 0.4825, m12 = -0.225
    det = 0.4825 ** 2 - 0.225 ** 2
    mi = np.array([[0.4825, 0.225], [0.225, 0.4825]]) / det
    assert m2(mt.N) == pytest.approx(np.array([[-0.075, -0.075], [-0.05, 0.05]]) @ mi, rel=1e-12)


@pytest.mark.parametrize('e1, clamped', [(-0.3, True), (0.0, True), (0.049, True), (0.05, False),
                                         (0.2, False)])
def test_e1_clamp(e1, clamped):
    tp = TrackingParams(lookahead=0.2, e1_min=0.05)
    mt = model_terms(e1, 0.1, 0.4, tp)
    assert mt.clamped is clamped
    used = max(e1, 0.05)
    expected = model_terms(used, 0.1, 0.4, tp)
    assert mt.kappa == expected.kappa and mt.N == expected.N and mt.K == expected.K
    assert m2(mt.kappa) == pytest.approx(kappa_np(used, 0.1, tp.nominal), abs=1e-15)
    assert np.all(np.isfinite(mt.N_inv)) and np.all(np.isfinite(mt.K))


@pytest.mark.parametrize('kw, match', [
    ({'lookahead': 0.0}, 'lookahead'), ({'lam': -1.0}, 'lambda'),
    ({'e1_min': 0.0}, 'e1_min'), ({'lookahead': 0.1, 'e1_min': 0.2}, 'e1_min')])
def test_invalid_tracking_params(kw, match):
    with pytest.raises(ValueError, match=match):
        TrackingParams(**kw)


# --------------------------------------------------------------------------------------------
# Lumped disturbance
# --------------------------------------------------------------------------------------------

def _x2(t, s, plant, traj, tp):
    chi, eta, om = body_twist(t, s, plant)
    return np.array(tracking_state(s[0], s[1], s[2], chi, eta, om, reference(t, traj), tp).x[2:])


SCENARIOS = {
    'slip+disturbance': (PlantParams(slip=SLIP, disturbance=DIST), TRACK),
    'payload-mismatch': (PlantParams(robot=RobotParams().with_payload(4.0, 1.0), disturbance=DIST),
                         TRACK),
    'odd-nominal': (PlantParams(robot=ODD, slip=SLIP), TRACK_ODD),
}


def _random_pose(rng, traj, tp):
    """
    Draw a random instant of ``traj`` with a look-ahead error and a heading near the reference's.

    The instant t is in [0.5, 20] s, the look-ahead error e has e1 in [0.1, 0.5] m and e2 in
    [-0.3, 0.3] m, the heading is within 0.5 rad of the reference's. Return
    ``(t, ref, e, psi, px, py)`` with (px, py) the position of M that gives e.
    """
    t = rng.uniform(0.5, 20.0)
    ref = reference(t, traj)
    e = np.array([rng.uniform(0.1, 0.5), rng.uniform(-0.3, 0.3)])
    psi = ref.theta + rng.uniform(-0.5, 0.5)
    px, py = pose_for_error(e, psi, ref, tp.lookahead)
    return t, ref, e, psi, px, py


@pytest.mark.parametrize('name', list(SCENARIOS))
def test_lumped_disturbance_is_what_the_nominal_model_misses(name):
    """
    The lumped disturbance is what the nominal model misses of x2_dot along the true motion.

    d = x2_dot - (K (x2 - lambda x1) + N tau) with x2_dot by finite differences along the
    true motion (t +- h, state +- h state_dot, reference at t +- h).
    """
    plant, tp = SCENARIOS[name]
    rng = np.random.default_rng(4)
    h = 1e-5
    for _ in range(20):
        t, ref, e, psi, px, py = _random_pose(rng, CIRCLE, tp)
        state = (px, py, psi, 0.0, 0.0, rng.uniform(0, 6), rng.uniform(0, 6))
        tau = tuple(rng.uniform(-3, 3, 2))
        ev = evaluate(t, state, tau, plant)
        s, sd = np.array(state), np.array(ev.state_dot)
        x2dot = (_x2(t + h, tuple(s + h * sd), plant, CIRCLE, tp)
                 - _x2(t - h, tuple(s - h * sd), plant, CIRCLE, tp)) / (2 * h)
        ts = tracking_state(px, py, psi, ev.chi, ev.eta_dot, ev.omega, ref, tp)
        x = np.array(ts.x)
        mt = model_terms(ts.e1, ts.e2, ev.omega, tp)
        Mb = mbar(tp.nominal)
        kap = kappa_np(ts.e1, ts.e2, tp.nominal)
        N = kap @ np.linalg.inv(Mb)
        K = -kap @ np.linalg.inv(Mb) @ b_matrix(tp.nominal, ev.omega) @ np.linalg.inv(kap)
        expected = x2dot - (K @ (x[2:] - tp.lam * x[:2]) + N @ np.array(tau))
        d = lumped_disturbance(px, py, psi, ev.chi, ev.eta_dot, ev.omega, ev.chi_dot, ev.eta_ddot,
                               ev.omega_dot, tau, ref, tp)
        assert not mt.clamped
        assert d == pytest.approx(tuple(expected), abs=1e-7)


def test_lumped_disturbance_closed_form_without_slip():
    """
    Without slip, tau_d or model error, the lumped disturbance has its closed form.

    No slip, no tau_d, exact nominal model: e_dot = kappa v + xi1 with xi1 = H T_dot and
    Mbar v_dot + B v = tau give d = kappa_dot v + xi1_dot - K xi1 + lambda e_dot.
    """
    rb = RobotParams()
    plant = PlantParams(robot=rb)
    tp = TRACK
    rng = np.random.default_rng(5)
    h = 1e-5
    for _ in range(20):
        t, ref, e, psi, px, py = _random_pose(rng, EIGHT, tp)
        v = rng.uniform(0, 6, 2)
        state = (px, py, psi, 0.0, 0.0, v[0], v[1])
        tau = tuple(rng.uniform(-3, 3, 2))
        ev = evaluate(t, state, tau, plant)
        ts = tracking_state(px, py, psi, ev.chi, ev.eta_dot, ev.omega, ref, tp)
        edot = np.array([ts.e1_dot, ts.e2_dot])
        k = rb.r / (2 * rb.b)
        kappa_dot = k * np.array([[edot[1], -edot[1]], [-edot[0], edot[0]]])
        Tdot = np.array(target_point(ref, tp.lookahead)[2:])
        Tddot = (np.array(target_point(reference(t + h, EIGHT), tp.lookahead)[2:])
                 - np.array(target_point(reference(t - h, EIGHT), tp.lookahead)[2:])) / (2 * h)
        xi1 = H(psi) @ Tdot
        xi1_dot = ev.omega * J @ H(psi) @ Tdot + H(psi) @ Tddot
        kap = kappa_np(e[0], e[1], rb)
        K = -kap @ np.linalg.inv(mbar(rb)) @ b_matrix(rb, ev.omega) @ np.linalg.inv(kap)
        expected = kappa_dot @ v + xi1_dot - K @ xi1 + tp.lam * edot
        d = lumped_disturbance(px, py, psi, ev.chi, ev.eta_dot, ev.omega, ev.chi_dot, ev.eta_ddot,
                               ev.omega_dot, tau, ref, tp)
        assert d == pytest.approx(tuple(expected), abs=1e-7)
