"""
The ``sweep:`` section of a sweep file and the per-run parameter draws (DESIGN 21).

Pure: no I/O. :func:`parse_spec` validates the section (a bad key or range raises
:class:`~wmr_sim.paramspec.ConfigError` naming it), :func:`draw` draws one run's numbers from
``(seed, index)`` alone, and :func:`overrides` turns them into ``section.key=value`` strings
(the syntax of ``simulate --set``).

Kinds of draw, each over ``[lo, hi]`` and recorded as the number drawn:

``uniform``
    the parameter's value (a list parameter gets the value in every element).
``relative``
    ``f``: the value is ``base * (1 + u)`` with ``u`` in ``[-f, f]``; ``u`` is recorded.
``scale``
    the value is ``base * u``; ``u`` is recorded.
``shift``
    the value is ``base + u`` (every element of a list); ``u`` is recorded.
``integer``
    an integer value in ``[lo, hi]`` (both included), e.g. a seed.

``index: i`` applies the draw to element ``i`` of a list parameter only; ``index: [i, j]`` to
elements ``i`` and ``j`` (the same number: e.g. both x edges of a patch rectangle).

``plants: [name, ...]`` (names of :data:`wmr_sim.plants.PLANT_ENGINES`) limits a draw to runs
on those plants; without it a draw applies on every plant. :func:`for_plant` keeps a plant's
draws (a draw's stream depends on its name only, so leaving some out changes no other).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import json
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union
import zlib

import numpy as np

from wmr_adp_control.config import SECTIONS
from wmr_adp_control.controllers.params import METHODS
from wmr_sim.paramspec import ConfigError
from wmr_sim.plants import PLANT_ENGINES

__all__ = ['KINDS', 'ParamDraw', 'FailureBounds', 'SweepSpec', 'parse_spec', 'for_plant', 'draw',
           'overrides', 'run_rng']

KINDS = ('uniform', 'relative', 'scale', 'shift', 'integer')
_TOP_KEYS = ('scenario', 'methods', 'eval_window', 'set', 'plant_set', 'parameters', 'failure')
_FAILURE_KEYS = ('rms_control_point_error_m', 'saturation_s', 'divergence_error_m')


@dataclass(frozen=True)
class ParamDraw:
    """One drawn parameter: ``name`` (as reported), its ``key`` and the draw's kind and range."""

    name: str
    key: str            # section.key, e.g. 'plant.robot.m_G'
    kind: str           # one of KINDS
    lo: float
    hi: float
    index: Union[None, int, Tuple[int, ...]] = None   # one element, or several (a list)
    plants: Optional[Tuple[str, ...]] = None          # the plants it applies on (None: all)


@dataclass(frozen=True)
class FailureBounds:
    """What makes a run a failure (DESIGN 21)."""

    rms_control_point_error_m: float = 0.05   # RMS |x1| over the window above this [m]
    saturation_s: float = 1.0                 # a wheel torque at its limit for longer [s]
    divergence_error_m: float = 2.0           # |x1| above this, or a non-finite state [m]


@dataclass(frozen=True)
class SweepSpec:
    """A validated ``sweep:`` section."""

    scenario: str                      # base scenario file, as written
    methods: Tuple[str, ...]
    eval_window: Tuple[float, float]   # metrics window as fractions of the duration
    fixed: Tuple[str, ...]             # overrides every run gets
    params: Tuple[ParamDraw, ...]
    failure: FailureBounds
    plant_fixed: Tuple[Tuple[str, Tuple[str, ...]], ...] = ()   # (plant, its overrides)


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def _range(where: str, value: Any) -> Tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f'{where}: expected [lo, hi], got {value!r}')
    lo, hi = _number(where, value[0]), _number(where, value[1])
    if lo > hi:
        raise ConfigError(f'{where}: lo {lo} is above hi {hi}')
    return lo, hi


def _check_keys(where: str, given: Mapping[str, Any], allowed: Sequence[str]) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ConfigError(f'{where}.{unknown[0]}: unknown key (expected one of '
                          f"{', '.join(allowed)})")


def _param(name: str, entry: Any) -> ParamDraw:
    where = f'sweep.parameters.{name}'
    if not isinstance(entry, Mapping):
        raise ConfigError(f'{where}: expected a mapping with key and one of {", ".join(KINDS)}')
    _check_keys(where, entry, ('key', 'index', 'plants') + KINDS)
    key = entry.get('key')
    section, dot, rest = str(key).partition('.')
    if not isinstance(key, str) or not dot or not rest or section not in SECTIONS:
        raise ConfigError(f'{where}.key: expected section.name with a section of '
                          f"{', '.join(SECTIONS)}, got {key!r}")
    kinds = [k for k in KINDS if k in entry]
    if len(kinds) != 1:
        raise ConfigError(f'{where}: give exactly one of {", ".join(KINDS)}')
    kind = kinds[0]
    if kind == 'relative':
        f = _number(f'{where}.relative', entry[kind])
        if not 0.0 <= f < 1.0:
            raise ConfigError(f'{where}.relative: {f} must be in [0, 1)')
        lo, hi = -f, f
    else:
        lo, hi = _range(f'{where}.{kind}', entry[kind])
        if kind == 'integer' and not (lo.is_integer() and hi.is_integer()):
            raise ConfigError(f'{where}.integer: expected integer bounds, got {entry[kind]!r}')
    index = entry.get('index')

    def bad_index(i: Any) -> bool:
        return isinstance(i, bool) or not isinstance(i, int) or i < 0

    if isinstance(index, list):
        if not index or any(bad_index(i) for i in index) or len(set(index)) != len(index):
            raise ConfigError(f'{where}.index: expected element indices >= 0, each once, '
                              f'got {index!r}')
        index = tuple(index)
    elif index is not None and bad_index(index):
        raise ConfigError(f'{where}.index: expected an element index >= 0, got {index!r}')
    plants = entry.get('plants')
    if plants is not None:
        if (not isinstance(plants, list) or not plants
                or any(p not in PLANT_ENGINES for p in plants)):
            raise ConfigError(f'{where}.plants: expected a list of plants of '
                              f"{', '.join(PLANT_ENGINES)}, got {plants!r}")
        plants = tuple(plants)
    return ParamDraw(name, key, kind, lo, hi, index, plants)


def parse_spec(doc: Any) -> SweepSpec:
    """
    Validate a sweep file's content (``{'sweep': {...}}``).

    Raises
    ------
    ConfigError
        Naming the offending key, e.g. ``sweep.parameters.mass.relative``.

    """
    if not isinstance(doc, Mapping) or 'sweep' not in doc:
        raise ConfigError("sweep: the file needs a top-level 'sweep:' section")
    extra = sorted(str(k) for k in doc if k != 'sweep')
    if extra:
        raise ConfigError(f"{extra[0]}: unknown top-level key (a sweep file has 'sweep:' only)")
    s = doc['sweep']
    if not isinstance(s, Mapping):
        raise ConfigError('sweep: expected a mapping')
    _check_keys('sweep', s, _TOP_KEYS)
    scenario = s.get('scenario', 'wmr.yaml')
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError(f'sweep.scenario: expected a file name, got {scenario!r}')
    methods = tuple(s.get('methods', ('dob_adp',)))
    for m in methods:
        if m not in METHODS:
            raise ConfigError(f"sweep.methods: {m!r} is not one of {', '.join(METHODS)}")
    if not methods:
        raise ConfigError('sweep.methods: name at least one method')
    lo, hi = _range('sweep.eval_window', s.get('eval_window', [0.5, 1.0]))
    if not 0.0 <= lo < hi <= 1.0:
        raise ConfigError('sweep.eval_window: expected fractions 0 <= start < end <= 1')
    fixed = s.get('set', []) or []
    if not isinstance(fixed, list) or not all(isinstance(x, str) and '=' in x for x in fixed):
        raise ConfigError("sweep.set: expected a list of 'section.key=value' strings")
    plant_set = s.get('plant_set', {}) or {}
    if not isinstance(plant_set, Mapping):
        raise ConfigError("sweep.plant_set: expected plant: ['section.key=value', ...]")
    plant_fixed = []
    for plant, extra in plant_set.items():
        if plant not in PLANT_ENGINES:
            raise ConfigError(f'sweep.plant_set.{plant}: not a plant (one of '
                              f"{', '.join(PLANT_ENGINES)})")
        if not isinstance(extra, list) or not all(isinstance(x, str) and '=' in x
                                                  for x in extra):
            raise ConfigError(f'sweep.plant_set.{plant}: expected a list of '
                              "'section.key=value' strings")
        plant_fixed.append((str(plant), tuple(extra)))
    params = s.get('parameters', {}) or {}
    if not isinstance(params, Mapping):
        raise ConfigError('sweep.parameters: expected a mapping of name to draw')
    failure = s.get('failure', {}) or {}
    if not isinstance(failure, Mapping):
        raise ConfigError('sweep.failure: expected a mapping')
    _check_keys('sweep.failure', failure, _FAILURE_KEYS)
    bounds = {}
    for k in _FAILURE_KEYS:
        if k in failure:
            bounds[k] = _number(f'sweep.failure.{k}', failure[k])
            if not bounds[k] > 0:
                raise ConfigError(f'sweep.failure.{k}: must be > 0')
    return SweepSpec(scenario, methods, (lo, hi), tuple(fixed),
                     tuple(_param(str(n), e) for n, e in params.items()),
                     FailureBounds(**bounds), tuple(plant_fixed))


def for_plant(spec: SweepSpec, plant: str) -> SweepSpec:
    """
    Return ``spec`` as it applies on ``plant``: its draws only, its ``plant_set`` in ``fixed``.

    The other plants' draws and fixed overrides are left out (with none of either, the spec
    is ``spec`` itself: the runs are those of a spec that never named other plants).
    """
    if plant not in PLANT_ENGINES:
        raise ConfigError(f"--plant: {plant!r} is not one of {', '.join(PLANT_ENGINES)}")
    extra = tuple(o for name, fixed in spec.plant_fixed if name == plant for o in fixed)
    return replace(spec, fixed=spec.fixed + extra, plant_fixed=(),
                   params=tuple(p for p in spec.params if p.plants is None or plant in p.plants))


def run_rng(seed: int, index: int, name: str) -> np.random.Generator:
    """Return the generator of parameter ``name`` in run ``index``: a function of those alone."""
    return np.random.default_rng([int(seed), int(index), zlib.crc32(name.encode('utf-8'))])


def draw(spec: SweepSpec, seed: int, index: int) -> Dict[str, float]:
    """
    Draw run ``index``'s numbers (name -> the number drawn, see the module's kinds).

    Each parameter has a stream of its own: adding or reordering parameters leaves the others'
    draws unchanged, and no draw depends on the worker or the order of the runs.
    """
    out: Dict[str, float] = {}
    for p in spec.params:
        rng = run_rng(seed, index, p.name)
        if p.kind == 'integer':
            out[p.name] = int(rng.integers(int(p.lo), int(p.hi), endpoint=True))
        else:
            out[p.name] = float(rng.uniform(p.lo, p.hi)) if p.hi > p.lo else float(p.lo)
    return out


def _apply(p: ParamDraw, base: Any, u: float) -> Any:
    def one(b: Any) -> Any:
        if p.kind == 'integer':
            return int(u)
        if p.kind == 'uniform':
            return float(u)
        if isinstance(b, bool) or not isinstance(b, (int, float)):
            raise ConfigError(f'sweep.parameters.{p.name}: {p.kind} needs a numeric {p.key}, '
                              f'got {b!r}')
        b = float(b)
        return b * (1.0 + u) if p.kind == 'relative' else b * u if p.kind == 'scale' else b + u

    if isinstance(base, (list, tuple)):
        if p.index is None:
            return [one(b) for b in base]
        chosen = (p.index,) if isinstance(p.index, int) else p.index
        for i in chosen:
            if i >= len(base):
                raise ConfigError(f'sweep.parameters.{p.name}.index: {i} is past the '
                                  f'{len(base)} elements of {p.key}')
        return [one(b) if i in chosen else b for i, b in enumerate(base)]
    if p.index is not None:
        raise ConfigError(f'sweep.parameters.{p.name}.index: {p.key} is not a list')
    return one(base)


def overrides(spec: SweepSpec, drawn: Mapping[str, float],
              base: Mapping[str, Any]) -> List[str]:
    """
    Return the run's ``section.key=value`` overrides: the fixed ones, then one per drawn key.

    ``base`` maps each drawn key to its value in the base scenario. Draws on one key (for
    example two elements of a list) apply in turn. Values are written as JSON (valid YAML
    flow), so floats round-trip exactly.
    """
    values: Dict[str, Any] = {}
    for p in spec.params:
        if p.key not in base:
            raise ConfigError(f'sweep.parameters.{p.name}.key: {p.key} is not a parameter')
        values[p.key] = _apply(p, values.get(p.key, base[p.key]), drawn[p.name])
    return list(spec.fixed) + [f'{k}={json.dumps(v)}' for k, v in values.items()]
