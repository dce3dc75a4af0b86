"""
Learning curves of the critic: weight error to the local W* for each update law.

    python -m wmr_adp_control.tools.learning_curve [--config FILE] [--duration S] --out DIR

Runs the offline closed loop once per law (same scenario, zero initial weights,
no probing unless the config asks for it) and plots ``||W(t) - W*(t)|| / ||W*(t)||``
where ``W*(t)`` is the local Riccati solution (DESIGN 5) at the operating point of
that instant. Writes ``learning_curve.png`` and ``learning_curve.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Dict, List, Optional

from matplotlib.figure import Figure
import numpy as np

from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
from wmr_adp_control.config import load_scenario
from wmr_adp_control.riccati import wstar_at
from wmr_adp_control.tools.paths import default_config
from wmr_sim.paramspec import ConfigError

LAWS = ('concurrent', 'gradient')


def weight_error_curve(sc, out, every: int = 10):
    """(t, relative error to the local W*) sampled every ``every`` control steps."""
    log, W = out['log'], out['weights']
    col = {n: log[:, i] for i, n in enumerate(LOG_FIELDS)}
    cp = sc.controller.params
    ts, errs = [], []
    for k in range(0, len(log), every):
        ws = np.array(wstar_at(cp, col['e1'][k], col['e2'][k], col['omega'][k]))
        ts.append(float(col['t'][k]))
        errs.append(float(np.linalg.norm(W[k] - ws) / np.linalg.norm(ws)))
    return np.array(ts), np.array(errs)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog='learning_curve',
                                 description=__doc__.strip().split('\n\n')[0])
    ap.add_argument('--config', default=None)
    ap.add_argument('--set', dest='overrides', action='append', default=[])
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--out', required=True)
    args = ap.parse_args(argv)
    curves: Dict[str, Dict] = {}
    for law in LAWS:
        try:
            sc = load_scenario(args.config or default_config(),
                               list(args.overrides) + [f'controller.critic.update_law={law}'])
        except ConfigError as exc:
            print(f'learning_curve: invalid configuration: {exc}', file=sys.stderr)
            return 2
        print(f'learning_curve: {law} law, {args.duration:.0f} s ...', file=sys.stderr, flush=True)
        t, err = weight_error_curve(sc, run_closed_loop(sc, args.duration))
        below = np.nonzero(err > 0.05)[0]
        reached = (None if err[-1] > 0.05 else float(t[below[-1] + 1]) if len(below)
                   else float(t[0]))
        curves[law] = {'t': t.tolist(), 'relative_error': err.tolist(), 'time_to_5pct_s': reached,
                       'final_relative_error': float(err[-1])}
    os.makedirs(args.out, exist_ok=True)
    fig = Figure(figsize=(7, 3.6))     # no pyplot: no GUI backend, no global state
    ax = fig.subplots()
    for law, c in curves.items():
        if c['time_to_5pct_s'] is not None:
            label = f"{law}: 5 % at {c['time_to_5pct_s']:.1f} s"
        else:
            label = f"{law}: not within 5 % (final {100 * c['final_relative_error']:.0f} %)"
        ax.semilogy(c['t'], np.maximum(c['relative_error'], 1e-6), label=label)
    ax.axhline(0.05, color='k', ls=':', lw=1, label='5 %')
    ax.set_xlabel('simulated time [s]')
    ax.set_ylabel(r'$\|W - W^*\| / \|W^*\|$')
    ax.set_title('Critic learning from zero weights, no probing (default scenario)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, 'learning_curve.png'), dpi=120)
    with open(os.path.join(args.out, 'learning_curve.json'), 'w', encoding='utf-8') as fh:
        json.dump({law: {k: v for k, v in c.items() if k in ('time_to_5pct_s',
                                                             'final_relative_error')}
                   for law, c in curves.items()}, fh, indent=2)
    for law, c in curves.items():
        print(f"{law}: time to 5 % of W* = {c['time_to_5pct_s']}, "
              f"final error = {c['final_relative_error']:.4f}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
