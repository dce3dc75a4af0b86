"""
The simulated robot as a stateful object over the pure dynamics (DESIGN 2.5).

The transition is a pure function of time, state and the torque held over the interval:
:func:`wmr_sim.integrator.integrate`, run compiled where it can be
(:func:`wmr_sim.dynamics.dynamics_model`, DESIGN 20). :class:`Plant` keeps the state and the
time and is what the plant node and the offline closed loop step. Lockstep steps land exactly
on ``k * period``; real-time intervals accumulate.

A new plant is not armed: it integrates the model without its exogenous inputs (the torque
disturbance and the exogenous slip velocities, :func:`without_exogenous`), so a robot that
nobody commands yet is not pushed around. :meth:`Plant.arm`, called on the first command,
switches them on at the plant's own time (DESIGN 2.4, 8.4).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence, Tuple

from wmr_sim.disturbance import DisturbanceParams
from wmr_sim.dynamics import Dynamics, dynamics_model
from wmr_sim.model import PlantEval, PlantParams
from wmr_sim.plant_config import PlantConfig

__all__ = ['Plant', 'without_exogenous']


def without_exogenous(p: PlantParams) -> PlantParams:
    """
    Return ``p`` without the inputs that act on the robot from outside (DESIGN 2.4).

    Gone: the torque disturbance ``tau_d(t)`` and the exogenous slip velocities (the
    longitudinal and lateral sinusoids, including their ``f = 0`` offsets), which move a
    robot that stands still under zero torque. Kept: the floor itself (slip ratio, the patch
    with its time window, the skid gain), whose slip is proportional to the wheel or body
    speeds and is therefore zero on a robot at rest.
    """
    slip = dataclasses.replace(p.slip, exo_delta_amplitude=(0.0, 0.0),
                               exo_delta_frequency_hz=0.0, exo_delta_phase=(0.0, 0.0),
                               exo_eta_amplitude=0.0, exo_eta_frequency_hz=0.0,
                               exo_eta_phase=0.0)
    return dataclasses.replace(p, slip=slip, disturbance=DisturbanceParams())


class Plant:
    """
    State ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` of the robot at time ``t`` [s].

    Parameters
    ----------
    cfg : PlantConfig
        Dynamics, integration rate and initial pose.
    period : float
        Lockstep control period [s] of :meth:`step`.

    Attributes
    ----------
    armed : bool
        Whether the exogenous inputs act (:meth:`arm`); until then the plant integrates
        :func:`without_exogenous` of its parameters.
    armed_at : float or None
        Plant time [s] at which it was armed.
    halted, halt_reason : bool, str
        Whether the plant stopped (keeping its last good state), and why.

    """

    def __init__(self, cfg: PlantConfig, period: float) -> None:
        self.cfg = cfg
        self.params = cfg.params
        self.period = period
        self.substeps = cfg.substeps(period)
        self.k = 0                      # lockstep steps taken
        self.t = 0.0
        self.state: Tuple[float, ...] = cfg.initial_state()
        self.tau: Tuple[float, float] = (0.0, 0.0)   # torque applied over the last interval
        self.halted = False             # the state went non-finite: the plant stops
        self.halt_reason = ''
        self.armed = False
        self.armed_at: Optional[float] = None
        self._unarmed = without_exogenous(self.params)
        # The compiled model where there is one (DESIGN 20), armed and not.
        self._models = (dynamics_model(self._unarmed), dynamics_model(self.params))

    @property
    def dynamics(self) -> PlantParams:
        """Return the parameters integrated now: without the exogenous inputs until armed."""
        return self.params if self.armed else self._unarmed

    @property
    def model(self) -> Dynamics:
        """Return the model of :attr:`dynamics`: ``integrate`` and ``evaluate`` bound to it."""
        return self._models[self.armed]

    def arm(self) -> bool:
        """
        Switch the exogenous inputs on from the current time ``t`` on; True the first time.

        Their profiles keep the plant's own time: armed at ``t_a``, the disturbance torque is
        ``tau_d(t)`` for ``t >= t_a``, not ``tau_d(t - t_a)``.
        """
        if self.armed:
            return False
        self.armed = True
        self.armed_at = self.t
        return True

    def evaluate(self, tau: Optional[Sequence[float]] = None) -> PlantEval:
        """Evaluate the dynamics at the current state under ``tau`` (default: the applied one)."""
        return self._models[self.armed].evaluate(self.t, self.state,
                                                 self.tau if tau is None else tau)

    def step(self, tau: Sequence[float]) -> bool:
        """
        Integrate one period from ``t_k`` with ``tau`` held; ``t`` becomes ``(k + 1) period``.

        Returns False (and halts, keeping the last finite state) when the state goes
        non-finite.
        """
        state = self._models[self.armed].integrate(self.t, self.state, tau, self.period,
                                                   self.substeps)
        self.k += 1
        self.t = self.k * self.period
        self.tau = (float(tau[0]), float(tau[1]))     # also when the step halts the plant
        return self._accept(state)

    def advance(self, tau: Sequence[float], dt: float) -> bool:
        """
        Integrate ``dt`` [s] with ``tau`` held (real time).

        Substeps are at most ``1 / integration_rate_hz`` long. Returns False (and halts,
        keeping the last finite state) when the state goes non-finite.
        """
        state = self._models[self.armed].integrate(self.t, self.state, tau, dt,
                                                   self.cfg.substeps(dt))
        if not self._accept(state):
            return False
        self.t += dt
        self.tau = (float(tau[0]), float(tau[1]))
        return True

    def _accept(self, state) -> bool:
        if not all(map(math.isfinite, state)):
            self.halted, self.halt_reason = True, 'the state went non-finite'
            return False
        self.state = state
        return True
