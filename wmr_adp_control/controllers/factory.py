"""The controller object for a method name (DESIGN 7)."""
from __future__ import annotations

from typing import Callable, Dict

from wmr_adp_control.controllers.baselines import (BacksteppingController, FeedbackLinearisingPD,
                                                   PidController)
from wmr_adp_control.controllers.dob_adp import DobAdpController
from wmr_adp_control.controllers.interface import TrackingController
from wmr_adp_control.controllers.params import (ControllerParams, METHODS,
                                                TRACTION_AWARE_METHODS)
from wmr_adp_control.controllers.supervised import SupervisedController

__all__ = ['make_controller', 'make_law']

_BUILDERS: Dict[str, Callable[[ControllerParams], TrackingController]] = {
    'dob_adp': DobAdpController,
    'dob_adp_traction': DobAdpController,
    'adp': lambda p: DobAdpController(p, use_observer=False),
    'oracle': lambda p: DobAdpController(p, use_observer=False, oracle=True),
    'dob_pd': lambda p: FeedbackLinearisingPD(p, use_observer=True),
    'fl_pd': FeedbackLinearisingPD,
    'pid': PidController,
    'backstepping': BacksteppingController,
}
assert tuple(_BUILDERS) == METHODS, 'every method name has exactly one builder'


def make_law(params: ControllerParams) -> TrackingController:
    """Build the method's own law of ``params.method``, without the supervisor (DESIGN 7)."""
    return _BUILDERS[params.method](params)


def make_controller(params: ControllerParams) -> TrackingController:
    """
    Build the controller of ``params.method``.

    Every method runs under the start-anywhere supervisor and the wheel-spin guard (DESIGN 13,
    14). ``dob_adp_traction`` is the paper's law (``dob_adp``) with the
    slip damping of DESIGN 13.1. ``oracle`` is DOB + ADP with the observer replaced by the
    true lumped disturbance, which the caller supplies in ``true_disturbance`` before each step
    (offline only).
    """
    return SupervisedController(make_law(params), params,
                                slip_damping=params.method in TRACTION_AWARE_METHODS)
