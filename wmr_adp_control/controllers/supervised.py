"""
The start-anywhere wrapper around every tracking method (DESIGN 14).

:class:`SupervisedController` implements
:class:`~wmr_adp_control.controllers.interface.TrackingController` around a *local* method
(DOB + ADP, an ablation or a baseline): a :class:`~wmr_adp_control.supervisor.ModeMachine`
hands the wheels to the recovery law of :mod:`wmr_adp_control.recovery` outside the region
where the local analysis holds, back to the local law with a bumpless blend inside it, and the
local law learns and observes only while it drives. ``status.mode`` reports the mode.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

from wmr_adp_control.controllers.interface import (all_finite, Measurement,
                                                   MeasurementNoise, TrackingController)
from wmr_adp_control.controllers.params import ControllerParams
from wmr_adp_control.recovery import recovery_twist, WheelSpeedLoop
from wmr_adp_control.supervisor import BLEND, in_region, ModeMachine, RECOVER, TRACK
from wmr_adp_control.tracking import tracking_state
from wmr_adp_control.traction import TractionGuard
from wmr_adp_control.trajectories import Reference
from wmr_sim.geometry import wrap_angle

__all__ = ['SupervisedController']


class SupervisedController:
    """
    A local tracking method under the start-anywhere supervisor.

    Parameters
    ----------
    local : TrackingController
        The method that tracks near the path; its ``status`` is shared (and completed here).
    params : ControllerParams
        ``params.supervisor`` configures the regions, the hand-over and the recovery law;
        with ``supervisor.enabled`` False the local method always drives.
    slip_damping : bool
        Whether the local law's torque gets the slip damping of DESIGN 13.1 while a wheel's
        slip rises (the method ``dob_adp_traction``; ``traction.slip_damping`` its gain).

    """

    def __init__(self, local: TrackingController, params: ControllerParams,
                 slip_damping: bool = False) -> None:
        self.local = local
        self.slip_damping = slip_damping
        self._damp_until = -math.inf  # the slip damping is on while t < this [s]
        self.status = local.status
        self.status.mode = ''
        self._configure(params)
        self.machine = ModeMachine(params.supervisor)
        self._tau = (0.0, 0.0)        # torque applied at the last step [N m]

    def _configure(self, params: ControllerParams) -> None:
        self.params = params
        self.dt = 1.0 / params.rate_hz
        self.supervise = params.supervisor.enabled
        n = params.tracking.nominal
        if getattr(self, 'guard', None) is None:
            self.guard = TractionGuard(params.traction, n.r, n.b, n.I_W)
        else:                           # a spin under way stays limited across new gains
            self.guard.params = params.traction
            self.guard.set_robot(n.r, n.b, n.I_W)
        noise = self.local.measurement_noise
        self.guard.set_noise(noise.twist_var[0], noise.twist_var[2],
                             params.encoder_speed_sigma ** 2)
        rp = params.supervisor.recovery
        loop = getattr(self, 'loop', None)
        self.loop = WheelSpeedLoop(rp.wheel_kp, rp.wheel_ki)
        if loop is not None:
            self.loop.integral[:] = loop.integral

    # -- the TrackingController attributes the local method owns ------------------------------
    @property
    def critic(self):
        """Return the learned value function of the local method (None if it learns none)."""
        return self.local.critic

    @property
    def needs_true_disturbance(self) -> bool:
        """Whether the local method reads ``true_disturbance`` (offline oracle)."""
        return self.local.needs_true_disturbance

    @property
    def true_disturbance(self) -> Tuple[float, float]:
        """Return the true lumped disturbance handed to the local method [m/s^2]."""
        return self.local.true_disturbance

    @true_disturbance.setter
    def true_disturbance(self, value: Tuple[float, float]) -> None:
        self.local.true_disturbance = value

    @property
    def measurement_noise(self) -> MeasurementNoise:
        """Return the noise of the measurements (the local method and the guard use it)."""
        return self.local.measurement_noise

    @measurement_noise.setter
    def measurement_noise(self, value: MeasurementNoise) -> None:
        self.local.measurement_noise = value
        self.guard.set_noise(value.twist_var[0], value.twist_var[2],
                             self.params.encoder_speed_sigma ** 2)

    @property
    def adapt(self) -> bool:
        """Tell whether the local method learns and estimates (set by the supervisor per step)."""
        return self.local.adapt

    @adapt.setter
    def adapt(self, value: bool) -> None:
        self.local.adapt = value

    # -- life cycle -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the estimates a data gap invalidates (local method and recovery loop)."""
        self.local.reset()
        self.loop.reset()
        self.guard.reset()
        self._damp_until = -math.inf

    def applied(self, tau: Sequence[float]) -> None:
        """Pass the torque the wheels got after the last step [N m] on to the local law."""
        self.local.applied(tau)

    def restart(self, weights: Optional[Sequence[float]] = None) -> None:
        """Begin a new run: the local method restarts and the mode is decided afresh."""
        self.local.restart(weights)
        self.loop.reset()
        self.guard.reset()
        self.machine.reset()
        self._tau = (0.0, 0.0)
        self._damp_until = -math.inf

    def set_params(self, params: ControllerParams) -> None:
        """Apply new gains at run time; the mode and what was learned carry over."""
        self.local.set_params(params)
        self._configure(params)
        self.machine.params = params.supervisor

    # -- the step -------------------------------------------------------------------------------
    def _speed_errors(self, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        n = self.params.tracking.nominal
        v, w = recovery_twist(meas.x, meas.y, meas.psi, ref, self.params.supervisor.recovery)
        ev, ew = v - meas.chi, n.b * (w - meas.omega)
        return (ev + ew) / n.r, (ev - ew) / n.r

    def step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        """
        Torques ``(tau_R, tau_L)`` [N m] of the mode in force, through the guard (DESIGN 14.3).

        Inputs the local method refuses (non-finite, absurd) are left to it: it returns zero
        torque and counts them. While a wheel spins (DESIGN 13) the local method and the
        recovery loop hold what they learn and estimate, and the guard limits the torque.
        """
        local = self.local
        st = self.status
        finite = math.isfinite(t) and all_finite(meas) and all_finite(ref)
        spin = finite and self.guard.spinning(meas.w_R, meas.w_L, meas.chi, meas.omega)
        local.adapt = not spin
        if (finite and self.slip_damping
                and self.guard.slip_rising(meas.w_R, meas.w_L, meas.chi, meas.omega)):
            self._damp_until = t + self.params.traction.damping_hold_s
        if not finite or not self.supervise:
            tau = local.step(t, meas, ref)
            if finite:
                st.mode = TRACK
                tau = self._limit(meas, self._damp(t, meas, tau))
            self._tau = tau
            return tau
        try:
            ts = tracking_state(meas.x, meas.y, meas.psi, meas.chi, meas.eta_dot, meas.omega,
                                ref, self.params.tracking)
            heading = wrap_angle(ref.theta - meas.psi)
            finite = all_finite(ts.x) and math.isfinite(heading)
        except (ArithmeticError, ValueError):
            finite = False
        if not finite:
            tau = local.step(t, meas, ref)     # refuses and counts the step
            self._tau = tau
            return tau
        sp = self.params.supervisor
        before = self.machine.mode
        mode = self.machine.update(in_region(ts.x, heading, ts.e1, sp.enter),
                                   in_region(ts.x, heading, ts.e1, sp.leave), self.dt)
        if mode == RECOVER and before in (TRACK, BLEND):
            # Bumpless into the recovery law: its PI loops continue from the applied torque.
            self.loop.preload(self._speed_errors(meas, ref), self._tau)
        elif mode in (TRACK, BLEND) and before == RECOVER:
            local.reset()                       # the observer restarts at the hand-over
        if mode == TRACK:
            tau = self._damp(t, meas, local.step(t, meas, ref))
        else:
            rec = self.loop.output(self._speed_errors(meas, ref), 0.0 if spin else self.dt,
                                   self.params.torque_limit)
            if mode == RECOVER:
                st.steps += 1
                tau = rec
                lim = self.params.torque_limit
                st.saturated = abs(tau[0]) >= lim or abs(tau[1]) >= lim
                st.u_op = rec       # no disturbance compensation in the recovery law
                st.e1_clamped = False
            else:
                loc = local.step(t, meas, ref)
                k = self.machine.weight
                tau = (k * loc[0] + (1.0 - k) * rec[0], k * loc[1] + (1.0 - k) * rec[1])
                u = st.u_op
                st.u_op = (k * u[0] + (1.0 - k) * rec[0], k * u[1] + (1.0 - k) * rec[1])
                local.applied(tau)
            st.x, st.e1, st.e2, st.heading_error = ts.x, ts.e1, ts.e2, heading
        st.mode = mode
        st.handovers, st.fallbacks = self.machine.handovers, self.machine.fallbacks
        tau = self._limit(meas, tau)
        self._tau = tau
        return tau

    def _damp(self, t: float, meas: Measurement,
              tau: Tuple[float, float]) -> Tuple[float, float]:
        """
        Return the local law's torque less the slip damping ``k_d s_i`` while it is on.

        DESIGN 13.1: ``s_i = r w_i - (chi +- b omega)`` [m/s], the same slip the guard reads;
        the damping is on for ``damping_hold_s`` after the last rising slip. The result is
        saturated to ``torque_limit`` and handed to the local law as what was applied.
        """
        damped = t < self._damp_until
        self.status.slip_damped = damped
        k = self.params.traction.slip_damping
        if not damped or k == 0.0:
            return tau
        n = self.params.tracking.nominal
        bo = n.b * meas.omega
        lim = self.params.torque_limit
        tr = tau[0] - k * (n.r * meas.w_R - meas.chi - bo)
        tl = tau[1] - k * (n.r * meas.w_L - meas.chi + bo)
        out = (min(lim, max(-lim, tr)), min(lim, max(-lim, tl)))
        self.local.applied(out)
        return out

    def _limit(self, meas: Measurement, tau: Tuple[float, float]) -> Tuple[float, float]:
        """Return the guard's torque (DESIGN 13), telling the local law what was applied."""
        out = self.guard.limit(meas.w_R, meas.w_L, meas.chi, meas.omega, tau[0], tau[1],
                               self.dt)
        st = self.status
        st.traction_limited = self.guard.active
        if out != tau:
            self.local.applied(out)
        st.tau = out
        return out
