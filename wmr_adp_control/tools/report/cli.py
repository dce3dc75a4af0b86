"""
``report BAG --out DIR [--config YAML] [--eval-window START END] [--until T]``.

:func:`write_report` reads the bag and writes the figures, metrics.json and summary.md;
:func:`main` is the console entry point (exit 0 on success, 1 for a bag or window that gives no
report, 2 for an invalid config). ``--ros-args`` and what follows are ignored.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
from typing import Any, Dict, List, Optional, Sequence

from wmr_adp_control.bag.reader import read_bag
from wmr_adp_control.config import load_scenario
from wmr_adp_control.tools.report.data import extract
from wmr_adp_control.tools.report.figures import make_figures
from wmr_adp_control.tools.report.summary import (comparison_metrics, DESIGN_METRIC_KEYS,
                                                  format_value, run_metrics, write_summary)
from wmr_sim.paramspec import ConfigError

__all__ = ['write_report', 'main']


def _find_config(bag: Path) -> Optional[Path]:
    for cand in (bag / 'config.yaml', bag.parent / 'config.yaml'):
        if cand.is_file():
            return cand
    return None


def write_report(bag_path, out, config: Optional[str] = None,
                 eval_window: Optional[Sequence[float]] = None,
                 until: Optional[float] = None, quiet: bool = False) -> Dict[str, Any]:
    """
    Read the bag, write figures, metrics.json and summary.md into ``out``; return the metrics.

    Parameters
    ----------
    bag_path : str or path
        Bag directory (or a file in it).
    out : str or path
        Output directory (created).
    config : str, optional
        Scenario YAML of the run; default ``config.yaml`` in the bag directory or next to it,
        if there is one.
    eval_window : (float, float), optional
        Window (start, end) [s] of the metrics; default the config's
        ``simulation.eval_window_s``, without a config the second half of the recording.
    until : float, optional
        Ignore control steps at or after this time [s].
    quiet : bool
        Do not say on stderr that the bag had to be recovered.

    Raises
    ------
    FileNotFoundError
        No such bag.
    wmr_sim.paramspec.ConfigError
        Invalid config.
    ValueError
        No control steps, or none in the evaluation window.

    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag_dir = Path(bag_path)
    if bag_dir.is_file():
        bag_dir = bag_dir.parent
    if config is None:
        found = _find_config(bag_dir)
        config = str(found) if found else None
    sc = load_scenario(config) if config else None
    bag = read_bag(bag_dir)
    run = extract(bag, sc, until=until)
    if len(run.t) == 0:
        raise ValueError('the bag holds no control steps')
    if eval_window is None:
        if sc is not None:
            eval_window = sc.simulation.eval_window_s
        else:
            mid = 0.5 * (run.t[0] + run.t[-1])
            eval_window = (float(mid), float(run.t[-1]))
            run.notes.append('no config and no --eval-window: evaluation window = second half '
                             'of the recording')
    lo, hi = eval_window
    if not ((run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)).any():
        raise ValueError(f'no control steps in the evaluation window [{lo}, {hi}] s '
                         f'(recorded {run.t[0]:.2f} ... {run.t[-1]:.2f} s); pass --eval-window')
    tol = sc.simulation.convergence_tolerance if sc is not None else 0.05
    metrics = run_metrics(run, (lo, hi), tol)
    metrics.update(comparison_metrics(run, (lo, hi)))
    if sc is not None:
        metrics['method'] = sc.controller.params.method
    metrics['source'] = 'bag'
    metrics['bag'] = str(bag_dir)
    figures = make_figures(run, out, (lo, hi))
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n', encoding='utf-8')
    write_summary(out, metrics, run, figures, str(bag_dir), config)
    if bag.recovered and not quiet:
        print(f'report: {bag_dir} was incomplete (recorder killed?); recovered it',
              file=sys.stderr)
    return metrics


def main(argv: Optional[List[str]] = None) -> int:
    """Run the ``report`` command line; return the exit code."""
    ap = argparse.ArgumentParser(
        prog='report', description='Figures, metrics.json and summary.md from a rosbag2 of the '
        'wmr_adp_control graph (recorder or ros2 bag record; sqlite3 or mcap).')
    ap.add_argument('bag', help='bag directory (metadata.yaml missing: recovered first)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--config', help='scenario YAML the run used (default: config.yaml next to '
                    'the bag); gives the patch, limits, W* and the tracking parameters')
    ap.add_argument('--eval-window', nargs=2, type=float, metavar=('START', 'END'),
                    help="metrics window [s] (default: the config's simulation.eval_window_s)")
    ap.add_argument('--until', type=float, help='ignore control steps at or after this time [s]')
    # ROS tools pass --ros-args when started by ros2 run/launch; nothing here uses them.
    argv = sys.argv[1:] if argv is None else argv
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    a = ap.parse_args(argv)
    try:
        m = write_report(a.bag, a.out, a.config, a.eval_window, a.until)
    except ConfigError as exc:
        print(f'report: invalid config: {exc}', file=sys.stderr)
        return 2
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f'report: {exc}', file=sys.stderr)
        return 1
    for k in DESIGN_METRIC_KEYS:
        print(f'{k}: {format_value(m.get(k))}')
    print(f"report: wrote {os.path.join(a.out, 'summary.md')}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
