"""
Faults of the running graph, with the installed executables as separate processes.

The processes talk over DDS on localhost (fixtures in conftest.py); the rules are DESIGN
8.3-8.5 and the README's fault table.

- Garbage on every subscribed topic of the running nodes: dropped or clamped by the rules of
  wmr_sim.ros.messages and wmr_adp_control.ros.adapters (README, "What each node does on
  each fault"), counted in /diagnostics, warned
  about (throttled); no non-finite or out-of-limit torque is published or integrated and every
  node stays alive.
- kill -9 of the running controller leaves loadable weights; a new controller reloads them and
  the loop tracks again. The plant killed and restarted mid-run: time restarts at 0 and the
  controller and the trajectory restart with it.

All waits are bounded; no assertion is on a wall-clock duration.
"""
from __future__ import annotations

import bisect
import math
import signal
import time

from nodes_harness import data, diagnostics as _diag, no_traceback, params
import pytest

pytestmark = pytest.mark.integration

START_TIMEOUT = 30.0     # s: process start + discovery on a loaded 2-core machine
NAN, INF, HUGE = float('nan'), float('inf'), 1e300


def _latest_diag(diags, node, **match):
    """Return the newest status of ``node`` (name before ':') whose values include ``match``."""
    for _, arr in reversed(diags):
        for d in arr:
            if d['name'].split(':')[0] == node and all(d.get(k) == v for k, v in match.items()):
                return d
    return None


def _pump(probe, seconds, rate_hz, publish_next):
    """
    Call ``publish_next(i)`` at about ``rate_hz`` for ``seconds`` while spinning the probe.

    Return the number of calls.
    """
    period = 1.0 / rate_hz
    i = 0
    start = time.monotonic()
    deadline = start + seconds
    next_at = start
    while time.monotonic() < deadline:
        if time.monotonic() >= next_at:
            publish_next(i)
            i += 1
            next_at += period
        probe.executor.spin_once(timeout_sec=min(0.002, period))
    return i


def _count(text, needle):
    return sum(needle in line for line in text.splitlines())


# --- garbage on every subscribed topic ---------------------------------------------------------

def test_garbage_on_every_subscribed_topic(launcher, probe, config_file):
    """
    Real-time graph (wall clock) plus a sim-time trajectory node for /clock.

    The probe publishes malformed messages at the running nodes at 50 Hz per topic: 4 s at the
    controller's inputs and /clock, then 3 s of commands at the plant.
    """
    import copy

    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from wmr_adp_control.ros import adapters as ad
    from wmr_sim.ros import messages as rm
    from wmr_sim.ros import stamps
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import COMMAND_FIELDS, GROUND_TRUTH_FIELDS
    from wmr_adp_control.trajectories import Reference

    torque_limit, max_effort = 20.0, 40.0       # config/wmr.yaml
    g = {k: i for i, k in enumerate(GROUND_TRUTH_FIELDS)}
    e = {k: i for i, k in enumerate(TRACKING_ERROR_FIELDS)}

    def own_command(m):   # the controller's commands carry the layout label; garbage does not
        return list(m.data) if rm.array_fields(m) == COMMAND_FIELDS else None

    cmds, _ = probe.subscribe(Float64MultiArray, '/wheel_effort_controller/commands',
                              own_command)
    gt, _ = probe.subscribe(Float64MultiArray, '/plant/ground_truth', data)
    te, _ = probe.subscribe(Float64MultiArray, '/controller/tracking_error', data)
    odom, _ = probe.subscribe(Odometry, '/odom', depth=100)
    diags, _ = probe.subscribe(DiagnosticArray, '/diagnostics', _diag)
    sim_refs, _ = probe.subscribe(
        MultiDOFJointTrajectory, '/simtraj/reference',
        lambda m: (stamps.stamp_to_ns(m.header.stamp), ad.reference_from_msg(m)))

    # Real time on a loaded 2-core machine: the nodes can be starved for more than the default
    # 0.1 s timeouts (zero torque, the robot drifts); 0.5 s keeps the loop closed. The garbage
    # stamped 2 s back is still older than that.
    wall = ['-p', 'use_sim_time:=false']
    plant = launcher.start('plant', *params(config_file), '-p', 'lockstep:=false', '-p',
                           'command_timeout_s:=0.5')
    traj = launcher.start('trajectory', *params(config_file), *wall)
    ctrl = launcher.start('controller', *params(config_file), '-p', 'lockstep:=false', *wall,
                          '-p', 'state_timeout_s:=0.5')
    # A trajectory node following /clock (as in lockstep), in its own namespace (where the
    # params file's 'trajectory' section does not apply: the defaults are the same but for
    # use_sim_time): the only /clock subscriber here (the real-time nodes use wall time).
    simtraj = launcher.start('trajectory', '--ros-args', '-r', '__ns:=/simtraj', '-p',
                             'use_sim_time:=true')
    nodes = (plant, traj, ctrl, simtraj)

    assert probe.spin_until(lambda: sum(c is not None and c != [0.0, 0.0] for _, c in cmds)
                            >= 100 and len(te) > 100, 60.0), ctrl.output()[-2000:]
    sim = {'mode': 'following /clock'}
    assert probe.spin_until(lambda: _latest_diag(diags, 'plant') is not None
                            and _latest_diag(diags, 'controller') is not None, 10.0), diags[-2:]
    odom_pub = probe.node.create_publisher(Odometry, '/odom', 10)
    js_pub = probe.node.create_publisher(JointState, '/joint_states', 10)
    ref_pub = probe.node.create_publisher(MultiDOFJointTrajectory, '/reference', 10)
    cmd_pub = probe.node.create_publisher(Float64MultiArray, '/wheel_effort_controller/commands',
                                          10)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    pubs = (odom_pub, js_pub, ref_pub, cmd_pub, clock_pub)
    assert probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs),
                            START_TIMEOUT)
    probe.spin_for(2.0)     # the loop runs a while first
    n_te = len(te)

    def now_ns():
        return probe.node.get_clock().now().nanoseconds

    # Every garbage message below would move |x1| by metres if the controller used it.
    def odom_garbage(k):
        m = copy.deepcopy(odom[-1][1])      # the plant's latest, then spoiled
        m.header.stamp = stamps.ns_to_stamp(now_ns())
        p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
        p.x += 10.0
        if k == 0:
            p.y = NAN
        elif k == 1:
            tw.linear.x = INF
        elif k == 2:
            q.x = q.y = q.z = q.w = 0.0
        elif k == 3:
            q.w = NAN
        elif k == 4:
            m.header.frame_id = 'map'
        elif k == 5:
            m.child_frame_id = 'base_footprint'
        elif k == 6:
            m.header.stamp = stamps.ns_to_stamp(now_ns() - 2_000_000_000)   # time going back
        elif k == 7:
            p.x = HUGE
        elif k == 8:
            tw.angular.z = -HUGE
        return m
    odom_kinds = 9

    def js_garbage(k):
        m = JointState(name=['right_wheel_joint', 'left_wheel_joint'], velocity=[1e3, -1e3],
                       position=[0.0, 0.0], effort=[0.0, 0.0])
        m.header.stamp = stamps.ns_to_stamp(now_ns())
        if k == 0:
            m.name = ['right_wheel', 'left_wheel']
        elif k == 1:
            m.velocity = [1.0]
        elif k == 2:
            m.velocity = [NAN, 0.0]
        elif k == 3:
            m.velocity = []
        elif k == 4:
            m.velocity = [HUGE, 0.0]
        elif k == 5:
            m.name = ['right_wheel_joint', 'right_wheel_joint']
        elif k == 6:
            m.header.stamp = stamps.ns_to_stamp(now_ns() - 2_000_000_000)
        elif k == 7:
            m.velocity = [0.0, -INF]
        return m
    js_kinds = 8

    def ref_garbage(k):
        m = ad.reference_msg(stamps.ns_to_stamp(now_ns()),
                             Reference(10.0, 10.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
        pt = m.points[0]
        if k == 0:
            pt.transforms[0].translation.x = NAN
        elif k == 1:
            m.joint_names = ['base_footprint']
        elif k == 2:
            pt.velocities[0].linear.x = HUGE
        elif k == 3:
            m.header.frame_id = 'map'
        elif k == 4:
            m.header.stamp = stamps.ns_to_stamp(now_ns() - 2_000_000_000)
        elif k == 5:
            m.points = []
        elif k == 6:
            pt.transforms[0].rotation.w = 0.0
            pt.transforms[0].rotation.z = 0.0
        elif k == 7:
            pt.accelerations[0].angular.z = INF
        return m
    ref_kinds = 8

    # /clock for the sim-time trajectory: 10 ms steps; every 10th tick back by 5 s (the node
    # restarts its grid), and invalid times: negative (rclpy's time source would raise), an
    # unnormalised nanosec, an instant whose next grid instant no int32 stamp can hold.
    period = 10_000_000
    clock_ns = [100 * 10 ** 9]
    good_clock = []
    bad_clock = [0]

    def clock_garbage(k):
        if k == 1:
            bad_clock[0] += 1
            return Clock(clock=Time(sec=-3, nanosec=0))
        if k == 2:
            bad_clock[0] += 1
            return Clock(clock=Time(sec=5, nanosec=2_000_000_000))
        if k == 3:
            bad_clock[0] += 1
            return Clock(clock=Time(sec=2 ** 31 - 1, nanosec=999_999_999))
        clock_ns[0] += -5 * 10 ** 9 if k == 0 else period
        good_clock.append(clock_ns[0])
        return Clock(clock=stamps.ns_to_stamp(clock_ns[0]))

    # The sim-time trajectory reports from its /clock callback: valid clock ticks around the
    # garbage let it publish its counters.
    def good_ticks(seconds):
        n0 = len(diags)
        _pump(probe, seconds, 20.0, lambda i: clock_pub.publish(clock_garbage(4)))
        assert probe.spin_until(lambda: _latest_diag(diags[n0:], 'trajectory', **sim), 10.0), \
            simtraj.output()[-2000:]
        return _latest_diag(diags, 'trajectory', **sim)

    before = {n: dict(_latest_diag(diags, n)) for n in ('plant', 'controller')}
    before['simtraj'] = good_ticks(1.5)

    # Phase 1: the controller's inputs (and /clock). Each tick one garbage message per topic.
    sent = {'odom': 0, 'joint_states': 0, 'reference': 0}

    def phase1(i):
        odom_pub.publish(odom_garbage(i % odom_kinds))
        js_pub.publish(js_garbage(i % js_kinds))
        ref_pub.publish(ref_garbage(i % ref_kinds))
        clock_pub.publish(clock_garbage(i % 10))
        for k in sent:
            sent[k] += 1

    t0 = time.monotonic()
    ticks = _pump(probe, 4.0, 50.0, phase1)
    phase1_wall = time.monotonic() - t0
    probe.spin_for(2.5)     # diagnostics at 1 Hz
    mid = {n: dict(_latest_diag(diags, n)) for n in ('plant', 'controller')}
    mid['simtraj'] = good_ticks(1.5)
    for name, proc in zip(('plant', 'trajectory', 'controller', 'simtraj'), nodes):
        assert proc.alive(), f'{name} died:\n{proc.output()[-3000:]}'

    c0, c1 = before['controller'], mid['controller']
    rejected = 0
    for topic in ('odom', 'joint_states', 'reference'):
        got = int(c1[f'rejected_{topic}']) - int(c0[f'rejected_{topic}'])
        rejected += got
        print(f'{topic}: {sent[topic]} garbage messages sent, {got} rejected')
        # Counted, and never more than the garbage: the plant's and the trajectory's own
        # messages are not rejected. No lower fraction: best effort (the real-time
        # subscriptions, depth 1 since DESIGN 22) loses messages when the controller is
        # starved (seen: 17 % to 100 % arrived). Each rule is unit-tested (test_ros_adapters,
        # test_inputs); below: nothing reached the control law.
        assert 1 <= got <= sent[topic], (topic, got, sent[topic], c1)
    # Nothing reached the control law: no input refused inside the step, nothing non-finite.
    assert c1['rejected_nonfinite_input'] == c0['rejected_nonfinite_input'] == '0', c1
    assert c1['nonfinite_internal'] == '0', c1
    assert int(c1['steps']) > int(c0['steps']) + 100, (c0, c1)
    # Every step used the plant's odometry and the trajectory's reference: its state stamp is
    # one the plant published (ground truth carries the odometry stamps), and its target point
    # T = M + R(psi) (e1, e2), with M the true pose at that stamp, lies on the path's offset
    # circle |T| = sqrt(r^2 + L^2). Garbage stamps are the probe's; garbage references sit
    # at (10, 10) m. (How well real time tracks depends on the load: not asserted.)
    rows = [r for _, r in te[n_te:]]
    assert rows and all(all(math.isfinite(v) for v in r) for r in rows)
    probe.spin_for(0.5)     # the ground truth of the last steps
    truth = sorted((r[g['t']], r) for _, r in gt)
    t_truth = [t_ for t_, _ in truth]
    radius = math.hypot(2.0, 0.2)                    # config/wmr.yaml: circle r, lookahead L
    off_path = not_plant = 0
    for r in rows:
        i = bisect.bisect_left(t_truth, r[e['t']] - 1e-6)
        if i == len(truth) or abs(t_truth[i] - r[e['t']]) > 1e-6:
            not_plant += 1
            continue
        m = truth[i][1]
        c_, s_ = math.cos(m[g['psi']]), math.sin(m[g['psi']])
        tx = m[g['x']] + c_ * r[e['e1']] - s_ * r[e['e2']]
        ty = m[g['y']] + s_ * r[e['e1']] + c_ * r[e['e2']]
        off_path += abs(math.hypot(tx, ty) - radius) > 1e-6
    worst = max(math.hypot(r[e['x1_1']], r[e['x1_2']]) for r in rows)
    print(f'phase 1: {ticks} ticks in {phase1_wall:.1f} s; {len(rows)} steps, worst |x1| '
          f'{worst * 1e3:.1f} mm')
    assert not_plant == 0 and off_path == 0, (not_plant, off_path, len(rows))

    # Warnings: present, throttled (at most one a second from the one call site, so far
    # fewer lines than rejected messages).
    err = ctrl.stderr()
    warn_lines = _count(err, 'rejected ')
    print(f"controller: {warn_lines} 'rejected' warning lines for {rejected} rejected of "
          f'{sum(sent.values())} garbage messages')
    assert 1 <= warn_lines <= phase1_wall + 4 and warn_lines < rejected, (warn_lines, rejected)
    # The sim-time trajectory followed the valid clock instants (restarting its grid when
    # time went back) and stamped references only there and one period ahead.
    assert simtraj.alive()
    t_err = simtraj.stderr()
    assert '/clock went back' in t_err and 'restarting' in t_err, t_err[-2000:]
    last_good = good_clock[-1]
    assert probe.spin_until(lambda: any(ns == last_good + period for _, (ns, _r) in sim_refs),
                            10.0), (last_good, sim_refs[-3:])
    allowed = set(good_clock) | {ns + period for ns in good_clock}
    ref_stamps = {ns for _, (ns, _r) in sim_refs}
    assert ref_stamps <= allowed, sorted(ref_stamps - allowed)[:5]
    assert all(math.isfinite(v) for _, (_ns, r) in sim_refs for v in r)
    s0, s1 = before['simtraj'], mid['simtraj']
    got = int(s1['rejected_clock']) - int(s0['rejected_clock'])
    restarts = int(s1['restarts']) - int(s0['restarts'])
    print(f'simtraj: {bad_clock[0]} invalid /clock sent, {got} rejected; {restarts} restarts; '
          f"{_count(t_err, 'ignored a /clock')} warning lines")
    assert 1 <= got <= bad_clock[0], (got, bad_clock, s1)
    assert 1 <= restarts <= ticks // 10 + 1, restarts
    assert 1 <= _count(t_err, 'ignored a /clock') <= phase1_wall + 4

    # Phase 2: commands at the plant: wrong length, non-finite (rejected), huge (clamped).
    cmd_sent = {'rejected': 0, 'clamped': 0}
    bad_cmds = ([1.0, 2.0, 3.0], [], [NAN, 0.0], [0.0, INF], [-INF, 1.0])
    huge_cmds = ([HUGE, -HUGE], [-HUGE, 0.0])

    def phase2(i):
        if i % 7 < 5:
            cmd_pub.publish(Float64MultiArray(data=bad_cmds[i % 7]))
            cmd_sent['rejected'] += 1
        else:
            cmd_pub.publish(Float64MultiArray(data=huge_cmds[i % 7 - 5]))
            cmd_sent['clamped'] += 1

    n_gt = len(gt)
    t0 = time.monotonic()
    _pump(probe, 3.0, 50.0, phase2)
    phase2_wall = time.monotonic() - t0
    probe.spin_for(2.5)
    after = {n: dict(_latest_diag(diags, n)) for n in ('plant', 'controller')}
    p0, p1 = mid['plant'], after['plant']
    rej = int(p1['rejected_commands']) - int(p0['rejected_commands'])
    clamped = int(p1['clamped_commands']) - int(p0['clamped_commands'])
    print(f'plant: {cmd_sent} sent, {rej} rejected, {clamped} clamped')
    # (Best effort again.) The controller's commands are never rejected nor clamped (they are
    # within torque_limit < max_effort).
    assert 1 <= rej <= cmd_sent['rejected'], (rej, cmd_sent, p1)
    assert 1 <= clamped <= cmd_sent['clamped'], (clamped, cmd_sent, p1)
    plant_err = plant.stderr()
    n_warn = _count(plant_err, 'rejected command') + _count(plant_err, 'command clamped')
    assert 2 <= n_warn <= 2 * (phase2_wall + 4) and n_warn < rej + clamped, n_warn
    # What the plant integrated: finite, every applied torque within max_effort.
    rows = [r for _, r in gt[n_gt:]]
    assert len(rows) > 50 and all(all(math.isfinite(v) for v in r) for r in rows)
    taus = [abs(r[g[k]]) for r in rows for k in ('tau_R', 'tau_L')]
    assert max(taus) <= max_effort, max(taus)

    # Throughout: the controller only ever published finite torques within its limit.
    own = [c for _, c in cmds if c is not None]
    assert own and all(len(c) == 2 and all(math.isfinite(v) and abs(v) <= torque_limit
                                           for v in c) for c in own)

    # All alive and still publishing afterwards.
    n_cmd, n_odom = len(cmds), len(odom)
    assert probe.spin_until(lambda: len(cmds) > n_cmd + 50 and len(odom) > n_odom + 50, 20.0)
    assert sum(c is not None and c != [0.0, 0.0] for _, c in cmds[n_cmd:]) > 20
    for name, proc in zip(('plant', 'trajectory', 'controller', 'simtraj'), nodes):
        assert proc.alive(), f'{name} died:\n{proc.output()[-3000:]}'
    for proc in nodes:
        assert proc.stop(signal.SIGINT) == 0, proc.output()[-2000:]
    no_traceback(*nodes)


# --- restarts mid-run (lockstep) ---------------------------------------------------------------

def _publisher_gids(probe, topic):
    return {bytes(i.endpoint_gid) for i in probe.node.get_publishers_info_by_topic(topic)}


def _wait_for(cond, timeout, what, poll=0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not cond():
        time.sleep(poll)
    assert cond(), what


def _rms(values):
    return math.sqrt(sum(v * v for v in values) / len(values))


def _start_lockstep_graph(launcher, probe, config_file, weights_file, lockstep_timeout_s=0.2):
    """
    Start the plant and the controller, then the trajectory once the probe is matched.

    The trajectory starts last so that the probe sees every step live: Fast DDS may not deliver
    transient-local history to a reader matched late (eProsima/Fast-DDS#3822), and the loop
    cannot close before the first reference.
    ``lockstep_timeout_s``: short to step on quickly without a controller; a run compared with
    the offline simulator step for step wants it long (a timeout steps with a held command).
    """
    from std_msgs.msg import Float64MultiArray

    streams = {}
    for key, topic in (('gt', '/plant/ground_truth'), ('te', '/controller/tracking_error'),
                       ('w', '/controller/critic_weights')):
        streams[key] = probe.subscribe(Float64MultiArray, topic, data, transient_local=True)
    plant_args = (*params(config_file), '-p', f'lockstep_timeout_s:={lockstep_timeout_s}')
    ctrl_args = (*params(config_file), '-p', f'weights_file:={weights_file}', '-p',
                 'weights_save_period_s:=0.2')
    plant = launcher.start('plant', *plant_args)
    ctrl = launcher.start('controller', *ctrl_args)
    assert probe.spin_until(lambda: all(sub.get_publisher_count() > 0
                                        for _, sub in streams.values()), START_TIMEOUT), \
        plant.output()[-2000:] + ctrl.output()[-2000:]
    traj = launcher.start('trajectory', *params(config_file))
    return plant, ctrl, traj, plant_args, ctrl_args, {k: v[0] for k, v in streams.items()}


def _control_point_errors(rows):
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS

    e = {k: i for i, k in enumerate(TRACKING_ERROR_FIELDS)}
    return [(r[e['t']], math.hypot(r[e['x1_1']], r[e['x1_2']])) for r in rows]


def test_controller_killed_mid_run_reloads_its_weights_and_tracks_again(launcher, probe,
                                                                        config_file, tmp_path):
    """
    After kill -9 of the controller, a new one reloads the last checkpoint and tracks again.

    The weights file holds the last checkpoint; a new controller loads it, its first step
    learns on from exactly those weights, and the loop tracks again. The plant meanwhile holds
    the last command, then zero torque.
    """
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.controllers.interface import Measurement
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS
    from wmr_adp_control.trajectories import reference
    from wmr_adp_control.weights_io import load_weights

    kill_at, after = 10.0, 8.0      # simulated seconds
    weights_file = tmp_path / 'w.json'
    plant, ctrl, traj, _, ctrl_args, s = _start_lockstep_graph(
        launcher, probe, config_file, weights_file)
    gt, te, w = s['gt'], s['te'], s['w']
    assert probe.spin_until(lambda: bool(te) and te[-1][1][0] >= kill_at, 120.0), \
        plant.output()[-2000:] + ctrl.output()[-2000:]
    old_gids = _publisher_gids(probe, '/controller/critic_weights')
    ctrl.send(signal.SIGKILL)
    assert ctrl.wait(10.0) == -signal.SIGKILL
    probe.spin_for(1.0)              # what was in flight; the plant steps on timeouts
    old_w = [tuple(r) for _, r in w]
    n_te, n_w = len(te), len(w)
    t_last_old = te[-1][1][0]

    # The file is a complete checkpoint of learned weights, one the controller published.
    saved, meta = load_weights(str(weights_file))
    assert max(abs(v) for v in saved) > 1.0, saved
    steps = meta['controller_steps']
    assert 1 <= steps <= len(old_w) and old_w[steps - 1] == saved, (steps, len(old_w))
    print(f'\nkilled at t = {t_last_old:.2f} s after {len(old_w)} steps; checkpoint of step '
          f'{steps}, |W| = {math.sqrt(sum(v * v for v in saved)):.2f}')

    # A new controller with the same weights file. The plant is paused meanwhile (lockstep:
    # sim time stands still) until the probe has matched the new controller's publishers, so
    # that it sees the new controller's very first step.
    plant.send(signal.SIGSTOP)
    try:
        ctrl2 = launcher.start('controller', *ctrl_args)
        _wait_for(lambda: 'weights from' in ctrl2.stderr(), START_TIMEOUT, ctrl2.output())
        assert str(weights_file) in ctrl2.stderr()
        assert probe.spin_until(
            lambda: _publisher_gids(probe, '/controller/critic_weights') - old_gids
            and _publisher_gids(probe, '/controller/tracking_error') - old_gids, START_TIMEOUT)
        probe.spin_for(0.5)
    finally:
        plant.send(signal.SIGCONT)
    assert probe.spin_until(lambda: len(te) > n_te and te[-1][1][0] >= te[n_te][1][0] + after,
                            120.0), ctrl2.output()[-2000:] + plant.output()[-2000:]
    new_te = [r for _, r in te[n_te:]]
    t1 = new_te[0][0]
    assert len(w) > n_w

    # The first step of the new controller, recomputed offline from the plant's ground truth
    # at that instant: a controller restarted with the saved weights gives the same torque,
    # error and updated weights (equal up to the odometry's quaternion round trip).
    g = {k: i for i, k in enumerate(GROUND_TRUTH_FIELDS)}
    rows = {round(r[0], 6): r for _, r in gt}
    r1 = rows[round(t1, 6)]
    sc = load_scenario(str(config_file))
    offline = make_controller(sc.controller.params)
    offline.restart(saved)
    meas = Measurement(*(r1[g[k]] for k in ('x', 'y', 'psi', 'chi', 'eta_dot', 'omega',
                                            'w_R', 'w_L')))
    tau = offline.step(t1, meas, reference(t1, sc.trajectory.params))
    first_w = w[n_w][1]
    scale = max(abs(v) for v in saved)
    assert max(abs(a - b) for a, b in zip(first_w, offline.critic.W)) <= 1e-9 * scale
    assert first_w != list(saved)                       # it learns on
    # Not what a controller starting from zero weights would publish.
    from_zero = make_controller(sc.controller.params)
    from_zero.step(t1, meas, reference(t1, sc.trajectory.params))
    assert max(abs(a - b) for a, b in zip(first_w, from_zero.critic.W)) > 0.5 * scale
    assert max(abs(a - b) for a, b in zip(new_te[0][1:5], offline.status.x)) <= 1e-9
    if f'ignored a late command for t = {t1:.3f} s' not in plant.stderr():
        assert abs(r1[g['tau_R']] - tau[0]) <= 1e-9 and abs(r1[g['tau_L']] - tau[1]) <= 1e-9
    # else: step t1 timed out as the plant resumed from SIGSTOP (its wall-clock timeout had
    # run out meanwhile) and the plant refused the answer that came after, as it must:
    # taken for the next step, it would have shifted every later command by one step.

    # Between the kill and the new controller the plant held the last command (at most
    # command_timeout_s = 0.1 s: 10 steps, plus the step it answered), then zero torque.
    # (The last command may be for a step whose tracking_error the probe did not get.)
    gap = [(r[g['tau_R']], r[g['tau_L']]) for t, r in sorted(rows.items())
           if round(t_last_old, 6) < t < round(t1, 6)]
    held = [tau_ for tau_ in gap if tau_ != (0.0, 0.0)]
    assert gap and len(set(held)) <= 1 and len(held) <= 11 and gap[:len(held)] == held, gap
    assert 'no command for t =' in plant.stderr()

    # Tracking: back near the uninterrupted run (offline, same instants) within a few seconds.
    end = new_te[-1][0]
    log = run_closed_loop(sc, duration=end + 0.02)['log']      # past the last instant
    f = {k: i for i, k in enumerate(LOG_FIELDS)}
    nominal = {round(r[f['t']], 6): math.hypot(r[f['x1_1']], r[f['x1_2']]) for r in log}
    cp = _control_point_errors(new_te)
    late = [v for t, v in cp if t >= end - 3.0]
    nom = [nominal[round(t, 6)] for t, _ in cp if t >= end - 3.0]
    settle = [v for t, v in cp if t >= t1 + 3.0]
    before = [v for t, v in _control_point_errors([r for _, r in te[:n_te]])
              if t >= t_last_old - 3.0]
    print(f'resumed at t = {t1:.2f} s ({len(gap)} plant steps without a controller); '
          f'|x1| max {max(v for _, v in cp) * 1e3:.2f} mm right after, '
          f'max {max(settle) * 1e3:.2f} mm from 3 s on; RMS over the last 3 s '
          f'{_rms(late) * 1e3:.3f} mm (uninterrupted offline run {_rms(nom) * 1e3:.3f} mm; '
          f'the graph before the kill {_rms(before) * 1e3:.3f} mm)')
    assert max(settle) < 0.01
    assert _rms(late) <= 1.5 * _rms(nom) + 0.5e-3
    for p in (plant, ctrl2, traj):
        assert p.stop(signal.SIGINT) == 0, p.output()[-2000:]
    no_traceback(plant, ctrl2, traj)


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM], ids=['SIGKILL', 'SIGTERM'])
def test_plant_restarted_mid_run_the_graph_restarts_with_it(launcher, probe, config_file,
                                                            tmp_path, sig):
    """
    A new plant after the old one is killed or stopped restarts the whole graph with it.

    The running plant is killed (SIGKILL) or stopped (SIGTERM) and a new one started: time
    restarts at 0 at the initial pose (/clock goes back); the trajectory and the controller
    restart with it, the controller keeping its learned weights. From there the graph equals
    the offline simulator started with those weights, step for step.
    """
    from rosgraph_msgs.msg import Clock

    from wmr_sim.ros import stamps
    from wmr_adp_control.closed_loop import LOG_FIELDS, run_closed_loop
    from wmr_adp_control.config import load_scenario
    from wmr_adp_control.controllers.factory import make_controller
    from wmr_adp_control.interfaces import TRACKING_ERROR_FIELDS
    from wmr_sim.interfaces import GROUND_TRUTH_FIELDS
    from wmr_adp_control.weights_io import load_weights

    kill_at, rerun = 8.0, 10.0      # simulated seconds
    weights_file = tmp_path / 'w.json'
    clocks, _ = probe.subscribe(Clock, '/clock', lambda m: stamps.stamp_to_ns(m.clock))
    # The default lockstep timeout (2 s): the new run is compared with the offline one.
    plant, ctrl, traj, plant_args, _, s = _start_lockstep_graph(launcher, probe, config_file,
                                                                weights_file, 2.0)
    gt, te, w = s['gt'], s['te'], s['w']
    assert probe.spin_until(lambda: bool(te) and te[-1][1][0] >= kill_at, 120.0), \
        plant.output()[-2000:] + ctrl.output()[-2000:]
    plant.send(sig)
    assert plant.wait(10.0) == (-signal.SIGKILL if sig == signal.SIGKILL else 0)
    probe.spin_for(1.0)
    t_last_old = te[-1][1][0]
    if sig == signal.SIGTERM:   # its publishers are gone at once: the watchdog sees it
        _wait_for(lambda: 'no odom publisher (plant gone)' in ctrl.stderr(), 10.0,
                  ctrl.stderr()[-2000:])
    # The controller idles (no state) and checkpoints its last weights: the ones it restarts
    # with when the new plant comes.
    assert probe.spin_until(lambda: tuple(load_weights(str(weights_file))[0]) == tuple(w[-1][1]),
                            10.0)
    W = tuple(w[-1][1])
    n_gt, n_te, n_clock = len(gt), len(te), len(clocks)

    # The new plant's ground truth from its first step: Fast DDS may not deliver
    # transient-local history to a reader that matched late (eProsima/Fast-DDS#3822; seen:
    # fewer than half of the steps). The trajectory is paused until the probe has matched the
    # new plant: the controller waits for a reference of the new run, so the loop cannot
    # close before (sim time stands at 0 meanwhile).
    old_gt = _publisher_gids(probe, '/plant/ground_truth')
    traj.send(signal.SIGSTOP)
    try:
        plant2 = launcher.start('plant', *plant_args)
        assert probe.spin_until(lambda: _publisher_gids(probe, '/plant/ground_truth') - old_gt,
                                START_TIMEOUT), plant2.output()[-2000:]
        probe.spin_for(0.5)
    finally:
        traj.send(signal.SIGCONT)
    assert probe.spin_until(lambda: len(te) > n_te and te[-1][1][0] >= rerun - 0.01 - 1e-9,
                            120.0), \
        plant2.output()[-2000:] + ctrl.output()[-2000:] + traj.output()[-2000:]
    # A step's ground truth follows its command (published off the loop's critical path).
    assert probe.spin_until(lambda: len(gt) > n_gt and gt[-1][1][0] >= rerun - 0.01 - 1e-9,
                            10.0), plant2.output()[-2000:]
    c_err, t_err = ctrl.stderr(), traj.stderr()
    assert 'state time went back to 0.000 s: restarting' in c_err, c_err[-2000:]
    assert '/clock went back to 0.000 s: restarting' in t_err, t_err[-2000:]
    # /clock went back (the probe may match the new plant's /clock late: not from 0 on).
    assert any(c < t_last_old * 1e9 - 1e9 for _, c in clocks[n_clock:]), clocks[n_clock:][:3]
    assert plant2.alive() and ctrl.alive() and traj.alive()

    # The new run, from t = 0 at the initial pose, against the offline run whose controller
    # starts from the weights W (a fresh controller restarted with them).
    sc = load_scenario(str(config_file))
    c = make_controller(sc.controller.params)
    c.restart(W)
    log = run_closed_loop(sc, duration=rerun, controller=c)['log']
    f = {k: i for i, k in enumerate(LOG_FIELDS)}
    e = {k: i for i, k in enumerate(TRACKING_ERROR_FIELDS)}
    new_te = {round(r[0], 6): r for _, r in te[n_te:]}
    missing = [r[f['t']] for r in log if round(r[f['t']], 6) not in new_te]
    assert not missing and new_te[0.0][0] == 0.0, missing[:5]    # every step, from t = 0
    x1_graph = [(new_te[round(r[f['t']], 6)][e['x1_1']], new_te[round(r[f['t']], 6)][e['x1_2']])
                for r in log]
    x1_diff = max(max(abs(a - r[f['x1_1']]), abs(b - r[f['x1_2']]))
                  for (a, b), r in zip(x1_graph, log))
    assert x1_diff < 1e-6, x1_diff
    # The plant's ground truth at every step.
    g = {k: i for i, k in enumerate(GROUND_TRUTH_FIELDS)}
    new_gt = {round(r[0], 6): r for _, r in gt[n_gt:]}
    common = [r for r in log if round(r[f['t']], 6) in new_gt]
    assert len(common) == len(log), (len(common), len(log))
    pose_diff = max(math.hypot(new_gt[round(r[f['t']], 6)][g['x']] - r[f['x']],
                               new_gt[round(r[f['t']], 6)][g['y']] - r[f['y']]) for r in common)
    assert pose_diff < 1e-6, pose_diff
    assert new_gt[0.0][1:4] == gt[0][1][1:4]           # the initial pose, as in the first run
    # Tracking: over the same instants as at the end of the first run (from zero weights),
    # at least as good: with learned weights the start transient settles sooner.
    cp_new = dict(_control_point_errors([r for _, r in te[n_te:]]))
    cp_old = dict(_control_point_errors([r for _, r in te[:n_te]]))
    win = [t for t in cp_new if kill_at - 3.0 <= t <= kill_at and t in cp_old]
    rms_new, rms_old = _rms([cp_new[t] for t in win]), _rms([cp_old[t] for t in win])
    print(f'\nplant stopped ({sig.name}) at t = {t_last_old:.2f} s; new run to {rerun} s: max '
          f'|x1 graph - offline| {x1_diff:.2g} m, |p| {pose_diff:.2g} m over {len(common)} '
          f'steps; RMS |x1| over [{kill_at - 3.0:g}, {kill_at:g}] s {rms_new * 1e3:.3f} mm '
          f'(first run {rms_old * 1e3:.3f} mm); over the last 3 s '
          f'{_rms([v for t, v in cp_new.items() if t >= rerun - 3.0]) * 1e3:.3f} mm')
    assert len(win) >= 250 and rms_new <= rms_old
    for p in (plant2, traj, ctrl):
        assert p.stop(signal.SIGINT) == 0, p.output()[-2000:]
    no_traceback(plant2, traj, ctrl)
