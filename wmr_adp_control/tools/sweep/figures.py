"""
The sweep's figures (DESIGN 21), drawn with matplotlib's Agg backend.

``error_cdf.png``: the empirical CDF of each method's RMS control-point error [m];
``error_vs_params.png``: that error against each drawn parameter, one panel per parameter,
failed runs marked with a cross.
"""
from __future__ import annotations

import math
import os
from typing import Any, Dict, List, Sequence

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from wmr_adp_control.tools.report.figures import STYLE

# Files, not a display (pyplot is imported, no figure exists yet).
matplotlib.use('Agg')

__all__ = ['FIGURES', 'make_figures']

FIGURES = ('error_cdf.png', 'error_vs_params.png')
ERROR = 'rms_control_point_error_m'


def _error(run: Dict[str, Any]) -> float:
    m = run['metrics']
    v = m.get(ERROR) if m else None
    return float(v) if v is not None else math.nan


def make_figures(runs: Sequence[Dict[str, Any]], methods: Sequence[str], bound: float,
                 out_dir: str) -> List[str]:
    """
    Write the figures into ``out_dir``; return their file names.

    ``bound`` [m] is the failure bound on the RMS error, drawn as a line.
    """
    # The report's style without its constrained layout, which takes seconds on the grid.
    plt.rcParams.update({**STYLE, 'figure.constrained_layout.use': False})
    colours = {m: f'C{i}' for i, m in enumerate(methods)}
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for m in methods:
        e = np.sort([x for x in (_error(r) for r in runs if r['method'] == m)
                     if math.isfinite(x)])
        n = sum(r['method'] == m for r in runs)
        if len(e):
            # Runs without metrics (stopped early) keep the CDF below 1.
            ax.step(e, np.arange(1, len(e) + 1) / n, where='post', color=colours[m], label=m)
    ax.axvline(bound, color='k', ls='--', lw=0.8, label='failure bound')
    ax.set_xscale('log')
    ax.set_xlabel('RMS control-point error over the evaluation window [m]')
    ax.set_ylabel('fraction of runs')
    ax.set_ylim(0.0, 1.02)
    ax.set_title('Error CDF per method')
    ax.legend(loc='lower right')
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, FIGURES[0]))
    plt.close(fig)

    names = sorted({k for r in runs for k in r['params']}, key=list(runs[0]['params']).index)
    cols = min(3, max(1, len(names)))
    rows = max(1, math.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        for m in methods:
            mine = [r for r in runs if r['method'] == m]
            for failed, marker in ((False, '.'), (True, 'x')):
                sel = [r for r in mine if r['failure']['failed'] == failed]
                ax.scatter([r['params'][name] for r in sel], [_error(r) for r in sel],
                           s=10, marker=marker, color=colours[m],
                           label=m if not failed else f'{m} (failed)')
        ax.axhline(bound, color='k', ls='--', lw=0.8)
        ax.set_yscale('log')
        ax.set_xlabel(name)
        ax.ticklabel_format(axis='x', style='sci', scilimits=(-3, 4))   # seeds: 1e6, not 7 digits
        ax.set_ylabel('RMS error [m]')
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    fig.suptitle('RMS control-point error against each drawn parameter')
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc='lower center', ncol=min(4, max(1, len(labels))),
               frameon=False)
    fig.subplots_adjust(left=0.08, right=0.98, top=1.0 - 0.5 / (2.6 * rows),
                        bottom=0.7 / (2.6 * rows), hspace=0.55, wspace=0.35)
    fig.savefig(os.path.join(out_dir, FIGURES[1]))
    plt.close(fig)
    return list(FIGURES)
