"""
What ``demo`` watches of the running graph: the rclpy node :class:`Monitor` and :class:`Progress`.

The monitor subscribes (best effort, depth 1) to the controller's tracking error and critic
weights (DESIGN 8.1), keeps the newest ``/diagnostics`` status of each node (8.6) and answers
graph queries; it is spun by :meth:`Monitor.poll`, never in a
thread of its own. :class:`Progress` prints one line: simulated time [s], real-time factor,
control-point error ``|x1|`` [m], rate of change of the critic weights ``|dW/dt|`` [1/s].
"""
from __future__ import annotations

import collections
import math
import sys
import time
from typing import Dict, List, Optional, Set

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray

from wmr_adp_control.interfaces import CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC, TRACKING_ERROR_TOPIC
from wmr_sim.interfaces import DIAGNOSTICS_TOPIC, fields_from_label, private_topic

__all__ = ['Monitor', 'Progress']


class Monitor:
    """
    An rclpy node ``demo_monitor`` following the controller's tracking error and weights.

    ``t`` is the time of the run [s] at the last tracking error (None before the first),
    ``cpe`` the control-point error ``|x1|`` [m] there, ``W`` the last critic weights,
    ``status[node]`` the values of that node's newest diagnostics status. ``rclpy`` is
    initialised without signal handlers: the demo handles SIGINT itself.
    """

    def __init__(self) -> None:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('demo_monitor')
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.t: Optional[float] = None      # seconds of the run (see _on_error)
        self.t0: Optional[float] = None
        self.cpe = math.nan
        self.W: Optional[List[float]] = None
        self.history = collections.deque(maxlen=400)
        self.status: Dict[str, Dict[str, str]] = {}
        self.node.create_subscription(Float64MultiArray,
                                      private_topic(CONTROLLER_NODE, TRACKING_ERROR_TOPIC),
                                      self._on_error, qos)
        self.node.create_subscription(Float64MultiArray,
                                      private_topic(CONTROLLER_NODE, CRITIC_WEIGHTS_TOPIC),
                                      self._on_weights, qos)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      QoSProfile(depth=10))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_error(self, msg) -> None:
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

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            self.status[st.name.split(':')[0]] = {kv.key: kv.value for kv in st.values}

    def poll(self) -> None:
        """Handle what has arrived (a few callbacks, no waiting)."""
        for _ in range(4):
            self.executor.spin_once(timeout_sec=0.0)

    def weight_rate(self) -> float:
        """Return ``|W(t) - W(t - ~1 s)| / elapsed`` [1/s] (time of the run)."""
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

    def change_state(self, node: str, transition_id: int, timeout: float = 30.0) -> bool:
        """
        Ask the managed ``node`` for a transition (DESIGN 17.2); True when it succeeded.

        Waits at most ``timeout`` s for the service and as long again for the answer,
        handling the other callbacks meanwhile.
        """
        client = self.node.create_client(ChangeState, f'/{node}/change_state')
        try:
            end = time.monotonic() + timeout
            while not client.service_is_ready() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.05)
            if not client.service_is_ready():
                return False
            future = client.call_async(ChangeState.Request(
                transition=Transition(id=transition_id)))
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.05)
            return future.done() and future.result().success
        finally:
            self.node.destroy_client(client)

    def published_topics(self, node: str) -> Optional[Set[str]]:
        """Return the topics ``node`` (root namespace) publishes, None if not discovered yet."""
        try:
            return {t for t, _ in self.node.get_publisher_names_and_types_by_node(node, '/')}
        except Exception:  # noqa: BLE001 - node not discovered yet
            return None

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


class Progress:
    """
    The progress line of a run of ``duration`` seconds.

    On a terminal it is rewritten in place; otherwise one line per tenth of the run. ``quiet``:
    nothing.
    """

    def __init__(self, duration: float, quiet: bool) -> None:
        self.duration = duration
        self.tty = sys.stdout.isatty() and not quiet
        self.quiet = quiet
        self.last_decile = -1
        self.width = 0

    def show(self, t: Optional[float], wall: float, cpe: float, wrate: float) -> None:
        """Show time ``t`` [s] after ``wall`` seconds, ``|x1|`` [m] and ``|dW/dt|`` [1/s]."""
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
        """End the line on a terminal."""
        if self.tty and self.width:
            print(flush=True)
            self.width = 0
