"""
Composite DOB + single-critic ADP tracking controller (DESIGN 6) and its ablations.

``tau = u_op - N^-1 d_hat`` (+ probing), saturated; ``use_observer=False`` is the ADP-only
ablation, ``oracle=True`` replaces ``d_hat`` by the true lumped disturbance (offline only).
With noise-free measurements ``d_hat`` comes from the lag observer (DESIGN 4); with noisy ones
(``measurement_noise`` not zero) from its Kalman form, whose filtered ``x`` then also feeds the
critic and the policy (DESIGN 4.4).
``step`` never returns a non-finite or out-of-limit torque: non-finite inputs or internal
values give zero torque and are counted in ``status``.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

from wmr_adp_control.controllers.interface import (all_finite, ControllerStatus, Measurement,
                                                   MeasurementNoise, NOISE_FREE)
from wmr_adp_control.controllers.params import ControllerParams, ProbingParams
from wmr_adp_control.critic import Critic, tracking_drift
from wmr_adp_control.kalman_observer import axis_noise, KalmanObserver
from wmr_adp_control.observer import DisturbanceObserver
from wmr_adp_control.tracking import model_terms, tracking_state
from wmr_adp_control.trajectories import Reference
from wmr_sim.geometry import wrap_angle

__all__ = ['DobAdpController', 'probing_torque']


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


def _check_period_steps(p: ControllerParams) -> int:
    """Return the steps between two Lyapunov checks of the critic (0: no check)."""
    if p.safety_check_period_s > 0.0:
        return max(1, int(round(p.safety_check_period_s * p.rate_hz)))
    return 0


class DobAdpController:
    """
    tau = u_op - N^-1 d_hat (+ probing), saturated (DESIGN 6).

    ``use_observer`` False gives the ADP-without-DOB ablation; ``oracle`` gives the
    known-d oracle (the caller sets ``true_disturbance`` before each step). Implements
    :class:`~wmr_adp_control.controllers.interface.TrackingController`.
    """

    def __init__(self, params: ControllerParams, use_observer: bool = True,
                 oracle: bool = False) -> None:
        self.params = params
        self.needs_true_disturbance = oracle
        self.true_disturbance = (0.0, 0.0)
        self.adapt = True
        self.dt = 1.0 / params.rate_hz
        self.critic = Critic(params.critic)
        self.observer = DisturbanceObserver(params.observer_gain, params.tracking.lam)
        self.kalman = KalmanObserver(params.kalman, params.tracking.lam)
        self._noise: MeasurementNoise = NOISE_FREE
        self.use_observer = use_observer
        self.status = ControllerStatus()
        self.check_every = _check_period_steps(params)
        self._safe_weights = list(self.critic.W)
        self._k = 0                # steps since the (re)start: phase of the safety check
        self._observed = None      # (x, K, N, t) of the last step the observer propagated
        self._filtered = None      # (K, N, t) of the last step the Kalman observer saw

    @property
    def measurement_noise(self) -> MeasurementNoise:
        """Return the noise of the measurements; not zero: the Kalman observer (DESIGN 4.4)."""
        return self._noise

    @measurement_noise.setter
    def measurement_noise(self, value: MeasurementNoise) -> None:
        if value.is_zero() != self._noise.is_zero():
            self.reset()          # the other observer takes over: it starts afresh
        self._noise = value

    def reset(self) -> None:
        """Restart the observer (e.g. after a data gap); the critic keeps its weights."""
        self.observer.reset()
        self.kalman.reset()
        self._observed = None
        self._filtered = None

    def applied(self, tau: Sequence[float]) -> None:
        """Model the last interval in the observer with ``tau`` [N m], what the wheels got."""
        if self.use_observer and self._observed is not None:
            x, K, N, t = self._observed
            self.observer.propagate(x, K, N, tau, self.dt, t)
        if self._filtered is not None:
            K, N, t = self._filtered
            self.kalman.propagate(K, N, tau, t)

    def restart(self, weights: Optional[Sequence[float]] = None) -> None:
        """
        Begin a new run (time restarts).

        Afterwards the controller behaves exactly as one just built with ``weights``
        (default: its current weights) as the initial weights. The observer, the critic's
        learning state (stored-state cycle, rate scale), the fallback weights of the safety
        check and its phase start afresh; the counters in ``status`` carry on.
        """
        W = list(self.critic.W) if weights is None else list(weights)
        critic = Critic(self.params.critic)
        critic.reset(W)            # raises ValueError on bad weights, before anything changes
        self.critic = critic
        self.observer.reset()
        self.kalman.reset()
        self._filtered = None
        self._safe_weights = list(critic.W)
        self._k = 0

    # Growth rate [1/s] beyond the open loop's that marks a diverged critic. The stochastic
    # value iteration passes through mildly unstable weights in its first steps from zero
    # (measured: +0.07 /s at 0.1 s); a diverged one gives +50 /s and more.
    UNSAFE_MARGIN = 0.5

    def _supervise(self, A, N) -> None:
        """
        Lyapunov check (DESIGN 5) of the critic.

        Unsafe: the greedy policy destabilises the nominal model at the current operating
        point (more than no control would), or the weights sit on the projection bound. Then
        the last safe weights are restored and the learning rates halved (an event counted in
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
            raise ValueError('controller.method cannot change at run time')
        weights = list(self.critic.W)
        rate_scale = self.critic.rate_scale
        self.params = params
        self.dt = 1.0 / params.rate_hz
        self.critic = Critic(params.critic)
        self.critic.reset(weights)
        self.critic.rate_scale = rate_scale
        self.check_every = _check_period_steps(params)
        # The estimate and the step under way carry over; only the gains change.
        self.observer.gain = params.observer_gain
        self.observer.lam = params.tracking.lam
        self.kalman.params = params.kalman
        self.kalman.lam = params.tracking.lam

    def step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        """
        Torques ``(tau_R, tau_L)`` [N m] for the measurement and reference at ``t`` [s].

        ``t`` is the time of the measurement: the observer differences states over the real
        interval between them (late or lost states), not over the nominal period.
        """
        st = self.status
        st.steps += 1
        self._k += 1
        if not (all_finite(meas) and all_finite(ref) and math.isfinite(t)):
            st.rejected += 1
            self.reset()
            st.tau = (0.0, 0.0)
            return st.tau
        try:
            return self._step(t, meas, ref)
        except (ArithmeticError, ValueError):
            # Finite but absurd inputs can still overflow or divide by zero (a singular N
            # from cancellation): refuse the step like a non-finite one.
            st.nonfinite += 1
            self.reset()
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
        if self.check_every and self._k % self.check_every == 0:
            self._supervise(A, N)
        adapt = self.adapt
        filtered = self.use_observer and p.kalman.enabled and not self._noise.is_zero()
        if filtered:     # DESIGN 4.4: filtered x and d from the noisy state
            noise = self._noise
            r2 = axis_noise(noise.pose_var, noise.twist_var, tp.lookahead, tp.lam,
                            math.hypot(ref.vx, ref.vy))
            x, _ = self.kalman.estimate(x, r2, t, learn=adapt)
        u1, u2 = self.critic.step(x, A, N, self.dt, learn=p.learn and adapt)
        if filtered:
            d1, d2 = self.kalman.bound(Ni, p.torque_limit)
        elif self.use_observer:
            if adapt:
                self.observer.estimate(x, t)
            else:   # the estimate holds; the interval under way is not differenced (DESIGN 14.4)
                self.observer.hold()
            d1, d2 = self.observer.bound(Ni, p.torque_limit)
        elif self.needs_true_disturbance:
            d1, d2 = self.true_disturbance
        else:
            d1 = d2 = 0.0
        pr, pl = probing_torque(t, p.probing)
        tr = u1 - (Ni[0] * d1 + Ni[1] * d2) + pr
        tl = u2 - (Ni[2] * d1 + Ni[3] * d2) + pl
        if not (math.isfinite(tr) and math.isfinite(tl)):
            st.nonfinite += 1
            self.reset()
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
        self._observed = self._filtered = None
        if filtered:     # the filter predicts x also while d holds
            self.kalman.propagate(mt.K, N, tau, t)
            self._filtered = (mt.K, N, t)
        elif self.use_observer and adapt:
            self.observer.propagate(x, mt.K, N, tau, self.dt, t)
            self._observed = (x, mt.K, N, t)
        st.x = x
        st.d_hat = (d1, d2)
        st.u_op = (u1, u2)
        st.tau = tau
        st.saturated = sat
        st.e1_clamped = mt.clamped
        st.e1, st.e2 = ts.e1, ts.e2
        st.heading_error = wrap_angle(ref.theta - meas.psi)
        return tau
