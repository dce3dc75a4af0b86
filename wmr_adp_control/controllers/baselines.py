"""
Baseline tracking controllers for comparison (DESIGN 7).

Each implements :class:`~wmr_adp_control.controllers.interface.TrackingController`:
``step(t, meas, ref) -> (tau_R, tau_L)`` with saturation and the non-finite guard, and a
``status`` updated in place; none has a critic.

- ``pid``: PID on the control-point error, longitudinal error -> common torque,
  lateral error -> differential torque.
- ``backstepping``: Kanayama et al. (1990) kinematic tracking law for M, with a
  PI loop on the wheel speeds.
- ``fl_pd``: feedback-linearising PD on the x1/x2 model of DESIGN 3 (no learning, no DOB).
- ``dob_pd``: the same PD with the DOB compensation ``-N^-1 d_hat`` (ablation).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

from wmr_adp_control.controllers.interface import (all_finite, ControllerStatus, Measurement,
                                                   NOISE_FREE)
from wmr_adp_control.controllers.params import BaselineGains, ControllerParams
from wmr_adp_control.observer import DisturbanceObserver
from wmr_adp_control.tracking import model_terms, tracking_state
from wmr_adp_control.trajectories import Reference
from wmr_sim.geometry import wrap_angle

__all__ = ['PidController', 'BacksteppingController', 'FeedbackLinearisingPD']


class _Base:
    """Guard, saturation and status shared by the baselines."""

    critic = None                      # no learned value function
    needs_true_disturbance = False

    def __init__(self, params: ControllerParams) -> None:
        self.params = params
        self.true_disturbance = (0.0, 0.0)
        self.measurement_noise = NOISE_FREE   # these laws do not filter
        self.adapt = True                # False: integrators and estimates hold (DESIGN 14.4)
        self.gains: BaselineGains = params.baseline
        self.dt = 1.0 / params.rate_hz
        self.status = ControllerStatus()
        self._integral = [0.0, 0.0]    # the integrators of the PI(D) baselines

    def reset(self) -> None:
        """Forget integrators and estimates (after a data gap)."""
        self._integral[:] = [0.0, 0.0]

    def applied(self, tau: Sequence[float]) -> None:
        """Take the torque the wheels got after the last step [N m]; these laws model none."""

    def restart(self, weights: Optional[Sequence[float]] = None) -> None:
        """
        Begin a new run (time restarts): as a freshly built controller.

        No critic, so ``weights`` must be None.
        """
        if weights is not None:
            raise ValueError(f'controller.method {self.params.method} has no critic weights')
        self.reset()

    def set_params(self, params: ControllerParams) -> None:
        """Apply new gains at run time (integrators and estimates kept)."""
        if params.method != self.params.method:
            raise ValueError('controller.method cannot change at run time')
        self.params = params
        self.gains = params.baseline
        self.dt = 1.0 / params.rate_hz

    def step(self, t: float, meas: Measurement, ref: Reference) -> Tuple[float, float]:
        """Torques ``(tau_R, tau_L)`` [N m], saturated; zero on a non-finite value."""
        st = self.status
        st.steps += 1
        if not (math.isfinite(t) and all_finite(meas) and all_finite(ref)):
            st.rejected += 1
            self.reset()
            st.tau = (0.0, 0.0)
            return st.tau
        tp = self.params.tracking
        try:
            ts = tracking_state(meas.x, meas.y, meas.psi, meas.chi, meas.eta_dot, meas.omega, ref,
                                tp)
            tr, tl = self._law(t, meas, ref, ts)
        except (ArithmeticError, ValueError):    # finite but absurd input overflowed
            tr = tl = math.nan
        if not (math.isfinite(tr) and math.isfinite(tl)):
            st.nonfinite += 1
            self.reset()
            st.tau = (0.0, 0.0)
            return st.tau
        lim = self.params.torque_limit
        sat = abs(tr) > lim or abs(tl) > lim
        tau = (max(-lim, min(lim, tr)), max(-lim, min(lim, tl)))
        self._after(ts, meas, tau)
        st.x, st.tau, st.saturated = ts.x, tau, sat
        st.u_op = self._feedback(tr, tl)
        st.e1, st.e2 = ts.e1, ts.e2
        st.heading_error = wrap_angle(ref.theta - meas.psi)
        return tau

    def _after(self, ts, meas, tau) -> None:
        pass

    def _feedback(self, tr: float, tl: float) -> Tuple[float, float]:
        """
        Return ``u_op``, the law's torque beyond disturbance compensation [N m] (DESIGN 11).

        Without an observer that is the whole (unsaturated) torque.
        """
        return tr, tl


class PidController(_Base):
    """PID on the control-point error x1 (body frame)."""

    def _law(self, t, meas, ref, ts):
        g = self.gains
        x1a, x1b, x2a, x2b = ts.x
        lam = self.params.tracking.lam
        d1, d2 = x2a - lam * x1a, x2b - lam * x1b            # x1_dot
        if self.adapt:
            self._integral[0] += self.dt * x1a
            self._integral[1] += self.dt * x1b
        common = g.pid_kp[0] * x1a + g.pid_ki[0] * self._integral[0] + g.pid_kd[0] * d1
        diff = g.pid_kp[1] * x1b + g.pid_ki[1] * self._integral[1] + g.pid_kd[1] * d2
        return common + diff, common - diff


class BacksteppingController(_Base):
    """Kanayama kinematic law for M, tracked by PI wheel-speed loops."""

    def _law(self, t, meas, ref, ts):
        g = self.gains
        n = self.params.tracking.nominal
        c, s = math.cos(meas.psi), math.sin(meas.psi)
        dx, dy = ref.x - meas.x, ref.y - meas.y
        ex, ey = c * dx + s * dy, -s * dx + c * dy
        eth = wrap_angle(ref.theta - meas.psi)
        vr = math.hypot(ref.vx, ref.vy)
        v = vr * math.cos(eth) + g.bs_kx * ex
        w = ref.omega + vr * (g.bs_ky * ey + g.bs_ktheta * math.sin(eth))
        wr_c, wl_c = (v + n.b * w) / n.r, (v - n.b * w) / n.r
        er, el = wr_c - meas.w_R, wl_c - meas.w_L
        if self.adapt:
            self._integral[0] += self.dt * er
            self._integral[1] += self.dt * el
        return (g.wheel_kp * er + g.wheel_ki * self._integral[0],
                g.wheel_kp * el + g.wheel_ki * self._integral[1])


class FeedbackLinearisingPD(_Base):
    """N tau = -K (x2 - lambda x1) - k1 x1 - k2 x2 (- d_hat with the DOB)."""

    def __init__(self, params: ControllerParams, use_observer: bool = False) -> None:
        super().__init__(params)
        self.use_observer = use_observer
        self.observer = DisturbanceObserver(params.observer_gain, params.tracking.lam)
        self._mt = None
        self._t = 0.0
        self._x = None
        self._u_fb = (0.0, 0.0)

    def reset(self) -> None:
        super().reset()
        self.observer.reset()
        self._x = None

    def _law(self, t, meas, ref, ts):
        g = self.gains
        tp = self.params.tracking
        mt = model_terms(ts.e1, ts.e2, meas.omega, tp)
        self._mt = mt
        x1a, x1b, x2a, x2b = ts.x
        ya, yb = x2a - tp.lam * x1a, x2b - tp.lam * x1b
        K, Ni = mt.K, mt.N_inv
        va = -(K[0] * ya + K[1] * yb) - g.pd_k1 * x1a - g.pd_k2 * x2a
        vb = -(K[2] * ya + K[3] * yb) - g.pd_k1 * x1b - g.pd_k2 * x2b
        self._t = t
        self._u_fb = (Ni[0] * va + Ni[1] * vb, Ni[2] * va + Ni[3] * vb)   # before -N^-1 d_hat
        if self.use_observer:
            if self.adapt:
                self.observer.estimate(ts.x, t)
            else:
                self.observer.hold()
            d1, d2 = self.observer.bound(Ni, self.params.torque_limit)
            va -= d1
            vb -= d2
            self.status.d_hat = (d1, d2)
        self.status.e1_clamped = mt.clamped
        return Ni[0] * va + Ni[1] * vb, Ni[2] * va + Ni[3] * vb

    def _feedback(self, tr: float, tl: float) -> Tuple[float, float]:
        """Return ``u_op``: the PD torque ``N^-1 (-K y - k1 x1 - k2 x2)`` (tau + N^-1 d_hat)."""
        return self._u_fb

    def _after(self, ts, meas, tau) -> None:
        if self.use_observer and self._mt is not None and self.adapt:
            self.observer.propagate(ts.x, self._mt.K, self._mt.N, tau, self.dt, self._t)
            self._x = ts.x

    def applied(self, tau: Sequence[float]) -> None:
        """Model the last interval in the observer with ``tau`` [N m], what the wheels got."""
        if self.use_observer and self._mt is not None and self._x is not None and self.adapt:
            self.observer.propagate(self._x, self._mt.K, self._mt.N, tau, self.dt, self._t)
