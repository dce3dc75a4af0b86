"""
Lost, late and stopped robot state in real time (DESIGN 8.4).

The plant, trajectory and controller run in real time as separate processes; between the
plant and the controller sits ``state_relay.py``, which drops 20 % of the odom and joint_states
messages (seeded), delays the rest by 20 ms, and can stop forwarding altogether.

The controller's rule (controller_node, real time, DESIGN 22): each new state steps as it
arrives, with the newest reference, and nothing is sent without one; a watchdog tick at which
the newest state's stamp is older than ``state_timeout_s`` publishes zero torque, and the
first fresh state restarts the observer (``controller.reset()``) and resumes. (Stepping once
per state is tested in test_controller_node.py and test_event_driven.py; here the single
command on the last state before the zeros is its consequence.)

Assertions count commands and compare tracking errors; none is on wall-clock time.
"""
from __future__ import annotations

import math
import pathlib
import signal
import sys

from nodes_harness import params as _params, Proc
import numpy as np
import pytest

pytestmark = pytest.mark.integration

RELAY = pathlib.Path(__file__).resolve().parents[1] / 'support' / 'state_relay.py'
DROP = 0.2              # fraction of state messages lost
DELAY_S = 0.02          # latency added to every forwarded state message [s]
SEED = 7
RUN_S = 20.0            # controller time of each run before the window closes [s]
WINDOW_S = (8.0, RUN_S)  # tracking compared after the start-up transient [s]
PAUSE_TICKS = 100       # the state stops for this many control ticks (1 s at 100 Hz)
RECOVER_S = 10.0        # time after the state returned by which tracking is back [s]
START_TIMEOUT = 30.0
# RMS of the nominal run above which the robot is lost [m] (it tracks at ~2 mm).
NOMINAL_LOST_M = 0.05
WALL = ['-p', 'use_sim_time:=false']
RELAYED = ['-r', 'odom:=relayed/odom', '-r', 'joint_states:=relayed/joint_states']


def _control_point_error(row) -> float:
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    i = TRACKING_ERROR_FIELDS.index('x1_1')
    return math.hypot(row[i], row[i + 1])


def _run(launcher, probe, config_file, relay: bool):
    """
    Start a real-time graph (through the relay or not) and let the controller run RUN_S seconds.

    Return its processes and the probe's recordings.
    """
    from std_msgs.msg import Bool, Float64MultiArray

    te, te_sub = probe.subscribe(Float64MultiArray, '/controller/tracking_error',
                                 lambda m: list(m.data))
    cmds, _ = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                              lambda m: list(m.data))
    procs = {'plant': launcher.start('plant', *_params(config_file), '-p', 'lockstep:=false'),
             'trajectory': launcher.start('trajectory', *_params(config_file), *WALL)}
    gate = None
    if relay:
        procs['relay'] = Proc(pathlib.Path(sys.executable),
                              [str(RELAY), '--drop', str(DROP), '--delay', str(DELAY_S),
                               '--seed', str(SEED)], launcher.logdir, 'relay', launcher.domain)
        launcher.procs.append(procs['relay'])
        from wmr_sim.ros.qos import LATCHED
        gate = probe.node.create_publisher(Bool, '/relay/pass', LATCHED)
    procs['controller'] = launcher.start(
        'controller', *_params(config_file), '-p', 'lockstep:=false', *WALL,
        *(RELAYED if relay else ()))
    assert probe.spin_until(lambda: len(te) > 0 and te[-1][1][0] - te[0][1][0] >= RUN_S,
                            RUN_S * 4 + START_TIMEOUT), \
        '\n'.join(p.output()[-1500:] for p in procs.values())
    return procs, te, cmds, gate


def _dump(path: pathlib.Path, te, cmds) -> None:
    """Save the recordings, for a look after a failure (arrival time, then the message data)."""
    np.savez(path, te=np.array([[a, *r] for a, r in te]),
             cmds=np.array([[a, *c] for a, c in cmds]))


def _starved_steps(te, timeout_s: float, window=None) -> int:
    """
    Count the steps that came more than ``timeout_s`` after the previous one.

    Only steps in ``window`` (s after the first step) count, if given. Such a step means the
    machine did not run the graph in real time (20 % loss alone makes a gap of 10 periods a
    1e-7 event).
    """
    t = np.array([r[0] for _, r in te])
    late = np.diff(t) > timeout_s
    if window is not None:
        rel = t[1:] - t[0]
        late &= (rel >= window[0]) & (rel <= window[1])
    return int(late.sum())


def _rms_in_window(te) -> float:
    t0 = te[0][1][0]
    e = [_control_point_error(r) for _, r in te if WINDOW_S[0] <= r[0] - t0 <= WINDOW_S[1]]
    assert len(e) > 100
    return float(np.sqrt(np.mean(np.square(e))))


def _relay_counts(text: str) -> dict:
    """``{topic: (received, forwarded, dropped, paused)}`` from the relay's exit lines."""
    out = {}
    for line in text.splitlines():
        if line.startswith('relay: '):
            w = line.split()
            out[w[1]] = tuple(int(w[i]) for i in (3, 5, 7, 9))
    return out


def test_tracking_with_lost_and_late_state_and_when_the_state_stops(launcher, probe,
                                                                    config_file,
                                                                    record_property):
    from std_msgs.msg import Bool

    from wmr_adp_control.config import load_scenario

    cfg = load_scenario(str(config_file)).controller
    period = 1.0 / cfg.params.rate_hz
    limit = cfg.params.torque_limit

    procs, te, cmds, _ = _run(launcher, probe, config_file, relay=False)
    _dump(launcher.logdir / 'nominal.npz', te, cmds)
    starved = _starved_steps(te, cfg.state_timeout_s, WINDOW_S)
    rms_nominal = _rms_in_window(te)
    peak_nominal = max(abs(v) for _, c in cmds for v in c)
    for p in procs.values():
        assert p.stop(signal.SIGINT) == 0, p.output()[-2000:]
    if starved:
        pytest.skip(f'the machine did not run the graph in real time: {starved} controller '
                    f'steps more than {cfg.state_timeout_s} s apart in the nominal run '
                    f'(RMS {rms_nominal * 1e3:.1f} mm); a real-time comparison means nothing')
    # The start-up is safe (DESIGN 8.4: the plant is not armed before the controller's first
    # command), so the nominal run tracks; were it lost, the bound below would compare against
    # metres and pass whatever the lossy run did.
    assert rms_nominal <= NOMINAL_LOST_M, \
        f'the nominal run lost the robot (RMS {rms_nominal * 1e3:.0f} mm)'

    # 1. 20 % of the state lost, the rest 20 ms late: tracking within 3x nominal RMS + 1 mm.
    # Measured (2026-12, real time on 2 loaded cores): nominal 1.8 mm, lossy 3.5 mm.
    procs, te, cmds, gate = _run(launcher, probe, config_file, relay=True)
    _dump(launcher.logdir / 'lossy.npz', te, cmds)
    rms_lossy = _rms_in_window(te)
    starved = _starved_steps(te, cfg.state_timeout_s, WINDOW_S)
    if starved:
        pytest.skip(f'the machine did not run the graph in real time: {starved} controller '
                    f'steps more than {cfg.state_timeout_s} s apart in the lossy run '
                    f'(RMS {rms_lossy * 1e3:.1f} mm)')
    record_property('rms_nominal_m', rms_nominal)
    record_property('rms_lost_and_late_m', rms_lossy)
    print(f'\nRMS control-point error {WINDOW_S} s: nominal {rms_nominal * 1e3:.2f} mm, '
          f'{DROP:.0%} lost + {DELAY_S * 1e3:.0f} ms late {rms_lossy * 1e3:.2f} mm')
    assert rms_lossy <= 3.0 * rms_nominal + 1e-3
    assert all(math.isfinite(v) and abs(v) <= limit for _, c in cmds for v in c)

    # 2. The state stops. Nothing is sent without a new state (no zero-order hold), so the
    # last state's command comes once, and the watchdog's zero torque follows once the state
    # is older than state_timeout_s, at every tick from then on.
    n_cmd = len(cmds)
    gate.publish(Bool(data=False))
    assert probe.spin_until(lambda: sum(c == [0.0, 0.0] for _, c in cmds[n_cmd:]) >= PAUSE_TICKS,
                            30.0), procs['controller'].output()[-2000:]
    stopped = [c for _, c in cmds[n_cmd:]]
    first_zero = stopped.index([0.0, 0.0])
    assert first_zero > 0, 'zero torque before the state stopped'
    held = 1
    while held < first_zero and stopped[first_zero - held - 1] == stopped[first_zero - 1]:
        held += 1
    record_property('commands_on_last_state', held)
    print(f'state stopped: {held} command(s) on the last state (timeout '
          f'{cfg.state_timeout_s} s = {cfg.state_timeout_s / period:.0f} periods), then zero '
          'torque')
    assert held == 1, f'the last command was sent {held} times'
    assert all(c == [0.0, 0.0] for c in stopped[first_zero:])
    assert f'missing or older than {cfg.state_timeout_s} s' in procs['controller'].stderr()
    last_stamp = te[-1][1][0]

    # 3. The state returns: control resumes (observer restarted) with no command at the
    # torque limit, and the tracking error comes back to the nominal level (the designed
    # convergence takes ~5 s from 10 cm: config/wmr.yaml's start, offline).
    n_resume, n_te = len(cmds), len(te)
    gate.publish(Bool(data=True))
    assert probe.spin_until(lambda: len(te) > n_te and te[-1][1][0] - last_stamp >= RECOVER_S,
                            RECOVER_S * 4 + START_TIMEOUT)
    _dump(launcher.logdir / 'lossy.npz', te, cmds)
    starved = _starved_steps(te[n_te:], cfg.state_timeout_s)
    if starved:
        pytest.skip(f'the machine did not run the graph in real time: {starved} controller '
                    f'steps more than {cfg.state_timeout_s} s apart after the state returned')
    after = [c for _, c in cmds[n_resume:]]
    peak = max(abs(v) for c in after for v in c)
    resumed = [_control_point_error(r) for _, r in te[n_te:]]
    tail = [_control_point_error(r) for _, r in te[n_te:] if r[0] - last_stamp >= RECOVER_S - 2]
    rms_tail = float(np.sqrt(np.mean(np.square(tail))))
    record_property('peak_torque_after_resume_Nm', peak)
    record_property('rms_recovered_m', rms_tail)
    print(f'resumed: |x1| {resumed[0] * 1e3:.1f} mm at the first step, peak |tau| {peak:.2f} N m '
          f'(limit {limit}; nominal run peak {peak_nominal:.2f}); RMS |x1| '
          f'{RECOVER_S - 2:.0f}-{RECOVER_S:.0f} s after: {rms_tail * 1e3:.2f} mm')
    assert all(math.isfinite(v) for c in after for v in c)
    assert peak < limit
    assert 'control resumed' in procs['controller'].stderr()
    assert rms_tail <= 3.0 * rms_nominal + 1e-3

    for p in procs.values():
        assert p.stop(signal.SIGINT) == 0, p.output()[-2000:]
    counts = _relay_counts(procs['relay'].output())
    assert set(counts) == {'odom', 'joint_states'}, procs['relay'].output()
    for topic, (n, fwd, dropped, paused) in counts.items():
        # the seeded loss is 20 % of what arrived (binomial: 4 sigma)
        assert abs(dropped / n - DROP) <= 4 * math.sqrt(DROP * (1 - DROP) / n), counts
        assert paused >= PAUSE_TICKS * 0.5 and fwd <= n - dropped - paused
    for p in procs.values():
        assert 'Traceback' not in p.stderr(), p.stderr()[-2000:]
