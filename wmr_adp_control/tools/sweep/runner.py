"""
The sweep's runs (DESIGN 21): planning them, and one run in a worker.

:func:`plan` turns a validated spec into :class:`Job` objects (the draws are made here, in the
caller, from ``(seed, index)`` only); :func:`run_job` simulates one job and classifies it.
A job carries the base scenario's text, not its path, so a worker on another machine needs
the package but not the caller's files.
"""
from __future__ import annotations

from dataclasses import dataclass
import hashlib
import math
import os
import tempfile
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import (CONTROLLER_SPECS, ESTIMATOR_NODE_SPECS, load_scenario,
                                    Scenario, SIMULATION_SPECS, TRAJECTORY_SPECS)
from wmr_adp_control.tools.simulate import log_metrics
from wmr_adp_control.tools.sweep.draws import (draw, FailureBounds, for_plant, overrides,
                                               SweepSpec)
from wmr_sim.paramspec import ConfigError
from wmr_sim.plant_config import PLANT_SPECS
from wmr_sim.plants import make_plant

__all__ = ['Job', 'plan', 'run_job', 'base_values', 'longest_saturation_s', 'classify']

_SPECS = {'plant': PLANT_SPECS, 'trajectory': TRAJECTORY_SPECS, 'controller': CONTROLLER_SPECS,
          'estimator': ESTIMATOR_NODE_SPECS, 'simulation': SIMULATION_SPECS}


@dataclass(frozen=True)
class Job:
    """One run: draw ``index`` simulated with ``method`` for ``duration`` [s]."""

    index: int
    method: str
    params: Dict[str, float]       # name -> number drawn
    overrides: Tuple[str, ...]     # section.key=value, as simulate --set takes them
    duration: float                # [s]
    base_text: str                 # the base scenario file's content
    failure: FailureBounds
    plant: str = 'analytic'        # the simulated plant (wmr_sim.plants.PLANT_ENGINES)


def base_values(sc: Scenario, keys: Sequence[str]) -> Dict[str, Any]:
    """Return each ``section.key``'s value in the scenario (its default when not in the file)."""
    out: Dict[str, Any] = {}
    for key in keys:
        section, _, name = key.partition('.')
        values = sc.sections.get(section, {})
        if name in values:
            out[key] = values[name]
            continue
        spec = [s for s in _SPECS.get(section, ()) if s.name == name]
        if spec:
            out[key] = spec[0].default
    return out


def plan(spec: SweepSpec, base_path: str, runs: int, duration: float, seed: int,
         methods: Sequence[str], plant: str = 'analytic') -> List[Job]:
    """
    Return the jobs, run index major, method minor: every method simulates the same draw.

    ``plant`` (a key of :data:`wmr_sim.plants.PLANT_ENGINES`) is what every job simulates;
    the spec applies as :func:`~.draws.for_plant` gives it for that plant.

    Raises
    ------
    ConfigError
        When a drawn key is unknown or a range leaves its parameter's limits (each range's
        ends are tried against the base scenario before anything runs; on the MuJoCo plant
        the plant is built at both ends too).

    """
    spec = for_plant(spec, plant)
    with open(base_path, encoding='utf-8') as fh:
        text = fh.read()
    window = [duration * spec.eval_window[0], duration * spec.eval_window[1]]
    fixed = [f'simulation.eval_window_s={window}']
    base_sc = load_scenario(base_path, list(spec.fixed) + fixed)
    base = base_values(base_sc, [p.key for p in spec.params])
    _check_ends(spec, base_path, base, fixed, plant)
    jobs = []
    for index in range(runs):
        drawn = draw(spec, seed, index)
        ov = tuple(overrides(spec, drawn, base) + fixed)
        jobs.extend(Job(index, m, drawn, ov + (f'controller.method={m}',), duration, text,
                        spec.failure, plant) for m in methods)
    return jobs


def _check_ends(spec: SweepSpec, base_path: str, base: Dict[str, Any],
                fixed: List[str], plant: str = 'analytic') -> None:
    """Load the scenario with every range at its low ends, then at its high ends."""
    def load(drawn: Dict[str, float]) -> None:
        sc = load_scenario(base_path, overrides(spec, drawn, base) + fixed)
        if plant != 'analytic':   # what only that plant refuses (MuJoCo: a chassis inertia)
            make_plant(plant, sc.plant, 1.0 / sc.controller.params.rate_hz)

    for side in ('lo', 'hi'):
        try:
            load({p.name: getattr(p, side) for p in spec.params})
        except ConfigError:
            # Which one: each range at this end, the others at their low ends.
            for p in spec.params:
                end = getattr(p, side)
                try:
                    load({q.name: (end if q is p else q.lo) for q in spec.params})
                except ConfigError as exc:
                    msg = str(exc)
                    if msg.startswith('sweep.'):
                        raise
                    raise ConfigError(f'sweep.parameters.{p.name}: at {end:g}: {msg}') from exc
            raise


_FILES: Dict[str, str] = {}


def _scenario_file(text: str) -> str:
    """Write the base scenario once per process (by content) and return its path."""
    digest = hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]
    path = _FILES.get(digest)
    if path is None:
        # Named by content: processes that write it at once write the same bytes.
        path = os.path.join(tempfile.gettempdir(), f'wmr_sweep_base_{digest}.yaml')
        tmp = f'{path}.{os.getpid()}.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            fh.write(text)
        os.replace(tmp, path)
        _FILES[digest] = path
    return path


def longest_saturation_s(log: np.ndarray, torque_limit: float, dt: float) -> float:
    """Return the longest stretch [s] with a wheel torque at ``torque_limit`` [N m]."""
    tau = log[:, [LOG_FIELDS.index('tau_R'), LOG_FIELDS.index('tau_L')]]
    sat = np.any(np.abs(tau) >= torque_limit * (1.0 - 1e-12), axis=1)
    best = run = 0
    for s in sat:
        run = run + 1 if s else 0
        best = max(best, run)
    return best * dt


def classify(metrics: Optional[Dict[str, Any]], completed: bool,
             bounds: FailureBounds) -> Dict[str, Any]:
    """Return ``{'failed': bool, 'reasons': [...]}``: diverged, saturated, error_bound."""
    reasons = []
    rms = metrics.get('rms_control_point_error_m') if metrics else None
    peak = metrics.get('max_control_point_error_m') if metrics else None
    if (not completed or rms is None or not math.isfinite(rms) or peak is None
            or not math.isfinite(peak) or peak > bounds.divergence_error_m):
        reasons.append('diverged')
    if metrics and metrics.get('longest_saturation_s', 0.0) > bounds.saturation_s:
        reasons.append('saturated')
    if rms is not None and math.isfinite(rms) and rms > bounds.rms_control_point_error_m:
        reasons.append('error_bound')
    return {'failed': bool(reasons), 'reasons': reasons}


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def run_job(job: Job) -> Dict[str, Any]:
    """
    Simulate one job and return its record (no wall-clock values: a pure function of the job).

    ``metrics`` are simulate's (``log_metrics``) plus ``longest_saturation_s``; None when the
    run ended before its evaluation window.
    """
    sc = load_scenario(_scenario_file(job.base_text), list(job.overrides))
    out = run_closed_loop(sc, job.duration, engine=job.plant)
    cp = sc.controller.params
    dt = 1.0 / cp.rate_hz
    log = out['log']
    state = log[:, [LOG_FIELDS.index(f) for f in ('x', 'y', 'psi', 'x1_1', 'x1_2')]]
    completed = len(log) == int(round(job.duration / dt)) and bool(np.isfinite(state).all())
    try:
        metrics: Optional[Dict[str, Any]] = log_metrics(sc, out)
    except ValueError:       # no samples in the evaluation window: it stopped before
        metrics = None
    if metrics is not None:
        metrics['longest_saturation_s'] = longest_saturation_s(log, cp.torque_limit, dt)
        metrics = {k: _finite(v) for k, v in metrics.items()}
    return {'index': job.index, 'method': job.method, 'params': dict(job.params),
            'overrides': list(job.overrides), 'metrics': metrics,
            'failure': classify(metrics, completed, job.failure)}
