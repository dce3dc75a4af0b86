"""
``bench ros``: the installed ROS graph's loop figures next to a bare rclpy ping-pong (DESIGN 11).

Runs the installed plant, trajectory and controller executables in lockstep, and the same three
nodes composed in one process (``composed``, DESIGN 23) in lockstep, each lockstep graph at the
scenario's RK4 rate and at 100 Hz (one substep: the middleware's share), with a probe process
(:mod:`.probes`) that keeps the middleware's publish and reception timestamps of the state and
the command: lockstep round trip, controller turnaround and step time [us], steps/s and the
real-time factor. Then the real-time controller and trajectory against a driver process that
plays the robot on its own clock (DESIGN 22): at 97 Hz against ``rate_hz`` 100, and at 500 Hz
against ``rate_hz`` 500; state-to-command latency [us] (command received at the driver minus
the driver's publication of the odom it answers) and deadline misses (an interval over 1.5
periods). Writes ``ros.md`` and ``ros.json``; without the nodes it writes a skip record (with
the ping-pong if rclpy imports). Child processes run in a localhost-only, private ROS domain
unless the environment sets one.
"""
from __future__ import annotations

import bisect
import importlib.util
import json
import os
import sys
import tempfile
import threading
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ament_index_python.packages import get_package_prefix

from wmr_adp_control.config import load_scenario
from wmr_adp_control.tools.bench.common import (BENCH_COMMAND, command_line, fmt, machine_info,
                                                md_header, md_table, percentiles, text_table,
                                                write_outputs)
from wmr_adp_control.tools.bench.driver import DRIVER_RUNS, driver_statistics, run_driver
from wmr_adp_control.tools.paths import default_config
from wmr_adp_control.tools.processes import Process, stop_all

__all__ = ['ros', 'NODE_MODULES', 'LOCKSTEP_GRAPHS', 'ros_environment', 'nodes_available',
           'ping_pong', 'lockstep_statistics']

NODE_MODULES = ('wmr_sim.plant_node', 'wmr_adp_control.ros.trajectory_node',
                'wmr_adp_control.ros.controller_node')
# The probes are hidden subcommands of bench (``python -m`` of the package).
# stop_all's waits [s]: SIGINT and a 5 s grace, then SIGKILL (the SIGTERM step cut to nothing).
_STOP_WAITS = (5.0, 0.0, 5.0)
# The lockstep runs: (key, label, composed, RK4 rate [Hz] or None for the scenario's).
LOCKSTEP_GRAPHS = (
    ('lockstep', 'separate processes', False, None),
    ('lockstep_composed', 'composed, one process', True, None),
    ('lockstep_rk4_100', 'separate processes, RK4 100 Hz', False, 100.0),
    ('lockstep_composed_rk4_100', 'composed, one process, RK4 100 Hz', True, 100.0),
)


def ros_environment() -> Dict[str, str]:
    """Return the environment of ROS processes: localhost discovery, a private domain if unset."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 101)   # 101..200, not tests' 1..100
    return env


def _rclpy_import_error() -> Optional[str]:
    """Return why rclpy does not import, None if it does."""
    try:
        # Imported here on purpose: whether it imports is the question (this module itself
        # runs without rclpy; only the probe processes need it).
        import rclpy  # noqa: F401
    except ImportError as exc:
        return str(exc)
    return None


def nodes_available() -> Tuple[bool, str]:
    """Whether the plant, trajectory and controller nodes exist (importable modules)."""
    error = _rclpy_import_error()
    if error is not None:
        return False, f'rclpy is not importable ({error})'
    missing = [m for m in NODE_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        return False, 'missing ' + ', '.join(missing)
    return True, ''


def ping_pong(count: int, env: Dict[str, str], timeout_s: float = 30.0) -> Dict[str, Any]:
    """Run a bare rclpy ping-pong between two processes (the echo and the pinger)."""
    procs: List[Process] = []
    try:
        procs.append(Process('bench_pong', BENCH_COMMAND + ['_pong'], env=env))
        ping = Process('bench_ping', BENCH_COMMAND + ['_ping', '--count', str(count),
                                                      '--timeout', str(timeout_s)],
                       env=env, pipe=True)
        procs.append(ping)
        out = ping.communicate(timeout=timeout_s + 120.0)
    finally:
        stop_all(procs, waits=_STOP_WAITS)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    return json.loads(lines[-1]) if lines else {}


def _executables() -> Tuple[Optional[Dict[str, str]], str]:
    """Return the installed plant, trajectory and controller executables, or why not."""
    try:
        prefix = get_package_prefix('wmr_adp_control')
    except Exception as exc:  # noqa: BLE001 - not installed / no ament index
        return None, f'wmr_adp_control is not in the ament index ({exc}); run `make build`'
    exes = {n: os.path.join(prefix, 'lib', 'wmr_adp_control', n)
            for n in ('plant', 'trajectory', 'controller', 'composed')}
    missing = [p for p in exes.values() if not os.access(p, os.X_OK)]
    if missing:
        return None, 'not installed: ' + ', '.join(missing)
    return exes, ''


def lockstep_statistics(odom: Sequence[Sequence[float]], cmds: Sequence[Sequence[int]],
                        clock: Sequence[Sequence[float]], period_s: float) -> Dict[str, Any]:
    """
    Compute the lockstep loop figures from the probe's records.

    ``odom``: (source ns, received ns, stamp s); ``cmds``: (source ns, received ns);
    ``clock``: (source ns, received ns, sim s). Each state is paired with the first command
    published after it and before the next state. Round trip = state published -> command
    received (at the probe, a subscriber on the same host like the plant); controller
    turnaround = state published -> command published. A state without a command before the
    next one is a step the controller missed.
    """
    res: Dict[str, Any] = {'states': len(odom), 'commands': len(cmds)}
    odom = sorted(odom)
    cmds = sorted(cmds)
    src = [c[0] for c in cmds]
    rtts, turn, missed = [], [], 0
    for i, o in enumerate(odom):
        nxt = odom[i + 1][0] if i + 1 < len(odom) else None
        j = bisect.bisect_left(src, o[0])
        if j < len(cmds) and (nxt is None or cmds[j][0] < nxt):
            rtts.append((cmds[j][1] - o[0]) / 1000.0)
            turn.append((cmds[j][0] - o[0]) / 1000.0)
        elif nxt is not None:
            missed += 1
    res['round_trip_us'] = percentiles(rtts) if rtts else None
    res['controller_turnaround_us'] = percentiles(turn) if turn else None
    res['states_without_command'] = missed
    if len(odom) > 1:
        res['step_wall_us'] = percentiles([(b[0] - a[0]) / 1000.0
                                           for a, b in zip(odom, odom[1:])])
    if len(clock) > 1:
        clock = sorted(clock)
        sim = clock[-1][2] - clock[0][2]
        wall = (clock[-1][0] - clock[0][0]) / 1e9
        res['simulated_s'], res['wall_s'] = sim, wall
        res['real_time_factor'] = sim / wall if wall > 0 else None
    return res


def ros(args, argv=None) -> Dict[str, Any]:
    """Run ``bench ros``; print the table, write the outputs, return the JSON data."""
    info = machine_info()
    env = ros_environment()
    cmd = command_line(argv)
    data: Dict[str, Any] = {'command': cmd, 'machine': info,
                            'ROS_DOMAIN_ID': env['ROS_DOMAIN_ID'],
                            'ROS_AUTOMATIC_DISCOVERY_RANGE': env['ROS_AUTOMATIC_DISCOVERY_RANGE']}
    ok, why = nodes_available()
    exes = None
    if ok:
        exes, why = _executables()
        ok = exes is not None
    if not ok:
        print(f'skipped: nodes not available ({why})')
        data.update(skipped='nodes not available', reason=why)
        md = [md_header('ROS graph', cmd, info), f'\nskipped: nodes not available ({why})\n']
        if _rclpy_import_error() is None:   # the middleware baseline is still worth having
            print(f'bench ros: bare rclpy ping-pong ({args.pings} round trips) ...',
                  file=sys.stderr, flush=True)
            pp = ping_pong(args.pings, env)
            data['ping_pong'] = pp
            r = pp.get('rtt_us') or {}
            line = ('bare rclpy ping-pong between two processes: '
                    f"{pp.get('round_trips', 0)} round trips, "
                    f"p50 {fmt(r.get('p50'))} us, p99 {fmt(r.get('p99'))} us, "
                    f"{pp.get('round_trips_per_s') or 0:.0f} round trips/s")
            print(line)
            md.append(f'Measured anyway: {line}.\n')
        write_outputs(args.out, 'ros', '\n'.join(md), data)
        return data
    return _ros_graph(args, env, exes, data, info, cmd)


def _graph_commands(exes: Dict[str, str], config: str, composed: bool, rk4_hz: Optional[float],
                    extra: Optional[Dict[str, Sequence[str]]] = None
                    ) -> List[Tuple[str, List[str]]]:
    """Return the processes of one graph: ``(name, command)``, in start order."""
    params = ['--ros-args', '--params-file', config]
    if composed:
        rate = ['--param', f'plant:integration_rate_hz:={rk4_hz!r}'] if rk4_hz else []
        return [('composed', [exes['composed'], '--nodes', 'trajectory', 'controller', 'plant',
                              *rate, *params])]
    cmds = []
    for name in ('trajectory', 'controller', 'plant'):
        rate = ['-p', f'integration_rate_hz:={rk4_hz!r}'] if rk4_hz and name == 'plant' else []
        cmds.append((name, [exes[name], *params, *rate, *(extra or {}).get(name, ())]))
    return cmds


def _cpu_s(pids: Sequence[int]) -> Optional[float]:
    """Return the CPU time (user + system, all threads) the processes ``pids`` used [s]."""
    total = 0.0
    try:
        for pid in pids:
            with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
                fields = fh.read().rsplit(')', 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None
    return total


def _run_graph(commands: Sequence[Tuple[str, List[str]]], env: Dict[str, str], duration: float,
               wall_limit: float, log_dir: str, tag: str, reliable: bool) -> Dict[str, Any]:
    """
    Start the probe, then the graph's ``commands``; return the probe's records.

    ``cpu`` in the records: (system clock ns, CPU seconds of the graph's processes) every 0.2 s.
    """
    procs: List[Process] = []
    cpu: List[Tuple[int, float]] = []
    done = threading.Event()

    def sample(pids):
        while not done.wait(0.2):
            c = _cpu_s(pids)
            if c is not None:
                cpu.append((time.time_ns(), c))

    try:
        probe = Process('bench_probe', BENCH_COMMAND + ['_probe', '--duration', str(duration),
                                                        '--wall-limit', str(wall_limit)]
                        + (['--reliable'] if reliable else []), env=env, pipe=True)
        procs.append(probe)
        time.sleep(1.0)    # the probe subscribes before the plant publishes step 0
        for name, command in commands:
            procs.append(Process(name, command, log=os.path.join(log_dir, f'{tag}_{name}.log'),
                                 env=env))
        sampler = threading.Thread(target=sample, args=([p.pid for p in procs[1:]],),
                                   daemon=True)
        sampler.start()
        out = probe.communicate(timeout=wall_limit + 60.0)
    finally:
        done.set()
        stop_all(procs, waits=_STOP_WAITS)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    rec = json.loads(lines[-1]) if lines else {'odom': [], 'commands': [], 'clock': []}
    rec['cpu'] = cpu
    return rec


def cpu_per_step(cpu: Sequence[Tuple[int, float]], clock: Sequence[Sequence[float]],
                 period_s: float) -> Optional[float]:
    """
    Return the graph's CPU time per lockstep step [us] between its first and last clock seen.

    ``cpu``: (system clock ns, CPU s) samples; ``clock``: the probe's (source ns, received ns,
    sim s). The CPU time at the first and the last clock is interpolated in the samples.
    """
    if len(cpu) < 2 or len(clock) < 2:
        return None
    clock = sorted(clock)
    ts, cs = [c[0] for c in cpu], [c[1] for c in cpu]

    def at(ns):
        j = min(max(bisect.bisect_left(ts, ns), 1), len(ts) - 1)
        t0, t1 = ts[j - 1], ts[j]
        return cs[j - 1] + (cs[j] - cs[j - 1]) * (ns - t0) / (t1 - t0) if t1 > t0 else cs[j]

    if clock[0][0] < ts[0] or clock[-1][0] > ts[-1]:
        return None                 # the samples do not cover the run
    steps = (clock[-1][2] - clock[0][2]) / period_s
    return (at(clock[-1][0]) - at(clock[0][0])) / steps * 1e6 if steps > 0 else None


def _lockstep_run(exes, config, env, args, log_dir, key, composed, rk4_hz, period):
    """Run one lockstep graph; return its figures (lockstep_statistics, timeout warnings)."""
    rec = _run_graph(_graph_commands(exes, config, composed, rk4_hz), env, args.duration,
                     args.duration * 20 + 60, log_dir, key, reliable=True)
    lock = lockstep_statistics(rec['odom'], rec['commands'], rec['clock'], period)
    log = os.path.join(log_dir, f"{key}_{'composed' if composed else 'plant'}.log")
    try:   # the plant logs each step it had to take without a command (throttled: a lower bound)
        with open(log, encoding='utf-8', errors='replace') as fh:
            lock['plant_timeout_warnings'] = sum(1 for ln in fh if 'no command for t' in ln)
    except OSError:
        lock['plant_timeout_warnings'] = None
    sim, wall = lock.get('simulated_s'), lock.get('wall_s')
    lock['steps_per_s'] = sim / period / wall if sim and wall else None
    lock['cpu_us_per_step'] = cpu_per_step(rec.get('cpu', []), rec['clock'], period)
    return lock


def _ros_graph(args, env, exes, data, info, cmd) -> Dict[str, Any]:
    """Run the ping-pong, the lockstep and the real-time graph; print and write the report."""
    config = args.config or default_config()
    log_dir = tempfile.mkdtemp(prefix='bench_ros_')
    print(f'bench ros: node logs in {log_dir}', file=sys.stderr, flush=True)
    period = 1.0 / load_scenario(config).controller.params.rate_hz
    print(f'bench ros: ping-pong ({args.pings} round trips) ...', file=sys.stderr, flush=True)
    pp = ping_pong(args.pings, env)
    graphs = {}
    for key, label, composed, rk4_hz in LOCKSTEP_GRAPHS:
        print(f'bench ros: lockstep graph ({label}), {args.duration:g} simulated s ...',
              file=sys.stderr, flush=True)
        graphs[key] = _lockstep_run(exes, config, env, args, log_dir, key, composed, rk4_hz,
                                    period)
    lock = graphs['lockstep']
    runs = []
    for rate_hz, driver_hz in DRIVER_RUNS:
        print(f'bench ros: real-time controller at {rate_hz:g} Hz against a {driver_hz:g} Hz '
              f'driver, {args.realtime_duration:g} s ...', file=sys.stderr, flush=True)
        rec = run_driver(exes, config, env, rate_hz, driver_hz, args.realtime_duration + 1.0,
                         log_dir)
        st = driver_statistics(rec['states'], rec['commands'], 1.0 / rate_hz, 1.0 / driver_hz,
                               skip_s=1.0)
        st.update(rate_hz=rate_hz, driver_hz=driver_hz, duration_s=args.realtime_duration,
                  armed=rec.get('armed'), halted=rec.get('halted'))
        runs.append(st)
    data.update(config=config, ping_pong=pp, realtime=runs, **graphs)

    def p(d, k):
        return fmt(d[k]) if d and d.get(k) is not None else '–'

    header = ['measurement', 'p50 [us]', 'p99 [us]', 'other']
    ppr = pp.get('rtt_us') or {}
    lr, lt, ls = (lock.get(k) or {}
                  for k in ('round_trip_us', 'controller_turnaround_us', 'step_wall_us'))
    rows = [
        ['bare rclpy ping-pong (2 processes): publish -> echo received', p(ppr, 'p50'),
         p(ppr, 'p99'),
         f"{pp.get('round_trips_per_s') or 0:.0f} round trips/s, "
         f"{pp.get('round_trips', 0)} round trips"],
        ['lockstep: state published -> command received', p(lr, 'p50'), p(lr, 'p99'),
         f"{lock.get('states', 0)} states seen; {lock.get('states_without_command', '–')} "
         'without a command seen by the probe (plant timeout warnings: '
         f"{lock.get('plant_timeout_warnings', '–')})"],
        ['lockstep: state published -> command published', p(lt, 'p50'), p(lt, 'p99'),
         'trajectory hop + controller step + publishes'],
        ['lockstep: one step (state to next state)', p(ls, 'p50'), p(ls, 'p99'),
         f"real-time factor {lock.get('real_time_factor') or 0:.2f}x over "
         f"{lock.get('simulated_s') or 0:.1f} simulated s"],
    ]
    targets = {100.0: (1000.0, 2500.0)}     # issue 13: p50 <= 1 ms, p99 <= 2.5 ms at 100 Hz
    for st in runs:
        rr = st.get('latency_us') or {}
        goal = targets.get(st['rate_hz'])
        rows.append([
            f"real time {st['rate_hz']:g} Hz, driver {st['driver_hz']:g} Hz: state published "
            '-> command received', p(rr, 'p50'), p(rr, 'p99'),
            f"max {p(rr, 'max')} us; {st['answered']} of {st['states']} states answered "
            f"({st['answered_twice']} twice, {st['unmarked_commands']} watchdog zeros); "
            f"controller deadline misses {st.get('controller_deadline_misses', '–')}, driver "
            f"{st.get('driver_deadline_misses', '–')}, over {args.realtime_duration:g} s"
            + (f'; target p50 <= {goal[0]:g}, p99 <= {goal[1]:g} us' if goal else '')])
    g_header = ['lockstep graph', 'steps/s', 'real-time factor', 'CPU per step [us]',
                'step p50 [us]', 'step p99 [us]', 'round trip p50 [us]',
                'states without command']
    g_rows = []
    for key, label, _, _ in LOCKSTEP_GRAPHS:
        g = graphs[key]
        g_rows.append([label, fmt(g.get('steps_per_s')),
                       f"{g.get('real_time_factor') or 0:.2f}x", fmt(g.get('cpu_us_per_step')),
                       p(g.get('step_wall_us'), 'p50'), p(g.get('step_wall_us'), 'p99'),
                       p(g.get('round_trip_us'), 'p50'),
                       f"{g.get('states_without_command', '–')} of {g.get('states', 0)}"])
    ratio = (lr.get('p50') / ppr['p50']) if lr.get('p50') and ppr.get('p50') else None
    best = graphs['lockstep_composed'].get('real_time_factor') or 0.0
    verdict = [f"lockstep real-time factor {lock.get('real_time_factor') or 0:.2f}x (separate "
               f'processes), {best:.2f}x composed in one process (target 10x: '
               f"{'met' if best >= 10.0 else 'missed'})",
               *(f'{label}: {g["cpu_us_per_step"]:.0f} us of CPU per step, '
                 f'{g["cpu_us_per_step"] and 1e6 / g["cpu_us_per_step"] * period:.1f}x real time '
                 'with a core to itself'
                 for key, label, _, _ in LOCKSTEP_GRAPHS
                 for g in (graphs[key],) if g.get('cpu_us_per_step')),
               f'lockstep round trip p50 / ping-pong p50 = {ratio:.1f}' if ratio
               else 'no round trips measured',
               *(f"real time {st['rate_hz']:g} Hz (driver {st['driver_hz']:g} Hz): "
                 f"latency p50 {p(st.get('latency_us'), 'p50')} us, p99 "
                 f"{p(st.get('latency_us'), 'p99')} us; "
                 f"{st.get('controller_deadline_misses', '–')} controller and "
                 f"{st.get('driver_deadline_misses', '–')} driver deadline misses"
                 for st in runs)]
    md = '\n'.join([md_header('ROS graph', cmd, info),
                    '\nInstalled plant, trajectory and controller executables with '
                    f"`{os.path.basename(config)}`, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
                    f"ROS_AUTOMATIC_DISCOVERY_RANGE={env['ROS_AUTOMATIC_DISCOVERY_RANGE']}. "
                    'A probe process subscribes `odom`, the command and `/clock` and keeps the '
                    "middleware's source (publish) and reception timestamps, so its own "
                    'callback delays do not enter the figures (on a busy machine it can still '
                    'miss samples a reliable writer drops from its history before the probe '
                    'acknowledges them; pairs it did not see are left out). Lockstep run: '
                    f'{args.duration:g} simulated s. Real-time runs (DESIGN 22): trajectory and '
                    'controller (`lockstep:=false`, `use_sim_time:=false`, `rate_hz` as given) '
                    'against a driver process that integrates the plant model on its own '
                    'steady timer and publishes odom, then joint_states, stamped with its '
                    "clock; latency = the reception of the command marked with a state's "
                    "stamp minus that state's publication, both at the driver. "
                    f'{args.realtime_duration:g} s each, the first second after the first '
                    'command left out.\n',
                    md_table(header, rows, 'lrrl'), '',
                    'Lockstep graphs, each over the same simulated time: the three nodes as '
                    'separate processes, and composed in one process on one EventsExecutor '
                    '(`composed`, DESIGN 23); at the RK4 rate of the scenario and at 100 Hz (one '
                    'RK4 substep per step: what is left is mostly middleware and node code). '
                    'Steps/s from the `/clock` publish times of the plant. CPU per step: '
                    'the CPU time (user + system, every thread) of the processes of the graph '
                    'over the same steps, from `/proc`; 1e6 / it is the steps/s with a core '
                    'to itself, a figure the load of the machine does not lower (the wall figures '
                    'are shared with the rest of the machine).\n',
                    md_table(g_header, g_rows, 'lrrrrrrr'), '',
                    *(f'- {v}' for v in verdict)])
    data['verdict'] = verdict
    md_path, json_path = write_outputs(args.out, 'ros', md, data)
    print(text_table(header, rows))
    print(text_table(g_header, g_rows))
    print('\n'.join(verdict))
    print(f'wrote {md_path}, {json_path}')
    return data
