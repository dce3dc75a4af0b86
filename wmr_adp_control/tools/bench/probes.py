"""
The processes ``bench ros`` starts besides the nodes (DESIGN 11).

Each is a hidden ``bench`` subcommand run as ``python -m wmr_adp_control.tools.bench <sub>``
and prints at most one JSON line on stdout:

- ``_pong``: echo every message of :data:`PING_TOPIC` on :data:`PONG_TOPIC`;
- ``_ping``: sequential round trips through the echo; the line holds the round-trip
  percentiles [us];
- ``_probe``: observe the graph (state, command, clock); the line holds the middleware's
  source and reception timestamps [ns] and the sim time [s] of each message;
- ``_driver``: play the robot for a real-time controller (DESIGN 22): the plant model on the
  probe's own steady timer, publishing odom and joint_states and taking the commands; the
  line holds each state's publication time and each command's mark and reception time [ns].
"""
from __future__ import annotations

import json
import time
from typing import Any, Dict, List, Optional, Tuple

from nav_msgs.msg import Odometry
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from wmr_adp_control.config import load_scenario
from wmr_adp_control.tools.bench.common import percentiles
from wmr_sim.interfaces import CLOCK_TOPIC, COMMAND_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC
from wmr_sim.plant import Plant
from wmr_sim.ros import messages as rm
from wmr_sim.ros.stamps import ns_to_stamp, stamp_to_seconds

__all__ = ['PING_TOPIC', 'PONG_TOPIC', 'pong_main', 'ping_main', 'probe_main', 'driver_main']

PING_TOPIC, PONG_TOPIC = 'bench_ping', 'bench_pong'


def pong_main() -> int:
    """Echo process of the ping-pong: republish every message of PING_TOPIC on PONG_TOPIC."""
    rclpy.init()
    node = rclpy.create_node('bench_pong')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, PONG_TOPIC, qos)
    node.create_subscription(Float64MultiArray, PING_TOPIC, pub.publish, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - SIGINT / context shut down: quiet
        pass
    finally:
        try:
            node.destroy_node()
            rclpy.try_shutdown()
        except Exception:  # noqa: BLE001
            pass
    return 0


def ping_main(count: int, warmup: int, timeout_s: float) -> int:
    """Run ``count`` sequential round trips after ``warmup``; print one JSON line of RTTs [us]."""
    rclpy.init()
    node = rclpy.create_node('bench_ping')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, PING_TOPIC, qos)
    got: List[float] = []
    node.create_subscription(Float64MultiArray, PONG_TOPIC, lambda m: got.append(m.data[0]), qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    result: Dict[str, Any] = {}
    try:
        deadline = time.monotonic() + timeout_s
        while (pub.get_subscription_count() == 0 or node.count_publishers(PONG_TOPIC) == 0) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        msg = Float64MultiArray()
        # [seq, stamp, then the payload size of a command + a little]
        msg.data = [0.0] * 4
        rtts: List[float] = []
        lost = 0
        k = 0
        # Discovery done does not mean the echo path is matched both ways: resend until one
        # comes back.
        while not got and time.monotonic() < deadline:
            msg.data[0] = -1.0
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.05)
        got.clear()
        t_start = time.perf_counter()
        while k < warmup + count and time.monotonic() < deadline + 60.0:
            seq = float(k)
            msg.data[0] = seq
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            wait_until = time.monotonic() + 1.0
            while not (got and got[-1] == seq) and time.monotonic() < wait_until:
                ex.spin_once(timeout_sec=0.5)
            t1 = time.perf_counter_ns()
            if got and got[-1] == seq:
                if k >= warmup:
                    rtts.append((t1 - t0) / 1000.0)
            else:
                lost += 1
            got.clear()
            k += 1
            if k == warmup:
                t_start = time.perf_counter()
        wall = time.perf_counter() - t_start
        result = {'round_trips': len(rtts), 'lost': lost, 'wall_s': wall,
                  'round_trips_per_s': len(rtts) / wall if wall > 0 else None,
                  'rtt_us': percentiles(rtts) if rtts else None}
    finally:
        print(json.dumps(result), flush=True)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if result.get('round_trips') else 1


def probe_main(duration: float, wall_limit: float, reliable: bool = False) -> int:
    """
    Observe the graph; print one JSON line of what was seen.

    Records, from the middleware's message info (system clock, ns, the same on one host), the
    source (publish) and reception timestamps of the state (odometry) and of the command, and
    the sim time of the clock, so the figures do not depend on how quickly this process ran
    its callbacks. Stops when the clock (lockstep) or the wall clock (real time, no clock)
    has advanced ``duration`` s since the first command, or after ``wall_limit`` s.
    """
    rclpy.init()
    node = rclpy.create_node('bench_probe')
    odom: List[Tuple[int, int, float]] = []
    cmds: List[Tuple[int, int]] = []
    clock: List[Tuple[int, int, float]] = []
    # Reliable in lockstep (every sample counts; the graph's publishers are reliable there),
    # best effort in real time (matches either kind of publisher).
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE if reliable
                     else ReliabilityPolicy.BEST_EFFORT)

    def on_odom(m, info):
        odom.append((info['source_timestamp'], info['received_timestamp'],
                     stamp_to_seconds(m.header.stamp)))

    def on_cmd(m, info):
        cmds.append((info['source_timestamp'], info['received_timestamp']))

    def on_clock(m, info):
        clock.append((info['source_timestamp'], info['received_timestamp'],
                      stamp_to_seconds(m.clock)))

    node.create_subscription(Odometry, ODOM_TOPIC, on_odom, qos)
    node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_cmd, qos)
    node.create_subscription(ClockMsg, CLOCK_TOPIC, on_clock, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + wall_limit
    first_cmd_wall = None
    try:
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
            if cmds and first_cmd_wall is None:
                first_cmd_wall = time.monotonic()
            if first_cmd_wall is not None:
                if clock and clock[-1][2] - clock[0][2] >= duration:
                    break
                if not clock and time.monotonic() - first_cmd_wall >= duration:
                    break
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({'odom': odom, 'commands': cmds, 'clock': clock}), flush=True)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def driver_main(config: Optional[str], rate_hz: float, duration: float, wall_limit: float) -> int:
    """
    Play the robot on this process's own clock; print one JSON line of what was sent and got.

    A steady timer at ``rate_hz`` integrates the plant of ``config`` (perfect sensors) over
    the real interval with the last command (zero once older than ``command_timeout_s``),
    reads the system clock, publishes ``odom`` and then ``joint_states`` stamped with it, and
    records that time. Each command's ``for_stamp_ns`` mark and reception time (the
    middleware's, system clock) are recorded, and its source time. Stops ``duration`` s after
    the first command, or after ``wall_limit`` s.
    """
    rclpy.init()
    node = rclpy.create_node('bench_driver')
    cfg = load_scenario(config).plant
    plant = Plant(cfg, 1.0 / rate_hz)
    wheels = cfg.wheels
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    odom_pub = node.create_publisher(Odometry, ODOM_TOPIC, qos)
    js_pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, qos)
    states: List[int] = []                          # publication times = the stamps [ns]
    cmds: List[Tuple[Optional[int], int, int]] = []     # (mark, received, source) [ns]
    held = {'tau': (0.0, 0.0), 'at': -1e9, 'last': None}
    msgs: Dict[str, Any] = {'odom': None, 'js': None}

    def on_cmd(m, info):
        cmds.append((rm.command_stamp(m), info['received_timestamp'], info['source_timestamp']))
        try:
            efforts, _ = rm.command_from_msg(m, cfg.max_effort)
        except ValueError:
            return
        held['tau'], held['at'] = wheels.from_driver(*efforts), time.monotonic()
        plant.arm()

    def on_tick():
        now = time.monotonic()
        last, held['last'] = held['last'], now
        if last is not None and not plant.halted:
            fresh = now - held['at'] <= cfg.command_timeout_s
            plant.advance(held['tau'] if fresh else (0.0, 0.0), min(now - last, 0.1))
        x = plant.state
        ev = plant.evaluate()
        t_ns = time.time_ns()
        stamp = ns_to_stamp(t_ns)
        msgs['odom'] = rm.odometry_msg(stamp, x[0], x[1], x[2], ev.chi, ev.eta_dot, ev.omega,
                                       cfg.odom_frame, cfg.base_frame, msgs['odom'])
        msgs['js'] = rm.joint_state_msg(stamp, wheels.command_joints, wheels.to_driver(x[3], x[4]),
                                        wheels.to_driver(x[5], x[6]),
                                        wheels.to_driver(*plant.tau), msgs['js'])
        odom_pub.publish(msgs['odom'])
        js_pub.publish(msgs['js'])
        states.append(t_ns)

    node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_cmd,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_timer(1.0 / rate_hz, on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + wall_limit
    first_cmd = None
    try:
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
            if cmds and first_cmd is None:
                first_cmd = time.monotonic()
            if first_cmd is not None and time.monotonic() - first_cmd >= duration:
                break
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({'rate_hz': rate_hz, 'states': states, 'commands': cmds,
                          'armed': plant.armed, 'halted': plant.halted}), flush=True)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
