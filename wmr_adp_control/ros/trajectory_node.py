"""
``trajectory``: publishes the desired motion of M (DESIGN 3, 8.3).

``reference`` (trajectory_msgs/MultiDOFJointTrajectory, one point stamped with its time) from
``trajectories.reference(t, params)``, and ``reference_path`` (nav_msgs/Path, transient local)
once at start. With ``use_sim_time`` the node follows ``/clock`` directly (its own reliable
subscription, no sim-time timer) and publishes the instants of
:class:`wmr_adp_control.reference_grid.ReferenceGrid`: in lockstep exactly one reference per
control instant, one period ahead. Invalid ``/clock`` times are dropped and counted (negative
or unnormalised ones before rclpy's time source sees them, :mod:`wmr_sim.ros.clock_guard`).
Without sim time a wall-clock timer at ``rate_hz`` publishes ``reference(now - start)`` stamped
now. ``/diagnostics`` about once a second of wall time.
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import time  # noqa: E402, I100 - after the signal handlers
from typing import Optional  # noqa: E402

from nav_msgs.msg import Path  # noqa: E402
from rclpy.event_handler import PublisherEventCallbacks  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from wmr_adp_control.config import trajectory_config, TRAJECTORY_SPECS  # noqa: E402
from wmr_adp_control.interfaces import (REFERENCE_PATH_TOPIC, REFERENCE_TOPIC,  # noqa: E402
                                        TRAJECTORY_NODE)
from wmr_adp_control.reference_grid import ReferenceGrid  # noqa: E402
from wmr_adp_control.ros import adapters as ad  # noqa: E402
from wmr_adp_control.trajectories import reference  # noqa: E402
from wmr_sim.interfaces import CLOCK_TOPIC  # noqa: E402
from wmr_sim.loop_stats import LoopStats  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics, OK, WARN  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import declare_and_build  # noqa: E402
from wmr_sim.ros.qos import (LATCHED, quiet_publisher, RECORDED, RELIABLE,  # noqa: E402
                             subscription_events)
from wmr_sim.ros.stamps import clock_problem, ns_to_stamp, stamp_to_ns  # noqa: E402
from wmr_sim.timebase import seconds_to_ns  # noqa: E402

__all__ = ['TrajectoryNode', 'main']


class TrajectoryNode(Node):
    """Reference publisher; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(TRAJECTORY_NODE)
        self.cfg, _ = declare_and_build(self, TRAJECTORY_SPECS, 'trajectory', trajectory_config,
                                        read_only=lambda s: True)
        cfg = self.cfg
        self._params = cfg.params
        self._grid = ReferenceGrid(seconds_to_ns(1.0 / cfg.rate_hz))
        self._start_ns: Optional[int] = None
        self.published = 0
        self.restarts = 0
        self.rejected_clock = 0
        self.off_grid = 0
        self._msg = None     # refilled in place
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        # Following /clock (lockstep): a deep history for recorders, as the plant's topics.
        self._pub = self.create_publisher(MultiDOFJointTrajectory, REFERENCE_TOPIC,
                                          RECORDED if self._sim_time else RELIABLE,
                                          **quiet_publisher())
        # Latched, and sent again to each new reader: Fast DDS does not always deliver
        # transient-local history to a late joiner (eProsima/Fast-DDS#3822). The same message
        # each time (stamp included), so a reader that got both sees one path twice.
        self._path_msg: Optional[Path] = None
        self._path_pub = self.create_publisher(
            Path, REFERENCE_PATH_TOPIC, LATCHED, event_callbacks=PublisherEventCallbacks(
                matched=self._on_path_matched, use_default_callbacks=False))
        self._diag = Diagnostics(self, 'reference', 'wmr_adp_control')
        self.loop_stats = LoopStats(None if self._sim_time else 1.0 / cfg.rate_hz)   # DESIGN 17.3
        if self._sim_time:
            # Reliable and ordered: in lockstep a lost clock tick would cost the step.
            self._clock_sub = self.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock,
                                                       RELIABLE, **subscription_events(True))
        else:
            self._timer = self.create_timer(1.0 / cfg.rate_hz, self._on_timer)
        self._publish_path()
        # Sim time: a negative /clock would make rclpy's time source raise (and end the node);
        # _on_clock counts and reports the invalid ones.
        self._clock_guard = guard_time_source(self, quiet=True)
        self.get_logger().info(
            f'{cfg.params.kind} at {cfg.params.speed} m/s, {cfg.rate_hz} Hz, '
            f"{'following /clock' if self._sim_time else 'wall clock'}")

    def _publish_path(self) -> None:
        cfg = self.cfg
        n = cfg.path_samples
        refs = (reference(i * cfg.path_duration_s / (n - 1), self._params) for i in range(n))
        self._path_msg = ad.path_msg(self.get_clock().now().to_msg(), cfg.frame_id, refs)
        self._path_pub.publish(self._path_msg)

    def _on_path_matched(self, status) -> None:
        if status.current_count_change > 0 and self._path_msg is not None:
            self._path_pub.publish(self._path_msg)

    def _publish(self, t: float, stamp) -> None:
        self._msg = ad.reference_msg(stamp, reference(t, self._params), self.cfg.frame_id,
                                     self._msg)
        self._pub.publish(self._msg)
        self.published += 1
        self.loop_stats.tick(time.monotonic())

    def _maybe_diagnostics(self) -> None:
        if not self._diag.due():
            return
        self._diag.publish(
            OK if self.published else WARN,
            'publishing' if self.published else 'waiting for /clock',
            {'mode': 'following /clock' if self._sim_time else 'wall clock',
             'published': self.published, 'restarts': self.restarts,
             'rejected_clock': self.rejected_clock, 'off_grid_clock': self.off_grid,
             **self.loop_stats.report()},
            self.get_clock().now().to_msg())

    def _on_clock(self, msg: ClockMsg) -> None:
        self._maybe_diagnostics()
        reason = clock_problem(msg.clock)
        ns = stamp_to_ns(msg.clock)
        step = self._grid.on_clock(ns) if reason is None else None
        if step is not None and step.rejected:
            reason = step.rejected
        if reason is not None:
            self.rejected_clock += 1
            self.get_logger().warn(f'ignored a /clock message ({self.rejected_clock} so far): '
                                   f'{reason}', throttle_duration_sec=1.0)
            return
        if step.restart:
            self.restarts += 1
            self.get_logger().info(f'/clock went back to {ns * 1e-9:.3f} s: restarting '
                                   f'({self.restarts} restarts)', throttle_duration_sec=1.0)
        if step.off_grid:
            self._off_grid(ns)
        for instant in step.publish:
            self._publish(instant * 1e-9, ns_to_stamp(instant))

    def _off_grid(self, ns: int) -> None:
        self.off_grid += 1
        self.get_logger().warn(
            f'/clock instant {ns * 1e-9:.6f} s is off the {self.cfg.rate_hz} Hz reference grid '
            "(in lockstep set rate_hz = 1 / the plant's control_period_s)",
            throttle_duration_sec=10.0)

    def _on_timer(self) -> None:
        self._maybe_diagnostics()
        now = self.get_clock().now()
        if self._start_ns is None:
            self._start_ns = now.nanoseconds
        self._publish((now.nanoseconds - self._start_ns) * 1e-9, now.to_msg())


def main(args=None) -> int:
    """Entry point of ``trajectory``."""
    return run_node(TrajectoryNode, 'trajectory', args)


if __name__ == '__main__':
    raise SystemExit(main())
