"""
The ``demo`` command: its arguments and the orchestration of one run (the package's steps 1-5).

``main`` returns the exit code: 0 done, 1 a failure (not installed, a node died, no progress,
the report failed), 2 an invalid configuration or an existing run name, 130 interrupted.
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
from pathlib import Path
import signal
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ament_index_python.packages import get_package_prefix
from lifecycle_msgs.msg import Transition

from wmr_adp_control.bag.reader import read_bag
from wmr_adp_control.bag.storage import STORAGES
from wmr_adp_control.config import load_scenario, Scenario
from wmr_adp_control.interfaces import (CONTROLLER_NODE, DEFAULT_RECORD_TOPICS, ESTIMATOR_NODE,
                                        TRACKING_ERROR_TOPIC, TRAJECTORY_NODE)
from wmr_adp_control.tools import demo as demo_package
from wmr_adp_control.tools.demo import live
from wmr_adp_control.tools.demo.config_file import write_config
from wmr_adp_control.tools.demo.monitor import Monitor, Progress
from wmr_adp_control.tools.paths import default_config, PACKAGE
from wmr_adp_control.tools.processes import Process, stop_all
from wmr_adp_control.tools.report.cli import write_report
from wmr_adp_control.tools.report.data import extract
from wmr_adp_control.tools.report.summary import DESIGN_METRIC_KEYS
from wmr_sim.interfaces import ODOM_TOPIC, PLANT_NODE, private_topic
from wmr_sim.paramspec import ConfigError
from wmr_sim.plants import PLANT_EXECUTABLES

__all__ = ['main']

# The installed executables (setup.py), each running the node of the same name.
EXECUTABLES = ('recorder', 'trajectory', 'controller', 'plant', 'estimator')
# The estimator runs only with simulation.estimator: true (it then publishes odom).
STOP_ORDER = (('plant', 'composed'), ('estimator', 'controller', 'trajectory'), ('recorder',),
              ('viewer',))
# The recorded topics that must be among those the recorder matched before the trajectory
# starts: when they are not even published yet, the plant's and the controller's endpoints are
# not all discovered.
_FIRST_TOPICS = ('/' + ODOM_TOPIC, '/' + private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC))


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='demo',
                                 description=demo_package.__doc__.strip().split('\n\n')[0])
    ap.add_argument('--config', help='scenario YAML (default: the installed config/wmr.yaml)')
    ap.add_argument('--name', help='run name: results in runs/NAME (default: a timestamp)')
    ap.add_argument('--duration', type=float, help="simulated seconds (default: the scenario's "
                    'simulation.duration_s)')
    ap.add_argument('--realtime', action='store_true',
                    help='run in real time (lockstep off, use_sim_time off)')
    ap.add_argument('--composed', action='store_true',
                    help='run the plant, controller (and estimator) and, in lockstep, the '
                    'trajectory composed in one process on one executor (DESIGN 23)')
    ap.add_argument('--set', dest='overrides', action='append', default=[],
                    metavar='SECTION.KEY=VALUE', help='override a parameter (repeatable)')
    ap.add_argument('--plant', choices=tuple(PLANT_EXECUTABLES), default='analytic',
                    help='the simulated robot: the analytic slip model (plant, default) or the '
                    'MuJoCo physics engine (plant_mujoco, DESIGN 24)')
    ap.add_argument('--runs', default='runs', help='parent directory of the runs (default: runs)')
    ap.add_argument('--storage', default='mcap', choices=STORAGES,
                    help='bag storage (default: mcap, as rosbag2 since Iron)')
    ap.add_argument('--no-report', action='store_true', help='record only')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    live.add_arguments(ap)
    return ap


def _scenario(config: str, a: argparse.Namespace) -> Scenario:
    """
    Load ``config`` with the overrides of ``a`` (``--set``, ``--duration``, ``--realtime``).

    An evaluation window that ends after the run is cut to the run (with a warning).
    Raises ConfigError.
    """
    overrides = list(a.overrides)
    if a.duration is not None:
        if not a.duration > 0:
            raise ConfigError('--duration must be > 0')
        overrides.append(f'simulation.duration_s={a.duration!r}')
    if a.realtime:
        overrides += ['plant.lockstep=false', 'controller.lockstep=false',
                      'plant.use_sim_time=false', 'trajectory.use_sim_time=false',
                      'controller.use_sim_time=false']
    sc = load_scenario(config, overrides)
    if a.realtime and sc.simulation.estimator:
        overrides += ['estimator.lockstep=false', 'estimator.use_sim_time=false']
        sc = load_scenario(config, overrides)
    duration = sc.simulation.duration_s
    lo, hi = sc.simulation.eval_window_s
    if hi > duration + 1e-9:
        new = (lo if lo < duration else 0.5 * duration, duration)
        print(f'demo: evaluation window [{lo:g}, {hi:g}] s ends after the run; using '
              f'[{new[0]:g}, {new[1]:g}] s', file=sys.stderr)
        overrides.append(f'simulation.eval_window_s=[{new[0]!r}, {new[1]!r}]')
        sc = load_scenario(config, overrides)
    return sc


class _Stop:
    """Counts SIGINT and SIGTERM of the demo (handled between the steps of the run)."""

    count = 0

    @classmethod
    def handler(cls, signum, _frame) -> None:
        cls.count += 1


def _matched_all(monitor: Monitor, rec: Process, nodes: Sequence[str]) -> bool:
    """Tell whether the recorder matched every recorded topic that ``nodes`` publish."""
    topics = set()
    for node in nodes:
        published = monitor.published_topics(node)
        if published is None:
            return False
        topics |= published
    wanted = topics & set(DEFAULT_RECORD_TOPICS)
    if not all(t in wanted for t in _FIRST_TOPICS):
        return False   # their endpoints are not all known yet
    text = rec.output()
    return all(f'matched a publisher on {t}\n' in text for t in wanted)


def _state_side_up(monitor: Monitor) -> bool:
    """
    Real time: tell whether the plant waits un-armed and the controller lacks only the reference.

    From their ``/diagnostics`` (DESIGN 8.6): the plant's ``armed`` and the controller's
    ``waiting_for``, the inputs it has no fresh sample of. The controller then has the plant's
    state, so the first reference closes the loop at once.
    """
    monitor.poll()
    plant = monitor.status.get(PLANT_NODE, {})
    ctrl = monitor.status.get(CONTROLLER_NODE, {})
    return plant.get('armed') == 'False' and ctrl.get('waiting_for') == 'reference'


def _died(children: Sequence[Process]) -> Optional[str]:
    """Return the message for the first of ``children`` that has exited, None if none has."""
    dead = [c for c in children if not c.alive()]
    if dead:
        c = dead[0]
        return f'{c.name} exited with code {c.returncode}:\n{c.tail()}'
    return None


def _wait_until(pred, timeout: float, children: Sequence[Process], step=0.05) -> Optional[str]:
    """Wait for ``pred()``; return an error text if a child died, time ran out or Ctrl-C."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if _Stop.count:
            return 'interrupted'
        dead = _died(children)
        if dead:
            return dead
        if pred():
            return None
        time.sleep(step)
    return 'timed out'


def _run(a: argparse.Namespace, sc: Scenario, exe_dir: Path, run: Path, lockstep: bool
         ) -> Tuple[Optional[str], Optional[float], float]:
    """
    Start the graph, follow the run to its end, stop the graph (steps 2-4).

    Return the error (None, 'interrupted' or a message), the last time of the run the monitor
    saw [s] (None if none) and the wall time of the run [s].
    """
    duration = sc.simulation.duration_s
    dt = 1.0 / sc.controller.params.rate_hz
    cfg_path = run / 'config.yaml'
    children: Dict[str, Process] = {}
    monitor: Optional[Monitor] = None
    progress = Progress(duration, a.quiet)
    error: Optional[str] = None
    wall0 = time.monotonic()
    t_start = None
    try:
        monitor = Monitor()
        params = ['--ros-args', '--params-file', str(cfg_path)]

        def start(node: str, extra: Sequence[str] = ()) -> Process:
            exe = PLANT_EXECUTABLES[a.plant] if node == PLANT_NODE else node
            c = Process(exe, [str(exe_dir / exe)] + params + list(extra),
                        log=run / 'logs' / f'{exe}.log')
            children[node] = c
            return c

        rec = start('recorder', ['-p', f"output:={run / 'bag'}", '-p', f'storage:={a.storage}',
                                 '-p', f"use_sim_time:={'true' if lockstep else 'false'}"])
        error = _wait_until(lambda: 'recording' in rec.output(), 60.0, [rec])
        view = start('viewer', live.viewer_args(a, lockstep)) if a.live and not error else None
        if view is not None:
            error = _wait_until(lambda: live.served_url(view.output()), 60.0, [view])
            if error is None:
                print(f'demo: live view on {live.served_url(view.output())}: open it in '
                      f'Foxglove, layout {live.LAYOUT}', flush=True)
        # Start order (DESIGN 8.2, 8.4, 17.2). DDS matches a new process's endpoints only after
        # ~1-2 s. Lockstep: the controller starts unconfigured (autostart:=false) and is
        # configured at once (its topics appear, it commands nothing), the trajectory starts
        # too, and the controller is activated only once the recorder (and the viewer) have
        # matched every topic of the plant, the controller and the trajectory (the recorder
        # logs each match; waited for here): the loop closes with that activation, so nothing
        # of the run is missed. In real time the plant integrates from its start, but it is
        # not armed
        # (no exogenous disturbance, zero torque) until the controller's first command, which
        # needs the reference: the trajectory starts once the plant is seen waiting un-armed
        # and the controller has its state. Nothing here relies on a latched message.
        # With simulation.estimator the estimator comes up with them: it publishes odom, and the
        # plant waits for a reader of its sensors, the controller for odom.
        nodes = (PLANT_NODE, ESTIMATOR_NODE, CONTROLLER_NODE) if sc.simulation.estimator else (
            PLANT_NODE, CONTROLLER_NODE)
        if error is None:
            if a.composed:      # one process, the same order (DESIGN 23)
                members = tuple(PLANT_EXECUTABLES[a.plant] if n == PLANT_NODE else n
                                for n in nodes) + ((TRAJECTORY_NODE,) if lockstep else ())
                gate = ['--param', f'{CONTROLLER_NODE}:autostart:=false'] if lockstep else []
                children['composed'] = Process('composed', [
                    str(exe_dir / 'composed'), '--nodes', *members, *gate] + params,
                    log=run / 'logs' / 'composed.log')
            else:
                for node in nodes:
                    gated = lockstep and node == CONTROLLER_NODE
                    start(node, ['-p', 'autostart:=false'] if gated else ())
            if lockstep:
                if not monitor.change_state(CONTROLLER_NODE, Transition.TRANSITION_CONFIGURE):
                    error = _died(list(children.values())) or (
                        f"the controller did not configure (see {run / 'logs'})")
                else:
                    if not a.composed:
                        start(TRAJECTORY_NODE)
                    nodes = nodes + (TRAJECTORY_NODE,)
        if error is None:
            error = _wait_until(lambda: _matched_all(monitor, rec, nodes) and (
                view is None or live.viewer_matched(view.output(), set().union(
                    *(monitor.published_topics(n) or () for n in nodes)))), 30.0,
                list(children.values()), step=0.1)
            if error == 'timed out':
                print('demo: warning: the recorder has not matched every topic of '
                      f"{', '.join(nodes)} within 30 s; starting anyway", file=sys.stderr)
                error = None
        if error is None and not lockstep:
            error = _wait_until(lambda: _state_side_up(monitor), 30.0, list(children.values()),
                                step=0.1)
            if error == 'timed out':
                print('demo: warning: the plant has not reported waiting un-armed, or the '
                      'controller having its state, within 30 s; starting anyway',
                      file=sys.stderr)
                error = None
        if error is None and view is not None and a.live_wait > 0:
            print(f'demo: waiting up to {a.live_wait:g} s for a Foxglove client', flush=True)
            error = _wait_until(lambda: live.client_subscribed(view.output()), a.live_wait,
                                list(children.values()), step=0.1)
            error = None if error == 'timed out' else error
        if error is None:
            if lockstep:
                if not monitor.change_state(CONTROLLER_NODE, Transition.TRANSITION_ACTIVATE):
                    error = f"the controller did not activate (see {run / 'logs'})"
            else:
                start(TRAJECTORY_NODE)
            t_start = time.monotonic()
        if error is None:
            # Lockstep: the loop closes with the activation, then runs as fast as it goes.
            error = _wait_until(lambda: (monitor.poll(), monitor.t is not None)[1], 120.0,
                                list(children.values()), step=0.02)
            if error == 'timed out':
                error = f"the loop did not start within 120 s (see {run / 'logs'})"
            elif error is None:
                print(f'demo: graph up and running after {time.monotonic() - wall0:.1f} s',
                      flush=True)
                if not lockstep:    # real time: the run is counted from the first control step
                    t_start = time.monotonic()
        t_start = time.monotonic() if t_start is None else t_start
        last_t, last_change = None, time.monotonic()
        while error is None:
            if _Stop.count:
                error = 'interrupted'
                break
            error = _died(list(children.values()))
            if error:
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
            stop_all(cs, waits, hurry=lambda: _Stop.count > 1)
        for c in children.values():
            if c.escalated:
                print(f'demo: {c.name} needed {c.escalated}', file=sys.stderr)
        if monitor is not None:
            monitor.close()
    return error, sim_t, run_wall


def _report(run: Path, sc: Scenario, lockstep: bool) -> Dict[str, Any]:
    """
    Write the report of ``run`` into ``run/report`` (step 5); return its metrics.

    An evaluation window with no control step recorded falls back to the second half of what
    was recorded (with a warning).
    """
    bag, out, cfg_path = run / 'bag', run / 'report', run / 'config.yaml'
    try:
        return write_report(bag, out, config=str(cfg_path),
                            until=sc.simulation.duration_s if lockstep else None)
    except ValueError as exc:
        if 'evaluation window' not in str(exc):
            raise
        print(f'demo: {exc}; reporting the second half of what was recorded', file=sys.stderr)
        r = extract(read_bag(bag), sc)
        return write_report(bag, out, config=str(cfg_path),
                            eval_window=(0.5 * (r.t[0] + r.t[-1]), r.t[-1]))


def _print_metrics(metrics: Dict[str, Any]) -> None:
    print('demo: metrics (evaluation window '
          f"{metrics['eval_window_s'][0]:g} ... {metrics['eval_window_s'][1]:g} s):")
    for k in DESIGN_METRIC_KEYS:
        v = metrics.get(k)
        if k == 'critic_weights_final' and v:
            v = '[' + ', '.join(f'{x:.4g}' for x in v) + ']'
        elif isinstance(v, float):
            v = f'{v:.6g}'
        print(f'  {k}: {v}')


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``demo`` with ``argv`` (default: the command line); return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    a = _parser().parse_args(argv)

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    config = a.config or default_config()
    try:
        sc = _scenario(config, a)
    except ConfigError as exc:
        print(f'demo: invalid configuration: {exc}', file=sys.stderr)
        return 2
    duration = sc.simulation.duration_s
    lockstep = bool(sc.plant.lockstep) and not a.realtime
    dt = 1.0 / sc.controller.params.rate_hz

    name = a.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    run = Path(a.runs) / name
    if run.exists():
        print(f'demo: {run} exists; pick another --name', file=sys.stderr)
        return 2
    try:
        exe_dir = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE
    except Exception as exc:  # noqa: BLE001 - not installed / not sourced
        print(f'demo: the package is not installed or not on AMENT_PREFIX_PATH ({exc}); '
              'build it and source install/setup.bash (make demo does both)', file=sys.stderr)
        return 1
    missing = [n for n in EXECUTABLES + (PLANT_EXECUTABLES[a.plant],)
               + (('composed',) if a.composed else ())
               if not (exe_dir / n).is_file()]
    if missing:
        print(f"demo: executables missing in {exe_dir}: {', '.join(missing)}", file=sys.stderr)
        return 1
    (run / 'logs').mkdir(parents=True)
    write_config(sc.sections, run / 'config.yaml')
    bag = run / 'bag'

    signal.signal(signal.SIGINT, _Stop.handler)
    signal.signal(signal.SIGTERM, _Stop.handler)
    mode = ('lockstep (simulated time)' if lockstep else 'real time') + (
        ', composed in one process' if a.composed else '') + (
        f', {a.plant} plant' if a.plant != 'analytic' else '')
    print(f'demo: {name}: {duration:g} s {mode}, config {config}; results in {run}', flush=True)

    error, sim_t, run_wall = _run(a, sc, exe_dir, run, lockstep)
    interrupted = error == 'interrupted'
    if error and not interrupted:
        print(f'demo: {error}', file=sys.stderr)
    if sim_t is not None:
        print(f"demo: {sim_t + dt:.2f} s {'simulated' if lockstep else 'run'} in "
              f'{run_wall:.1f} s wall '
              f'({(sim_t + dt) / run_wall if run_wall > 0 else math.nan:.1f}x real time)')
    if a.no_report or not bag.exists():
        return 130 if interrupted else (1 if error else 0)
    try:
        metrics = _report(run, sc, lockstep)
    except Exception as exc:  # noqa: BLE001 - the run is kept; tell what failed
        print(f'demo: report failed: {type(exc).__name__}: {exc}', file=sys.stderr)
        return 1
    _print_metrics(metrics)
    print(f"demo: report in {run / 'report' / 'summary.md'}, bag in {bag}, "
          f"logs in {run / 'logs'}")
    return 130 if interrupted else (1 if error else 0)
