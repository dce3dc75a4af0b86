"""
The plant's arming (wmr_sim.plant.Plant.arm, DESIGN 2.4, 8.4) against the model it gates.

Oracles, on a plant with every exogenous input on (constant, step, sinusoid and noise torque,
longitudinal and lateral exogenous slip) and the floor's own slip (ratio, timed patch, skid):

* not armed, it moves exactly (bit for bit) as the integrator on a parameter set written here
  by hand without those inputs, in real-time intervals and in lockstep steps;
* not armed and at rest under zero torque, its state does not change at all, where an armed
  one is pushed away; also on the friction-limited tyres (DESIGN 2.6, 10-entry state);
* armed at ``t_a``, its next interval is the integrator on the full parameters from ``t_a``
  (the profiles in the plant's own time), not from 0; ``armed_at`` is ``t_a``;
* the offline closed loop commands from step 0, so its plant is armed from ``t = 0``.
"""
import dataclasses

import pytest

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.integrator import integrate
from wmr_sim.model import PlantParams
from wmr_sim.plant import Plant, without_exogenous
from wmr_sim.plant_config import plant_config
from wmr_sim.slip import SlipParams

PERIOD = 0.01
# Every input that acts on the robot from outside, and a floor that slips.
PUSHED = {
    'disturbance.constant': [0.3, -0.2], 'disturbance.step.time_s': 0.05,
    'disturbance.step.value': [0.5, 0.4], 'disturbance.sinusoid.amplitude': [1.0, 0.8],
    'disturbance.sinusoid.frequency_hz': 0.7, 'disturbance.sinusoid.phase': [0.3, 1.1],
    'disturbance.noise.rms': 0.2, 'disturbance.noise.seed': 3,
    'slip.exogenous.delta_amplitude': [0.02, 0.01], 'slip.exogenous.delta_frequency_hz': 1.3,
    'slip.exogenous.delta_phase': [0.4, 0.9], 'slip.exogenous.eta_amplitude': 0.015,
    'slip.exogenous.eta_frequency_hz': 0.9, 'slip.exogenous.eta_phase': 0.2,
    'slip.ratio': [0.1, 0.05], 'slip.lateral_gain': 0.1, 'slip.patch.enabled': True,
    'slip.patch.x': [-1.0, 1.0], 'slip.patch.y': [-3.0, -1.0], 'slip.patch.ratio': 0.3,
    'slip.patch.lateral_gain': 0.2, 'slip.patch.active_from_s': 0.02,
    'slip.patch.time_ramp_s': 0.05,
}


def _cfg(**extra):
    return plant_config({**PUSHED, **extra})


def _by_hand(p: PlantParams) -> PlantParams:
    """Write out the same robot and floor without any exogenous input."""
    s = p.slip
    floor = SlipParams(
        ratio_R=s.ratio_R, ratio_L=s.ratio_L, patch_enabled=s.patch_enabled,
        patch_x=s.patch_x, patch_y=s.patch_y, patch_edge_width=s.patch_edge_width,
        patch_ratio=s.patch_ratio, patch_lateral_gain=s.patch_lateral_gain,
        patch_active_from_s=s.patch_active_from_s, patch_active_until_s=s.patch_active_until_s,
        patch_time_ramp_s=s.patch_time_ramp_s, lateral_gain=s.lateral_gain)
    return PlantParams(robot=p.robot, slip=floor, disturbance=DisturbanceParams())


def test_the_configuration_pushes_the_robot():
    """The inputs above are all on: without them the tests below would prove nothing."""
    p = _cfg().params
    assert all(v != 0.0 for v in disturbance_torque(0.3, p.disturbance))
    assert p.slip.exo_delta_amplitude != (0.0, 0.0) and p.slip.exo_eta_amplitude != 0.0
    assert without_exogenous(p) == _by_hand(p) and without_exogenous(p) != p


def test_not_armed_it_moves_exactly_as_the_model_without_exogenous_inputs():
    cfg = _cfg(initial_velocity=[0.4, 0.5])   # rolling: the floor's slip acts
    free = _by_hand(cfg.params)
    plant = Plant(cfg, PERIOD)
    t, state = 0.0, cfg.initial_state()
    for dt in (0.004, 0.013, 0.01, 0.0271, 0.002):       # real-time intervals, zero torque
        assert plant.advance((0.0, 0.0), dt)
        state = integrate(t, state, (0.0, 0.0), dt, cfg.substeps(dt), free)
        t += dt
        assert plant.state == state and plant.t == t
    assert not plant.armed and plant.armed_at is None
    assert plant.evaluate().tau_d_R == plant.evaluate().tau_d_L == 0.0
    # Lockstep steps of a plant nobody armed: the same.
    step = Plant(cfg, PERIOD)
    state = cfg.initial_state()
    for k in range(5):
        assert step.step((0.0, 0.0))
        state = integrate(k * PERIOD, state, (0.0, 0.0), PERIOD, step.substeps, free)
        assert step.state == state
    # The full model moves it elsewhere.
    pushed = integrate(0.0, cfg.initial_state(), (0.0, 0.0), 5 * PERIOD, 25, cfg.params)
    assert abs(pushed[0] - state[0]) + abs(pushed[1] - state[1]) > 1e-6


def test_not_armed_at_rest_under_zero_torque_it_does_not_move():
    cfg = _cfg()
    idle, armed = Plant(cfg, PERIOD), Plant(cfg, PERIOD)
    armed.arm()
    for _ in range(200):                                  # 2 s
        assert idle.advance((0.0, 0.0), PERIOD) and armed.advance((0.0, 0.0), PERIOD)
    assert idle.state == cfg.initial_state()              # bit for bit
    x0, y0, psi0 = cfg.initial_pose
    moved = abs(armed.state[0] - x0) + abs(armed.state[1] - y0) + abs(armed.state[2] - psi0)
    assert moved > 1e-3


def test_not_armed_on_tyres_at_rest_it_does_not_move():
    cfg = plant_config({k: v for k, v in PUSHED.items() if k.startswith('disturbance.')}
                       | {'traction.enabled': True})
    assert cfg.params.traction is not None and len(cfg.initial_state()) == 10
    idle, armed = Plant(cfg, PERIOD), Plant(cfg, PERIOD)
    armed.arm()
    for _ in range(100):
        assert idle.advance((0.0, 0.0), PERIOD) and armed.advance((0.0, 0.0), PERIOD)
    assert idle.state == cfg.initial_state()
    assert max(abs(a - b) for a, b in zip(armed.state, cfg.initial_state())) > 1e-3


@pytest.mark.parametrize('t_a', [0.0, 0.37])
def test_arming_switches_the_inputs_on_at_the_plants_own_time(t_a):
    cfg = _cfg(initial_velocity=[0.3, -0.2])
    plant = Plant(cfg, PERIOD)
    if t_a:
        assert plant.advance((0.0, 0.0), t_a)
    s_a = plant.state
    assert plant.arm() is True and plant.armed and plant.armed_at == t_a
    assert plant.arm() is False and plant.armed_at == t_a    # once
    ev = plant.evaluate()
    assert (ev.tau_d_R, ev.tau_d_L) == disturbance_torque(t_a, cfg.params.disturbance)
    tau, dt = (0.8, -0.5), 0.02
    assert plant.advance(tau, dt)
    assert plant.state == integrate(t_a, s_a, tau, dt, cfg.substeps(dt), cfg.params)
    if t_a:     # not the profiles restarted at the arming instant
        shifted = integrate(0.0, s_a, tau, dt, cfg.substeps(dt), cfg.params)
        assert abs(shifted[5] - plant.state[5]) > 1e-6


def test_a_lockstep_step_after_arming_uses_the_full_model():
    cfg = _cfg()
    plant = Plant(cfg, PERIOD)
    assert plant.step((0.0, 0.0))                         # step 0 not armed
    plant.arm()
    s1 = plant.state
    assert plant.armed_at == PERIOD
    assert plant.step((1.0, 1.0))
    assert plant.state == integrate(PERIOD, s1, (1.0, 1.0), PERIOD, plant.substeps, cfg.params)


def test_the_offline_closed_loop_plant_is_armed_from_step_0():
    from wmr_adp_control.closed_loop import closed_loop_steps
    from wmr_adp_control.config import load_scenario

    sc = load_scenario(None, [])
    sc = dataclasses.replace(sc, plant=_cfg(initial_pose=list(sc.plant.initial_pose)))
    ctrl_steps = closed_loop_steps(sc, _Zero(), duration=3 * PERIOD)
    first = next(ctrl_steps)
    second = next(ctrl_steps)
    assert first.ev.tau_d_R == disturbance_torque(0.0, sc.plant.params.disturbance)[0]
    assert second.state == integrate(0.0, first.state, first.tau, PERIOD,
                                     sc.plant.substeps(PERIOD), sc.plant.params)


class _Zero:
    """A controller that commands zero torque (enough for the loop's plant)."""

    needs_true_disturbance = False
    measurement_noise = None      # set by the loop (the Protocol's attribute)

    def step(self, t, meas, ref):
        return (0.0, 0.0)
