"""
The scenario as a ROS parameter file (DESIGN 8.6).

One top-level key per section (the node of that name reads it), ``ros__parameters`` under it,
dotted keys nested; numbers typed as the nodes declare them (an integer given for a float
parameter is written as a float).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict

from wmr_adp_control.config import (CONTROLLER_SPECS, ESTIMATOR_NODE_SPECS, SIMULATION_SPECS,
                                    TRAJECTORY_SPECS)
from wmr_sim.plant_config import PLANT_SPECS

import yaml

__all__ = ['write_config']


def _specs() -> Dict[str, Dict[str, Any]]:
    return {sec: {s.name: s for s in specs} for sec, specs in (
        ('plant', PLANT_SPECS), ('trajectory', TRAJECTORY_SPECS),
        ('controller', CONTROLLER_SPECS), ('estimator', ESTIMATOR_NODE_SPECS),
        ('simulation', SIMULATION_SPECS))}


def _unflatten(flat: Dict[str, Any]) -> Dict[str, Any]:
    tree: Dict[str, Any] = {}
    for key, value in flat.items():
        node = tree
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return tree


def write_config(sections: Dict[str, Dict[str, Any]], path: Path) -> None:
    """
    Write the scenario ``sections`` to ``path`` as a ROS parameter file.

    Keys are nested, numbers typed as the nodes declare them (``--set trajectory.speed=1``
    must reach the node as the double 1.0), tuples written as lists.
    """
    specs = _specs()
    doc = {}
    for sec, values in sections.items():
        typed = {}
        for key, value in values.items():
            spec = specs.get(sec, {}).get(key)
            kind = spec.kind if spec is not None else None
            if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif kind == 'float_list' and isinstance(value, (list, tuple)):
                value = [float(v) for v in value]
            elif isinstance(value, tuple):
                value = list(value)
            typed[key] = value
        doc[sec] = {'ros__parameters': _unflatten(typed)}
    path.write_text('# Written by demo: the scenario as run (overrides applied).\n'
                    + yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
