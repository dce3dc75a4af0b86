"""
The simulated plants by name: the analytic model and the physics engine (DESIGN 24).

Both have the contract :class:`SimulatedPlant` states, the one the plant node and the offline
closed loop use. :func:`make_plant` loads a plant's module when it is first asked for, as a
plugin registry does, so a process that runs the analytic plant never loads MuJoCo (a quarter
of a second at start-up). :data:`PLANT_EXECUTABLES` names the installed executable (and the
``composed`` component) that runs each plant as the node ``plant``.
"""
from __future__ import annotations

import importlib
from typing import Dict, Optional, Protocol, Sequence, Tuple

from wmr_sim.model import PlantEval, PlantParams
from wmr_sim.plant_config import PlantConfig

__all__ = ['PLANT_ENGINES', 'PLANT_EXECUTABLES', 'SimulatedPlant', 'make_plant']

# name -> (module, class)
PLANT_ENGINES: Dict[str, Tuple[str, str]] = {
    'analytic': ('wmr_sim.plant', 'Plant'),
    'mujoco': ('wmr_sim.mujoco_plant', 'MujocoPlant'),
}
# name -> the executable (setup.py) and composed component of the node 'plant' on it
PLANT_EXECUTABLES: Dict[str, str] = {'analytic': 'plant', 'mujoco': 'plant_mujoco'}


class SimulatedPlant(Protocol):
    """
    What the plant node and the closed loop use of a simulated plant (DESIGN 2.5, 24).

    ``state`` is ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` at time ``t`` [s] after ``k``
    lockstep steps of ``period`` [s] (``substeps`` integration steps each); ``tau`` [N m] the
    torque applied over the last interval. A plant is not ``armed`` (no exogenous inputs)
    until :meth:`arm`; a ``halted`` one keeps its last good state and says why.
    """

    cfg: PlantConfig
    params: PlantParams
    period: float
    substeps: int
    k: int
    t: float
    state: Tuple[float, ...]
    tau: Tuple[float, float]
    armed: bool
    armed_at: Optional[float]
    halted: bool
    halt_reason: str

    def arm(self) -> bool:
        """Switch the exogenous inputs on from ``t``; True the first time."""

    def step(self, tau: Sequence[float]) -> bool:
        """Integrate one period with ``tau`` held; False (halted) on failure."""

    def advance(self, tau: Sequence[float], dt: float) -> bool:
        """Integrate ``dt`` [s] with ``tau`` held (real time); False (halted) on failure."""

    def evaluate(self, tau: Optional[Sequence[float]] = None) -> PlantEval:
        """Return the truth at the current state under ``tau`` (default: the applied one)."""


def make_plant(engine: str, cfg: PlantConfig, period: float) -> SimulatedPlant:
    """
    Return a new plant of ``engine`` (a key of PLANT_ENGINES) with lockstep ``period`` [s].

    Raises
    ------
    KeyError
        For an unknown engine.
    wmr_sim.paramspec.ConfigError
        For parameters the plant refuses.

    """
    module, cls = PLANT_ENGINES[engine]
    return getattr(importlib.import_module(module), cls)(cfg, period)
