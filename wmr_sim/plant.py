"""
The simulated robot as a stateful object over the pure dynamics (DESIGN 2.5).

:func:`wmr_sim.integrator.integrate` is the transition (a pure function of time, state and the
torque held over the interval); :class:`Plant` keeps the state and the time and is what the
plant node and the offline closed loop step. Lockstep steps land exactly on ``k * period``;
real-time intervals accumulate.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

from wmr_sim.integrator import integrate
from wmr_sim.model import evaluate, PlantEval
from wmr_sim.plant_config import PlantConfig

__all__ = ['Plant']


class Plant:
    """
    State ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` of the robot at time ``t`` [s].

    Parameters
    ----------
    cfg : PlantConfig
        Dynamics, integration rate and initial pose.
    period : float
        Lockstep control period [s] of :meth:`step`.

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

    def evaluate(self) -> PlantEval:
        """Evaluate the dynamics at the current state under the last applied torque."""
        return evaluate(self.t, self.state, self.tau, self.params)

    def step(self, tau: Sequence[float]) -> bool:
        """
        Integrate one period from ``t_k`` with ``tau`` held; ``t`` becomes ``(k + 1) period``.

        Returns False (and halts, keeping the last finite state) when the state goes
        non-finite.
        """
        state = integrate(self.t, self.state, tau, self.period, self.substeps, self.params)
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
        state = integrate(self.t, self.state, tau, dt, self.cfg.substeps(dt), self.params)
        if not self._accept(state):
            return False
        self.t += dt
        self.tau = (float(tau[0]), float(tau[1]))
        return True

    def _accept(self, state) -> bool:
        if not all(math.isfinite(v) for v in state):
            self.halted = True
            return False
        self.state = state
        return True
