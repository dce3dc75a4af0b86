"""
The report's PNG figures of a run (:data:`FIGURES`: file name -> title).

:func:`make_figures` draws from a :class:`~wmr_adp_control.tools.report.data.RunData` with
matplotlib's Agg backend (no display needed); each figure is written only when its series are
available. Times in s, lengths in m, angles in rad, torques in N m.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List

import matplotlib
from matplotlib.patches import Rectangle
import matplotlib.pyplot as plt
import numpy as np

from wmr_adp_control.interfaces import CRITIC_WEIGHT_FIELDS
from wmr_adp_control.tools.report.data import RunData

# Files, not a display: select the non-interactive backend (pyplot is imported, no figure yet).
matplotlib.use('Agg')

__all__ = ['FIGURES', 'make_figures']

FIGURES = {
    'fig3_path.png': 'Reference and actual path of M (paper Fig. 3)',
    'fig4_error_x.png': 'Tracking error in x (paper Fig. 4)',
    'fig5_error_y.png': 'Tracking error in y (paper Fig. 5)',
    'fig6_error_heading.png': 'Heading tracking error (paper Fig. 6)',
    'fig7_velocity_errors.png': 'Linear and angular velocity errors (paper Fig. 7)',
    'fig8_critic_weights.png': 'Convergence of the critic weights (paper Fig. 8)',
    'fig9_disturbance.png': 'Disturbance estimate against the true lumped disturbance',
    'fig10_torques.png': 'Wheel torques and their limit',
    'fig11_control_point_error.png': 'Control-point and position error',
}

# matplotlib settings of every figure (set when the figures are made).
STYLE = {
    'figure.dpi': 150, 'savefig.dpi': 150, 'font.size': 9, 'axes.titlesize': 10,
    'axes.labelsize': 9, 'legend.fontsize': 8, 'axes.grid': True, 'grid.alpha': 0.3,
    'lines.linewidth': 1.1, 'figure.constrained_layout.use': True,
}


def _shade_window(ax, window):
    if window is not None:
        ax.axvspan(window[0], window[1], color='0.85', alpha=0.5, lw=0, zorder=0,
                   label='evaluation window')


def legend_below(fig, axes, ncol=None) -> None:
    """Draw one legend for the figure, below the axes (never over the curves)."""
    seen: Dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith('_') and lab not in seen:
                seen[lab] = h
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc='outside lower center',
                   ncol=ncol or min(len(seen), 4), frameon=False)


def _save(fig, out: Path, name: str, written: List[str]) -> None:
    fig.savefig(out / name)
    written.append(name)
    plt.close(fig)


def make_figures(run: RunData, out: Path, window=None, title: str = '') -> List[str]:
    """
    Write the PNG figures of ``run`` into ``out``; return the file names written.

    ``window`` (start, end) [s] is shaded as the evaluation window; ``title`` is appended to
    every figure's title. Skipping the x/y or the velocity error figures (no odom or no
    reference) adds a note to ``run.notes``.
    """
    plt.rcParams.update(STYLE)
    out = Path(out)
    written: List[str] = []
    t = run.t
    suffix = f' - {title}' if title else ''

    # Fig. 3: path
    if run.pose is not None or run.ref is not None:
        fig, ax = plt.subplots(figsize=(5.0, 5.0))
        if run.patch is not None:
            (x0, x1), (y0, y1) = run.patch
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor='tab:blue', alpha=0.12,
                                   edgecolor='tab:blue', lw=0.8, ls=':',
                                   label='slippery patch'))
        if run.path_ref is not None and len(run.path_ref):
            ax.plot(run.path_ref[:, 0], run.path_ref[:, 1], color='0.6', lw=0.8, ls=':',
                    label='reference_path (published)')
        if run.pose is not None:
            ax.plot(run.pose[:, 0], run.pose[:, 1], color='tab:red', lw=1.8, alpha=0.8,
                    label='actual M', zorder=2)
        if run.ref is not None:   # on top, dashed: visible where the robot tracks it closely
            ax.plot(run.ref[:, 0], run.ref[:, 1], 'k--', lw=0.9, label='reference $p_d$',
                    zorder=3)
            ok = ~np.isnan(run.pose[:, 0])
            if ok.any():
                i0 = int(np.argmax(ok))
                ax.plot(run.pose[i0, 0], run.pose[i0, 1], 'o', color='tab:red', ms=4,
                        label='start')
        ax.set_aspect('equal', adjustable='datalim')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.set_title('Reference and actual path' + suffix)
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=3, frameon=False)
        _save(fig, out, 'fig3_path.png', written)

    # Figs. 4-6: x, y, heading errors
    if run.ref is not None and run.pose is not None:
        for name, data, label, axis in (
                ('fig4_error_x.png', run.ref[:, 0] - run.pose[:, 0], '$x_d - x$', 'x'),
                ('fig5_error_y.png', run.ref[:, 1] - run.pose[:, 1], '$y_d - y$', 'y')):
            fig, ax = plt.subplots(figsize=(6.0, 2.8))
            _shade_window(ax, window)
            ax.plot(t, data, color='tab:blue', label=label)
            ax.axhline(0.0, color='k', lw=0.6)
            ax.set_xlabel('time [s]')
            ax.set_ylabel(f'{label} [m]')
            ax.set_title(f'Tracking error in {axis}' + suffix)
            legend_below(fig, [ax])
            _save(fig, out, name, written)
    else:
        run.notes.append('x/y error figures need odom and the reference')
    fig, ax = plt.subplots(figsize=(6.0, 2.8))
    _shade_window(ax, window)
    ax.plot(t, run.heading_error, color='tab:blue', label=r'$\theta_d - \psi$ (wrapped)')
    ax.axhline(0.0, color='k', lw=0.6)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('heading error [rad]')
    ax.set_title('Heading tracking error' + suffix)
    legend_below(fig, [ax])
    _save(fig, out, 'fig6_error_heading.png', written)

    # Fig. 7: velocity errors
    if run.ref is not None and run.twist is not None:
        v_ref = np.hypot(run.ref[:, 3], run.ref[:, 4])
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.0, 4.2), sharex=True)
        _shade_window(a1, window)
        _shade_window(a2, window)
        a1.plot(t, v_ref - run.twist[:, 0], color='tab:blue', label=r'$v_d - \chi$')
        a1.set_ylabel('linear [m/s]')
        a2.plot(t, run.ref[:, 5] - run.twist[:, 2], color='tab:orange',
                label=r'$\omega_d - \omega$')
        a2.set_ylabel('angular [rad/s]')
        a2.set_xlabel('time [s]')
        for a in (a1, a2):
            a.axhline(0.0, color='k', lw=0.6)
        a1.set_title('Velocity errors (reference minus odometry)' + suffix)
        legend_below(fig, [a1, a2])
        _save(fig, out, 'fig7_velocity_errors.png', written)
    else:
        run.notes.append('velocity error figure needs odom and the reference')

    # Fig. 8: critic weights (and their distance to W* when it is known)
    if len(run.weights):
        colors = plt.get_cmap('tab10').colors
        if run.w_star is not None:
            fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True,
                                          gridspec_kw={'height_ratios': (3, 1.2)})
        else:
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            ax2 = None
        for i, name in enumerate(CRITIC_WEIGHT_FIELDS):
            ax.plot(t, run.weights[:, i], color=colors[i], label=name)
            if run.w_star is not None:
                ax.axhline(run.w_star[i], color=colors[i], ls='--', lw=0.8)
        if run.w_star is not None:
            ax.plot([], [], 'k--', lw=0.8, label='$W^*$ (dashed)')
            rel = (np.linalg.norm(run.weights - run.w_star, axis=1)
                   / np.linalg.norm(run.w_star))
            _shade_window(ax2, window)
            ax2.semilogy(t, np.maximum(rel, 1e-6), color='k', lw=1.0)
            ax2.set_ylabel(r'$\|W - W^*\| / \|W^*\|$')
            ax2.set_xlabel('time [s]')
        else:
            ax.set_xlabel('time [s]')
        ax.set_ylabel('critic weight $W_i$')
        ax.set_title('Convergence of the critic weights' + suffix)
        ax.legend(loc='center left', bbox_to_anchor=(1.01, 0.5), title='basis $X_iX_j$')
        _save(fig, out, 'fig8_critic_weights.png', written)

    # Fig. 9: disturbance
    if run.d_hat is not None or run.d_true is not None:
        fig, axs = plt.subplots(2, 1, figsize=(6.0, 4.2), sharex=True)
        for k, a in enumerate(axs):
            _shade_window(a, window)
            if run.d_true is not None:
                a.plot(t, run.d_true[:, k], color='k', lw=1.4,
                       label='true $d_i$ (from ground truth)')
            if run.d_hat is not None:
                a.plot(t, run.d_hat[:, k], color='tab:red', lw=0.9, ls='--',
                       label=r'observer estimate $\hat d_i$')
            a.set_ylabel(f'$d_{k + 1}$ [m/s$^2$]')
        axs[1].set_xlabel('time [s]')
        legend_below(fig, axs, ncol=3)
        axs[0].set_title('Lumped disturbance: observer estimate and truth' + suffix)
        _save(fig, out, 'fig9_disturbance.png', written)

    # Fig. 10: torques
    if not np.isnan(run.tau).all():
        fig, ax = plt.subplots(figsize=(6.0, 3.0))
        _shade_window(ax, window)
        ax.plot(t, run.tau[:, 0], color='tab:blue', label=r'$\tau_R$')
        ax.plot(t, run.tau[:, 1], color='tab:orange', label=r'$\tau_L$')
        peak = float(np.nanmax(np.abs(run.tau))) or 1.0
        span = 1.25 * peak
        for lim, style, label in ((run.torque_limit, ('tab:red', '--'), 'controller limit'),
                                  (run.max_effort, ('0.4', ':'), 'actuator limit')):
            if lim is None:
                continue
            lim = float(lim)
            if lim <= 1.6 * peak:
                span = max(span, 1.1 * lim)
                for sgn in (1, -1):
                    ax.axhline(sgn * lim, color=style[0], ls=style[1], lw=0.8,
                               label=f'{label} $\\pm${lim:g} N m' if sgn == 1 else None)
            else:  # far off scale: say so instead of squashing the torques
                ax.plot([], [], color=style[0], ls=style[1], lw=0.8,
                        label=f'{label} $\\pm${lim:g} N m (off scale)')
        ax.set_ylim(-span, span)
        ax.set_xlabel('time [s]')
        ax.set_ylabel('wheel torque [N m]')
        ax.set_title('Wheel torque commands' + suffix)
        legend_below(fig, [ax], ncol=2)
        _save(fig, out, 'fig10_torques.png', written)

    # Fig. 11: control-point and position error
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    _shade_window(ax, window)
    ax.plot(t, run.control_point_error, color='tab:blue', label='control point $|x_1|$')
    ax.plot(t, run.position_error, color='tab:green', label='position $|p_d - M|$')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('error [m]')
    ax.set_ylim(bottom=0.0)
    ax.set_title('Control-point and position error' + suffix)
    legend_below(fig, [ax])
    _save(fig, out, 'fig11_control_point_error.png', written)
    return written
