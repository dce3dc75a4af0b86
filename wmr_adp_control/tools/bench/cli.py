"""
The ``bench`` command line: the parser and :func:`main`.

The subcommands and outputs are those of the package docstring
(:mod:`wmr_adp_control.tools.bench`). The hidden subcommands ``_pong``, ``_ping``, ``_probe``
and ``_driver`` run the processes of ``bench ros`` (:mod:`.probes`).
"""
from __future__ import annotations

import argparse
import sys
from typing import List, Optional

from wmr_adp_control.controllers.params import METHODS
from wmr_adp_control.tools import bench
from wmr_adp_control.tools.bench.accuracy import accuracy, DEFAULT_PLANTS
from wmr_adp_control.tools.bench.compute import compute
from wmr_adp_control.tools.bench.friction import friction
from wmr_adp_control.tools.bench.probes import driver_main, ping_main, pong_main, probe_main
from wmr_adp_control.tools.bench.ros_graph import ros
from wmr_adp_control.tools.bench.sensors import sensors
from wmr_adp_control.tools.bench.sim import sim
from wmr_adp_control.tools.bench.start import start
from wmr_adp_control.tools.bench.traction import traction
from wmr_sim.plants import PLANT_ENGINES

__all__ = ['main']

BENCHMARKS = {'accuracy': accuracy, 'compute': compute, 'sim': sim, 'ros': ros, 'start': start,
              'traction': traction, 'sensors': sensors, 'friction': friction}
# The order of ``bench all``.
ALL = ('compute', 'sim', 'accuracy', 'start', 'traction', 'sensors', 'friction', 'ros')


def _parser() -> argparse.ArgumentParser:
    doc = bench.__doc__.strip().split('\n\n')
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--out', default=argparse.SUPPRESS,
                        help='output directory (default docs/bench)')
    ap = argparse.ArgumentParser(prog='bench', description=doc[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog='\n\n'.join(doc[1:]))
    ap.add_argument('--out', default='docs/bench', help='output directory (default docs/bench)')
    sub = ap.add_subparsers(dest='command')
    a = sub.add_parser('accuracy', parents=[common],
                       help='tracking accuracy: every method x scenario')
    a.add_argument('--scenarios', default='*', metavar='GLOB',
                   help='scenario names or a path glob (default: all of config/scenarios and '
                        "config/wmr.yaml, named 'default')")
    a.add_argument('--methods', nargs='+', choices=METHODS, default=None, help='default: all')
    a.add_argument('--duration', type=float, default=None,
                   help="simulated seconds (default: the scenario's)")
    a.add_argument('--plants', nargs='+', choices=tuple(PLANT_ENGINES),
                   default=list(DEFAULT_PLANTS),
                   help='the simulated plants, a column each (default: '
                        f"{' '.join(DEFAULT_PLANTS)}; DESIGN 24)")
    a.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    st = sub.add_parser('start', parents=[common],
                        help='start anywhere: every method from seeded starts (DESIGN 14.5)')
    st.add_argument('--starts', type=int, default=50, help='starts per path (default 50)')
    st.add_argument('--seed', type=int, default=15, help='seed of the starts (default 15)')
    st.add_argument('--methods', nargs='+', choices=METHODS, default=None, help='default: all')
    st.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    tr = sub.add_parser('traction', parents=[common],
                        help='every method over low-friction patches (DESIGN 13)')
    tr.add_argument('--duration', type=float, default=60.0, help='simulated seconds per run')
    tr.add_argument('--methods', nargs='+', choices=METHODS, default=None, help='default: all')
    tr.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    se = sub.add_parser('sensors', parents=[common],
                        help='tracking and chatter against sensor noise, odom vs estimator')
    se.add_argument('--duration', type=float, default=None,
                    help="simulated seconds (default: the scenario's; window: its second half)")
    se.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    fr = sub.add_parser('friction', parents=[common],
                        help='every method on the MuJoCo plant against the patch mu')
    fr.add_argument('--duration', type=float, default=None,
                    help="simulated seconds (default: the scenario's, 120 s, window 60-120 s; "
                         'given: window its second half)')
    fr.add_argument('--methods', nargs='+', choices=METHODS, default=None, help='default: all')
    fr.add_argument('--mus', type=float, nargs='+', default=None,
                    help='patch friction coefficients (default: the sweep, 0.9 to 0.005)')
    fr.add_argument('--quick', action='store_true',
                    help='40 s runs (window 20-40 s) at mu 0.9, 0.03 and 0.01')
    fr.add_argument('--jobs', type=int, default=None, help='worker processes (default: CPU count)')
    c = sub.add_parser('compute', parents=[common], help='controller step time p50/p99')
    c.add_argument('--steps', type=int, default=20000,
                   help='timed steps per controller (default 20000)')
    c.add_argument('--config', default=None,
                   help='scenario of the replay (default config/wmr.yaml)')
    c.add_argument('--replay', type=float, default=30.0, help='simulated seconds of the replay')
    c.add_argument('--rounds', type=int, default=4, help='interleaved rounds')
    c.add_argument('--warmup', type=int, default=500, help='untimed steps first')
    s = sub.add_parser('sim', parents=[common], help='offline simulation real-time factor')
    s.add_argument('--duration', type=float, default=30.0, help='simulated seconds per rate')
    s.add_argument('--e2e-duration', type=float, default=600.0,
                   help='simulated seconds of the end-to-end simulate runs (default 600)')
    s.add_argument('--e2e-repeat', type=int, default=2, help='end-to-end simulate runs')
    s.add_argument('--prototype-duration', type=float, default=20.0,
                   help='simulated seconds of the numpy prototype')
    s.add_argument('--rates', type=float, nargs='+', default=[100.0, 500.0, 1000.0],
                   help='RK4 rates [Hz]')
    s.add_argument('--config', default=None, help='scenario (default config/wmr.yaml)')
    s.add_argument('--repeat', type=int, default=7,
                   help='interleaved passes of the component timing')
    r = sub.add_parser('ros', parents=[common],
                       help='ROS graph: lockstep and real-time loops, ping-pong')
    r.add_argument('--duration', type=float, default=30.0,
                   help='simulated seconds of the lockstep run')
    r.add_argument('--realtime-duration', type=float, default=60.0,
                   help='seconds of each real-time run against the driver (100 and 500 Hz)')
    r.add_argument('--pings', type=int, default=4000, help='ping-pong round trips')
    r.add_argument('--config', default=None, help='scenario (default config/wmr.yaml)')
    sub.add_parser('all', parents=[common], help='every benchmark with its defaults')
    hp = sub.add_parser('_pong', help=argparse.SUPPRESS)
    hp.set_defaults(hidden=True)
    pi = sub.add_parser('_ping', help=argparse.SUPPRESS)
    pi.add_argument('--count', type=int, default=4000)
    pi.add_argument('--warmup', type=int, default=200)
    pi.add_argument('--timeout', type=float, default=30.0)
    pr = sub.add_parser('_probe', help=argparse.SUPPRESS)
    pr.add_argument('--duration', type=float, default=30.0)
    pr.add_argument('--wall-limit', type=float, default=600.0)
    pr.add_argument('--reliable', action='store_true')
    dr = sub.add_parser('_driver', help=argparse.SUPPRESS)
    dr.add_argument('--config', default=None)
    dr.add_argument('--rate', type=float, default=100.0)
    dr.add_argument('--duration', type=float, default=60.0)
    dr.add_argument('--wall-limit', type=float, default=600.0)
    return ap


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``bench`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    ap = _parser()
    args = ap.parse_args(argv)
    command = args.command or 'all'
    if command == '_pong':
        return pong_main()
    if command == '_ping':
        return ping_main(args.count, args.warmup, args.timeout)
    if command == '_probe':
        return probe_main(args.duration, args.wall_limit, args.reliable)
    if command == '_driver':
        return driver_main(args.config, args.rate, args.duration, args.wall_limit)
    try:
        if command == 'all':
            for name in ALL:
                sub_args = ap.parse_args(['--out', args.out, name])
                print(f'\n== bench {name} ==', flush=True)
                BENCHMARKS[name](sub_args, [name] if argv is None else list(argv) + [name])
            return 0
        BENCHMARKS[command](args, argv)
    except KeyboardInterrupt:
        print('\nbench: interrupted', file=sys.stderr)
        return 130
    return 0
