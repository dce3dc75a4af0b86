"""
The simulated plants by name: the analytic model and the physics engine (DESIGN 24).

Both have :class:`wmr_sim.plant.Plant`'s contract. :func:`make_plant` loads a plant's module
when it is first asked for, as a plugin registry does, so a process that runs the analytic
plant never loads MuJoCo (a quarter of a second at start-up).
"""
from __future__ import annotations

import importlib
from typing import Dict, Tuple

from wmr_sim.plant_config import PlantConfig

__all__ = ['PLANT_ENGINES', 'make_plant']

# name -> (module, class)
PLANT_ENGINES: Dict[str, Tuple[str, str]] = {
    'analytic': ('wmr_sim.plant', 'Plant'),
    'mujoco': ('wmr_sim.mujoco_plant', 'MujocoPlant'),
}


def make_plant(engine: str, cfg: PlantConfig, period: float):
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
