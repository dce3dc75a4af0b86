"""
``demo``: run the ROS graph on a scenario, record it, report it.

    demo [--config FILE] [--name NAME] [--duration S] [--realtime] [--set section.key=value ...]

1. Validates the scenario (``wmr_adp_control.config.load_scenario``; exit 2 with the message on
   an invalid one) and writes it, overrides applied, to ``runs/<name>/config.yaml``.
2. Starts ``recorder`` (first, so nothing is missed), ``trajectory``, ``controller`` and, once
   those are up, ``plant`` as separate processes: the installed executables of
   ``<prefix>/lib/wmr_adp_control/`` with ``--ros-args --params-file runs/<name>/config.yaml``.
   Their output goes to ``runs/<name>/logs/``.
3. Runs the scenario duration in lockstep simulated time (as fast as the loop goes; the plant
   owns ``/clock``), or in real time with ``--realtime`` (lockstep off, ``use_sim_time`` off),
   showing progress on one terminal line: simulated time, real-time factor, control-point error,
   rate of change of the critic weights.
4. Stops the graph in order (plant, then controller and trajectory, then the recorder, which
   drains and closes the bag): SIGINT, then SIGTERM, then SIGKILL, each with a bounded wait. A
   Ctrl-C of the demo does the same (a second one hurries it).
5. Runs ``report`` on ``runs/<name>/bag`` into ``runs/<name>/report/`` and prints the metrics.

DDS discovery stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless set.
"""
from __future__ import annotations

import argparse
import collections
import datetime
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import yaml

__all__ = ['main', 'write_config', 'Child', 'PACKAGE']

PACKAGE = 'wmr_adp_control'
NODES = ('recorder', 'trajectory', 'controller', 'plant')
STOP_ORDER = (('plant',), ('controller', 'trajectory'), ('recorder',))


# -- configuration ---------------------------------------------------------------------------

def _specs() -> Dict[str, Dict[str, Any]]:
    from wmr_adp_control.config import CONTROLLER_SPECS, SIMULATION_SPECS, TRAJECTORY_SPECS
    from wmr_sim.plant_config import PLANT_SPECS

    return {sec: {s.name: s for s in specs} for sec, specs in (
        ('plant', PLANT_SPECS), ('trajectory', TRAJECTORY_SPECS),
        ('controller', CONTROLLER_SPECS), ('simulation', SIMULATION_SPECS))}


def _unflatten(flat: Dict[str, Any]) -> Dict[str, Any]:
    tree: Dict[str, Any] = {}
    for key, value in flat.items():
        node = tree
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return tree


def write_config(sections: Dict[str, Dict[str, Any]], path: Path) -> None:
    """
    The scenario as a ROS parameter file: nested keys, numbers typed as the nodes declare
    them (``--set trajectory.speed=1`` must reach the node as the double 1.0)."""
    specs = _specs()
    doc = {}
    for sec, values in sections.items():
        typed = {}
        for key, value in values.items():
            spec = specs.get(sec, {}).get(key)
            kind = spec.kind if spec is not None else None
            if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif kind == 'float_list' and isinstance(value, (list, tuple)):
                value = [float(v) for v in value]
            elif isinstance(value, tuple):
                value = list(value)
            typed[key] = value
        doc[sec] = {'ros__parameters': _unflatten(typed)}
    path.write_text('# Written by demo: the scenario as run (overrides applied).\n'
                    + yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')


def _default_config() -> str:
    from wmr_adp_control.tools.paths import default_config

    return default_config()


# -- child processes -------------------------------------------------------------------------

def _with_pdeathsig(cmd: List[str]) -> List[str]:
    """
    ``cmd`` so that it gets SIGTERM when the demo dies (the recorder then still closes the
    bag): util-linux ``setpriv --pdeathsig`` where available (no preexec_fn: the demo has DDS
    threads running when it starts the plant)."""
    import shutil

    setpriv = shutil.which('setpriv')
    if setpriv:
        return [setpriv, '--pdeathsig', 'TERM', '--'] + cmd
    return cmd


class Child:
    """One node process, output to a log file."""

    def __init__(self, name: str, cmd: List[str], log: Path) -> None:
        self.name = name
        self.cmd = cmd
        self.log = log
        self._fh = open(log, 'w', encoding='utf-8')
        # Own session: a terminal Ctrl-C reaches the demo only, which stops the graph in order.
        self.p = subprocess.Popen(_with_pdeathsig(cmd), stdin=subprocess.DEVNULL,
                                  stdout=self._fh, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        self.escalated: Optional[str] = None

    def alive(self) -> bool:
        return self.p.poll() is None

    def output(self) -> str:
        try:
            return self.log.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''

    def tail(self, n: int = 15) -> str:
        return '\n'.join('    ' + x for x in self.output().splitlines()[-n:])

    def signal(self, sig: int) -> None:
        if self.alive():
            try:
                self.p.send_signal(sig)
            except ProcessLookupError:
                pass

    def close(self) -> None:
        self._fh.close()


def stop_children(children: Sequence[Child], waits=(10.0, 5.0, 5.0), hurry=lambda: False) -> None:
    """SIGINT, wait; SIGTERM, wait; SIGKILL, wait (all children of one group in parallel)."""
    for sig, wait in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), waits):
        live = [c for c in children if c.alive()]
        if not live:
            return
        for c in live:
            if sig != signal.SIGINT:
                c.escalated = signal.Signals(sig).name
            c.signal(sig)
        end = time.monotonic() + (min(wait, 1.0) if hurry() and sig != signal.SIGKILL else wait)
        while time.monotonic() < end and any(c.alive() for c in live):
            time.sleep(0.05)


def _executables() -> Path:
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE


# -- progress ----------------------------------------------------------------------------------

class Monitor:
    """Subscribes (best effort, depth 1) to the controller's tracking error and critic weights."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('demo_monitor')
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.t: Optional[float] = None      # seconds of the run (see _on_error)
        self.t0: Optional[float] = None
        self.cpe = math.nan
        self.W: Optional[List[float]] = None
        self.history = collections.deque(maxlen=400)
        self.node.create_subscription(Float64MultiArray, 'controller/tracking_error',
                                      self._on_error, qos)
        self.node.create_subscription(Float64MultiArray, 'controller/critic_weights',
                                      self._on_weights, qos)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_error(self, msg) -> None:
        from wmr_sim.interfaces import fields_from_label

        label = msg.layout.dim[0].label if msg.layout.dim else ''
        f = fields_from_label(label) or ('t', 'x1_1', 'x1_2')
        d = dict(zip(f, msg.data))
        if 't' in d:
            if self.t0 is None:
                # Lockstep: simulated time from 0. Real time: ROS time (epoch); count from the
                # first control step.
                self.t0 = float(d['t']) if float(d['t']) > 1e6 else 0.0
            self.t = float(d['t']) - self.t0
            self.cpe = math.hypot(d.get('x1_1', math.nan), d.get('x1_2', math.nan))
            if self.W is not None:
                self.history.append((self.t, list(self.W)))

    def _on_weights(self, msg) -> None:
        self.W = list(msg.data)

    def poll(self) -> None:
        for _ in range(4):
            self.executor.spin_once(timeout_sec=0.0)

    def weight_rate(self) -> float:
        """|W(t) - W(t - ~1 s)| / elapsed [1/s] (simulated time)."""
        if len(self.history) < 2:
            return math.nan
        t1, w1 = self.history[-1]
        t0, w0 = self.history[0]
        for tt, ww in reversed(self.history):
            if t1 - tt >= 1.0 - 1e-9:
                t0, w0 = tt, ww
                break
        if t1 <= t0:
            return math.nan
        return math.sqrt(sum((a - b) ** 2 for a, b in zip(w1, w0))) / (t1 - t0)

    def nodes(self) -> List[str]:
        return [n for n, _ns in self.node.get_node_names_and_namespaces()]

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


class Progress:
    def __init__(self, duration: float, quiet: bool) -> None:
        self.duration = duration
        self.tty = sys.stdout.isatty() and not quiet
        self.quiet = quiet
        self.last_decile = -1
        self.width = 0

    def show(self, t: Optional[float], wall: float, cpe: float, wrate: float) -> None:
        if self.quiet or t is None:
            return
        rtf = t / wall if wall > 0 else math.nan
        text = (f'demo: t = {t:7.2f} / {self.duration:.1f} s sim | {rtf:5.1f}x real time | '
                f'|x1| = {cpe:.4f} m | |dW/dt| = {wrate:.3g} /s')
        if self.tty:
            pad = max(0, self.width - len(text))
            self.width = len(text)
            print('\r' + text + ' ' * pad, end='', flush=True)
        else:
            dec = int(10 * t / self.duration) if self.duration > 0 else 10
            if dec != self.last_decile:
                self.last_decile = dec
                print(text, flush=True)

    def end(self) -> None:
        if self.tty and self.width:
            print(flush=True)
            self.width = 0


# -- main --------------------------------------------------------------------------------------

class _Stop:
    count = 0

    @classmethod
    def handler(cls, signum, _frame) -> None:
        cls.count += 1


def _matched_all(monitor: 'Monitor', rec: 'Child') -> bool:
    """Has the recorder matched every recorded topic the plant and the controller publish?"""
    from wmr_adp_control.interfaces import DEFAULT_RECORD_TOPICS

    topics = set()
    for node in ('plant', 'controller'):
        try:
            topics |= {t for t, _ in monitor.node.get_publisher_names_and_types_by_node(node, '/')}
        except Exception:  # noqa: BLE001 - node not discovered yet
            return False
    wanted = topics & set(DEFAULT_RECORD_TOPICS)
    if '/odom' not in wanted or '/controller/tracking_error' not in wanted:
        return False   # their endpoints are not all known yet
    text = rec.output()
    return all(f'matched a publisher on {t}\n' in text for t in wanted)


def _wait_until(pred, timeout: float, children: Sequence[Child], step=0.05) -> Optional[str]:
    """Wait for ``pred()``; returns an error text if a child died, time ran out or Ctrl-C."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if _Stop.count:
            return 'interrupted'
        dead = [c for c in children if not c.alive()]
        if dead:
            c = dead[0]
            return f'{c.name} exited with code {c.p.returncode}:\n{c.tail()}'
        if pred():
            return None
        time.sleep(step)
    return 'timed out'


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog='demo', description=__doc__.strip().split('\n\n')[0])
    ap.add_argument('--config', help='scenario YAML (default: the installed config/wmr.yaml)')
    ap.add_argument('--name', help='run name: results in runs/NAME (default: a timestamp)')
    ap.add_argument('--duration', type=float, help="simulated seconds (default: the scenario's "
                    'simulation.duration_s)')
    ap.add_argument('--realtime', action='store_true',
                    help='run in real time (lockstep off, use_sim_time off)')
    ap.add_argument('--set', dest='overrides', action='append', default=[],
                    metavar='SECTION.KEY=VALUE', help='override a parameter (repeatable)')
    ap.add_argument('--runs', default='runs', help='parent directory of the runs (default: runs)')
    ap.add_argument('--storage', default='sqlite3', choices=('sqlite3', 'mcap'),
                    help='bag storage (default: sqlite3)')
    ap.add_argument('--no-report', action='store_true', help='record only')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    argv = sys.argv[1:] if argv is None else argv
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    a = ap.parse_args(argv)

    from wmr_adp_control.config import load_scenario
    from wmr_sim.paramspec import ConfigError

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    config = a.config or _default_config()
    overrides = list(a.overrides)
    if a.duration is not None:
        if not a.duration > 0:
            print('demo: invalid configuration: --duration must be > 0', file=sys.stderr)
            return 2
        overrides.append(f'simulation.duration_s={a.duration!r}')
    if a.realtime:
        overrides += ['plant.lockstep=false', 'controller.lockstep=false',
                      'plant.use_sim_time=false', 'trajectory.use_sim_time=false',
                      'controller.use_sim_time=false']
    try:
        sc = load_scenario(config, overrides)
        duration = sc.simulation.duration_s
        lo, hi = sc.simulation.eval_window_s
        if hi > duration + 1e-9:
            new = (lo if lo < duration else 0.5 * duration, duration)
            print(f'demo: evaluation window [{lo:g}, {hi:g}] s ends after the run; using '
                  f'[{new[0]:g}, {new[1]:g}] s', file=sys.stderr)
            overrides.append(f'simulation.eval_window_s=[{new[0]!r}, {new[1]!r}]')
            sc = load_scenario(config, overrides)
    except ConfigError as exc:
        print(f'demo: invalid configuration: {exc}', file=sys.stderr)
        return 2
    lockstep = bool(sc.plant.lockstep) and not a.realtime
    dt = 1.0 / sc.controller.params.rate_hz

    name = a.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    run = Path(a.runs) / name
    if run.exists():
        print(f'demo: {run} exists; pick another --name', file=sys.stderr)
        return 2
    try:
        exe_dir = _executables()
    except Exception as exc:  # noqa: BLE001 - not installed / not sourced
        print(f'demo: the package is not installed or not on AMENT_PREFIX_PATH ({exc}); '
              'build it and source install/setup.bash (make demo does both)', file=sys.stderr)
        return 1
    missing = [n for n in NODES if not (exe_dir / n).is_file()]
    if missing:
        print(f"demo: executables missing in {exe_dir}: {', '.join(missing)}", file=sys.stderr)
        return 1
    (run / 'logs').mkdir(parents=True)
    cfg_path = run / 'config.yaml'
    write_config(sc.sections, cfg_path)
    bag = run / 'bag'

    signal.signal(signal.SIGINT, _Stop.handler)
    signal.signal(signal.SIGTERM, _Stop.handler)
    print(f"demo: {name}: {duration:g} s {'lockstep (simulated time)' if lockstep else 'real time'}"
          f', config {config}; results in {run}', flush=True)

    children: Dict[str, Child] = {}
    monitor: Optional[Monitor] = None
    progress = Progress(duration, a.quiet)
    error: Optional[str] = None
    wall0 = time.monotonic()
    t_start = None
    try:
        monitor = Monitor()
        params = ['--ros-args', '--params-file', str(cfg_path)]

        def start(node: str, extra: Sequence[str] = ()) -> Child:
            c = Child(node, [str(exe_dir / node)] + params + list(extra),
                      run / 'logs' / f'{node}.log')
            children[node] = c
            return c

        rec = start('recorder', ['-p', f'output:={bag}', '-p', f'storage:={a.storage}',
                                 '-p', f"use_sim_time:={'true' if lockstep else 'false'}"])
        error = _wait_until(lambda: 'recording' in rec.output(), 60.0, [rec])
        # Start order. DDS matches a new process's endpoints only after ~1-2 s, and the plant
        # starts stepping as soon as it has matched the controller. So the plant and the
        # controller start first and the trajectory last: the loop cannot close before the
        # trajectory's first reference, and by then the recorder has matched every topic of
        # the plant and the controller (it logs each match; waited for here). Only the first
        # references can still be missed, and the report then takes them from the config.
        if error is None:
            start('plant')
            start('controller')
            error = _wait_until(lambda: _matched_all(monitor, rec), 30.0,
                                list(children.values()), step=0.1)
            if error == 'timed out':
                print('demo: warning: the recorder has not matched every topic of the plant and '
                      'the controller within 30 s; starting anyway', file=sys.stderr)
                error = None
        if error is None:
            start('trajectory')
            t_start = time.monotonic()
            # Lockstep: the loop closes with the first reference, then runs as fast as it goes.
            error = _wait_until(lambda: (monitor.poll(), monitor.t is not None)[1], 120.0,
                                list(children.values()), step=0.02)
            if error == 'timed out':
                error = f"the loop did not start within 120 s (see {run / 'logs'})"
            elif error is None:
                print(f'demo: graph up and running after {time.monotonic() - wall0:.1f} s',
                      flush=True)
        t_start = time.monotonic() if t_start is None else t_start
        last_t, last_change = None, time.monotonic()
        while error is None:
            if _Stop.count:
                error = 'interrupted'
                break
            dead = [c for c in children.values() if not c.alive()]
            if dead:
                c = dead[0]
                error = f'{c.name} exited with code {c.p.returncode}:\n{c.tail()}'
                break
            monitor.poll()
            wall = time.monotonic() - t_start
            progress.show(monitor.t, wall, monitor.cpe, monitor.weight_rate())
            if monitor.t is not None and monitor.t >= duration - dt - 1e-9:
                break
            if not lockstep and wall >= duration + 1.0:
                break
            if monitor.t != last_t:
                last_t, last_change = monitor.t, time.monotonic()
            elif time.monotonic() - last_change > 30.0:
                error = f"no progress for 30 s at t = {monitor.t} s (see {run / 'logs'})"
                break
            time.sleep(0.1)
        progress.show(monitor.t, time.monotonic() - t_start, monitor.cpe, monitor.weight_rate())
    except Exception as exc:  # noqa: BLE001 - whatever happens, stop the graph below
        error = f'{type(exc).__name__}: {exc}'
    finally:
        progress.end()
        run_wall = time.monotonic() - (t_start or wall0)
        sim_t = monitor.t if monitor is not None else None
        if children:
            print('demo: stopping the graph ...', flush=True)
        for group in STOP_ORDER:
            cs = [children[n] for n in group if n in children]
            # The recorder drains what is queued before closing: give it longer.
            waits = (30.0, 10.0, 5.0) if group == ('recorder',) else (5.0, 3.0, 3.0)
            stop_children(cs, waits, hurry=lambda: _Stop.count > 1)
        for c in children.values():
            c.close()
            if c.escalated:
                print(f'demo: {c.name} needed {c.escalated}', file=sys.stderr)
        if monitor is not None:
            monitor.close()
    interrupted = error == 'interrupted'
    if error and not interrupted:
        print(f'demo: {error}', file=sys.stderr)
    if sim_t is not None:
        print(f"demo: {sim_t + dt:.2f} s {'simulated' if lockstep else 'run'} in "
              f'{run_wall:.1f} s wall '
              f'({(sim_t + dt) / run_wall if run_wall > 0 else math.nan:.1f}x real time)')
    if a.no_report or not bag.exists():
        return 130 if interrupted else (1 if error else 0)

    from wmr_adp_control.tools.report import DESIGN_METRIC_KEYS, write_report

    out = run / 'report'
    try:
        try:
            metrics = write_report(bag, out, config=str(cfg_path),
                                   until=duration if lockstep else None)
        except ValueError as exc:
            if 'evaluation window' not in str(exc):
                raise
            print(f'demo: {exc}; reporting the second half of what was recorded',
                  file=sys.stderr)
            from wmr_adp_control.bag.reader import read_bag
            from wmr_adp_control.tools.report import extract

            r = extract(read_bag(bag), sc)
            metrics = write_report(bag, out, config=str(cfg_path),
                                   eval_window=(0.5 * (r.t[0] + r.t[-1]), r.t[-1]))
    except Exception as exc:  # noqa: BLE001 - the run is kept; tell what failed
        print(f'demo: report failed: {type(exc).__name__}: {exc}', file=sys.stderr)
        return 1
    print('demo: metrics (evaluation window '
          f"{metrics['eval_window_s'][0]:g} ... {metrics['eval_window_s'][1]:g} s):")
    for k in DESIGN_METRIC_KEYS:
        v = metrics.get(k)
        if k == 'critic_weights_final' and v:
            v = '[' + ', '.join(f'{x:.4g}' for x in v) + ']'
        elif isinstance(v, float):
            v = f'{v:.6g}'
        print(f'  {k}: {v}')
    print(f"demo: report in {out / 'summary.md'}, bag in {bag}, logs in {run / 'logs'}")
    return 130 if interrupted else (1 if error else 0)


if __name__ == '__main__':
    sys.exit(main())
