"""
The report's metrics (metrics.json) and its summary.md.

:func:`run_metrics` gives the DESIGN 9 metrics of a run (the same function ``simulate`` uses,
:func:`wmr_adp_control.metrics.compute_metrics`); :func:`comparison_metrics` adds what only a
bag with the config and the ground truth gives (W*, the disturbance estimate's error).
:func:`write_summary` writes the Markdown summary. Units are in the metric names (``_m``,
``_rad``, ``_s``, ``_Nm``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from wmr_adp_control.interfaces import CRITIC_WEIGHT_FIELDS
from wmr_adp_control.metrics import compute_metrics
from wmr_adp_control.tools.report.data import RunData
from wmr_adp_control.tools.report.figures import FIGURES

__all__ = ['DESIGN_METRIC_KEYS', 'run_metrics', 'comparison_metrics', 'format_value',
           'write_summary']

# The metrics of DESIGN 9 that a report and ``simulate`` both give (and ``report`` prints).
DESIGN_METRIC_KEYS = ('rms_control_point_error_m', 'rms_position_error_m', 'max_position_error_m',
                      'rms_heading_error_rad', 'critic_convergence_time_s',
                      'critic_weights_final', 'mean_abs_torque_Nm', 'duration_s',
                      'eval_window_s')


def run_metrics(run: RunData, eval_window: Sequence[float], tol: float = 0.05) -> Dict[str, Any]:
    """Return the DESIGN 9 metrics of the run (:func:`wmr_adp_control.metrics.compute_metrics`)."""
    return compute_metrics(run.t, run.control_point_error, run.position_error, run.heading_error,
                           run.tau, run.weights, eval_window, tol=tol)


def comparison_metrics(run: RunData, eval_window: Sequence[float]) -> Dict[str, Any]:
    """
    Return the metrics that compare the run with W* and with the true disturbance.

    ``critic_local_wstar`` and ``critic_wstar_relative_error_final`` (``|W - W*| / |W*|`` at the
    last step) when W* and weights are known; ``rms_d_hat_error`` [m/s^2] over the evaluation
    window when the estimate and the truth are (None without a sample where both are).
    """
    lo, hi = eval_window
    out: Dict[str, Any] = {}
    sel = (run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)
    if run.w_star is not None and len(run.weights):
        err = np.linalg.norm(run.weights - run.w_star, axis=1) / np.linalg.norm(run.w_star)
        out['critic_local_wstar'] = [float(w) for w in run.w_star]
        out['critic_wstar_relative_error_final'] = float(err[-1])
    if run.d_hat is not None and run.d_true is not None:
        diff = (run.d_hat - run.d_true)[sel]
        diff = diff[~np.isnan(diff).any(axis=1)]
        out['rms_d_hat_error'] = (float(np.sqrt(np.mean(np.sum(diff ** 2, axis=1))))
                                  if len(diff) else None)
    return out


def format_value(v) -> str:
    """Return a metric value as the summary and the console show it (4 significant digits)."""
    if v is None:
        return '–'
    if isinstance(v, float):
        return f'{v:.4g}'
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(format_value(x) for x in v) + ']'
    return str(v)


def write_summary(out: Path, metrics: Dict[str, Any], run: RunData, figures: List[str],
                  bag_path: str, config: Optional[str]) -> None:
    """
    Write ``out/summary.md``.

    Bag, config, control steps and evaluation window; the metrics table; the final critic
    weights (and W*); the ``figures`` written; the run's notes; the message count per topic.
    """
    lines = ['# Run report', '',
             f'- bag: `{bag_path}`' + (' (recovered: the recorder did not close it)'
                                       if run.recovered else ''),
             f'- config: `{config}`' if config else '- config: none',
             f'- control steps: {len(run.t)} (dt = {run.dt * 1e3:.3g} ms), '
             f't = {run.t[0]:.2f} ... {run.t[-1]:.2f} s' if len(run.t) else '- no control steps',
             f"- evaluation window: {metrics['eval_window_s'][0]:g} ... "
             f"{metrics['eval_window_s'][1]:g} s ({metrics['samples_in_window']} samples)",
             '', '## Metrics', '', '| metric | value |', '|---|---|']
    for k, v in metrics.items():
        if k in ('critic_weights_final',):
            continue
        lines.append(f'| `{k}` | {format_value(v)} |')
    if metrics.get('critic_weights_final'):
        lines += ['', 'Final critic weights (basis ' + ', '.join(CRITIC_WEIGHT_FIELDS) + '):',
                  '', '`' + format_value(metrics['critic_weights_final']) + '`']
        if run.w_star is not None:
            lines += ['', run.w_star_note + ':', '', '`' + format_value(list(run.w_star)) + '`']
    lines += ['', '## Figures', '']
    for name in figures:
        lines += [f'### {FIGURES.get(name, name)}', '', f'![{FIGURES.get(name, name)}]({name})',
                  '']
    notes = list(run.notes) + ([run.w_star_note] if run.w_star is None and run.w_star_note
                               else [])
    if notes:
        lines += ['## Notes', ''] + [f'- {n}' for n in notes] + ['']
    lines += ['## Messages per topic', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{k}` | {v} |' for k, v in sorted(run.counts.items())]
    (out / 'summary.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')
