"""
The figure of ``bench friction``: tracking error and peak slip against the patch friction.

Plotting only: the rows come computed (:mod:`wmr_adp_control.tools.bench.friction`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Sequence

import matplotlib
import matplotlib.pyplot as plt

from wmr_adp_control.tools.report.figures import legend_below, STYLE

matplotlib.use('Agg')

__all__ = ['friction_figure']


def friction_figure(runs: Sequence[Dict[str, Any]], methods: Sequence[str],
                    limits: Dict[str, float], path: Path, title: str) -> None:
    """
    Write the error and peak-slip panels against the patch mu (log-log) to ``path`` (PNG).

    ``runs``: rows with ``method``, ``mu``, ``rms_control_point_error_m``,
    ``max_control_point_error_m`` and ``peak_slip_mps`` (None where a run has no window); one
    line per method in ``methods`` (RMS solid, max dashed in the same colour). ``limits``:
    labelled values of mu drawn as vertical lines (the first solid, the others dotted).
    """
    with plt.rc_context(STYLE):
        fig, (a, b) = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True)
        for i, method in enumerate(methods):
            rows = sorted((r for r in runs if r['method'] == method), key=lambda r: r['mu'])
            colour = f'C{i % 10}'
            for ax, key, style, label in (
                    (a, 'rms_control_point_error_m', '-o', method),
                    (a, 'max_control_point_error_m', '--', f'_{method} max'),
                    (b, 'peak_slip_mps', '-o', method)):
                pts = [(r['mu'], r[key]) for r in rows if r[key] is not None and r[key] > 0]
                if pts:
                    ax.plot(*zip(*pts), style, color=colour, ms=3, label=label,
                            lw=1.1 if style != '--' else 0.8)
        for k, (label, mu) in enumerate(limits.items()):
            for ax in (a, b):
                ax.axvline(mu, color='k', lw=1.0, ls='-' if k == 0 else ':',
                           label=f'{label} = {mu:.4f}')
        a.plot([], [], 'k-', lw=1.1, label='RMS over the window (solid)')
        a.plot([], [], 'k--', lw=0.8, label='max over the window (dashed)')
        for ax in (a, b):
            ax.set_xscale('log')
            ax.set_yscale('log')
        a.set_ylabel('control-point error |x1| [m]')
        b.set_ylabel('peak slip speed [m/s]')
        b.set_xlabel('patch friction mu')
        fig.suptitle(title)
        legend_below(fig, (a, b), ncol=4)
        fig.savefig(path)
        plt.close(fig)
