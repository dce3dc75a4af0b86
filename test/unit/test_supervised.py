"""
The supervised controller in the closed loop (DESIGN 14.3, 14.4).

Oracles: the bare law (the default start never leaves it), the critic's weights (frozen outside
the local region and while a wheel spins), the torque limit (the observer's compensation), and
the counterfactual of a hand-over without the blend.
"""
import numpy as np
import pytest

from wmr_adp_control.closed_loop import closed_loop_steps
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller, make_law
from wmr_adp_control.controllers.interface import Measurement
from wmr_adp_control.supervisor import BLEND, RECOVER, TRACK
from wmr_adp_control.tracking import model_terms
from wmr_adp_control.trajectories import Reference


def _scenario(source_root, *overrides):
    return load_scenario(str(source_root / 'config' / 'wmr.yaml'),
                         ['plant.integration_rate_hz=100.0', *overrides])


def test_the_default_start_runs_the_bare_law_bit_for_bit(source_root):
    sc = _scenario(source_root)
    bare = [s.tau for s in closed_loop_steps(sc, make_law(sc.controller.params), 10.0)]
    ctrl = make_controller(sc.controller.params)
    modes = set()
    supervised = []
    for s in closed_loop_steps(sc, ctrl, 10.0):
        supervised.append(s.tau)
        modes.add(ctrl.status.mode)
    assert modes == {TRACK}
    assert supervised == bare


FAR = ('plant.initial_pose=[1.5, -0.5, 2.5]', 'plant.initial_velocity=[-0.8, 0.7]')


def _far_run(source_root, *overrides, duration=20.0):
    sc = _scenario(source_root, *FAR, *overrides)
    ctrl = make_controller(sc.controller.params)
    rows = []
    for s in closed_loop_steps(sc, ctrl, duration):
        rows.append((ctrl.status.mode, s.tau, list(ctrl.critic.W)))
    return ctrl, rows


def test_a_far_start_recovers_hands_over_once_and_learns_only_locally(source_root):
    ctrl, rows = _far_run(source_root)
    modes = [m for m, _, _ in rows]
    assert modes[0] == RECOVER and modes[-1] == TRACK
    assert ctrl.status.handovers == 1 and ctrl.status.fallbacks == 0
    first_local = modes.index(BLEND)
    # Recovery: the critic is not stepped, its weights stay the initial ones (zero).
    assert first_local > 100 and all(w == [0.0] * 10 for _, _, w in rows[:first_local])
    assert rows[-1][2] != [0.0] * 10                     # it learned once local


def _largest_jump(rows, at):
    return max(max(abs(rows[k][1][0] - rows[k - 1][1][0]), abs(rows[k][1][1] - rows[k - 1][1][1]))
               for k in range(at, at + 60))


def test_the_blend_makes_the_hand_over_bumpless(source_root):
    """Against the counterfactual: the same hand-over without a blend steps the torque."""
    _, rows = _far_run(source_root)
    at = [m for m, _, _ in rows].index(BLEND)
    blended = _largest_jump(rows, at)
    _, rows0 = _far_run(source_root, 'controller.supervisor.blend_s=0.0')
    at0 = next(k for k in range(1, len(rows0))
               if rows0[k][0] == TRACK and rows0[k - 1][0] == RECOVER)
    switched = _largest_jump(rows0, at0)
    assert blended < 0.5 * switched, (blended, switched)


def _spinning_measurement(slip):
    # Body at 0.5 m/s straight on; both wheels turn faster than the ground by `slip` [m/s].
    r = 0.15
    return Measurement(0.0, -2.0, 0.0, 0.5, 0.0, 0.0, (0.5 + slip) / r, (0.5 + slip) / r)


def test_a_spinning_wheel_holds_the_critic_and_the_observer(source_root):
    sc = _scenario(source_root)
    ctrl = make_controller(sc.controller.params)
    ref = Reference(0.0, -2.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(50):                                   # rolling: the law learns, estimates
        ctrl.step(0.01 * k, _spinning_measurement(0.0)._replace(x=0.005 * k), ref._replace(
            x=0.005 * k + 0.01))
    W, d_hat = list(ctrl.critic.W), ctrl.status.d_hat
    assert not ctrl.status.traction_limited
    for k in range(50, 80):                               # spinning (2 m/s of slip)
        ctrl.step(0.01 * k, _spinning_measurement(2.0)._replace(x=0.005 * k), ref._replace(
            x=0.005 * k + 0.01))
        assert ctrl.status.traction_limited
        assert list(ctrl.critic.W) == W and ctrl.status.d_hat == d_hat


def test_the_observer_compensation_never_exceeds_the_actuators(source_root):
    """A disturbance beyond the actuators: the estimate saturates at the torque it implies."""
    sc = _scenario(source_root, 'plant.disturbance.constant=[60.0, -60.0]')
    cp = sc.controller.params
    law = make_law(cp)
    worst = 0.0
    for s in closed_loop_steps(sc, law, 3.0):
        st = law.status
        n_inv = np.asarray(model_terms(st.e1, st.e2, s.meas.omega, cp.tracking).N_inv)
        worst = max(worst, float(np.abs(n_inv.reshape(2, 2) @ np.asarray(st.d_hat)).max()))
    assert worst == pytest.approx(cp.torque_limit, rel=1e-9)


def test_restart_decides_the_mode_afresh(source_root):
    """After restart a state inside R_in is handed to the local law at once, without a dwell."""
    ctrl, _ = _far_run(source_root, duration=0.5)
    assert ctrl.status.mode == RECOVER
    ctrl.restart()
    sc = _scenario(source_root)
    on_start = Measurement(*sc.plant.initial_pose, 0.0, 0.0, 0.0, 0.0, 0.0)
    ref = Reference(0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ctrl.step(0.0, on_start, ref)
    assert ctrl.status.mode == TRACK          # a machine not reset would still need its dwell
