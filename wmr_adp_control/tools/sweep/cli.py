"""
The ``sweep`` command line (the usage is the package docstring, :mod:`.sweep`).

Exit status: 0 done; 2 an invalid sweep file or argument (nothing written); 130 interrupted
(nothing written: the outputs are written together once every run is done).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from typing import Any, Dict, List, Optional

from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools import sweep
from wmr_adp_control.tools.bench.common import machine_info, md_header, Progress
from wmr_adp_control.tools.paths import config_dir
from wmr_adp_control.tools.sweep.draws import for_plant, parse_spec
from wmr_adp_control.tools.sweep.executors import execute
from wmr_adp_control.tools.sweep.figures import make_figures
from wmr_adp_control.tools.sweep.runner import plan, run_job
from wmr_adp_control.tools.sweep.summary import summarise, summary_table
from wmr_sim.paramspec import ConfigError
from wmr_sim.plants import PLANT_ENGINES

import yaml

__all__ = ['main']


def _parser() -> argparse.ArgumentParser:
    doc = sweep.__doc__.strip().split('\n\n')
    ap = argparse.ArgumentParser(prog='sweep', description=doc[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog='\n\n'.join(doc[1:]))
    ap.add_argument('--config', default=None,
                    help='sweep file (default: config/sweep.yaml)')
    ap.add_argument('--runs', type=int, required=True, help='number of drawn runs (indices)')
    ap.add_argument('--duration', type=float, required=True, help='simulated seconds per run')
    ap.add_argument('--seed', type=int, required=True, help='seed of the draws (>= 0)')
    ap.add_argument('--methods', nargs='+', choices=METHODS, default=None,
                    help="methods every draw is simulated with (default: the file's)")
    ap.add_argument('--plant', choices=tuple(PLANT_ENGINES), default='analytic',
                    help='the plant every draw runs on: the analytic slip model (default) or '
                    "the MuJoCo physics engine (DESIGN 24); the file's draws and plant_set "
                    'that name other plants are left out')
    ap.add_argument('--jobs', type=int, default=None,
                    help='local worker processes (default: CPU count; 1: this process)')
    ap.add_argument('--scheduler', default=None, metavar='ADDRESS',
                    help='run on the Dask distributed cluster of this scheduler (tcp://host:port)')
    ap.add_argument('--out', required=True, help='output directory')
    return ap


def _load(args: argparse.Namespace):
    path = args.config or os.path.join(config_dir(), 'sweep.yaml')
    if not args.runs >= 1:
        raise ConfigError('--runs must be >= 1')
    if not args.duration > 0:
        raise ConfigError('--duration must be > 0')
    if args.seed < 0:
        raise ConfigError('--seed must be >= 0')
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError('--jobs must be >= 1')
    try:
        with open(path, encoding='utf-8') as fh:
            doc = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'{path}: {exc}') from exc
    spec = parse_spec(doc)
    base = os.path.join(os.path.dirname(os.path.abspath(path)), spec.scenario)
    if not os.path.isfile(base):
        raise ConfigError(f'sweep.scenario: {base} is not a file')
    methods = tuple(args.methods or spec.methods)
    jobs = plan(spec, base, args.runs, args.duration, args.seed, methods, args.plant)
    return path, base, spec, methods, jobs


def _write(out_dir: str, data: Dict[str, Any], markdown: str, methods, bound: float) -> List[str]:
    """Write every output into a staging folder, then move them into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    stage = os.path.join(out_dir, f'.sweep-partial-{os.getpid()}')
    os.makedirs(stage, exist_ok=True)
    try:
        with open(os.path.join(stage, 'sweep.json'), 'w', encoding='utf-8') as fh:
            json.dump(data, fh, indent=1)
            fh.write('\n')
        with open(os.path.join(stage, 'sweep.md'), 'w', encoding='utf-8') as fh:
            fh.write(markdown.rstrip() + '\n')
        names = ['sweep.json', 'sweep.md'] + make_figures(data['runs'], methods, bound, stage)
        for name in names:
            os.replace(os.path.join(stage, name), os.path.join(out_dir, name))
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [os.path.join(out_dir, n) for n in names]


def main(argv: Optional[List[str]] = None) -> int:
    """Run the sweep; return the exit status."""
    args = _parser().parse_args(argv)
    command = ' '.join(['sweep'] + list(sys.argv[1:] if argv is None else argv))
    try:
        path, base, spec, methods, jobs = _load(args)
    except ConfigError as exc:
        print(f'sweep: invalid configuration: {exc}', file=sys.stderr)
        return 2
    info = machine_info()
    workers = args.jobs or os.cpu_count() or 1
    where = f'scheduler {args.scheduler}' if args.scheduler else f'{workers} local worker(s)'
    print(f'sweep: {args.runs} draws x {len(methods)} method(s) = {len(jobs)} runs of '
          f'{args.duration:g} s on the {args.plant} plant, {where}', file=sys.stderr)
    prog = Progress('sweep', len(jobs), every_fraction=0.1)
    t0 = time.perf_counter()

    def on_done(n: int) -> None:
        wall = time.perf_counter() - t0
        prog.update(n, f'{n / wall:.2f} runs/s' if wall > 0 else '')

    try:
        runs = execute(run_job, jobs, workers, args.scheduler, on_done)
    except KeyboardInterrupt:
        prog.close()
        print('sweep: interrupted; nothing written', file=sys.stderr)
        return 130
    prog.close()
    wall = time.perf_counter() - t0
    summary = summarise(runs, methods)
    data = {'command': command, 'config': os.path.abspath(path), 'scenario': base,
            'seed': args.seed, 'draws': args.runs, 'duration_s': args.duration,
            'methods': list(methods), 'plant': args.plant, 'executor': where,
            'failure_bounds': dict(vars(spec.failure)), 'eval_window_fraction':
            list(spec.eval_window), 'machine': info, 'wall_s': wall,
            'runs_per_s': len(jobs) / wall if wall > 0 else None,
            'runs': runs, 'summary': summary}
    table = summary_table(summary)
    b = spec.failure
    drawn = for_plant(spec, args.plant)
    markdown = (md_header('Monte Carlo sweep', command, info)
                + f'\n{len(jobs)} runs ({args.runs} draws x {len(methods)} methods) of '
                f'{args.duration:g} s on the {args.plant} plant, seed {args.seed}, on {where}: '
                f'{wall:.1f} s wall ({len(jobs) / wall:.2f} runs/s).\nFailure: diverged '
                f'(non-finite state, stopped early or |x1| > {b.divergence_error_m:g} m), a '
                f'wheel torque saturated for over {b.saturation_s:g} s, or an RMS control-point '
                f'error over {b.rms_control_point_error_m:g} m.\nDrawn on the {args.plant} '
                f"plant: {', '.join(p.name for p in drawn.params) or 'nothing'}"
                + (f"; fixed: {', '.join(f'`{o}`' for o in drawn.fixed)}" if drawn.fixed
                   else '') + '.\n\n' + table + '\n')
    written = _write(args.out, data, markdown, methods, b.rms_control_point_error_m)
    print(table)
    print(f'sweep: {wall:.1f} s wall, {len(jobs) / wall:.2f} runs/s; wrote '
          f"{', '.join(written)}", file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
