"""
The interface of every tracking method (DESIGN 7).

It is what the nodes, the offline loop and the benchmarks rely on, and nothing else.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Optional, Protocol, runtime_checkable, Sequence, Tuple

from wmr_adp_control.controllers.params import ControllerParams
from wmr_adp_control.critic import Critic
from wmr_adp_control.trajectories import Reference

__all__ = ['Measurement', 'MeasurementNoise', 'NOISE_FREE', 'ControllerStatus',
           'TrackingController', 'all_finite']


def all_finite(values: Sequence[float]) -> bool:
    """Whether every value is finite (the input check of every controller's step)."""
    for v in values:
        if not math.isfinite(v):
            return False
    return True


class Measurement(NamedTuple):
    """State of the robot as a driver reports it (odom frame, body twist; SI)."""

    x: float
    y: float
    psi: float
    chi: float         # forward speed of M [m/s]
    eta_dot: float     # lateral speed of M [m/s]
    omega: float       # yaw rate [rad/s]
    w_R: float         # wheel speeds [rad/s]
    w_L: float


class MeasurementNoise(NamedTuple):
    """
    Variances of the measurement's white noise (the odometry's covariance diagonal).

    ``pose_var``: (x, y, psi) [m^2, m^2, rad^2]; ``twist_var``: (chi, eta_dot, omega)
    [m^2/s^2, m^2/s^2, rad^2/s^2]. All zero: a perfect measurement.
    """

    pose_var: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    twist_var: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def is_zero(self) -> bool:
        """Whether every variance is zero (the noise-free case of DESIGN 4.4)."""
        return not (any(self.pose_var) or any(self.twist_var))


NOISE_FREE = MeasurementNoise()


class ControllerStatus:
    """What the last step saw and did (for diagnostics and logs); updated in place."""

    __slots__ = ('x', 'd_hat', 'u_op', 'tau', 'saturated', 'e1_clamped', 'rejected',
                 'nonfinite', 'steps', 'e1', 'e2', 'heading_error', 'unsafe_events',
                 'closed_loop_margin', 'mode', 'traction_limited', 'handovers', 'fallbacks',
                 'slip_damped')

    def __init__(self) -> None:
        self.x = (0.0, 0.0, 0.0, 0.0)
        self.d_hat = (0.0, 0.0)
        self.u_op = (0.0, 0.0)
        self.tau = (0.0, 0.0)
        self.saturated = False
        self.e1_clamped = False
        self.rejected = 0          # steps refused for non-finite input
        self.nonfinite = 0         # steps whose internal values went non-finite
        self.steps = 0
        self.e1 = 0.0
        self.e2 = 0.0
        self.heading_error = 0.0
        self.unsafe_events = 0       # Lyapunov-check failures of the critic (weights restored)
        self.closed_loop_margin = 0.0
        self.mode = ''               # supervisor mode: 'track', 'recover' or 'blend' (DESIGN 14)
        self.traction_limited = False  # the wheel-spin guard limits a torque (DESIGN 13)
        self.handovers = 0           # supervisor: recovery law -> local law (DESIGN 14.3)
        self.fallbacks = 0           # supervisor: local law -> recovery law
        self.slip_damped = False     # the slip damping of DESIGN 13.1 is on


@runtime_checkable
class TrackingController(Protocol):
    """
    A tracking method: wheel torques from a measurement of M and the reference.

    Attributes
    ----------
    params : ControllerParams
        The parameters in force (:meth:`set_params` replaces them).
    status : ControllerStatus
        What the last step saw and did.
    critic : Critic or None
        The learned value function; None for methods that learn none.
    needs_true_disturbance : bool
        True for methods that need the true lumped disturbance (offline only): the caller
        sets ``true_disturbance`` before each step.
    true_disturbance : (float, float)
        The true lumped disturbance d [m/s^2] (read only when ``needs_true_disturbance``).
    measurement_noise : MeasurementNoise
        The noise of the measurements given to :meth:`step` (the caller sets it from the
        odometry's covariance; default :data:`NOISE_FREE`). A method may use it to filter.
    adapt : bool
        True (the default): a step learns and estimates. A supervisor sets it False for steps
        whose data the model cannot explain (a wheel spinning): the critic does not learn, the
        observer and the integrators hold.

    """

    params: ControllerParams
    status: ControllerStatus
    critic: Optional[Critic]
    needs_true_disturbance: bool
    true_disturbance: Tuple[float, float]
    measurement_noise: MeasurementNoise
    adapt: bool

    def step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        """
        Torques ``(tau_R, tau_L)`` [N m] for the measurement and reference at ``t`` [s].

        Never non-finite, never beyond ``params.torque_limit``: a non-finite input or
        internal value gives zero torque and is counted in ``status``.
        """

    def reset(self) -> None:
        """Forget the estimates that a data gap invalidates (observer, integrators)."""

    def applied(self, tau: Sequence[float]) -> None:
        """
        Record the torque actually applied after the last :meth:`step` [N m].

        A supervisor that blends or limits the step's torque calls it right after the step, so
        that the estimates (the observer's model of the interval) use what the wheels got.
        """

    def restart(self, weights: Optional[Sequence[float]] = None) -> None:
        """
        Begin a new run (time restarts).

        Afterwards behave as a controller just built with ``weights`` (default: the current
        ones) as the initial critic weights. Methods without a critic take no weights
        (ValueError).
        """

    def set_params(self, params: ControllerParams) -> None:
        """
        Apply new gains at run time, keeping what was learned.

        Raises ValueError if ``params.method`` differs.
        """
