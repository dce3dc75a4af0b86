"""
``estimator``: fused odometry of M from the robot's sensors (DESIGN 16, 16.5).

Subscribes ``wheel/odometry`` (nav_msgs/Odometry), ``imu/data`` (sensor_msgs/Imu) and
``localization/pose`` (geometry_msgs/PoseWithCovarianceStamped), converts each message with
the parsers of :mod:`wmr_sim.ros.sensor_messages` and feeds the reading to
:class:`wmr_adp_control.estimation.Estimator` with ``now`` = the node's clock. A message that
fails its input rule is counted and warned about (at most once a second); nothing of it reaches
the filter.

Publish rule: once per wheel-odometry message, after adding it, ``odom`` (nav_msgs/Odometry,
pose and twist covariance diagonals from the estimate's variances) at that message's stamp. In
lockstep the controller therefore gets exactly one odom per plant step, with the step's stamp;
the step-0 handshake's re-sent readings are dropped as duplicates but still answered with the
step-0 odom. Never published: an odom stamped before the last one sent (the controller would
take it for a restarted run), a non-finite estimate, or one while the estimator is stale (no IMU
and no wheel odometry for ``timeout_s`` at the node's clock: warned, and the controller's
``state_timeout_s`` then gives zero torque). A prediction source stamped more than
``history_s`` before the newest reading means time went back (a restarted plant, a replayed
bag): the estimator is reset and the run starts over.

``/diagnostics`` about once a second of wall time (a steady timer, which also warns while stale).
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import math  # noqa: E402, I100 - after the signal handlers
import time  # noqa: E402
from typing import Callable, Dict, Optional  # noqa: E402

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from wmr_adp_control.config import estimator_node_config, ESTIMATOR_NODE_SPECS  # noqa: E402
from wmr_adp_control.estimation.estimator import Estimator, SENSORS  # noqa: E402
from wmr_adp_control.interfaces import ESTIMATOR_NODE  # noqa: E402
from wmr_sim.interfaces import FIX_TOPIC, IMU_TOPIC, ODOM_TOPIC, WHEEL_ODOM_TOPIC  # noqa: E402
from wmr_sim.loop_stats import LoopStats  # noqa: E402
from wmr_sim.ros import sensor_messages as sm  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.diagnostics import Diagnostics, ERROR, OK, PERIOD_S, WARN  # noqa: E402
from wmr_sim.ros.messages import Rejected  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import declare_and_build  # noqa: E402
from wmr_sim.ros.qos import (BEST_EFFORT, quiet_publisher, RECORDED, RELIABLE,  # noqa: E402
                             subscription_events)
from wmr_sim.ros.stamps import stamp_to_ns  # noqa: E402

__all__ = ['EstimatorNode', 'main']

OUTCOMES = ('accepted', 'rejected', 'dropped')


class EstimatorNode(Node):
    """Sensor fusion node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(ESTIMATOR_NODE)
        self.cfg, _ = declare_and_build(self, ESTIMATOR_NODE_SPECS, 'estimator',
                                        estimator_node_config, read_only=lambda s: True)
        cfg = self.cfg
        self.est = Estimator(cfg.params)
        # Totals over restarts (the estimator's own counts start over with it).
        self.counts: Dict[str, Dict[str, int]] = {k: dict.fromkeys(OUTCOMES, 0) for k in SENSORS}
        self.published = 0
        self.restarts = 0
        self.stale_events = 0
        self.nonfinite = 0
        self._last_ns: Optional[int] = None     # stamp of the last odom sent
        self._last_var = (math.nan, math.nan, math.nan)
        self._stale = False
        self._msg: Optional[Odometry] = None    # refilled in place
        # Lockstep: every sample is part of the run, as the plant's state topics (DESIGN 8.2).
        self._pub = self.create_publisher(Odometry, ODOM_TOPIC,
                                          RECORDED if cfg.lockstep else RELIABLE,
                                          **quiet_publisher())
        self._diag = Diagnostics(self, 'state estimator', 'wmr_adp_control')
        self.loop_stats = LoopStats()     # one per odom published (DESIGN 17.3)
        qos = RELIABLE if cfg.lockstep else BEST_EFFORT
        ev = subscription_events(cfg.lockstep)
        # The IMU first: of two ready messages of one step the executor takes it before the
        # wheel odometry, whose odom then includes it.
        self.create_subscription(Imu, IMU_TOPIC, self._on_imu, qos, **ev)
        self.create_subscription(Odometry, WHEEL_ODOM_TOPIC, self._on_wheel_odom, qos, **ev)
        self.create_subscription(PoseWithCovarianceStamped, FIX_TOPIC, self._on_fix, qos, **ev)
        self._timer = self.create_timer(PERIOD_S, self._on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._clock_guard = guard_time_source(self)     # only with use_sim_time
        self.get_logger().info(
            f"{'lockstep' if cfg.lockstep else 'real time'}: '{self._pub.topic_name}' on each "
            f'wheel-odometry message; frames {cfg.odom_frame} -> {cfg.base_frame}')

    # -- input --------------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _take(self, kind: str, parse: Callable, msg) -> Optional[float]:
        """
        Parse ``msg`` and add its reading; return its stamp [s] unless rejected.

        A prediction source stamped more than ``history_s`` before the newest reading restarts
        the estimator first (time went back).
        """
        try:
            reading = parse(msg)
        except Rejected as exc:
            self.counts[kind]['rejected'] += 1
            self.get_logger().warn(f'rejected a {kind} message ({self.counts[kind]["rejected"]} '
                                   f'so far): {exc}', throttle_duration_sec=1.0)
            return None
        newest = max((s for s in self.est.last_stamps.values() if s is not None),
                     default=None)
        if (kind != 'fix' and newest is not None
                and reading.stamp < newest - self.cfg.params.history_s):
            self._restart(reading.stamp, newest)
        before = dict(self.est.counts[kind])
        self.est.add(reading, self._now())
        for outcome in OUTCOMES:
            self.counts[kind][outcome] += self.est.counts[kind][outcome] - before[outcome]
        if self.est.counts[kind]['rejected'] > before['rejected']:
            self.get_logger().warn(
                f'rejected a {kind} reading stamped {reading.stamp:.3f} s at clock '
                f'{self._now():.3f} s (more than max_future_s ahead)', throttle_duration_sec=1.0)
            return None
        return reading.stamp

    def _restart(self, stamp: float, newest: float) -> None:
        self.restarts += 1
        self.est.reset()
        self._last_ns = None
        self.get_logger().info(f'time went back from {newest:.3f} s to {stamp:.3f} s: '
                               f'estimator restarted ({self.restarts} restarts)')

    def _on_imu(self, msg: Imu) -> None:
        self._take('imu', lambda m: sm.imu_reading_from_msg(m, self.cfg.base_frame), msg)

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        self._take('fix', lambda m: sm.fix_reading_from_msg(m, self.cfg.odom_frame), msg)

    def _on_wheel_odom(self, msg: Odometry) -> None:
        cfg = self.cfg
        t = self._take('wheel_odom', lambda m: sm.wheel_odom_reading_from_msg(
            m, cfg.odom_frame, cfg.base_frame), msg)
        if t is not None:
            self._publish(msg.header.stamp, t)

    # -- output -------------------------------------------------------------------------------
    def _publish(self, stamp, t: float) -> None:
        """Publish the odom at ``stamp`` (``t`` [s]) unless stale, backwards or non-finite."""
        ns = stamp_to_ns(stamp)
        if self._last_ns is not None and ns < self._last_ns:
            return
        if self._check_stale():
            return
        r = self.est.estimate(t)
        if r is None:
            return
        if not all(math.isfinite(v) for v in r[1:7] + r.pose_var + r.twist_var):
            self.nonfinite += 1
            self.get_logger().error(f'non-finite estimate at t = {t:.3f} s: not published '
                                    f'({self.nonfinite} so far)', throttle_duration_sec=1.0)
            return
        self._msg = sm.odom_reading_msg(stamp, r, self.cfg.odom_frame, self.cfg.base_frame,
                                        self._msg)
        self._pub.publish(self._msg)
        self._last_ns = ns
        self._last_var = r.pose_var
        self.published += 1
        self.loop_stats.tick(time.monotonic())

    def _check_stale(self) -> bool:
        """Tell whether the estimator is stale at the node's clock (warn when it becomes so)."""
        stale = self.published > 0 and self.est.stale(self._now())
        if stale and not self._stale:
            self.stale_events += 1
        if stale:
            self.get_logger().warn(
                f'no IMU and no wheel odometry for more than {self.cfg.params.timeout_s} s: '
                'not publishing odom', throttle_duration_sec=1.0)
        self._stale = stale
        return stale

    def _on_timer(self) -> None:
        stale = self._check_stale()
        if not self._diag.due():
            return
        values = {'mode': 'lockstep' if self.cfg.lockstep else 'real time',
                  'published': self.published, 'stale': stale,
                  'stale_events': self.stale_events, 'restarts': self.restarts,
                  'nonfinite_estimates': self.nonfinite, **self.loop_stats.report()}
        for kind in SENSORS:
            for outcome in OUTCOMES:
                values[f'{outcome}_{kind}'] = self.counts[kind][outcome]
            last = self.est.last_stamps[kind]
            values[f'last_stamp_{kind}'] = 'none' if last is None else f'{last:.3f}'
        vx, vy, vpsi = self._last_var
        values['position_std'] = f'{math.sqrt(max(vx, vy)):.4g}' if vx == vx else 'n/a'
        values['heading_std'] = f'{math.sqrt(vpsi):.4g}' if vpsi == vpsi else 'n/a'
        if self.nonfinite:
            level, message = ERROR, 'non-finite estimates'
        elif stale:
            level, message = WARN, 'stale: no IMU and no wheel odometry, odom not published'
        elif not self.published:
            level, message = WARN, f"waiting for '{WHEEL_ODOM_TOPIC}'"
        else:
            level, message = OK, 'publishing'
        self._diag.publish(level, message, values, self.get_clock().now().to_msg())


def main(args=None) -> int:
    """Entry point of ``estimator``."""
    return run_node(EstimatorNode, 'estimator', args)


if __name__ == '__main__':
    raise SystemExit(main())
