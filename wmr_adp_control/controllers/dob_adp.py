"""Composite DOB + ADP tracking controller (DESIGN 6) and its common interface.

Every method maps a measurement of M and the reference at the same instant to
wheel torques ``[tau_R, tau_L]``. ``step`` never returns a non-finite or
out-of-limit torque: non-finite inputs or internal values give zero torque and
are counted in ``status``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence, Tuple

from wmr_adp_control.critic import Critic, CriticParams, tracking_drift
from wmr_adp_control.observer import DisturbanceObserver
from wmr_adp_control.tracking import TrackingParams, model_terms, tracking_state
from wmr_adp_control.trajectories import Reference

__all__ = ["Measurement", "ProbingParams", "ControllerParams", "ControllerStatus",
           "DobAdpController", "probing_torque", "make_controller", "METHODS"]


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


@dataclass(frozen=True)
class ProbingParams:
    """Persistent-excitation signal added to the torque during learning.

    ``tau_p(t) = amplitude * exp(-t/decay_s) * sum_k sin(2 pi f_k t + k)`` for ``t < until_s``
    on both wheels with different phases.
    """

    amplitude: float = 0.0
    until_s: float = 0.0
    decay_s: float = 1.0e9
    frequencies_hz: Tuple[float, ...] = (0.13, 0.37, 0.71, 1.1, 1.9)


def probing_torque(t: float, p: ProbingParams) -> Tuple[float, float]:
    """Probing torque ``(right, left)`` [N m] at time ``t``."""
    if p.amplitude == 0.0 or t >= p.until_s or t < 0.0:
        return 0.0, 0.0
    a = p.amplitude * math.exp(-t / p.decay_s)
    sr = sl = 0.0
    for k, f in enumerate(p.frequencies_hz):
        ph = 2.0 * math.pi * f * t
        sr += math.sin(ph + k)
        sl += math.sin(1.3 * ph + 2.0 * k)
    return a * sr, a * sl


@dataclass(frozen=True)
class ControllerParams:
    """Parameters shared by the tracking controllers.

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
        DOB gain l_d [1/s].
    critic : CriticParams
    probing : ProbingParams
    learn : bool
        Whether the critic weights adapt.
    safety_check_period_s : float
        Period of the critic's Lyapunov check (0 disables it).
    """

    method: str = "dob_adp"
    rate_hz: float = 100.0
    torque_limit: float = 20.0
    tracking: TrackingParams = field(default_factory=TrackingParams)
    observer_gain: float = 50.0
    critic: CriticParams = field(default_factory=CriticParams)
    probing: ProbingParams = field(default_factory=ProbingParams)
    learn: bool = True
    baseline: "BaselineGains" = None  # type: ignore[assignment]
    safety_check_period_s: float = 0.1

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"controller.method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if not self.rate_hz > 0.0:
            raise ValueError("controller.rate_hz must be > 0")
        if not self.torque_limit > 0.0:
            raise ValueError(f"controller.torque_limit must be > 0, got {self.torque_limit!r}")
        if not self.observer_gain > 0.0:
            raise ValueError("controller.observer.gain must be > 0")
        if self.baseline is None:
            from wmr_adp_control.baselines import BaselineGains

            object.__setattr__(self, "baseline", BaselineGains())


class ControllerStatus:
    """What the last step saw and did (for diagnostics and logs); updated in place."""

    __slots__ = ("x", "d_hat", "u_op", "tau", "saturated", "e1_clamped", "rejected",
                 "nonfinite", "steps", "e1", "e2", "heading_error", "unsafe_events",
                 "closed_loop_margin")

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


def _finite(values: Sequence[float]) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class DobAdpController:
    """tau = u_op - N^-1 d_hat (+ probing), saturated (DESIGN 6).

    ``use_observer`` False gives the ADP-without-DOB ablation; ``oracle`` gives
    the known-d oracle (``step`` then needs ``d_true``).
    """

    def __init__(self, params: ControllerParams, use_observer: bool = True, oracle: bool = False) -> None:
        self.params = params
        self.oracle = oracle
        self.true_disturbance = (0.0, 0.0)
        self.dt = 1.0 / params.rate_hz
        self.critic = Critic(params.critic)
        self.observer = DisturbanceObserver(params.observer_gain, params.tracking.lam)
        self.use_observer = use_observer
        self.status = ControllerStatus()
        self._check_every = (max(1, int(round(params.safety_check_period_s * params.rate_hz)))
                             if params.safety_check_period_s > 0.0 else 0)
        self._safe_weights = list(self.critic.W)
        self._k = 0                # steps since the (re)start: phase of the safety check

    def reset(self) -> None:
        """Restart the observer (e.g. after a data gap); the critic keeps its weights."""
        self.observer.reset()

    def restart(self, weights: Sequence[float] | None = None) -> None:
        """Begin a new run (time restarts): afterwards the controller behaves exactly as one
        just built with ``weights`` (default: its current weights) as the initial weights.

        The observer, the critic's learning state (stored-state cycle, rate scale), the
        fallback weights of the safety check and its phase start afresh; the counters in
        ``status`` carry on.
        """
        W = list(self.critic.W) if weights is None else list(weights)
        critic = Critic(self.params.critic)
        critic.reset(W)            # raises ValueError on bad weights, before anything changes
        self.critic = critic
        self.observer.reset()
        self._safe_weights = list(critic.W)
        self._k = 0

    # Growth rate [1/s] beyond the open loop's that marks a diverged critic. The stochastic
    # value iteration passes through mildly unstable weights in its first steps from zero
    # (measured: +0.07 /s at 0.1 s); a diverged one gives +50 /s and more.
    UNSAFE_MARGIN = 0.5

    def _supervise(self, A, N) -> None:
        """Lyapunov check (DESIGN 5) of the critic.

        Unsafe: the greedy policy destabilises the nominal model at the current operating
        point (more than no control would), or the weights sit on the projection bound. Then the last safe weights are
        restored and the learning rates halved (an event counted in
        ``status.unsafe_events``). Safe: stable with margin and P > 0, so that
        ``V = x^T P x`` is a Lyapunov function of the policy; such weights become the new
        fallback. The transient from zero weights (marginal) is neither.
        """
        st = self.status
        critic = self.critic
        margin, open_loop, p_min = critic.closed_loop_margin(A, N)
        st.closed_loop_margin = margin
        norm = math.sqrt(sum(w * w for w in critic.W))
        if (margin > max(open_loop, 0.0) + self.UNSAFE_MARGIN
                or norm >= 0.999 * critic.params.weight_bound):
            st.unsafe_events += 1
            critic.reset(self._safe_weights)
            critic.rate_scale *= 0.5
        elif margin < -self.UNSAFE_MARGIN and p_min > 0.0:
            self._safe_weights[:] = critic.W

    def set_params(self, params: ControllerParams) -> None:
        """Apply new gains at run time, keeping the learned weights and the observer state."""
        if params.method != self.params.method:
            raise ValueError("controller.method cannot change at run time")
        weights = list(self.critic.W)
        rate_scale = self.critic.rate_scale
        self.params = params
        self.dt = 1.0 / params.rate_hz
        self.critic = Critic(params.critic)
        self.critic.reset(weights)
        self.critic.rate_scale = rate_scale
        self._check_every = (max(1, int(round(params.safety_check_period_s * params.rate_hz)))
                             if params.safety_check_period_s > 0.0 else 0)
        # The estimate and the step under way carry over; only the gains change.
        self.observer.gain = params.observer_gain
        self.observer.lam = params.tracking.lam

    def step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        """Torques ``(tau_R, tau_L)`` [N m] for the measurement and reference at ``t`` [s].

        ``t`` is the time of the measurement: the observer differences states over the real
        interval between them (late or lost states), not over the nominal period.
        """
        st = self.status
        st.steps += 1
        self._k += 1
        if not (_finite(meas) and _finite(ref) and math.isfinite(t)):
            st.rejected += 1
            self.observer.reset()
            st.tau = (0.0, 0.0)
            return st.tau
        try:
            return self._step(t, meas, ref)
        except (ArithmeticError, ValueError):
            # Finite but absurd inputs can still overflow or divide by zero (a singular N
            # from cancellation): refuse the step like a non-finite one.
            st.nonfinite += 1
            self.observer.reset()
            st.tau = (0.0, 0.0)
            return st.tau

    def _step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        st = self.status
        p = self.params
        tp = p.tracking
        ts = tracking_state(meas.x, meas.y, meas.psi, meas.chi, meas.eta_dot, meas.omega, ref, tp)
        mt = model_terms(ts.e1, ts.e2, meas.omega, tp)
        x = ts.x
        N, Ni = mt.N, mt.N_inv
        A = tracking_drift(mt.K, tp.lam)
        if self._check_every and self._k % self._check_every == 0:
            self._supervise(A, N)
        u1, u2 = self.critic.step(x, A, N, self.dt, learn=p.learn)
        if self.use_observer:
            d1, d2 = self.observer.estimate(x, t)
        elif self.oracle:
            d1, d2 = self.true_disturbance
        else:
            d1 = d2 = 0.0
        pr, pl = probing_torque(t, p.probing)
        tr = u1 - (Ni[0] * d1 + Ni[1] * d2) + pr
        tl = u2 - (Ni[2] * d1 + Ni[3] * d2) + pl
        if not (math.isfinite(tr) and math.isfinite(tl)):
            st.nonfinite += 1
            self.observer.reset()
            st.tau = (0.0, 0.0)
            return st.tau
        lim = p.torque_limit
        sat = False
        if tr > lim or tr < -lim:
            tr = lim if tr > 0 else -lim
            sat = True
        if tl > lim or tl < -lim:
            tl = lim if tl > 0 else -lim
            sat = True
        tau = (tr, tl)
        if self.use_observer:
            self.observer.propagate(x, mt.K, N, tau, self.dt, t)
        st.x = x
        st.d_hat = (d1, d2)
        st.u_op = (u1, u2)
        st.tau = tau
        st.saturated = sat
        st.e1_clamped = mt.clamped
        st.e1, st.e2 = ts.e1, ts.e2
        st.heading_error = wrap_angle(ref.theta - meas.psi)
        return tau


METHODS = ("dob_adp", "adp", "oracle", "dob_pd", "fl_pd", "pid", "backstepping")


def make_controller(params: ControllerParams):
    """The controller object for ``params.method`` (DESIGN 7).

    ``oracle`` is DOB + ADP with the observer replaced by the true lumped
    disturbance, which the caller supplies in ``controller.true_disturbance``
    before each step (offline only: a simulator knows it).
    """
    from wmr_adp_control import baselines

    m = params.method
    if m == "dob_adp":
        return DobAdpController(params)
    if m == "adp":
        return DobAdpController(params, use_observer=False)
    if m == "oracle":
        return DobAdpController(params, use_observer=False, oracle=True)
    if m == "dob_pd":
        return baselines.FeedbackLinearisingPD(params, use_observer=True)
    if m == "fl_pd":
        return baselines.FeedbackLinearisingPD(params)
    if m == "pid":
        return baselines.PidController(params)
    if m == "backstepping":
        return baselines.BacksteppingController(params)
    raise ValueError(f"unknown controller.method {m!r}")
