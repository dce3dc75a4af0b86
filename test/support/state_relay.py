"""
A lossy, late link for the robot state, as a ROS node in its own process (test helper).

Forwards ``odom`` and ``joint_states`` to ``relayed/odom`` and ``relayed/joint_states``
(start the controller with ``-r odom:=relayed/odom -r joint_states:=relayed/joint_states``):

* each message is dropped with probability ``--drop``, from a seeded random stream per topic
  (the drop pattern is a function of the message index, not of arrival interleaving);
* each forwarded message leaves ``--delay`` seconds (wall clock) after it arrived, its stamp
  unchanged, so the controller sees old data, as from a slow link;
* ``relay/pass`` (std_msgs/Bool, latched) false stops forwarding altogether, true resumes:
  the "state stops" / "state returns" fault.

Delayed messages are published from a thread that sleeps until each one is due (exact
delays without a 1 kHz timer in the executor). On exit it prints ``relay: <topic> received N
forwarded M dropped D paused P`` per topic.

Usage: python state_relay.py --drop 0.2 --delay 0.02 --seed 7 [--ros-args ...]
"""
from __future__ import annotations

import argparse
import collections
import random
import sys
import threading
import time

from nav_msgs.msg import Odometry
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StateRelay(Node):

    def __init__(self, drop: float, delay: float, seed: int) -> None:
        super().__init__('state_relay')
        self.drop = drop
        self.delay = delay
        self.passing = True
        self.counts = {}
        self._queue: collections.deque = collections.deque()   # (due, topic, pub, msg)
        self._cv = threading.Condition()
        self._stop = False
        for k, (topic, msg_type) in enumerate((('odom', Odometry),
                                               ('joint_states', JointState))):
            pub = self.create_publisher(msg_type, f'relayed/{topic}', STATE_QOS)
            rng = random.Random(seed * 1000 + k)
            self.counts[topic] = [0, 0, 0, 0]    # received, forwarded, dropped, paused
            self.create_subscription(msg_type, topic,
                                     lambda m, t=topic, p=pub, r=rng: self._on_msg(t, p, r, m),
                                     STATE_QOS)
        self.create_subscription(Bool, 'relay/pass', self._on_pass, LATCHED)
        self._thread = threading.Thread(target=self._sender, daemon=True)
        self._thread.start()
        self.get_logger().info(f'relaying state: drop {drop}, delay {delay} s, seed {seed}')

    def _on_pass(self, msg: Bool) -> None:
        self.passing = bool(msg.data)
        self.get_logger().info('forwarding' if self.passing else 'paused: forwarding nothing')

    def _on_msg(self, topic: str, pub, rng: random.Random, msg) -> None:
        c = self.counts[topic]
        c[0] += 1
        # One draw per message whether paused or not: the pattern depends on the index only.
        dropped = rng.random() < self.drop
        if dropped or not self.passing:
            c[2 if dropped else 3] += 1
            return
        with self._cv:
            self._queue.append((time.monotonic() + self.delay, topic, pub, msg))
            self._cv.notify()

    def _sender(self) -> None:
        while True:
            with self._cv:
                while not self._stop and not self._queue:
                    self._cv.wait()
                if self._stop:
                    return
                due, topic, pub, msg = self._queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._cv.wait(wait)
                    continue
                self._queue.popleft()
            try:
                pub.publish(msg)
            except Exception:  # noqa: BLE001 - the context is gone (shutdown): stop sending
                return
            self.counts[topic][1] += 1

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)
        for topic, (n, fwd, dropped, paused) in self.counts.items():
            print(f'relay: {topic} received {n} forwarded {fwd} dropped {dropped} '
                  f'paused {paused}', flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--drop', type=float, default=0.0)
    parser.add_argument('--delay', type=float, default=0.0)
    parser.add_argument('--seed', type=int, default=0)
    args, ros_args = parser.parse_known_args()
    rclpy.init(args=[sys.argv[0]] + ros_args)
    node = StateRelay(args.drop, args.delay, args.seed)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
