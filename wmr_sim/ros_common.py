"""ROS plumbing shared by the nodes: QoS profiles, event callbacks, and ``main``.

``run_node`` is the start-up / shutdown policy of every node: a refused
configuration exits with code 2 and a fatal message naming the parameter;
SIGINT / SIGTERM end the node with exit code 0 and no traceback.
"""
from __future__ import annotations

import sys
from typing import Any, Callable, List, Mapping, Optional, Sequence

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wmr_sim import ros_signals
from wmr_sim.paramspec import ConfigError, load_ros_yaml

__all__ = ["EXIT_CONFIG", "RELIABLE", "BEST_EFFORT", "RECORDED", "EVALUATION", "LATCHED",
           "quiet_publisher", "subscription_events", "ClockGuard", "guard_time_source",
           "explain_init_failure", "run_node"]

# Exit code of a node that refused its configuration.
EXIT_CONFIG = 2
# Longest executor wait [s]: bounds how long a recorded signal can go unnoticed.
SPIN_TIMEOUT_S = 0.25

RELIABLE = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
# Sensor input: a best-effort subscription takes reliable and best-effort publishers alike.
BEST_EFFORT = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
# Lockstep loop topics: a deep history so that a recorder that falls behind for a while still
# gets every sample (a reliable KEEP_LAST writer drops what a slow reader has not
# acknowledged beyond the depth).
RECORDED = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
# Evaluation and status streams (ground truth, critic weights, tracking error, d_hat): deep
# and transient local, so a recorder that matches late (discovery takes a moment) and asks
# for transient local still gets the samples since the start, up to the depth. Volatile
# subscribers are compatible and just get the live stream.
EVALUATION = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def quiet_publisher() -> dict:
    """``create_publisher`` kwargs without rclpy's default QoS-event handler.

    Every event handler is one more waitable that the executor rebuilds into its
    wait set for every message; the subscribing side reports incompatible QoS.
    """
    return {"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)}


def subscription_events(lockstep: bool) -> dict:
    """``create_subscription`` kwargs: rclpy's incompatible-QoS warning in real time (useful
    with a real robot), none in lockstep, where per-message executor cost is the speed."""
    if lockstep:
        return {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)}
    return {}


class ClockGuard:
    """Filters the ``/clock`` messages that reach rclpy's time source of one node.

    rclpy's TimeSource raises (and the executor with it: the node dies) on a negative
    ``/clock`` time; this drops such messages (``ros_adapters.clock_problem``). Unless
    ``quiet`` (a node that counts and reports them from its own ``/clock`` subscription),
    it counts them in ``rejected`` and warns at most once a second.
    """

    def __init__(self, node, quiet: bool = False) -> None:
        self.node = node
        self.quiet = quiet
        self.rejected = 0
        self.guarded = 0    # time-source subscriptions wrapped

    def wrap(self, callback: Callable) -> Callable:
        from wmr_adp_control.ros_adapters import clock_problem

        def guarded(msg):
            reason = clock_problem(msg.clock)
            if reason is None:
                callback(msg)
                return
            if not self.quiet:
                self.rejected += 1
                self.node.get_logger().warn(
                    f"ignored a /clock message ({self.rejected} so far): {reason}",
                    throttle_duration_sec=1.0)
        guarded.wmr_clock_guard = True
        return guarded


def guard_time_source(node, quiet: bool = False) -> ClockGuard:
    """Wrap the callback of the node's sim-time ``/clock`` subscription (rclpy's TimeSource,
    present with ``use_sim_time``) in a :class:`ClockGuard`. Call after the node is built."""
    from rclpy.time_source import TimeSource

    guard = ClockGuard(node, quiet)
    for sub in node.subscriptions:
        cb = sub.callback
        if (sub.topic_name == "/clock" and isinstance(getattr(cb, "__self__", None), TimeSource)
                and not getattr(cb, "wmr_clock_guard", False)):
            sub.callback = guard.wrap(cb)
            guard.guarded += 1
    return guard


def _params_files(argv: Sequence[str]) -> List[str]:
    files = []
    for i, a in enumerate(argv):
        if a == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def _mixed_list(sections: Mapping[str, Mapping[str, Any]]) -> Optional[str]:
    for sec, values in sections.items():
        for key, v in values.items():
            if isinstance(v, list) and len({type(e).__name__ for e in v}) > 1:
                return (f"{sec}.{key}: a list must not mix types (write all numbers as floats, "
                        f"e.g. 1.0), got {v!r}")
            if isinstance(v, list) and not v:
                return f"{sec}.{key}: empty lists cannot be typed by the ROS parameter parser"
    return None


def explain_init_failure(exc: Exception, argv: Sequence[str]) -> str:
    """A message for a failed ``rclpy.init`` (usually an unparsable params file)."""
    text = str(exc)
    for path in _params_files(argv):
        try:
            sections = load_ros_yaml(path)
        except ConfigError as cexc:
            return f"{cexc} (rcl: {text})"
        mixed = _mixed_list(sections)
        if mixed:
            return f"{path}: {mixed} (rcl: {text})"
    return text


def run_node(make_node: Callable[[], Any], name: str, args: Optional[List[str]] = None) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM; return the exit code.

    0 on a signal or external shutdown (no traceback), 2 when the configuration is
    refused (fatal message naming the parameter), 1 on an unexpected error.
    ``make_node()`` may return a node with a ``close()`` method, called before the
    node is destroyed (e.g. to save state).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    ros_signals.install()     # normally done already by the node module, before its imports
    argv = list(sys.argv if args is None else args)
    if ros_signals.SIGNALLED:
        return 0
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # rclpy raises RCLError (not exported) on a bad params file
        print(f"[FATAL] [{name}]: cannot start: {explain_init_failure(exc, argv)}",
              file=sys.stderr, flush=True)
        return EXIT_CONFIG
    node = None
    rc = 0
    try:
        # From here on rclpy's handlers see any signal; one that came before is recorded.
        if ros_signals.SIGNALLED:
            return 0
        executor = SingleThreadedExecutor()
        node = make_node()
        executor.add_node(node)
        # Not executor.spin(): rclpy's handler does not always wake a wait that has no timer
        # (measured: 2 of 25 SIGINTs left the trajectory blocked). A bounded wait lets the
        # recorded signal end the loop in any case; with traffic it never times out.
        while rclpy.ok() and not ros_signals.SIGNALLED:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ConfigError as exc:
        rclpy.logging.get_logger(name).fatal(f"invalid configuration: {exc}")
        rc = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    except Exception:
        if rclpy.ok() and not ros_signals.SIGNALLED:
            raise
        # Interrupted by the shutdown (e.g. a publish on a dead context).
        rc = 0
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # shutdown must not hide behind a traceback
                    rclpy.logging.get_logger(name).error(f"error while closing: {exc}")
                    rc = rc or 1
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
    return rc
