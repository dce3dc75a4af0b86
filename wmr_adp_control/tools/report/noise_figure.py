"""
The figure of ``bench sensors``: wheel torque and ``d_hat`` with and without sensor noise.

Plotting only: the series come computed (:mod:`wmr_adp_control.tools.bench.sensors`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Sequence

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from wmr_adp_control.tools.report.figures import legend_below, STYLE

matplotlib.use('Agg')

__all__ = ['noise_figure']


def noise_figure(series: Sequence[Dict[str, object]], path: Path, title: str) -> None:
    """
    Write the torque and ``d_hat`` panels of ``series`` to ``path`` (PNG).

    Each entry: ``label`` and the arrays ``t`` [s], ``tau_R`` [N m], ``d_hat_1``, ``d_true_1``
    [m/s^2] over the same window, drawn in order (the last on top). The true ``d`` is drawn
    once, from the last entry.
    """
    with plt.rc_context(STYLE):
        fig, (a, b) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
        for i, s in enumerate(series):
            t = np.asarray(s['t'])
            alpha = 0.45 if i == 0 and len(series) > 1 else 0.95
            a.plot(t, s['tau_R'], label=str(s['label']), lw=0.9, alpha=alpha, zorder=2 + i)
            b.plot(t, s['d_hat_1'], label=str(s['label']), lw=0.9, alpha=alpha, zorder=2 + i)
        last = series[-1]
        b.plot(last['t'], last['d_true_1'], 'k--', lw=1.0, zorder=9,
               label=f"true d ({last['label']})")
        a.set_ylabel('right-wheel torque [N m]')
        b.set_ylabel('d_hat, axis 1 [m/s^2]')
        b.set_xlabel('t [s]')
        fig.suptitle(title)
        legend_below(fig, (a, b), ncol=2)
        fig.savefig(path)
        plt.close(fig)
