"""
The MuJoCo plant (wmr_sim.mujoco_plant, DESIGN 24) against physics and the analytic model.

Oracles, none of them the plant's own code restated:

* no slip: on a high-friction floor, constant torques from rest for 3 s give the pose, yaw and
  wheel speeds of the analytic no-slip model (RK4 of wmr_sim.model) within measured bounds,
  and the gap shrinks as the contacts stiffen (it is the soft contact's, not a model's);
* energy: on a frictionless floor at zero torque the kinetic energy, computed here from Table 1
  and the engine's qpos/qvel (and checked against MuJoCo's own ``mj_energyVel``), is kept to
  the integrator's first-order error (halving with the time step; RK4 keeps it to 1e-7);
* slip: on a mu = 0.03 patch a torque far above what ``mu N`` transmits spins the wheels
  (slip from the wheel centre's velocity by ``mj_objectVelocity``), at the Coulomb rates of
  the ground speed and the wheel speed; the same torque on mu = 0.9 rolls; ``evaluate()``'s
  slip velocities agree with the independent figure;
* the scene: the compiled model carries Table 1 (masses, inertias, r, b; its mass matrix the
  paper's m and I), inertias MuJoCo refuses are refused first naming the key, and MuJoCo
  itself refuses exactly those (the check bypassed); a bad patch list names its key;
* the contract of wmr_sim.plant.Plant: steps land on ``k period``, real-time intervals add up,
  arming switches the disturbance torque on (and it acts with the model's sign), a non-finite
  torque or a fall off the floor halts keeping the last good state, ``evaluate()`` has no
  side effect;
* statics: at rest the driven wheels carry ``(2 m_W + m_G (1 - a / x_front)) / m`` of the
  weight, the front caster the rest.
"""
import math
import random

import mujoco
import numpy as np
import pytest

from wmr_sim.disturbance import disturbance_torque
from wmr_sim.integrator import integrate
from wmr_sim.interfaces import WHEEL_JOINTS
from wmr_sim.mujoco_plant import MujocoPlant
import wmr_sim.mujoco_scene as scene
from wmr_sim.paramspec import ConfigError
from wmr_sim.plant_config import plant_config
from wmr_sim.plants import make_plant

PERIOD = 0.01
# The time step and contact stiffness the bounds below were measured at (the defaults until the
# default step became 2.5 ms, 4 per period; the bounds hold there too: config/wmr.yaml runs).
ENGINE = {'mujoco.timestep_s': 0.002, 'mujoco.contact.time_constant_s': 0.005,
          'mujoco.integrator': 'implicitfast'}
HIGH_FRICTION = {**ENGINE, 'mujoco.floor.mu': 0.9, 'mujoco.patches.enabled': False}
FRICTIONLESS = {**ENGINE, 'mujoco.floor.mu': 0.0, 'mujoco.patches.enabled': False}


def _cfg(*sections, **keys):
    values = {}
    for s in sections:
        values.update(s)
    values.update({k.replace('__', '.'): v for k, v in keys.items()})
    return plant_config(values)


def _run(plant, tau, seconds):
    for _ in range(int(round(seconds / plant.period))):
        assert plant.step(tau), plant.halt_reason


# -- 1. no slip: the analytic model ------------------------------------------------------------
def _gap_to_no_slip(cfg, tau, seconds=3.0):
    """Run the MuJoCo plant and RK4 of the no-slip model; return their gaps and the model's."""
    plant = MujocoPlant(cfg, PERIOD)
    _run(plant, tau, seconds)
    p = cfg.params
    assert p.traction is None and not p.slip.patch_enabled           # the kinematic model...
    assert p.slip.ratio_R == p.slip.ratio_L == p.slip.lateral_gain == 0.0     # ...without slip
    model = integrate(0.0, cfg.initial_state(), tau, seconds, int(round(seconds * 500)), p)
    d = [a - b for a, b in zip(plant.state, model)]
    return (math.hypot(d[0], d[1]), abs(math.remainder(d[2], 2.0 * math.pi)),
            max(abs(d[5]), abs(d[6]))), model


@pytest.mark.parametrize('tau', [(2.0, 1.0), (1.0, 2.0), (1.5, 1.5), (0.5, -0.5)])
def test_on_high_friction_it_moves_as_the_no_slip_model(tau):
    """
    Constant torques from rest for 3 s on mu = 0.9: the analytic no-slip model's motion.

    Measured (MuJoCo 4.0.0, implicitfast, 2 ms step, 5 ms contact time constant), gap after 3 s
    in position of M / yaw / wheel speed:

    * (2, 1) and its mirror (1, 2): 1.61 mm, 1.10 mrad, 4.4e-3 rad/s;
    * (1.5, 1.5): 2.49 mm, 0, 1.7e-3 rad/s;
    * (0.5, -0.5) (turning on the spot): 0.06 mm, 1.06 mrad, 1.8e-3 rad/s.

    Bounds, about twice the worst: 5 mm, 2.5 mrad, 1e-2 rad/s. The motions are metres and
    radians (checked), so these are gaps of 1e-3 relative. The torques keep the lateral
    acceleration under a fifth of what the friction holds (chi omega <= 1.3 m/s^2).
    """
    cfg = _cfg(HIGH_FRICTION, initial_pose=[0.0, 0.0, 0.3])
    (pos, yaw, speed), model = _gap_to_no_slip(cfg, tau)
    # The robot went somewhere: metres or radians.
    assert math.hypot(model[0], model[1]) + abs(model[2] - 0.3) > 0.5, model
    assert pos < 5e-3
    assert yaw < 2.5e-3
    assert speed < 1e-2


def test_the_gap_to_the_no_slip_model_is_the_soft_contacts():
    """
    Stiffer contacts (0.5 ms step, 1 ms time constant) close the gap to the no-slip model.

    Measured for tau = (2, 1) over 3 s: position 1.61 -> 0.45 mm, yaw 1.10 -> 0.22 mrad, wheel
    speed 4.4e-3 -> 0.86e-3 rad/s, factors 3.6, 5.1 and 5.1. Bound: each falls by 2.5 or more.
    A model mismatch (a wrong inertia, a missing term) would stay as the contacts stiffen.
    """
    soft, _ = _gap_to_no_slip(_cfg(HIGH_FRICTION, initial_pose=[0.0, 0.0, 0.3]), (2.0, 1.0))
    stiff, _ = _gap_to_no_slip(_cfg(HIGH_FRICTION, initial_pose=[0.0, 0.0, 0.3], **{
        'mujoco.timestep_s': 0.0005, 'mujoco.contact.time_constant_s': 0.001}), (2.0, 1.0))
    for s, k in zip(soft, stiff):
        assert k < s / 2.5, (soft, stiff)


# -- 2. energy on a frictionless floor ----------------------------------------------------------
def _rotation(qw, qx, qy, qz):
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
        [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])


def _kinetic_energy(plant):
    """
    Kinetic energy [J] of the robot from Table 1 and the engine's qpos, qvel.

    The free joint's qvel is M's velocity in the world frame and the chassis' angular velocity
    in its own frame; the wheels turn on their hinges about the chassis' lateral axis. Chassis:
    m_G at G = (a, 0, com_height) in its frame, inertia (body_inertia, I_G); wheels: m_W at
    (0, -+b, 0), inertia (I_D, I_W, I_D) about (forward, spin, vertical), which a turn about
    the spin axis leaves as it is.
    """
    rb, mp = plant.params.robot, plant.cfg.mujoco
    q, v = plant.mj_data.qpos, plant.mj_data.qvel
    rot = _rotation(*q[3:7])
    v_m, w_b = v[0:3], v[3:6]

    def point_velocity(p):
        return v_m + rot @ np.cross(w_b, p)

    v_g = point_velocity(np.array([rb.a, 0.0, mp.com_height]))
    energy = 0.5 * rb.m_G * v_g @ v_g + 0.5 * w_b @ (
        np.array([mp.body_inertia[0], mp.body_inertia[1], rb.I_G]) * w_b)
    for side, spin in ((-1.0, v[6]), (1.0, v[7])):
        v_w = point_velocity(np.array([0.0, side * rb.b, 0.0]))
        w_w = w_b + np.array([0.0, spin, 0.0])
        energy += 0.5 * rb.m_W * v_w @ v_w + 0.5 * w_w @ (np.array([rb.I_D, rb.I_W, rb.I_D]) * w_w)
    return float(energy)


def _energy_drift(integrator, timestep, seconds=4.0):
    cfg = _cfg(FRICTIONLESS, initial_pose=[0.0, 0.0, 0.0], initial_velocity=[0.8, 0.6], **{
        'mujoco.integrator': integrator, 'mujoco.timestep_s': timestep})
    plant = MujocoPlant(cfg, PERIOD)
    e0, worst = _kinetic_energy(plant), 0.0
    for _ in range(int(round(seconds / PERIOD))):
        assert plant.step((0.0, 0.0))
        worst = max(worst, abs(_kinetic_energy(plant) / e0 - 1.0))
    return worst, plant


def test_the_kinetic_energy_computed_here_is_mujocos_and_the_papers():
    """
    At t = 0 (chi, omega) = (0.8 m/s, 0.6 rad/s), wheels rolling: three readings agree.

    ``1/2 m chi^2 + 1/2 I omega^2 + 1/2 I_W (w_R^2 + w_L^2)`` with the paper's ``m = m_G + 2
    m_W`` and ``I = I_G + m_G a^2 + 2 m_W b^2 + 2 I_D`` (planar, no slip), the 3-D sum above and
    MuJoCo's ``mj_energyVel`` (measured: equal to 1e-15 relative; bound 1e-12).
    """
    cfg = _cfg(FRICTIONLESS, initial_velocity=[0.8, 0.6])
    plant = MujocoPlant(cfg, PERIOD)
    rb = cfg.params.robot
    chi, omega = 0.8, 0.6
    m = rb.m_G + 2.0 * rb.m_W
    inertia = rb.I_G + rb.m_G * rb.a ** 2 + 2.0 * rb.m_W * rb.b ** 2 + 2.0 * rb.I_D
    w_r, w_l = (chi + rb.b * omega) / rb.r, (chi - rb.b * omega) / rb.r
    paper = 0.5 * m * chi ** 2 + 0.5 * inertia * omega ** 2 + 0.5 * rb.I_W * (w_r ** 2 + w_l ** 2)
    ours = _kinetic_energy(plant)
    model, d = plant.mj_model, plant.mj_data
    mujoco.mj_forward(model, d)
    mujoco.mj_energyVel(model, d)
    assert ours == pytest.approx(paper, rel=1e-12)
    assert ours == pytest.approx(float(d.energy[1]), rel=1e-12)
    # And after 1 s of free motion (a turned, translated robot), still MuJoCo's.
    _run(plant, (0.0, 0.0), 1.0)
    mujoco.mj_forward(model, d)
    mujoco.mj_energyVel(model, d)
    assert _kinetic_energy(plant) == pytest.approx(float(d.energy[1]), rel=1e-12)


def test_on_a_frictionless_floor_the_kinetic_energy_is_kept():
    """
    Zero torque, mu = 0, twist (0.8 m/s, 0.6 rad/s): 4 s, the energy's largest relative drift.

    Measured: implicitfast 1.149e-4 at a 2 ms step, 5.74e-5 at 1 ms (first order: the ratio is
    2.00, the integrator's error, not a loss); RK4 7.0e-8 at either. Bounds: 2.5e-4 at 2 ms,
    the ratio within [1.7, 2.3], RK4 1.5e-7. A contact that dissipates (the wheels' contact
    with three dimensions at MuJoCo's least friction 1e-5 gave -3.4e-4 at every step and
    integrator) fails all three.
    """
    coarse, plant = _energy_drift('implicitfast', 0.002)
    assert plant.state[2] > 2.0            # it turned and moved: the wheels spin freely
    assert coarse < 2.5e-4
    fine, _ = _energy_drift('implicitfast', 0.001)
    assert 1.7 < coarse / fine < 2.3
    rk4, _ = _energy_drift('RK4', 0.002)
    assert rk4 < 1.5e-7


# -- 3. slip on a low-friction patch ------------------------------------------------------------
def _wheel_slip(plant):
    """Slip velocities [m/s] from the wheel centres' velocity by MuJoCo, not by the plant."""
    m, d = plant.mj_model, plant.mj_data
    mujoco.mj_forward(m, d)
    x_axis = d.xmat[m.body('chassis').id].reshape(3, 3)[:, 0]
    heading = np.array([x_axis[0], x_axis[1], 0.0]) / math.hypot(x_axis[0], x_axis[1])
    res = np.zeros(6)
    out = []
    for name, w in (('right_wheel', plant.state[5]), ('left_wheel', plant.state[6])):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(name).id, res, 0)
        out.append(float(res[3:6] @ heading) - plant.params.robot.r * w)
    return out


TAU_SLIP = (3.0, 2.5)


def test_on_the_low_friction_patch_the_wheels_slip_at_coulombs_rates():
    """
    A torque of (3, 2.5) N m for 0.5 s from rest on the default patch (mu = 0.03).

    A wheel transmits at most ``r mu N = 0.15 x 0.03 x 59 = 0.26 N m``. Sliding, the floor
    pushes the robot with ``mu N_w``, ``N_w`` the wheels' load: the statics' ``m g (1 - x_c /
    x_f)`` (x_c = m_G a / m, x_f the front caster) plus ``(tau_R + tau_L) / x_f``, the motors'
    reaction lifting the caster. So ``chi = mu N_w t / m`` and ``w_i = (tau_i - r mu N_w / 2)
    t / I_W``. Measured: slip -1.92, -1.55 m/s; chi 0.9 % above Coulomb's, wheel speeds 0.26 %
    and 0.16 % below (sliding, MuJoCo's wheel contacts come and go). Bounds: slip beyond
    1 m/s, chi within 2 %, wheel speeds within 0.6 %; evaluate()'s slip the independent one's
    within 1e-6 m/s (measured 3.8e-7: the plant takes the vertical yaw rate and M's velocity,
    this the wheel centre's).
    """
    cfg = _cfg(ENGINE, initial_pose=[1.5, 0.0, 0.0])           # the default map and patch
    assert cfg.mujoco.patches == (scene.Patch(1.0, 3.0, -1.0, 1.0, 0.03),)
    plant = MujocoPlant(cfg, PERIOD)
    _run(plant, TAU_SLIP, 0.5)
    x_front = plant.state[0] + cfg.mujoco.caster_x[0] + cfg.mujoco.caster_radius
    assert 1.0 < plant.state[0] - cfg.params.robot.r and x_front < 3.0    # still on the patch
    slip = _wheel_slip(plant)
    assert all(s < -1.0 for s in slip), slip
    e = plant.evaluate()
    assert e.delta_dot_R == pytest.approx(slip[0], abs=1e-6)
    assert e.delta_dot_L == pytest.approx(slip[1], abs=1e-6)

    rb, mu, g, x_f = cfg.params.robot, 0.03, cfg.mujoco.gravity, cfg.mujoco.caster_x[0]
    m = rb.m_G + 2.0 * rb.m_W
    load = m * g * (1.0 - rb.m_G * rb.a / m / x_f) + sum(TAU_SLIP) / x_f
    t = plant.t
    assert e.chi == pytest.approx(mu * load * t / m, rel=0.02)
    for w, tau in zip(plant.state[5:7], TAU_SLIP):
        assert w == pytest.approx((tau - rb.r * mu * load / 2.0) * t / rb.I_W, rel=6e-3)


def test_on_high_friction_the_same_torque_rolls():
    """
    The same torque for 0.5 s from rest on mu = 0.9, off the patch: the wheels roll.

    Measured slip -3.5e-4 and -2.8e-4 m/s (the soft contact's creep) at 0.8 m/s; bound 7e-4
    m/s. evaluate() agrees with the independent slip to 1e-6 m/s (measured 2e-15).
    """
    cfg = _cfg(ENGINE, initial_pose=[-5.0, 0.0, 0.0])
    assert cfg.mujoco.friction_at(-5.0, 0.0) == 0.9
    plant = MujocoPlant(cfg, PERIOD)
    _run(plant, TAU_SLIP, 0.5)
    slip = _wheel_slip(plant)
    assert plant.evaluate().chi > 0.5
    assert all(abs(s) < 7e-4 for s in slip), slip
    e = plant.evaluate()
    assert e.delta_dot_R == pytest.approx(slip[0], abs=1e-6)
    assert e.delta_dot_L == pytest.approx(slip[1], abs=1e-6)


# -- 4. the scene -------------------------------------------------------------------------------
TABLE_1 = {'robot.m_G': 12.5, 'robot.m_W': 1.7, 'robot.I_G': 3.1, 'robot.I_W': 0.08,
           'robot.I_D': 0.045, 'robot.a': 0.15, 'robot.b': 0.27, 'robot.r': 0.11}


def test_the_compiled_model_carries_table_1():
    """Masses, inertias, G, r and b of a non-default robot, and its mass matrix at rest."""
    cfg = _cfg(ENGINE, TABLE_1, **{'mujoco.body_inertia': [2.2, 1.9], 'mujoco.com_height': 0.04})
    m = MujocoPlant(cfg, PERIOD).mj_model
    chassis, right, left = (m.body(n).id for n in ('chassis', 'right_wheel', 'left_wheel'))
    assert float(m.body_mass.sum()) == pytest.approx(12.5 + 2 * 1.7, rel=1e-12)
    assert mujoco.mj_getTotalmass(m) == pytest.approx(15.9, rel=1e-12)
    assert m.body_mass[chassis] == pytest.approx(12.5)
    assert m.body_mass[right] == m.body_mass[left] == pytest.approx(1.7)
    np.testing.assert_allclose(m.body_ipos[chassis], [0.15, 0.0, 0.04], atol=1e-12)
    np.testing.assert_allclose(m.body_inertia[chassis], [2.2, 1.9, 3.1], rtol=1e-12)
    for w, y in ((right, -0.27), (left, 0.27)):
        np.testing.assert_allclose(m.body_inertia[w], [0.045, 0.08, 0.045], rtol=1e-12)
        np.testing.assert_allclose(m.body_ipos[w], [0.0, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(m.body_pos[w], [0.0, y, 0.0], atol=1e-12)
        np.testing.assert_allclose(m.body_iquat[w], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    for name in ('right_wheel', 'left_wheel'):
        g = m.geom(name)
        assert int(g.type[0]) == mujoco.mjtGeom.mjGEOM_SPHERE and g.size[0] == pytest.approx(0.11)
    for joint in WHEEL_JOINTS:          # the wheel hinges: about the lateral axis
        np.testing.assert_allclose(m.jnt_axis[m.joint(joint).id], [0.0, 1.0, 0.0], atol=1e-12)
    # The mass matrix at the model's reference pose (upright, M at the origin): the total mass
    # for translation, the paper's I = I_G + m_G a^2 + 2 m_W b^2 + 2 I_D about the vertical
    # through M, m_G a coupling the lateral speed and the yaw rate, I_W on each hinge.
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    assert full[0, 0] == full[1, 1] == full[2, 2] == pytest.approx(15.9, rel=1e-12)
    paper_i = 3.1 + 12.5 * 0.15 ** 2 + 2 * 1.7 * 0.27 ** 2 + 2 * 0.045
    assert full[5, 5] == pytest.approx(paper_i, rel=1e-12)
    assert full[1, 5] == pytest.approx(12.5 * 0.15, rel=1e-12)
    assert full[6, 6] == full[7, 7] == pytest.approx(0.08, rel=1e-12)
    # At rest M stands at the wheel radius, less the contacts' give (measured 1.5e-5 m).
    plant = MujocoPlant(cfg, PERIOD)
    assert plant.mj_data.qpos[2] == pytest.approx(0.11, abs=5e-4)


def test_a_payload_is_a_flat_body_on_the_chassis():
    """
    A payload adds mass at G and a vertical moment; flat, half of it about each other axis.

    The default chassis (2.5, 2.5, I_G 4) with the 1.2 kg m^2 payload of the payload scenarios
    would break the rigid-body rule (5.2 > 2.5 + 2.5); as a flat slab (I_zz = I_xx + I_yy) it
    is (3.1, 3.1, 5.2), which MuJoCo accepts.
    """
    cfg = _cfg(ENGINE, **{'payload.mass': 3.0, 'payload.inertia': 1.2})
    m = MujocoPlant(cfg, PERIOD).mj_model
    chassis = m.body('chassis').id
    assert m.body_mass[chassis] == pytest.approx(13.0, rel=1e-12)
    np.testing.assert_allclose(m.body_inertia[chassis], [3.1, 3.1, 5.2], rtol=1e-12)


@pytest.mark.parametrize('values, key', [
    ({'robot.I_D': 0.01, 'robot.I_W': 0.1}, 'plant.robot.I_D'),          # 2 I_D < I_W
    ({'robot.I_D': 0.0}, 'plant.robot.I_D'),
    ({'mujoco.body_inertia': [1.0, 1.0], 'robot.I_G': 4.0}, 'plant.mujoco.body_inertia'),
    ({'mujoco.body_inertia': [8.0, 2.5], 'robot.I_G': 4.0}, 'plant.mujoco.body_inertia'),
])
def test_inertias_mujoco_refuses_are_refused_naming_the_key(values, key):
    cfg = _cfg(ENGINE, values)
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        make_plant('mujoco', cfg, PERIOD)


def _mujoco_accepts(cfg, monkeypatch):
    """Compile the scene's raw MJCF with our check bypassed: MuJoCo's own verdict."""
    with monkeypatch.context() as mp:
        mp.setattr(scene, 'check_inertia', lambda robot, params: None)
        xml = scene.scene_mjcf(cfg.params.robot, cfg.mujoco, cfg.max_effort)
    try:
        mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        assert 'inertia' in str(exc)
        return False
    return True


def _we_accept(cfg):
    try:
        scene.check_inertia(cfg.params.robot, cfg.mujoco)
    except ConfigError:
        return False
    return True


def test_mujoco_itself_refuses_the_inertias_we_refuse(monkeypatch):
    """
    The check matches MuJoCo's rule on 60 random inertias and the cases above.

    Log-uniform draws of (I_D, I_W, body_inertia, I_G) over two decades, some accepted and
    some refused; draws within 1e-6 relative of the rule's boundary are skipped (MuJoCo's
    tolerance there is its own). The defaults sit on the wheel's boundary (2 I_D = I_W, a thin
    disk) and both accept them.
    """
    rnd = random.Random(24)
    verdicts = set()
    assert _we_accept(_cfg(ENGINE)) and _mujoco_accepts(_cfg(ENGINE), monkeypatch)
    for case in ({'robot.I_D': 0.01, 'robot.I_W': 0.1},
                 {'mujoco.body_inertia': [1.0, 1.0], 'robot.I_G': 4.0}):
        cfg = _cfg(ENGINE, case)
        assert not _we_accept(cfg) and not _mujoco_accepts(cfg, monkeypatch)
    for _ in range(60):
        i_d, i_w, i_x, i_y, i_g = (10.0 ** rnd.uniform(-2.0, 0.0) for _ in range(5))
        triples = ((i_d, i_w, i_d), (i_x, i_y, i_g))
        if any(abs(a + b - c) < 1e-6 * c for t in triples for a, b, c in
               ((t[0], t[1], t[2]), (t[0], t[2], t[1]), (t[1], t[2], t[0]))):
            continue
        cfg = _cfg(ENGINE, {'robot.I_D': i_d, 'robot.I_W': i_w, 'robot.I_G': i_g,
                            'mujoco.body_inertia': [i_x, i_y]})
        ours = _we_accept(cfg)
        assert ours == _mujoco_accepts(cfg, monkeypatch), (i_d, i_w, i_x, i_y, i_g)
        verdicts.add(ours)
    assert verdicts == {True, False}


@pytest.mark.parametrize('rectangles', [[1.0, 3.0, -1.0, 1.0], [1.0, 3.0, -1.0, 1.0, 0.03, 5.0]])
def test_a_patch_list_not_of_fives_names_its_key(rectangles):
    with pytest.raises(ConfigError, match=r'plant\.mujoco\.patches\.rectangles'):
        _cfg(ENGINE, {'mujoco.patches.rectangles': rectangles})


# -- 6. Plant's contract ------------------------------------------------------------------------
def test_lockstep_steps_land_on_k_periods():
    """A period of 12.5 ms on a 2 ms step: 7 engine steps of 1.786 ms, the engine's clock too."""
    period = 0.0125
    plant = MujocoPlant(_cfg(ENGINE), period)
    assert plant.substeps == 7 and plant.mj_model.opt.timestep <= 0.002
    assert plant.substeps * plant.mj_model.opt.timestep == pytest.approx(period, rel=1e-14)
    for k in range(1, 41):
        assert plant.step((0.5, 0.4))
        assert plant.k == k and plant.t == k * period
        assert plant.mj_data.time == pytest.approx(k * period, abs=1e-12)


def test_real_time_intervals_accumulate_and_run_the_whole_steps_that_fit():
    """Intervals of any length add up in t; the engine runs the steps that fit, bit for bit."""
    cfg = _cfg(ENGINE)
    plant, lockstep = MujocoPlant(cfg, PERIOD), MujocoPlant(cfg, PERIOD)
    h = plant.mj_model.opt.timestep
    t = 0.0
    for dt in (0.003, 0.0071, 0.0004, 0.0125, 0.0019, 0.0251):
        assert plant.advance((0.8, 0.6), dt)
        t += dt
        assert plant.t == t
        assert t - h - 1e-12 < plant.mj_data.time <= t + 1e-12      # the whole steps in t
    assert t == pytest.approx(0.05)
    for _ in range(5):
        assert lockstep.step((0.8, 0.6))
    assert plant.state == lockstep.state         # the same 25 engine steps, the same torque


DISTURBED = {'disturbance.constant': [0.4, -0.3], 'disturbance.sinusoid.amplitude': [0.5, 0.2],
             'disturbance.sinusoid.frequency_hz': 1.3, 'disturbance.sinusoid.phase': [0.2, 1.0]}


def test_before_arming_no_disturbance_and_after_it_the_profile():
    cfg = _cfg(ENGINE, DISTURBED)
    plant, calm = MujocoPlant(cfg, PERIOD), MujocoPlant(_cfg(ENGINE), PERIOD)
    assert all(v != 0.0 for v in disturbance_torque(0.1, cfg.params.disturbance))
    for _ in range(10):
        assert plant.step((1.0, 0.7)) and calm.step((1.0, 0.7))
        e = plant.evaluate()
        assert e.tau_d_R == 0.0 and e.tau_d_L == 0.0
    assert plant.state == calm.state             # not armed: as a plant without disturbance
    assert plant.arm() and not plant.arm() and plant.armed_at == plant.t
    for _ in range(10):
        assert plant.step((1.0, 0.7))
        e = plant.evaluate()
        want = disturbance_torque(plant.t, cfg.params.disturbance)
        assert (e.tau_d_R, e.tau_d_L) == pytest.approx(want, abs=1e-9)
    assert plant.state != calm.state


def test_the_disturbance_acts_against_the_torque_as_in_the_model():
    """
    ``Mbar v_dot + ... + tau_d = tau``: armed, a constant tau_d equal to tau holds it at rest.

    Measured over 0.5 s: the wheel speeds stay under 1e-11 rad/s armed, reach 1.6 and 1.3
    rad/s not armed. Bounds: 1e-6 rad/s, 0.5 rad/s.
    """
    cfg = _cfg(ENGINE, {'disturbance.constant': [1.0, 0.5]})
    for armed in (True, False):
        plant = MujocoPlant(cfg, PERIOD)
        if armed:
            plant.arm()
        _run(plant, (1.0, 0.5), 0.5)
        speeds = [abs(w) for w in plant.state[5:7]]
        assert all(w < 1e-6 for w in speeds) if armed else all(w > 0.5 for w in speeds)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_a_non_finite_torque_halts_keeping_the_last_good_state(bad):
    plant = MujocoPlant(_cfg(ENGINE), PERIOD)
    _run(plant, (1.0, 1.0), 0.05)
    good = plant.state
    assert not plant.step((bad, 0.5))
    assert plant.halted and 'non-finite' in plant.halt_reason
    assert plant.state == good
    assert not plant.step((1.0, 1.0)) and not plant.advance((1.0, 1.0), 0.01)
    assert plant.state == good


def test_falling_off_the_floor_halts_keeping_the_last_good_state():
    """A 2 x 2 m floor, driving straight at 2 N m a wheel: over the edge in about 1.4 s."""
    cfg = _cfg(ENGINE, {'mujoco.floor.extent': [-1.0, 1.0, -1.0, 1.0],
                        'mujoco.patches.enabled': False}, initial_pose=[0.0, 0.0, 0.0])
    plant = MujocoPlant(cfg, PERIOD)
    for _ in range(300):
        good = plant.state
        if not plant.step((2.0, 2.0)):
            break
    assert plant.halted and 'fell off the floor' in plant.halt_reason
    assert plant.state == good and all(map(math.isfinite, good))
    assert 0.5 < good[0] < 1.5                   # it went at the edge x = 1 m
    assert not plant.step((0.0, 0.0)) and plant.state == good


@pytest.mark.parametrize('integrator', ['implicitfast', 'Euler', 'implicit', 'RK4'])
@pytest.mark.parametrize('timestep', [0.002, 0.0025])
def test_evaluate_has_no_side_effect_on_the_trajectory(integrator, timestep):
    """Evaluations between steps (at other torques, armed, disturbed) change no bit."""
    cfg = _cfg(ENGINE, DISTURBED, initial_velocity=[0.3, 0.2],
               **{'mujoco.integrator': integrator, 'mujoco.timestep_s': timestep})
    quiet, probed = MujocoPlant(cfg, PERIOD), MujocoPlant(cfg, PERIOD)
    for k in range(30):
        tau = (1.0 + 0.1 * math.sin(k), 0.8 - 0.1 * math.cos(k))
        if k == 10:
            quiet.arm()
            probed.arm()
        probed.evaluate()
        probed.evaluate((5.0, -5.0))
        probed.evaluate()
        assert quiet.step(tau) and probed.step(tau)
        probed.evaluate((-3.0, 2.0))
        if k % 7 == 0:
            probed.advance(tau, 0.0)              # no time: no engine step either
        assert probed.state == quiet.state
    assert np.array_equal(probed.mj_data.qpos, quiet.mj_data.qpos)
    assert np.array_equal(probed.mj_data.qvel, quiet.mj_data.qvel)


def test_evaluate_at_a_second_torque_is_a_fresh_evaluation():
    """The re-evaluation of the acceleration stage only equals a full one on a twin."""
    cfg = _cfg(ENGINE, DISTURBED, initial_velocity=[0.3, 0.2])
    a, b = MujocoPlant(cfg, PERIOD), MujocoPlant(cfg, PERIOD)
    for p in (a, b):
        p.arm()
        _run(p, (1.0, 0.5), 0.1)
    a.evaluate((4.0, 1.0))
    assert a.evaluate((-2.0, 3.0)) == b.evaluate((-2.0, 3.0))
    assert a.evaluate() == b.evaluate()
    # The torque shows in the wheel accelerations: 6 N m more on the right.
    assert a.evaluate((4.0, 1.0)).state_dot[5] > a.evaluate((-2.0, 1.0)).state_dot[5] + 1.0


# -- 7. statics: the wheels' share of the weight ------------------------------------------------
@pytest.mark.parametrize('a', [0.2, 0.0, 0.35])
def test_at_rest_the_wheels_carry_the_statics_share(a):
    """
    The wheel contacts' normal forces over m g against ``(2 m_W + m_G (1 - a / x_f)) / m``.

    x_f = 0.714 m is the front caster, the rear one clear of the floor. Measured: 0.79992030
    against 0.79991997 at the default a = 0.2 (3.4e-7), 1.7e-7 at a = 0.35, 7e-10 at a = 0;
    all the contacts together 1 - 3e-10 of the weight. Bound: 1e-6 for both.
    """
    cfg = _cfg(ENGINE, {'robot.a': a})
    plant = MujocoPlant(cfg, PERIOD)
    m, d = plant.mj_model, plant.mj_data
    mujoco.mj_forward(m, d)
    wheels = {m.geom('right_wheel').id, m.geom('left_wheel').id}
    force = np.zeros(6)
    on_wheels = total = 0.0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        total += force[0]
        if wheels & {int(d.contact[i].geom[0]), int(d.contact[i].geom[1])}:
            on_wheels += force[0]
    rb = cfg.params.robot
    weight = (rb.m_G + 2.0 * rb.m_W) * cfg.mujoco.gravity
    share = (2.0 * rb.m_W + rb.m_G * (1.0 - rb.a / cfg.mujoco.caster_x[0])) / (
        rb.m_G + 2.0 * rb.m_W)
    assert on_wheels / weight == pytest.approx(share, abs=1e-6)
    assert total / weight == pytest.approx(1.0, abs=1e-6)
    if a == 0.2:
        assert share == pytest.approx(0.8, abs=1e-3)     # the traction model's 0.8 (DESIGN 2.6)


@pytest.mark.parametrize('engine', ['analytic', 'mujoco'])
def test_both_plants_have_the_contract_the_node_and_the_loop_use(engine):
    """Every attribute and method of wmr_sim.plants.SimulatedPlant, with its declared type."""
    import typing

    from wmr_sim.plants import SimulatedPlant

    plant = make_plant(engine, _cfg(ENGINE), PERIOD)
    hints = typing.get_type_hints(SimulatedPlant)
    for name in hints:
        assert hasattr(plant, name), name
    for name in ('arm', 'step', 'advance', 'evaluate'):
        assert callable(getattr(plant, name)), name
    assert len(plant.state) == 7 and plant.k == 0 and plant.t == 0.0
    assert isinstance(plant.halt_reason, str) and plant.halted is False
    ev = plant.evaluate((0.1, 0.1))
    assert len(ev.state_dot) == 7 and plant.armed is False and plant.arm() and plant.armed
