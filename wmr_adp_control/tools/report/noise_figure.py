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
    [m/s^2] over the same window. The true ``d`` is drawn once, from the first entry.
    """
    with plt.rc_context(STYLE):
        fig, (a, b) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
        for i, s in enumerate(series):
            t = np.asarray(s['t'])
            a.plot(t, s['tau_R'], label=str(s['label']), lw=0.9, alpha=0.9, zorder=3 - i)
            b.plot(t, s['d_hat_1'], label=str(s['label']), lw=0.9, alpha=0.9, zorder=3 - i)
        first = series[0]
        b.plot(first['t'], first['d_true_1'], 'k--', lw=1.0, label='true d (noise-free run)')
        a.set_ylabel('right-wheel torque [N m]')
        b.set_ylabel('d_hat, axis 1 [m/s^2]')
        b.set_xlabel('t [s]')
        fig.suptitle(title)
        legend_below(fig, (a, b), ncol=2)
        fig.savefig(path)
        plt.close(fig)
