"""
Oracles for the slip-aware plant dynamics (DESIGN 2.1-2.3).

Every expected value is derived independently of ``wmr_sim.model``:

* the Newton-Euler equations of DESIGN 2.3 with the body accelerations taken by central
  finite differences of ``body_twist`` (the kinematics) along the state derivative;
* the kinetic energy summed body by body (no use of Mbar) and the power balance;
* the full-slip limit (torque only spins the wheels);
* the derived inertia constants against the numbers printed in DESIGN 2.3.
"""

import math

import numpy as np
import pytest

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.model import body_twist, derivative, evaluate, PlantParams, STATE_SIZE
from wmr_sim.robot import RobotParams
from wmr_sim.slip import SlipParams

# --------------------------------------------------------------------------------------------
# Scenarios: floors that exercise every term of the slip model, and a disturbance with every
# component. Positions are drawn around the patch so that its logistic edges (and their
# gradients) matter; times straddle the patch's time-window ramps.
# --------------------------------------------------------------------------------------------

PATCH = {'patch_enabled': True, 'patch_x': (-0.3, 0.4), 'patch_y': (-0.2, 0.5),
         'patch_edge_width': 0.1, 'patch_active_from_s': 0.5, 'patch_active_until_s': 3.0,
         'patch_time_ramp_s': 0.3}

SLIPS = {
    'ratio': SlipParams(ratio_R=0.2, ratio_L=0.35),
    'patch': SlipParams(ratio_R=0.05, ratio_L=0.1, patch_ratio=0.5, **PATCH),
    'lateral': SlipParams(lateral_gain=0.3, patch_lateral_gain=0.4, **PATCH),
    'exogenous': SlipParams(exo_delta_amplitude=(0.03, -0.02), exo_delta_frequency_hz=0.7,
                            exo_delta_phase=(0.3, 1.1), exo_eta_amplitude=0.02,
                            exo_eta_frequency_hz=0.4, exo_eta_phase=0.2),
    'combined': SlipParams(ratio_R=0.1, ratio_L=0.05, patch_ratio=0.4, patch_lateral_gain=0.3,
                           lateral_gain=0.15, exo_delta_amplitude=(0.02, -0.03),
                           exo_delta_frequency_hz=0.7, exo_delta_phase=(0.3, 1.1),
                           exo_eta_amplitude=0.01, exo_eta_frequency_hz=0.4, exo_eta_phase=0.2,
                           **PATCH),
}

DISTURBANCE = DisturbanceParams(constant=(0.3, -0.2), step_time_s=1.0, step_value=(0.1, 0.2),
                                sine_amplitude=(0.5, 0.4), sine_frequency_hz=0.3,
                                sine_phase=(0.0, 0.7), noise_rms=0.2, noise_seed=3)

# A robot that is not the default one, so that no constant can be right by accident.
ODD_ROBOT = RobotParams(m_G=12.5, m_W=1.7, I_G=3.3, I_W=0.08, I_D=0.04, a=0.15, b=0.27, r=0.12)

N_STATES = 25
H_FD = 1e-5
# Central differences with h = 1e-5: truncation ~h^2 |f'''| ~ 1e-9, round-off ~eps |f| / h
# ~ 1e-10; measured residuals are below 5e-10 N m. 1e-7 is two orders above that and still
# seven orders below the torques involved (|tau| up to 5 N m).
ATOL_TORQUE = 1e-7
ATOL_ACCEL = 1e-7


def random_state(rng, near_patch=True):
    """(t, state, tau) with the robot near the patch, moving, at a random time."""
    t = rng.uniform(0.0, 4.0)
    x = rng.uniform(-0.6, 0.7) if near_patch else rng.uniform(-5.0, 5.0)
    y = rng.uniform(-0.5, 0.8) if near_patch else rng.uniform(-5.0, 5.0)
    state = (x, y, rng.uniform(-math.pi, math.pi), rng.uniform(-10, 10), rng.uniform(-10, 10),
             rng.uniform(-6.0, 6.0), rng.uniform(-6.0, 6.0))
    tau = tuple(rng.uniform(-5.0, 5.0, 2))
    return t, state, tau


def fd_along_motion(fun, t, state, state_dot, h=H_FD):
    """Central difference of fun(t, state) along (t, state) -> (t + h, state + h state_dot)."""
    s = np.asarray(state, float)
    sd = np.asarray(state_dot, float)
    plus = np.asarray(fun(t + h, tuple(s + h * sd)), float)
    minus = np.asarray(fun(t - h, tuple(s - h * sd)), float)
    return (plus - minus) / (2.0 * h)


def twist_rates(t, state, tau, p):
    """
    Return (chi_dot, eta_ddot, omega_dot) by finite differences of body_twist.

    The differences are taken along the motion (t, state) -> (t +- h, state +- h state_dot)
    under the torque tau.
    """
    sd = derivative(t, state, tau, p)
    return fd_along_motion(lambda tt, ss: body_twist(tt, ss, p), t, state, sd)


def cases(slip_names, robots=(RobotParams(), ODD_ROBOT)):
    out = []
    for name in slip_names:
        for k, robot in enumerate(robots):
            out.append(pytest.param(name, robot, id=f'{name}-robot{k}'))
    return out


# --------------------------------------------------------------------------------------------
# Derived constants
# --------------------------------------------------------------------------------------------

def test_derived_constants_match_design_numbers():
    rb = RobotParams()
    # DESIGN 2.1 and 2.3, Table 1.
    assert rb.m == pytest.approx(14.0, abs=1e-12)
    assert rb.I == pytest.approx(4.86, abs=1e-12)
    assert rb.m11 == pytest.approx(0.4825, abs=1e-12)
    assert rb.m12 == pytest.approx(-0.225, abs=1e-12)
    assert rb.Q1 == pytest.approx(2.55, abs=1e-12)
    assert rb.Q2 == pytest.approx(-1.5, abs=1e-12)
    assert rb.G == pytest.approx(0.5, abs=1e-12)
    # B = (a m_G r^2 / 2b) omega [[0, 1], [-1, 0]]: 0.2 * 10 * 0.0225 / 0.6.
    assert rb.beta == pytest.approx(0.075, abs=1e-12)


@pytest.mark.parametrize('seed', range(5))
def test_derived_constants_follow_design_formulas(seed):
    rng = np.random.default_rng(seed)
    kw = {'m_G': rng.uniform(1, 30), 'm_W': rng.uniform(0, 5), 'I_G': rng.uniform(0.1, 10),
          'I_W': rng.uniform(0.01, 1), 'I_D': rng.uniform(0, 0.5), 'a': rng.uniform(0, 0.5),
          'b': rng.uniform(0.1, 0.6), 'r': rng.uniform(0.05, 0.4)}
    rb = RobotParams(**kw)
    m = kw['m_G'] + 2 * kw['m_W']
    inertia = kw['I_G'] + kw['m_G'] * kw['a'] ** 2 + 2 * kw['m_W'] * kw['b'] ** 2 + 2 * kw['I_D']
    r, b = kw['r'], kw['b']
    m11 = r ** 2 / (4 * b ** 2) * (m * b ** 2 + inertia) + kw['I_W']
    m12 = r ** 2 / (4 * b ** 2) * (m * b ** 2 - inertia)
    assert (rb.m, rb.I) == pytest.approx((m, inertia), rel=1e-13)
    assert (rb.m11, rb.m12) == pytest.approx((m11, m12), rel=1e-13, abs=1e-14)
    # Q = (Mbar - I_W Identity) / r
    assert rb.Q1 == pytest.approx((m11 - kw['I_W']) / r, rel=1e-12)
    assert rb.Q2 == pytest.approx(m12 / r, rel=1e-12, abs=1e-14)
    assert rb.G == pytest.approx(kw['a'] * kw['m_G'] * r / (2 * b), rel=1e-13, abs=1e-15)
    assert rb.beta == pytest.approx(kw['a'] * kw['m_G'] * r ** 2 / (2 * b), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize('name, value', [
    ('m_G', 0.0), ('I_G', -1.0), ('I_W', 0.0), ('b', 0.0), ('r', -0.1),
    ('m_W', -0.1), ('I_D', -1e-3), ('a', -0.2)])
def test_invalid_robot_parameters_are_refused_by_name(name, value):
    with pytest.raises(ValueError, match=rf'robot\.{name}'):
        RobotParams(**{name: value})


def test_payload_adds_to_body_only():
    rb = RobotParams().with_payload(mass=3.0, inertia=0.5)
    assert (rb.m_G, rb.I_G) == (13.0, 4.5)
    assert (rb.m_W, rb.I_W, rb.I_D, rb.a, rb.b, rb.r) == (2.0, 0.1, 0.05, 0.2, 0.3, 0.15)
    assert rb.m == pytest.approx(17.0)
    assert rb.I == pytest.approx(4.5 + 13.0 * 0.04 + 2 * 2.0 * 0.09 + 0.1)


# --------------------------------------------------------------------------------------------
# Kinematics (DESIGN 2.2)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('seed', range(3))
def test_kinematics_with_uniform_slip_ratio(seed):
    rng = np.random.default_rng(seed)
    rb = RobotParams()
    sR, sL = 0.2, 0.35
    p = PlantParams(robot=rb, slip=SlipParams(ratio_R=sR, ratio_L=sL))
    for _ in range(10):
        t, state, tau = random_state(rng, near_patch=False)
        x, y, psi, _, _, wR, wL = state
        gR = rb.r * wR * (1 - sR)     # s_i = r w_i + delta_dot_i, delta_dot_i = -s_i r w_i
        gL = rb.r * wL * (1 - sL)
        chi, omega = 0.5 * (gR + gL), (gR - gL) / (2 * rb.b)
        assert body_twist(t, state, p) == pytest.approx((chi, 0.0, omega), abs=1e-13)
        ev = evaluate(t, state, tau, p)
        assert (ev.delta_dot_R, ev.delta_dot_L) == pytest.approx((-sR * rb.r * wR,
                                                                 -sL * rb.r * wL))
        assert (ev.chi, ev.omega, ev.eta_dot) == pytest.approx((chi, omega, 0.0), abs=1e-13)
        sd = ev.state_dot
        assert len(sd) == STATE_SIZE
        assert sd[:5] == pytest.approx((chi * math.cos(psi), chi * math.sin(psi), omega, wR, wL),
                                       abs=1e-13)


@pytest.mark.parametrize('name', ['lateral', 'exogenous', 'combined'])
def test_pose_rates_follow_the_body_twist(name):
    rng = np.random.default_rng(11)
    p = PlantParams(slip=SLIPS[name])
    for _ in range(10):
        t, state, tau = random_state(rng)
        chi, eta_dot, omega = body_twist(t, state, p)
        psi = state[2]
        sd = derivative(t, state, tau, p)
        expected = (chi * math.cos(psi) - eta_dot * math.sin(psi),
                    chi * math.sin(psi) + eta_dot * math.cos(psi), omega, state[5], state[6])
        assert sd[:5] == pytest.approx(expected, abs=1e-13)


# --------------------------------------------------------------------------------------------
# Newton-Euler identities with slip (DESIGN 2.3)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('slip_name, robot', cases(SLIPS))
def test_newton_euler_identities_hold_with_slip(slip_name, robot):
    """F_R, F_L from the two body equations, then I_W w_dot_i = tau_i - r F_i - tau_d_i."""
    p = PlantParams(robot=robot, slip=SLIPS[slip_name], disturbance=DISTURBANCE)
    rng = np.random.default_rng(list(SLIPS).index(slip_name))
    m = robot.m_G + 2 * robot.m_W
    inertia = robot.I_G + robot.m_G * robot.a ** 2 + 2 * robot.m_W * robot.b ** 2 + 2 * robot.I_D
    worst = 0.0
    for _ in range(N_STATES):
        t, state, tau = random_state(rng)
        chi, eta_dot, omega = body_twist(t, state, p)
        chi_dot, eta_ddot, omega_dot = twist_rates(t, state, tau, p)
        # m (chi_dot - omega eta_dot) - m_G a omega^2 = F_R + F_L
        # I omega_dot + m_G a (eta_ddot + omega chi) = b (F_R - F_L)
        total = m * (chi_dot - omega * eta_dot) - robot.m_G * robot.a * omega ** 2
        diff = (inertia * omega_dot + robot.m_G * robot.a * (eta_ddot + omega * chi)) / robot.b
        F_R, F_L = 0.5 * (total + diff), 0.5 * (total - diff)
        tdR, tdL = disturbance_torque(t, DISTURBANCE)
        sd = derivative(t, state, tau, p)
        res = (robot.I_W * sd[5] - (tau[0] - robot.r * F_R - tdR),
               robot.I_W * sd[6] - (tau[1] - robot.r * F_L - tdL))
        worst = max(worst, abs(res[0]), abs(res[1]))
    assert worst < ATOL_TORQUE


@pytest.mark.parametrize('slip_name, robot', cases(SLIPS))
def test_reported_body_accelerations_match_finite_differences(slip_name, robot):
    p = PlantParams(robot=robot, slip=SLIPS[slip_name], disturbance=DISTURBANCE)
    rng = np.random.default_rng(5 + len(slip_name))
    for _ in range(N_STATES):
        t, state, tau = random_state(rng)
        ev = evaluate(t, state, tau, p)
        # The body accelerations depend on the wheel accelerations: difference along the
        # full derivative under this torque.
        chi_dot, eta_ddot, omega_dot = fd_along_motion(
            lambda tt, ss: body_twist(tt, ss, p), t, state, ev.state_dot)
        assert ev.chi_dot == pytest.approx(chi_dot, abs=ATOL_ACCEL)
        assert ev.omega_dot == pytest.approx(omega_dot, abs=ATOL_ACCEL)
        assert ev.eta_ddot == pytest.approx(eta_ddot, abs=ATOL_ACCEL)
        assert (ev.chi, ev.eta_dot, ev.omega) == pytest.approx(body_twist(t, state, p), abs=1e-14)
        assert (ev.tau_d_R, ev.tau_d_L) == pytest.approx(disturbance_torque(t, DISTURBANCE))


@pytest.mark.parametrize('slip_name', list(SLIPS))
def test_design_form_of_the_dynamics(slip_name):
    """
    The dynamics take DESIGN 2.3's form: Mbar v_dot + Q delta_ddot + G eta_ddot + h + tau_d = tau.

    The slip accelerations are taken by finite differences and every matrix is written from
    DESIGN 2.3.
    """
    rb = RobotParams()
    r, b = rb.r, rb.b
    Mbar = np.array([[0.4825, -0.225], [-0.225, 0.4825]])
    Q = (Mbar - 0.1 * np.eye(2)) / r
    G = 0.5 * np.array([1.0, -1.0])
    p = PlantParams(robot=rb, slip=SLIPS[slip_name], disturbance=DISTURBANCE)
    rng = np.random.default_rng(99)

    def slip_velocities(tt, ss):
        ev = evaluate(tt, ss, (0.0, 0.0), p)
        return ev.delta_dot_R, ev.delta_dot_L, ev.eta_dot

    for _ in range(N_STATES):
        t, state, tau = random_state(rng)
        ev = evaluate(t, state, tau, p)
        dd_R, dd_L, eta_dot = slip_velocities(t, state)
        ddd_R, ddd_L, eta_ddot = fd_along_motion(slip_velocities, t, state, ev.state_dot)
        wR, wL = state[5], state[6]
        sR, sL = r * wR + dd_R, r * wL + dd_L
        omega = (sR - sL) / (2 * b)
        h = (r * omega / (2 * b)) * np.array([0.2 * 10.0 * sL - b * 14.0 * eta_dot,
                                              -0.2 * 10.0 * sR - b * 14.0 * eta_dot])
        v_dot = np.array(ev.state_dot[5:7])
        lhs = Mbar @ v_dot + Q @ np.array([ddd_R, ddd_L]) + G * eta_ddot + h \
            + np.array(disturbance_torque(t, DISTURBANCE))
        assert lhs == pytest.approx(np.array(tau), abs=1e-6)


def test_without_slip_h_is_the_gyroscopic_term_b_v():
    """
    Without slip: Mbar v_dot + B v + tau_d = tau.

    B = (a m_G r^2 / 2b) omega [[0, 1], [-1, 0]].
    """
    rb = ODD_ROBOT
    p = PlantParams(robot=rb, disturbance=DISTURBANCE)
    m = rb.m_G + 2 * rb.m_W
    inertia = rb.I_G + rb.m_G * rb.a ** 2 + 2 * rb.m_W * rb.b ** 2 + 2 * rb.I_D
    k = rb.r ** 2 / (4 * rb.b ** 2)
    Mbar = np.array([[k * (m * rb.b ** 2 + inertia) + rb.I_W, k * (m * rb.b ** 2 - inertia)],
                     [k * (m * rb.b ** 2 - inertia), k * (m * rb.b ** 2 + inertia) + rb.I_W]])
    rng = np.random.default_rng(3)
    for _ in range(20):
        t, state, tau = random_state(rng, near_patch=False)
        v = np.array(state[5:7])
        omega = rb.r * (v[0] - v[1]) / (2 * rb.b)
        B = rb.a * rb.m_G * rb.r ** 2 / (2 * rb.b) * omega * np.array([[0.0, 1.0], [-1.0, 0.0]])
        v_dot = np.array(derivative(t, state, tau, p)[5:7])
        lhs = Mbar @ v_dot + B @ v + np.array(disturbance_torque(t, DISTURBANCE))
        assert lhs == pytest.approx(np.array(tau), abs=1e-12)


# --------------------------------------------------------------------------------------------
# Energy without slip
# --------------------------------------------------------------------------------------------

def kinetic_energy_by_bodies(rb, v):
    """Sum of the kinetic energies of body, wheels (translation, spin, yaw): no Mbar."""
    wR, wL = v
    chi = rb.r * (wR + wL) / 2
    omega = rb.r * (wR - wL) / (2 * rb.b)
    body = 0.5 * rb.m_G * (chi ** 2 + (rb.a * omega) ** 2) + 0.5 * rb.I_G * omega ** 2
    wheels = 0.5 * rb.m_W * ((chi + rb.b * omega) ** 2 + (chi - rb.b * omega) ** 2)
    spin = 0.5 * rb.I_W * (wR ** 2 + wL ** 2) + rb.I_D * omega ** 2
    return body + wheels + spin


@pytest.mark.parametrize('robot', [RobotParams(), ODD_ROBOT], ids=['table1', 'odd'])
def test_mbar_is_the_kinetic_energy_metric(robot):
    rng = np.random.default_rng(4)
    Mbar = np.array([[robot.m11, robot.m12], [robot.m12, robot.m11]])
    for _ in range(20):
        v = rng.uniform(-8, 8, 2)
        assert 0.5 * v @ Mbar @ v == pytest.approx(kinetic_energy_by_bodies(robot, v), rel=1e-12)


@pytest.mark.parametrize('robot', [RobotParams(), ODD_ROBOT], ids=['table1', 'odd'])
def test_power_balance_without_slip(robot):
    """d/dt (1/2 v^T Mbar v) = (tau - tau_d)^T v, the kinetic energy summed body by body."""
    p = PlantParams(robot=robot, disturbance=DISTURBANCE)
    rng = np.random.default_rng(8)
    for _ in range(N_STATES):
        t, state, tau = random_state(rng, near_patch=False)
        sd = derivative(t, state, tau, p)
        dE = fd_along_motion(lambda tt, ss: kinetic_energy_by_bodies(robot, ss[5:7]), t, state, sd)
        tdR, tdL = disturbance_torque(t, DISTURBANCE)
        power = (tau[0] - tdR) * state[5] + (tau[1] - tdL) * state[6]
        assert float(dE) == pytest.approx(power, abs=1e-7)


# --------------------------------------------------------------------------------------------
# Full slip
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('at_rest', [True, False], ids=['from-rest', 'spinning-wheels'])
def test_full_slip_torque_only_spins_the_wheels(at_rest):
    rb = RobotParams()
    p = PlantParams(robot=rb, slip=SlipParams(ratio_R=1.0, ratio_L=1.0, lateral_gain=0.5),
                    disturbance=DISTURBANCE)
    rng = np.random.default_rng(21)
    for _ in range(10):
        t, state, tau = random_state(rng, near_patch=False)
        if at_rest:
            state = state[:5] + (0.0, 0.0)
        ev = evaluate(t, state, tau, p)
        tdR, tdL = disturbance_torque(t, DISTURBANCE)
        assert ev.state_dot[5:7] == pytest.approx(((tau[0] - tdR) / rb.I_W,
                                                   (tau[1] - tdL) / rb.I_W),
                                                  rel=1e-12, abs=1e-12)
        assert (ev.chi, ev.omega, ev.eta_dot) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
        assert (ev.chi_dot, ev.omega_dot, ev.eta_ddot) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
        assert ev.state_dot[:3] == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)


def test_full_slip_effective_inertia_is_the_wheel_inertia():
    """Mbar - r Q S = I_W Identity at S = Identity (DESIGN 2.4)."""
    rb = ODD_ROBOT
    Mbar = np.array([[rb.m11, rb.m12], [rb.m12, rb.m11]])
    Q = np.array([[rb.Q1, rb.Q2], [rb.Q2, rb.Q1]])
    assert Mbar - rb.r * Q == pytest.approx(rb.I_W * np.eye(2), abs=1e-14)
