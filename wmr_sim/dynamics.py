"""
The model a plant steps: the compiled one where it exists, else the Python one (DESIGN 20).

:func:`dynamics_model` returns an object with ``integrate(t, state, tau, duration, substeps)``
and ``evaluate(t, state, tau)``, the contracts of :func:`wmr_sim.integrator.integrate` and
:func:`wmr_sim.model.evaluate` bound to one :class:`~wmr_sim.model.PlantParams`. The
kinematic-slip models run compiled (:mod:`wmr_sim.compiled_model`, the same results); the
traction model runs in Python.
"""
from __future__ import annotations

from typing import NamedTuple, Sequence, Tuple, Union

from wmr_sim.compiled_model import compiled_dynamics, CompiledDynamics
from wmr_sim.integrator import integrate
from wmr_sim.model import evaluate, PlantEval, PlantParams

__all__ = ['dynamics_model', 'PythonDynamics', 'Dynamics']


class PythonDynamics(NamedTuple):
    """The pure-Python model of ``params`` (:mod:`wmr_sim.model`, :mod:`wmr_sim.integrator`)."""

    params: PlantParams

    def integrate(self, t: float, state: Sequence[float], tau: Sequence[float],
                  duration: float, substeps: int) -> Tuple[float, ...]:
        """Integrate ``duration`` [s] in ``substeps`` RK4 steps with ``tau`` [N m] held."""
        return integrate(t, state, tau, duration, substeps, self.params)

    def evaluate(self, t: float, state: Sequence[float], tau: Sequence[float]) -> PlantEval:
        """Evaluate the dynamics at ``(t, state)`` under ``tau``."""
        return evaluate(t, state, tau, self.params)


Dynamics = Union[CompiledDynamics, PythonDynamics]


def dynamics_model(p: PlantParams) -> Dynamics:
    """Return the fastest model of ``p``: compiled for kinematic slip, Python for traction."""
    compiled = compiled_dynamics(p)
    return compiled if compiled is not None else PythonDynamics(p)
