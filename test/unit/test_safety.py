"""Learning safety (DESIGN 5.4): weight projection and the Lyapunov supervisor of the critic."""
import dataclasses

import numpy as np
import pytest

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.controllers.factory import make_controller

F = list(LOG_FIELDS)


def _run(source_root, alpha_scale, check_period, duration=20.0):
    sc = load_scenario(str(source_root / 'config' / 'wmr.yaml'))
    cp = sc.controller.params
    critic = dataclasses.replace(cp.critic, alpha_cl=cp.critic.alpha_cl * alpha_scale,
                                 alpha_c=cp.critic.alpha_c * alpha_scale)
    # The critic's own safeguard alone: the start-anywhere supervisor would also catch the
    # divergence (by handing over to the recovery law, DESIGN 14).
    ctrl = make_controller(dataclasses.replace(
        cp, critic=critic, safety_check_period_s=check_period,
        supervisor=dataclasses.replace(cp.supervisor, enabled=False)))
    log = run_closed_loop(sc, duration, controller=ctrl)['log']
    cp_err = np.hypot(log[:, F.index('x1_1')], log[:, F.index('x1_2')])
    return ctrl, cp_err


def test_nominal_learning_raises_no_event(source_root):
    ctrl, cp_err = _run(source_root, 1.0, 0.1)
    assert ctrl.status.unsafe_events == 0 and ctrl.critic.rate_scale == 1.0
    assert np.sqrt(np.mean(cp_err[-500:] ** 2)) < 0.003


def test_learning_rate_100x_too_large_stays_bounded_and_is_reported(source_root):
    """
    Learning rates 100x the default stay bounded: the supervisor steps in and reports it.

    alpha 100x the default: the value-iteration step diverges within a check period; the
    supervisor restores the last safe weights and halves the rates until learning is stable.
    Measured: 8 events, rate scale 1/256, transient max 0.55 m, then tracking as nominal.
    """
    ctrl, cp_err = _run(source_root, 100.0, 0.1)
    assert ctrl.status.unsafe_events >= 1
    assert ctrl.critic.rate_scale < 1.0
    assert np.all(np.isfinite(cp_err)) and cp_err.max() < 1.0
    assert np.sqrt(np.mean(cp_err[-500:] ** 2)) < 0.003
    assert np.linalg.norm(ctrl.critic.W) < 0.5 * ctrl.critic.params.weight_bound


def test_without_the_supervisor_the_same_rate_diverges(source_root):
    """The counterfactual that makes the test above meaningful."""
    ctrl, cp_err = _run(source_root, 100.0, 0.0)
    assert ctrl.status.unsafe_events == 0
    assert cp_err.max() > 1.0


@pytest.mark.parametrize('bound', [1.0, 30.0])
def test_projection_keeps_the_weights_in_the_ball(source_root, bound):
    sc = load_scenario(str(source_root / 'config' / 'wmr.yaml'),
                       [f'controller.critic.weight_bound={bound}',
                        'controller.critic.safety_check_period_s=0'])
    ctrl = make_controller(sc.controller.params)
    W = run_closed_loop(sc, 5.0, controller=ctrl)['weights']
    assert np.linalg.norm(W, axis=1).max() <= bound * (1 + 1e-12)
