"""
Soak: 30 minutes of simulated time in lockstep, without growth in memory or in loop time.

The installed graph runs on the combined scenario (DESIGN 10).

Why a soak: the graph tests run 15 s (1 500 steps). A per-step leak (a dict entry that is never
pruned, a message kept per step, a growing history in rclpy or the DDS layer) or a per-step cost
that grows with the run (a buffer scanned every step) does not show in 1 500 steps but does in
180 000: one leaked 100-byte object per step is 18 MB over 30 minutes.

The test starts the installed ``plant``, ``controller`` and ``trajectory`` executables as
separate processes in a private ROS domain (``nodes_harness``), on the installed
``config/scenarios/circle_combined.yaml`` (written as a node parameter file the way ``demo``
does, with ``write_config``). While the graph runs it samples, every ``SAMPLE_PERIOD_S`` of wall
time, the resident set size (``/proc/<pid>/status`` VmRSS) and the CPU time of each node
process, and the simulated time reached (the stamp of the controller's
``controller/tracking_error``, i.e. of the plant's state it answered). The probe keeps running
aggregates only: one float per step for ``|x1|`` in a preallocated array (1.4 MB for 30
minutes), never the messages.

Oracles (each can fail; the figures are printed and recorded with ``record_property`` first):

- memory: per node, the median RSS over the last ``MEM_WINDOW_S`` of the run and over the last
  third exceed the median over the first ``MEM_WINDOW_S`` after warm-up by at most
  ``MEM_GROWTH_BOUND_B``; the least-squares slope of RSS over simulated time after warm-up is
  at most ``MEM_SLOPE_BOUND_B_PER_S``.
- loop time: the median wall time per control step over the sample intervals of the last 10 %
  of the run is at most ``LOOP_TIME_RATIO_BOUND`` times the median over the first 10 % after
  warm-up (a ratio within one run: no absolute wall time is asserted); the same for the CPU time
  each node spends per step, which machine load from other jobs disturbs much less.
- completion: the simulated time reaches the duration, the nodes stay alive and exit 0 on
  SIGINT without a traceback, the plant reports at most ``MAX_LOCKSTEP_TIMEOUTS`` lockstep
  timeouts, the controller no zero-torque, non-finite or rejected steps.
- tracking: the RMS control-point error ``|x1|`` per ``BLOCK_S`` block (after warm-up) equals
  that of the offline simulator on the same steps (``run_closed_loop``, the reference) within
  ``OFFLINE_RTOL``, and the last block is at most ``TRACKING_BLOCK_RATIO_BOUND`` times the first.

Run with ``make soak`` (about 7-9 min wall on 2 cores); ``WMR_SOAK_DURATION_S=120 make soak``
tries it short (the windows then scale down with the duration). The samples (CSV), the figures
(JSON) and the node logs go to ``$WMR_SOAK_OUT`` (``make soak``: ``runs/soak``), else to the
test's tmp_path.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
import json
import math
import os
import pathlib
import re
import signal
import statistics
import sys
import time
from typing import Dict, List, Optional, Sequence, Tuple

from nodes_harness import Proc
import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.soak]

MiB = 1024 * 1024

# Simulated seconds of the soak (30 minutes). WMR_SOAK_DURATION_S overrides it, e.g.
# 120 while developing; the windows below scale down for short runs.
DURATION_S = float(os.environ.get('WMR_SOAK_DURATION_S', '1800'))
SCENARIO = 'circle_combined.yaml'
NODES = ('plant', 'controller', 'trajectory')

# Wall seconds between samples (RSS, CPU, simulated time): 0.25 s gives >= 3 intervals in the
# 10 % loop-time windows of a 120 s trial at 8x real time; reading /proc costs ~0.1 ms.
SAMPLE_PERIOD_S = 0.25
PROGRESS_PERIOD_S = 10.0   # wall seconds between progress lines on stderr
START_TIMEOUT_S = 30.0     # process start + discovery on a loaded 2-core machine
LOOP_START_TIMEOUT_S = 60.0
STALL_TIMEOUT_S = 60.0     # no simulated progress for this long (wall): the graph hangs

# Warm-up: the tracking transient is over after ~30 s of simulated time (offline: block RMS
# 26 mm over [0, 30) s, 2 mm after), and every DDS history (depth 1000 = 10 s of steps) is
# full long before 120 s.
WARMUP_S = min(120.0, DURATION_S / 6.0)
MEM_WINDOW_S = min(60.0, DURATION_S / 10.0)   # medians of RSS over these simulated seconds
BLOCK_S = min(300.0, DURATION_S / 4.0)        # tracking RMS blocks (5 minutes)
LOOP_WINDOW_FRACTION = 0.1                    # loop time: first / last 10 % of the run
MIN_WINDOW_SAMPLES = 3

# Memory bounds. Measured on two 30-minute soaks (README "Soak"): after warm-up each node's RSS
# (73-79 MiB) grew by 4-92 KiB, in a few steps of 4-56 KiB of malloc heap that stop (the
# trajectory's last page came at 354 s; over the last 1 000 s, 100 000 steps, at most one jump
# per node), least-squares slope <= 39 B per simulated second. 4 MiB (45x the largest growth)
# is exceeded by one leaked 26-byte object per step over the ~160 000 steps between the
# windows; the slope bound, 1 KiB per simulated second (10 B per step), by any per-step leak of
# a Python object (a mutant controller keeping 100 bytes per step: 15 KB per simulated second).
MEM_GROWTH_BOUND_B = 4 * MiB
MEM_SLOPE_BOUND_B_PER_S = 1024.0
LOOP_TIME_RATIO_BOUND = 1.5
# The graph is the offline simulator step by step: measured |x1| equal to 1.3e-13 m at every one
# of the 180 000 steps. 1 % (the RMS tolerance of test_nodes_integration) is far above round-off
# and below what a changed loop gives (a mutant controller adding a growing 3 Hz torque that the
# DOB mostly rejects: 1.2 % in the last block).
OFFLINE_RTOL = 0.01
TRACKING_BLOCK_RATIO_BOUND = 1.25   # offline: 1.864 / 1.911 mm = 0.975 (last / first block)
MAX_LOCKSTEP_TIMEOUTS = 3


@dataclass
class Sample:
    """One observation of the running graph."""

    wall: float                       # time.monotonic()
    t_sim: float                      # last simulated time answered by the controller
    rss: Dict[str, int]               # bytes per node
    kinds: Dict[str, Dict[str, int]]  # per node: RssAnon, RssFile, RssShmem [bytes]
    cpu: Dict[str, float]             # user + system CPU seconds per node


@dataclass
class TrackingStream:
    """
    Running aggregate of ``controller/tracking_error``: ``|x1|`` per step, nothing else.

    A float per step in a preallocated array (NaN where no message came) instead of the
    messages: 180 000 messages as Python lists would cost the test process ~100 MB.
    """

    rate_hz: float
    n_steps: int
    e: np.ndarray = field(init=False)
    last_t: Optional[float] = None
    received: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    beyond: int = 0

    def __post_init__(self) -> None:
        from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS

        self.e = np.full(self.n_steps, np.nan)
        self._i1 = TRACKING_ERROR_FIELDS.index('x1_1')
        self._i2 = TRACKING_ERROR_FIELDS.index('x1_2')

    def __call__(self, msg) -> None:
        d = msg.data
        t = float(d[0])
        k = int(round(t * self.rate_hz))
        if self.last_t is not None and t <= self.last_t:
            self.out_of_order += 1
        else:
            self.last_t = t
        if k >= self.n_steps:
            self.beyond += 1
            return
        if not math.isnan(self.e[k]):
            self.duplicates += 1
        self.e[k] = math.hypot(d[self._i1], d[self._i2])
        self.received += 1


RSS_KINDS = ('RssAnon', 'RssFile', 'RssShmem')


def read_memory(pid: int) -> Dict[str, int]:
    """
    Return the resident set size of ``pid`` and its parts [bytes], from /proc/<pid>/status.

    VmRSS and its parts (anonymous: heap; file: mapped libraries; shmem: e.g. Fast DDS's
    shared-memory transport segments): the parts tell where a growth is.
    """
    out = {}
    with open(f'/proc/{pid}/status', encoding='ascii') as fh:
        for line in fh:
            key = line.split(':', 1)[0]
            if key == 'VmRSS' or key in RSS_KINDS:
                out[key] = int(line.split()[1]) * 1024
    if 'VmRSS' not in out:
        raise RuntimeError(f'no VmRSS for pid {pid}')
    return out


_CLK_TCK = os.sysconf('SC_CLK_TCK')


def read_cpu(pid: int) -> float:
    """User + system CPU seconds of ``pid`` (/proc/<pid>/stat fields 14 and 15)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
        text = fh.read()
    fields = text[text.rindex(')') + 2:].split()   # after "pid (comm) ": field 3 onwards
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


def window(samples: Sequence[Sample], lo: float, hi: float) -> List[Sample]:
    return [s for s in samples if lo <= s.t_sim <= hi]


def median_rss(samples: Sequence[Sample], node: str) -> float:
    return float(statistics.median(s.rss[node] for s in samples))


def rss_slope(samples: Sequence[Sample], node: str) -> float:
    """Least-squares slope of RSS over simulated time [bytes per simulated second]."""
    t = np.array([s.t_sim for s in samples])
    r = np.array([s.rss[node] for s in samples], dtype=float)
    return float(np.polyfit(t, r, 1)[0])


@dataclass
class Interval:
    """What happened between two consecutive samples."""

    t0: float
    t1: float
    steps: int
    wall_per_step: float
    cpu_per_step: Dict[str, float]

    @property
    def rtf(self) -> float:
        return (self.t1 - self.t0) / (self.wall_per_step * self.steps)


def intervals(samples: Sequence[Sample], rate_hz: float) -> List[Interval]:
    out = []
    for a, b in zip(samples, samples[1:]):
        steps = int(round((b.t_sim - a.t_sim) * rate_hz))
        if steps <= 0:
            continue
        out.append(Interval(a.t_sim, b.t_sim, steps, (b.wall - a.wall) / steps,
                            {n: (b.cpu[n] - a.cpu[n]) / steps for n in a.cpu}))
    return out


def lockstep_counts(plant_stderr: str) -> Tuple[int, int]:
    """(timeouts, ignored commands) as last reported in the plant's throttled warnings."""
    timeouts = [int(m) for m in re.findall(r'\((\d+) timeouts\)', plant_stderr)]
    ignored = [int(m) for m in re.findall(r'arrived between steps \((\d+) so far\)', plant_stderr)]
    return max(timeouts, default=0), max(ignored, default=0)


def block_rms(e: np.ndarray, rate_hz: float, mask: np.ndarray) -> List[Tuple[float, float]]:
    """
    Return the RMS of ``e`` per BLOCK_S block after warm-up.

    ``[(block start s, RMS of e over the steps in mask)]``; the first block starts at WARMUP_S.
    """
    k = np.arange(e.size)
    t = k / rate_hz
    out = []
    start = 0.0
    while start < DURATION_S - 1e-9:
        lo = max(start, WARMUP_S)
        sel = mask & (t >= lo - 1e-9) & (t < start + BLOCK_S - 1e-9)
        if sel.any():
            out.append((lo, float(np.sqrt(np.mean(e[sel] ** 2)))))
        start += BLOCK_S
    return out


def _progress(s: Sample, prev: Optional[Sample], t_end: float) -> None:
    rtf = ((s.t_sim - prev.t_sim) / (s.wall - prev.wall)) if prev and s.wall > prev.wall else 0.0
    rss = ' '.join(f'{n} {s.rss[n] / MiB:.1f}' for n in NODES)
    print(f'soak: t = {s.t_sim:7.1f} / {t_end:.0f} s sim | {rtf:4.1f}x real time | '
          f'RSS MiB {rss}', file=sys.stderr, flush=True)


def test_soak_combined_scenario_lockstep(launcher, probe, install_prefix, tmp_path,
                                         record_property):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.tools.demo.config_file import write_config

    assert DURATION_S > 0, 'WMR_SOAK_DURATION_S must be > 0'
    scenario = install_prefix / 'share' / 'wmr_adp_control' / 'config' / 'scenarios' / SCENARIO
    assert scenario.is_file(), scenario
    sc = load_scenario(str(scenario))
    rate = sc.controller.params.rate_hz
    assert abs(sc.plant.control_period_s * rate - 1.0) < 1e-12, 'lockstep needs period = 1/rate'
    n_steps = int(round(DURATION_S * rate))
    t_last = (n_steps - 1) / rate
    cfg = tmp_path / 'soak.yaml'
    write_config(sc.sections, cfg)
    params = ['--ros-args', '--params-file', str(cfg)]

    stream = TrackingStream(rate, n_steps)
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    te_sub = probe.node.create_subscription(Float64MultiArray, '/controller/tracking_error',
                                            stream, qos)
    diag: Dict[str, str] = {}

    def on_diag(msg) -> None:
        # The plant and the trajectory publish /diagnostics too: the controller's only.
        for status in msg.status:
            if status.name.split(':')[0] == 'controller':
                diag.clear()
                diag.update({kv.key: kv.value for kv in status.values})

    diag_sub = probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)

    # Start order (Fast DDS may not deliver history to a late reader, eProsima/Fast-DDS#3822):
    # plant and controller first; once the probe has matched every topic it reads, the
    # trajectory, whose first reference closes the loop.
    procs: Dict[str, Proc] = {}
    procs['plant'] = launcher.start('plant', *params)
    procs['controller'] = launcher.start('controller', *params)
    assert probe.spin_until(lambda: te_sub.get_publisher_count() > 0
                            and diag_sub.get_publisher_count() > 0, START_TIMEOUT_S), \
        procs['controller'].output()[-2000:]
    procs['trajectory'] = launcher.start('trajectory', *params)
    assert probe.spin_until(lambda: stream.last_t is not None, LOOP_START_TIMEOUT_S), \
        'the loop did not close:\n' + '\n'.join(p.output()[-1500:] for p in procs.values())

    pids = {n: p.pid for n, p in procs.items()}

    def sample() -> Sample:
        mem = {n: read_memory(pid) for n, pid in pids.items()}
        return Sample(time.monotonic(), stream.last_t, {n: m['VmRSS'] for n, m in mem.items()},
                      {n: {k: m.get(k, 0) for k in RSS_KINDS} for n, m in mem.items()},
                      {n: read_cpu(pid) for n, pid in pids.items()})

    samples: List[Sample] = [sample()]
    wall0 = samples[0].wall
    last_print: Optional[Sample] = None
    stalled_since = samples[0]
    print(f'\nsoak: {DURATION_S:g} s of {SCENARIO} in lockstep, domain {launcher.domain}, '
          f'pids {pids}', file=sys.stderr, flush=True)
    while stream.last_t < t_last - 1e-9:
        probe.spin_for(SAMPLE_PERIOD_S)
        dead = [n for n, p in procs.items() if not p.alive()]
        assert not dead, f'{dead} exited at t = {stream.last_t} s:\n' + \
            '\n'.join(procs[n].output()[-3000:] for n in dead)
        s = sample()
        samples.append(s)
        if s.t_sim > stalled_since.t_sim:
            stalled_since = s
        assert s.wall - stalled_since.wall < STALL_TIMEOUT_S, \
            f'no progress for {STALL_TIMEOUT_S} s at t = {s.t_sim} s:\n' + \
            procs['plant'].output()[-2000:]
        if last_print is None or s.wall - last_print.wall >= PROGRESS_PERIOD_S:
            _progress(s, last_print, DURATION_S)
            last_print = s
    wall_run = samples[-1].wall - wall0
    sim_run = samples[-1].t_sim - samples[0].t_sim
    probe.spin_for(1.5)   # the last diagnostics (1 Hz) and any tracking samples still queued
    diag_end = dict(diag)
    rss_probe = read_memory(os.getpid())['VmRSS']

    # Stop in order: the plant, then the others (each: SIGINT, exit 0, no traceback).
    rcs = {n: procs[n].stop(signal.SIGINT, 15.0) for n in ('plant', 'controller', 'trajectory')}
    errs = {n: p.stderr() for n, p in procs.items()}
    timeouts, ignored = lockstep_counts(errs['plant'])

    # -- figures ----------------------------------------------------------------------------
    fig: Dict[str, float] = {'duration_s': DURATION_S, 'wall_s': wall_run,
                             'real_time_factor': sim_run / wall_run,
                             'samples': len(samples), 'lockstep_timeouts': timeouts,
                             'lockstep_ignored_commands': ignored,
                             'probe_rss_mib': rss_probe / MiB}
    failures: List[str] = []

    post = window(samples, WARMUP_S, DURATION_S)
    base_w = window(samples, WARMUP_S, WARMUP_S + MEM_WINDOW_S)
    end_w = window(samples, DURATION_S - MEM_WINDOW_S, DURATION_S)
    third_w = window(samples, DURATION_S * 2.0 / 3.0, DURATION_S)
    for name, w in (('post-warm-up', post), ('memory baseline', base_w),
                    ('memory end', end_w), ('last third', third_w)):
        assert len(w) >= MIN_WINDOW_SAMPLES, \
            f'{name} window has {len(w)} samples: run longer (WMR_SOAK_DURATION_S)'
    for n in NODES:
        base, end, third = (median_rss(base_w, n), median_rss(end_w, n),
                            median_rss(third_w, n))
        slope = rss_slope(post, n)
        spread = max(s.rss[n] for s in post) - min(s.rss[n] for s in post)
        fig.update({f'rss_{n}_start_mib': samples[0].rss[n] / MiB,
                    f'rss_{n}_warmup_mib': base / MiB, f'rss_{n}_end_mib': end / MiB,
                    f'rss_{n}_growth_kib': (end - base) / 1024,
                    f'rss_{n}_last_third_growth_kib': (third - base) / 1024,
                    f'rss_{n}_post_warmup_spread_kib': spread / 1024,
                    f'rss_{n}_slope_b_per_sim_s': slope})
        for kind in RSS_KINDS:   # where a growth is (reported, not asserted)
            med = [statistics.median(s.kinds[n][kind] for s in w) for w in (base_w, end_w)]
            fig[f'rss_{n}_{kind[3:].lower()}_growth_kib'] = (med[1] - med[0]) / 1024
        if max(end, third) - base > MEM_GROWTH_BOUND_B:
            failures.append(f'{n}: RSS grew {(max(end, third) - base) / MiB:.2f} MiB after '
                            f'warm-up (bound {MEM_GROWTH_BOUND_B / MiB:g} MiB)')
        if slope > MEM_SLOPE_BOUND_B_PER_S:
            failures.append(f'{n}: RSS slope {slope:.0f} B per simulated s '
                            f'(bound {MEM_SLOPE_BOUND_B_PER_S:g})')

    iv = intervals(samples, rate)
    span = LOOP_WINDOW_FRACTION * DURATION_S
    first_iv = [i for i in iv if WARMUP_S <= 0.5 * (i.t0 + i.t1) <= WARMUP_S + span]
    last_iv = [i for i in iv if 0.5 * (i.t0 + i.t1) >= DURATION_S - span]
    assert len(first_iv) >= MIN_WINDOW_SAMPLES and len(last_iv) >= MIN_WINDOW_SAMPLES, \
        (len(first_iv), len(last_iv))
    loop_first = statistics.median(i.wall_per_step for i in first_iv)
    loop_last = statistics.median(i.wall_per_step for i in last_iv)
    cpu_first = statistics.median(sum(i.cpu_per_step.values()) for i in first_iv)
    cpu_last = statistics.median(sum(i.cpu_per_step.values()) for i in last_iv)
    fig.update({'loop_ms_per_step_first': loop_first * 1e3,
                'loop_ms_per_step_last': loop_last * 1e3,
                'loop_time_ratio': loop_last / loop_first,
                'cpu_ms_per_step_first': cpu_first * 1e3, 'cpu_ms_per_step_last': cpu_last * 1e3,
                'cpu_time_ratio': cpu_last / cpu_first,
                'rtf_first': statistics.median(i.rtf for i in first_iv),
                'rtf_last': statistics.median(i.rtf for i in last_iv)})
    if loop_last > LOOP_TIME_RATIO_BOUND * loop_first:
        failures.append(f'loop time grew: median {loop_first * 1e3:.3f} -> {loop_last * 1e3:.3f} '
                        f'ms per step (bound x{LOOP_TIME_RATIO_BOUND}; CPU per step '
                        f'{cpu_first * 1e3:.3f} -> {cpu_last * 1e3:.3f} ms, load average '
                        f'{os.getloadavg()})')
    # Per node: a cost growing in one node is diluted in the sum (measured with a mutant
    # controller: its CPU per step x1.68, the sum x1.41).
    for n in NODES:
        a = statistics.median(i.cpu_per_step[n] for i in first_iv)
        b = statistics.median(i.cpu_per_step[n] for i in last_iv)
        fig.update({f'cpu_{n}_ms_per_step_first': a * 1e3, f'cpu_{n}_ms_per_step_last': b * 1e3,
                    f'cpu_{n}_ratio': b / a})
        if b > LOOP_TIME_RATIO_BOUND * a:
            failures.append(f'{n}: CPU time per step grew {a * 1e3:.3f} -> {b * 1e3:.3f} ms '
                            f'(bound x{LOOP_TIME_RATIO_BOUND})')

    # Tracking against the offline simulator on the steps the probe received (computed after
    # the graph has stopped, so it does not load the machine during the loop-time windows).
    wall_off = time.monotonic()
    log = run_closed_loop(sc, duration=DURATION_S)['log']
    wall_off = time.monotonic() - wall_off
    f = {name: i for i, name in enumerate(LOG_FIELDS)}
    assert log.shape[0] == n_steps
    e_off = np.hypot(log[:, f['x1_1']], log[:, f['x1_2']])
    got = ~np.isnan(stream.e)
    missing = int((~got).sum())
    graph_blocks = block_rms(stream.e, rate, got)
    off_blocks = block_rms(e_off, rate, got)
    post_steps = got & (np.arange(n_steps) / rate >= WARMUP_S - 1e-9)
    fig.update({'tracking_missing_steps': missing, 'tracking_duplicates': stream.duplicates,
                'tracking_out_of_order': stream.out_of_order,
                'max_abs_x1_post_warmup_mm': float(np.max(stream.e[post_steps])) * 1e3,
                'max_step_difference_to_offline_m':
                    float(np.max(np.abs(stream.e[got] - e_off[got]))),
                'offline_wall_s': wall_off})
    for (t0, g), (_, o) in zip(graph_blocks, off_blocks):
        fig[f'rms_x1_block_{t0:g}s_mm'] = g * 1e3
        fig[f'rms_x1_block_{t0:g}s_offline_mm'] = o * 1e3
        if abs(g - o) > OFFLINE_RTOL * o:
            failures.append(f'block from {t0:g} s: RMS |x1| {g * 1e3:.4f} mm, offline '
                            f'{o * 1e3:.4f} mm (rtol {OFFLINE_RTOL})')
    first_rms, last_rms = graph_blocks[0][1], graph_blocks[-1][1]
    fig['rms_x1_last_over_first_block'] = last_rms / first_rms
    if last_rms > TRACKING_BLOCK_RATIO_BOUND * first_rms:
        failures.append(f'tracking got worse: last block RMS {last_rms * 1e3:.4f} mm vs first '
                        f'{first_rms * 1e3:.4f} mm (bound x{TRACKING_BLOCK_RATIO_BOUND})')
    for key in ('steps', 'zero_torque_steps', 'stale_events', 'nonfinite_internal',
                'rejected_nonfinite_input', 'rejected_odom', 'rejected_joint_states',
                'rejected_reference', 'critic_unsafe_events', 'saturated_steps'):
        if key in diag_end:
            fig[f'diag_{key}'] = float(diag_end[key])

    # -- report -----------------------------------------------------------------------------
    out = pathlib.Path(os.environ.get('WMR_SOAK_OUT') or tmp_path)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'soak_samples.csv', 'w', newline='') as fh:
        wr = csv.writer(fh)
        wr.writerow(['wall_s', 't_sim_s'] + [f'rss_{n}_B' for n in NODES]
                    + [f'{k}_{n}_B' for n in NODES for k in RSS_KINDS]
                    + [f'cpu_{n}_s' for n in NODES])
        for s in samples:
            wr.writerow([f'{s.wall - wall0:.3f}', f'{s.t_sim:.2f}']
                        + [s.rss[n] for n in NODES]
                        + [s.kinds[n][k] for n in NODES for k in RSS_KINDS]
                        + [f'{s.cpu[n]:.2f}' for n in NODES])
    (out / 'soak_figures.json').write_text(json.dumps(fig, indent=1) + '\n')
    for n, err in errs.items():
        (out / f'{n}.log').write_text(procs[n].output())
    print(f'\nsoak figures ({DURATION_S:g} s simulated; samples, figures and node logs in '
          f'{out}):')
    for k, v in fig.items():
        record_property(k, v)
        print(f'  {k}: {v:.6g}' if isinstance(v, float) else f'  {k}: {v}')

    # -- oracles ----------------------------------------------------------------------------
    assert stream.last_t >= t_last - 1e-9
    assert rcs == dict.fromkeys(rcs, 0), f'exit codes {rcs}'
    for n, err in errs.items():
        assert 'Traceback' not in err, f'{n} stderr:\n{err[-3000:]}'
    assert timeouts <= MAX_LOCKSTEP_TIMEOUTS, errs['plant'][-3000:]
    assert missing <= 0.01 * n_steps, f'tracking_error missing at {missing} of {n_steps} steps'
    assert stream.duplicates == 0 and stream.out_of_order == 0, \
        (stream.duplicates, stream.out_of_order)
    assert diag_end, 'no /diagnostics from the controller'
    for key in ('zero_torque_steps', 'nonfinite_internal', 'rejected_nonfinite_input',
                'rejected_odom', 'rejected_joint_states', 'rejected_reference'):
        assert diag_end[key] == '0', (key, diag_end)
    assert int(diag_end['steps']) >= n_steps, diag_end['steps']
    assert not failures, '\n'.join(failures)
