"""
Every method the factory builds implements the TrackingController interface (DESIGN 7).

The Protocol's members are there with the Protocol's signatures; ``critic`` is a Critic exactly
for the methods with a critic, ``needs_true_disturbance`` exactly for the offline-only ones;
restart and set_params keep their contracts.
"""
import dataclasses
import inspect

import pytest

from wmr_adp_control.controllers.factory import make_controller
from wmr_adp_control.controllers.interface import ControllerStatus, TrackingController
from wmr_adp_control.controllers.params import (ControllerParams, CRITIC_METHODS, METHODS,
                                                OFFLINE_ONLY_METHODS)
from wmr_adp_control.critic import Critic

PROTOCOL_METHODS = ('step', 'reset', 'applied', 'restart', 'set_params')


@pytest.mark.parametrize('method', METHODS)
def test_each_method_implements_the_interface(method):
    params = ControllerParams(method=method)
    ctrl = make_controller(params)
    assert isinstance(ctrl, TrackingController)
    for name in PROTOCOL_METHODS:
        want = list(inspect.signature(getattr(TrackingController, name)).parameters)
        got = list(inspect.signature(getattr(type(ctrl), name)).parameters)
        assert got == want, (name, got, want)
    assert ctrl.params is params and isinstance(ctrl.status, ControllerStatus)
    assert (ctrl.critic is not None) == (method in CRITIC_METHODS)
    if ctrl.critic is not None:
        assert isinstance(ctrl.critic, Critic)
    assert ctrl.needs_true_disturbance == (method in OFFLINE_ONLY_METHODS)
    assert tuple(ctrl.true_disturbance) == (0.0, 0.0)


@pytest.mark.parametrize('method', METHODS)
def test_restart_and_set_params_keep_their_contracts(method):
    ctrl = make_controller(ControllerParams(method=method))
    ctrl.restart()
    if ctrl.critic is None:
        with pytest.raises(ValueError, match='no critic'):
            ctrl.restart([0.0] * 10)
    else:
        ctrl.restart([1.0] * 10)
        assert list(ctrl.critic.W) == [1.0] * 10
    other = next(m for m in METHODS if m != method)
    with pytest.raises(ValueError, match='cannot change'):
        ctrl.set_params(ControllerParams(method=other))
    faster = dataclasses.replace(ctrl.params, torque_limit=7.0)
    ctrl.set_params(faster)
    assert ctrl.params is faster
