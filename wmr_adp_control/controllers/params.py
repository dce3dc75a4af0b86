"""Parameters of the tracking controllers and the names of the methods (DESIGN 6, 7)."""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Tuple

from wmr_adp_control.critic import CriticParams
from wmr_adp_control.kalman_observer import KalmanParams
from wmr_adp_control.supervisor import SupervisorParams
from wmr_adp_control.tracking import TrackingParams
from wmr_adp_control.traction import TractionParams

__all__ = ['METHODS', 'CRITIC_METHODS', 'OFFLINE_ONLY_METHODS', 'TRACTION_AWARE_METHODS',
           'ProbingParams',
           'BaselineGains', 'ControllerParams']

# Every method make_controller builds (DESIGN 7).
METHODS = ('dob_adp', 'dob_adp_traction', 'adp', 'oracle', 'dob_pd', 'fl_pd', 'pid',
           'backstepping')
# The methods with a critic (learned weights, W*).
CRITIC_METHODS = ('dob_adp', 'dob_adp_traction', 'adp', 'oracle')
# The traction-aware methods: slip damping while a wheel's slip rises (DESIGN 13.1).
TRACTION_AWARE_METHODS = ('dob_adp_traction',)
# The methods that need what only a simulator knows (the true lumped disturbance).
OFFLINE_ONLY_METHODS = ('oracle',)


@dataclass(frozen=True)
class ProbingParams:
    """
    Persistent-excitation signal added to the torque during learning.

    ``tau_p(t) = amplitude * exp(-t/decay_s) * sum_k sin(2 pi f_k t + k)`` for ``t < until_s``
    on both wheels with different phases.
    """

    amplitude: float = 0.0
    until_s: float = 0.0
    decay_s: float = 1.0e9
    frequencies_hz: Tuple[float, ...] = (0.13, 0.37, 0.71, 1.1, 1.9)


@dataclass(frozen=True)
class BaselineGains:
    """
    Gains of the baselines (SI units).

    pid_kp, pid_ki, pid_kd : (longitudinal, lateral) gains, control-point error [m] to torque
        [N m].
    bs_kx, bs_ky, bs_ktheta : Kanayama gains [1/s, 1/m^2, 1/m].
    wheel_kp, wheel_ki : PI wheel-speed loop [N m s/rad, N m/rad].
    pd_k1, pd_k2 : x2_dot = -k1 x1 - k2 x2 after linearisation [1/s^2, 1/s].
    """

    pid_kp: Tuple[float, float] = (60.0, 60.0)
    pid_ki: Tuple[float, float] = (10.0, 10.0)
    pid_kd: Tuple[float, float] = (20.0, 20.0)
    bs_kx: float = 2.0
    bs_ky: float = 8.0
    bs_ktheta: float = 4.0
    wheel_kp: float = 3.0
    wheel_ki: float = 20.0
    pd_k1: float = 6.0
    pd_k2: float = 5.0


@dataclass(frozen=True)
class ControllerParams:
    """
    Parameters shared by the tracking controllers.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    rate_hz : float
        Control rate [Hz]; the step is ``1/rate_hz``.
    torque_limit : float
        Symmetric saturation per wheel [N m] (> 0).
    tracking : TrackingParams
    observer_gain : float
        DOB gain l_d [1/s] (noise-free states, DESIGN 4).
    kalman : KalmanParams
        The observer's process noise when the states are noisy (DESIGN 4.4).
    encoder_speed_sigma : float
        White noise of the wheel speeds [rad/s] (>= 0): the wheel-spin guard's detection
        thresholds allow for it (DESIGN 13).
    critic : CriticParams
    probing : ProbingParams
    learn : bool
        Whether the critic weights adapt.
    baseline : BaselineGains
    safety_check_period_s : float
        Period of the critic's Lyapunov check (0 disables it).
    supervisor : SupervisorParams
        The start-anywhere supervisor (DESIGN 14).
    traction : TractionParams
        The wheel-spin guard (DESIGN 13).

    """

    method: str = 'dob_adp'
    rate_hz: float = 100.0
    torque_limit: float = 20.0
    tracking: TrackingParams = field(default_factory=TrackingParams)
    observer_gain: float = 50.0
    kalman: KalmanParams = field(default_factory=KalmanParams)
    encoder_speed_sigma: float = 0.0
    critic: CriticParams = field(default_factory=CriticParams)
    probing: ProbingParams = field(default_factory=ProbingParams)
    learn: bool = True
    baseline: BaselineGains = field(default_factory=BaselineGains)
    safety_check_period_s: float = 0.1
    supervisor: SupervisorParams = field(default_factory=SupervisorParams)
    traction: TractionParams = field(default_factory=TractionParams)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"controller.method must be one of {', '.join(METHODS)}, "
                             f'got {self.method!r}')
        if not self.rate_hz > 0.0:
            raise ValueError('controller.rate_hz must be > 0')
        if not self.torque_limit > 0.0:
            raise ValueError(f'controller.torque_limit must be > 0, got {self.torque_limit!r}')
        if not self.observer_gain > 0.0:
            raise ValueError('controller.observer.gain must be > 0')
        if not (math.isfinite(self.encoder_speed_sigma) and self.encoder_speed_sigma >= 0.0):
            raise ValueError('controller.encoder_speed_sigma must be >= 0')
        t = self.tracking
        if self.supervisor.enabled and not self.supervisor.leave.lead >= t.e1_min:
            raise ValueError('controller.supervisor.leave.lead must be >= e1_min (the local '
                             'model is exact only there, DESIGN 14.1)')
