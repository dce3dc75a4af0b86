"""
The sweep's per-method summary and its table (DESIGN 21).

Percentiles are nearest-rank over the runs that have metrics (a run that stopped before its
evaluation window has none; it counts as a failure).
"""
from __future__ import annotations

from typing import Any, Dict, List, Sequence

from wmr_adp_control.tools.bench.common import fmt, md_table, percentiles

__all__ = ['ERRORS', 'summarise', 'summary_table']

# Errors summarised [m]: RMS and largest control-point error |x1| over the evaluation window.
ERRORS = ('rms_control_point_error_m', 'max_control_point_error_m')
REASONS = ('diverged', 'saturated', 'error_bound')


def summarise(runs: Sequence[Dict[str, Any]], methods: Sequence[str]) -> Dict[str, Any]:
    """
    Return ``{method: {n, failures, failure_rate, reasons, <error>: {p50, p95, max}}}``.

    ``reasons`` counts the runs failed for each reason (a run may have several).
    """
    out: Dict[str, Any] = {}
    for m in methods:
        mine = [r for r in runs if r['method'] == m]
        failed = [r for r in mine if r['failure']['failed']]
        entry: Dict[str, Any] = {
            'n': len(mine), 'failures': len(failed),
            'failure_rate': len(failed) / len(mine) if mine else None,
            'reasons': {k: sum(k in r['failure']['reasons'] for r in mine) for k in REASONS}}
        for key in ERRORS:
            vals = [r['metrics'][key] for r in mine
                    if r['metrics'] and r['metrics'].get(key) is not None]
            if vals:
                p = percentiles(vals, (50, 95))
                entry[key] = {'p50': p['p50'], 'p95': p['p95'], 'max': p['max'], 'n': len(vals)}
            else:
                entry[key] = {'p50': None, 'p95': None, 'max': None, 'n': 0}
        out[m] = entry
    return out


def summary_table(summary: Dict[str, Any]) -> str:
    """Return the summary as a markdown table (errors in mm)."""
    header = ['method', 'runs', 'RMS p50 [mm]', 'RMS p95 [mm]', 'RMS max [mm]', 'max p50 [mm]',
              'max p95 [mm]', 'max max [mm]', 'failure rate', 'diverged', 'saturated',
              'error bound']
    rows: List[List[Any]] = []
    for m, e in summary.items():
        rms, peak = e[ERRORS[0]], e[ERRORS[1]]
        rate = e['failure_rate']
        rows.append([m, e['n'], *(fmt(rms[q], 3, 1e3) for q in ('p50', 'p95', 'max')),
                     *(fmt(peak[q], 3, 1e3) for q in ('p50', 'p95', 'max')),
                     '–' if rate is None else f'{100 * rate:.1f} %',
                     *(e['reasons'][k] for k in REASONS)])
    return md_table(header, rows)
