"""
Oracles for the friction-limited tyre model (DESIGN 2.6).

Each expected value comes from outside ``wmr_sim.traction_model``:

* the stiff-tyre limit: the kinematic no-slip model (DESIGN 2.3) driven by the same torques,
  with the deviation first order in the tyre compliance ``1/B``;
* Coulomb's bound ``|F| <= mu N`` on the force and, by Newton, ``|a_G| <= mu g`` on the centre of
  mass, with the wheel spinning up under a torque the floor cannot hold;
* the kinetic energy summed body by body (body at G, two wheels) never grows without torque;
* the left-right mirror of the robot and its floor.
"""

import math
import random

import pytest

from wmr_adp_control.sensing import true_measurement
from wmr_sim.integrator import rk4_step
from wmr_sim.interfaces import GROUND_TRUTH_FIELDS
from wmr_sim.model import body_twist, derivative, evaluate, PlantParams
from wmr_sim.plant import Plant
from wmr_sim.plant_config import plant_config
from wmr_sim.robot import RobotParams
from wmr_sim.ros.messages import ground_truth_values
from wmr_sim.traction_model import required_rate_hz, slip_mobility, wheel_load
from wmr_sim.tyre import ContactParams, GRAVITY, magic_formula, peak_slip, tyre_force

RB = RobotParams()


def _run(p, state, torque, rate, duration):
    h = 1.0 / rate
    out = []
    for k in range(int(round(duration * rate))):
        state = rk4_step(k * h, state, torque(k * h), h, p)
        out.append(state)
    return out


def _torque(t):
    return 1.5 + math.sin(2.0 * t), 0.5 - 0.8 * math.cos(3.0 * t)


def test_stiff_tyres_reduce_to_the_rolling_model():
    """
    With stiff, high-mu tyres the traction model follows the no-slip model of DESIGN 2.3.

    In the linear part of the curve the slip speed is ``F / k`` with the contact stiffness
    ``k = mu N B C / V``: the trajectories differ by the integral of the slip, first order in
    ``1/B``. Quadrupling B must divide the deviation by 4 (3.5-4.5), and at B = 100 the
    force needed here (at most 2.5 N m / r, 17 N) slips at most 17 / 2.1e4 = 0.8 mm/s, so 2 s
    of driving (1 m) stay within 2 mm, the wheel speeds within 5e-3 rad/s.
    """
    w0 = 0.5 / RB.r
    kin = _run(PlantParams(), (0.0, 0.0, 0.0, 0.0, 0.0, w0, w0), _torque, 8000, 2.0)
    errors = []
    for shape_b in (25.0, 100.0):
        cp = ContactParams(mu=2.0, regularisation_speed=0.5, shape_B=shape_b)
        assert required_rate_hz(RB, cp) < 8000.0
        tr = _run(PlantParams(traction=cp), (0.0, 0.0, 0.0, 0.0, 0.0, w0, w0, 0.5, 0.0, 0.0),
                  _torque, 8000, 2.0)
        pos = max(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(tr, kin))
        wheel = max(max(abs(a[5] - b[5]), abs(a[6] - b[6])) for a, b in zip(tr, kin))
        errors.append((pos, wheel))
    assert math.hypot(kin[-1][0], kin[-1][1]) > 1.0            # it did drive
    assert 3.5 < errors[0][0] / errors[1][0] < 4.5, errors
    assert errors[1][0] < 2e-3 and errors[1][1] < 5e-3, errors


def test_the_force_never_exceeds_mu_n_and_opposes_the_sliding():
    rng = random.Random(3)
    for _ in range(20000):
        cp = ContactParams(shape_B=rng.uniform(0.5, 50.0), shape_C=rng.uniform(1.0, 1.999),
                           shape_E=rng.uniform(0.0, 1.0))
        scale = 10.0 ** rng.uniform(-6.0, 2.0)
        sx, sy = rng.gauss(0.0, scale), rng.gauss(0.0, scale)
        mu_n = rng.uniform(0.01, 200.0)
        fx, fy = tyre_force(sx, sy, rng.uniform(cp.regularisation_speed, 5.0), mu_n, cp)
        assert math.hypot(fx, fy) <= mu_n * (1.0 + 1e-14)
        assert fx * sx + fy * sy >= 0.0          # along the wheel-over-ground slip: dissipates


def test_the_curve_peaks_at_mu_n_and_falls_beyond():
    for shape in ((10.0, 1.9, 0.97), (5.0, 1.3, 0.0), (20.0, 1.65, 0.5)):
        k = peak_slip(*shape)
        assert magic_formula(k, *shape) == pytest.approx(1.0, abs=1e-12)
        assert magic_formula(0.9 * k, *shape) < 1.0 and magic_formula(1.1 * k, *shape) < 1.0
        assert magic_formula(5.0 * k, *shape) < magic_formula(2.0 * k, *shape)   # falling side


def test_a_held_torque_spins_the_wheels_on_ice_and_the_body_stays_within_mu_g():
    """On mu 0.03 a 20 N m torque breaks traction; Newton bounds the body's acceleration."""
    mu = 0.03
    cfg = plant_config({'traction.enabled': True, 'traction.mu': mu})
    plant = Plant(cfg, 0.01)
    share = cfg.params.traction.drive_load_fraction
    c = RB.a * RB.m_G / RB.m                 # centre of mass ahead of M
    spun_at = None
    for k in range(200):
        plant.tau = (20.0, 15.0)
        ev = plant.evaluate()
        chi, eta, om = plant.state[7:]
        a_x = ev.chi_dot - om * eta - c * om * om
        a_y = ev.eta_ddot + om * chi + c * ev.omega_dot
        assert math.hypot(a_x, a_y) <= mu * share * GRAVITY * (1.0 + 1e-9) <= mu * GRAVITY
        if k > 20:                            # sliding: the friction is close to its limit
            assert math.hypot(a_x, a_y) > 0.5 * mu * share * GRAVITY
        slip = min(RB.r * plant.state[5] - (chi + RB.b * om),
                   RB.r * plant.state[6] - (chi - RB.b * om))
        if spun_at is None and slip > 5.0:
            spun_at = plant.t
        assert plant.step((20.0, 15.0))
    assert spun_at is not None and spun_at < 2.0


def _kinetic_energy(state):
    """Body at G plus two wheels, each translating and turning: no use of RobotParams.I."""
    _, _, _, _, _, w_R, w_L, chi, eta, om = state
    body = 0.5 * RB.m_G * (chi ** 2 + (eta + RB.a * om) ** 2) + 0.5 * RB.I_G * om ** 2
    wheels = (0.5 * RB.m_W * ((chi + RB.b * om) ** 2 + (chi - RB.b * om) ** 2 + 2 * eta ** 2)
              + RB.I_D * om ** 2 + 0.5 * RB.I_W * (w_R ** 2 + w_L ** 2))
    return body + wheels


def _random_state(rng, spread=2.0):
    return (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi), 0.0, 0.0,
            rng.gauss(0, 5 * spread), rng.gauss(0, 5 * spread), rng.gauss(0, spread),
            rng.gauss(0, 0.3 * spread), rng.gauss(0, spread))


def test_friction_dissipates_the_kinetic_energy():
    """Without torque the energy rate is the contact forces' power on the sliding: <= 0."""
    rng = random.Random(11)
    cp = ContactParams(patch_enabled=True, patch_x=(-1.0, 1.5), patch_y=(-2.0, 0.5),
                       patch_edge_width=0.3, patch_mu=0.1)
    p = PlantParams(traction=cp)
    h = 1e-6
    for _ in range(500):
        s = _random_state(rng, rng.choice((0.01, 0.3, 3.0)))
        sd = derivative(0.0, s, (0.0, 0.0), p)
        ahead = tuple(a + h * d for a, d in zip(s, sd))
        back = tuple(a - h * d for a, d in zip(s, sd))
        rate = (_kinetic_energy(ahead) - _kinetic_energy(back)) / (2 * h)
        assert rate <= 1e-6 * (1.0 + _kinetic_energy(s)), (s, rate)
    for _ in range(3):                        # and along trajectories, step by step
        run = _run(p, _random_state(rng), lambda t: (0.0, 0.0), 500, 1.0)
        energy = [_kinetic_energy(s) for s in run]
        assert all(b <= a * (1.0 + 1e-12) for a, b in zip(energy, energy[1:]))
        assert energy[-1] < 0.99 * energy[0]   # the sliding's energy is gone (rolling stays)


def _mirror(s):
    x, y, psi, p_R, p_L, w_R, w_L, chi, eta, om = s
    return (x, -y, -psi, p_L, p_R, w_L, w_R, chi, -eta, -om)


def test_mirror_symmetry():
    """Swapping the wheels and mirroring pose, twist and floor mirrors the motion."""
    cp = ContactParams(patch_enabled=True, patch_x=(-1.0, 1.5), patch_y=(-2.0, 0.5),
                       patch_edge_width=0.3, patch_mu=0.1)
    mirrored = ContactParams(patch_enabled=True, patch_x=(-1.0, 1.5), patch_y=(-0.5, 2.0),
                             patch_edge_width=0.3, patch_mu=0.1)
    p, pm = PlantParams(traction=cp), PlantParams(traction=mirrored)
    rng = random.Random(5)
    for _ in range(300):
        s = _random_state(rng, rng.choice((0.05, 1.0)))
        tau = (rng.uniform(-20, 20), rng.uniform(-20, 20))
        ev = evaluate(0.0, s, tau, p)
        evm = evaluate(0.0, _mirror(s), (tau[1], tau[0]), pm)
        assert evm.state_dot == pytest.approx(_mirror(ev.state_dot), rel=1e-12, abs=1e-12)
        assert (evm.delta_dot_R, evm.delta_dot_L) == pytest.approx(
            (ev.delta_dot_L, ev.delta_dot_R), rel=1e-12, abs=1e-12)


def test_the_evaluation_reports_the_slip_and_twist_of_the_state():
    rng = random.Random(2)
    p = PlantParams(traction=ContactParams())
    for _ in range(100):
        s = _random_state(rng)
        ev = evaluate(0.0, s, (1.0, -2.0), p)
        chi, eta, om = s[7:]
        assert body_twist(0.0, s, p) == (chi, eta, om) == (ev.chi, ev.eta_dot, ev.omega)
        # ground speed of each contact = r w + delta_dot (DESIGN 2.2)
        assert RB.r * s[5] + ev.delta_dot_R == pytest.approx(chi + RB.b * om, abs=1e-12)
        assert RB.r * s[6] + ev.delta_dot_L == pytest.approx(chi - RB.b * om, abs=1e-12)
        assert (ev.chi_dot, ev.eta_ddot, ev.omega_dot) == ev.state_dot[7:]


def test_the_rate_bound_is_where_rk4_turns_unstable():
    """
    Near standstill the contact is linear: RK4 keeps it stable up to |lambda| h = 2.785.

    At 0.95 of the rate that limit implies, a small slip grows; at 1.05 of it, it decays. The
    validated rate (RK4_STEP_LIMIT = 2) lies above.
    """
    cp = ContactParams()
    k = cp.mu * wheel_load(RB, cp) * cp.shape_B * cp.shape_C / cp.regularisation_speed
    edge = k * slip_mobility(RB) / 2.785
    assert required_rate_hz(RB, cp) == pytest.approx(edge * 2.785 / 2.0)
    p = PlantParams(traction=cp)
    start = (0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.01, 0.0, 0.0, 0.0)   # a common-mode slip
    for factor, grows in ((0.95, True), (1.05, False)):
        end = _run(p, start, lambda t: (0.0, 0.0), edge * factor, 0.5)[-1]
        slip = abs(RB.r * end[5] - end[7])
        assert (slip > 1.5e-3) is grows, (factor, slip)


def test_the_configuration():
    cfg = plant_config({'traction.enabled': True, 'initial_velocity': [0.4, 0.5],
                        'initial_pose': [1.0, 2.0, 0.3]})
    w_R, w_L = (0.4 + RB.b * 0.5) / RB.r, (0.4 - RB.b * 0.5) / RB.r
    assert cfg.initial_state() == (1.0, 2.0, 0.3, 0.0, 0.0, w_R, w_L, 0.4, 0.0, 0.5)
    assert plant_config({}).params.traction is None
    assert cfg.params.traction == ContactParams()      # the table's defaults are the dataclass's
    assert plant_config({}).initial_state() == (0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for bad, match in (
            ({'slip.lateral_gain': 0.1}, r'plant\.traction\.enabled: .*slip\.lateral_gain'),
            ({'slip.exogenous.eta_amplitude': 0.1}, r'slip\.exogenous\.eta_amplitude'),
            ({'integration_rate_hz': 300.0}, r'plant\.integration_rate_hz: .* 384 Hz'),
            ({'traction.curve.B': 20.0}, r'plant\.integration_rate_hz: .* 768 Hz'),
            ({'traction.patch.enabled': True, 'traction.patch.y': [1.0, 0.0]},
             r'plant\.traction\.patch')):
        with pytest.raises(ValueError, match=match):
            plant_config({'traction.enabled': True, **bad})
    assert plant_config({'traction.enabled': True, 'traction.curve.B': 20.0,
                         'integration_rate_hz': 800.0}).params.traction.shape_B == 20.0


def test_the_slip_mobility_is_the_largest_eigenvalue_of_j_minv_jt():
    """Against numpy: the body's mass matrix at M and the wheels, the four slip velocities."""
    np = pytest.importorskip('numpy')
    rng = random.Random(4)
    for rb in [RB] + [RobotParams(m_G=rng.uniform(1, 50), m_W=rng.uniform(0, 5),
                                  I_G=rng.uniform(0.1, 10), I_W=rng.uniform(0.01, 1),
                                  I_D=rng.uniform(0, 0.5), a=rng.uniform(0, 0.5),
                                  b=rng.uniform(0.1, 0.6), r=rng.uniform(0.05, 0.4))
                      for _ in range(50)]:
        mga = rb.a * rb.m_G
        mass = np.diag([rb.m, rb.m, rb.I, rb.I_W, rb.I_W])
        mass[1, 2] = mass[2, 1] = mga
        jac = np.array([[1, 0, rb.b, -rb.r, 0], [1, 0, -rb.b, 0, -rb.r],
                        [0, 1, 0, 0, 0], [0, 1, 0, 0, 0]], dtype=float)
        top = np.linalg.eigvalsh(jac @ np.linalg.inv(mass) @ jac.T)[-1]
        assert slip_mobility(rb) == pytest.approx(top, rel=1e-12)


def test_the_plant_reports_a_ten_entry_state_as_it_reports_seven():
    """The ground-truth record and the closed loop's measurement read the same fields."""
    p = PlantParams(traction=ContactParams())
    s = (1.0, 2.0, 0.3, 4.0, 5.0, 3.0, 2.0, 0.4, -0.01, 0.2)
    ev = evaluate(0.5, s, (1.0, 2.0), p)
    truth = dict(zip(GROUND_TRUTH_FIELDS, ground_truth_values(0.5, s, ev, (1.0, 2.0))))
    pose_wheels = (truth['x'], truth['y'], truth['psi'], truth['w_R'], truth['w_L'])
    assert pose_wheels == (1.0, 2.0, 0.3, 3.0, 2.0)
    assert (truth['chi'], truth['eta_dot'], truth['omega']) == (0.4, -0.01, 0.2)
    assert truth['delta_dot_R'] == ev.delta_dot_R and truth['omega_dot'] == ev.omega_dot
    assert tuple(true_measurement(s, ev)) == (1.0, 2.0, 0.3, 0.4, -0.01, 0.2, 3.0, 2.0)
