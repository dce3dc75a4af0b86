"""
``viewer``: the live view, a Foxglove WebSocket server fed from the graph (DESIGN 19).

Subscribes the graph's topics (it only listens: it publishes nothing to ROS, so it cannot slow
the lockstep loop other than by sharing the CPU) and logs each message, converted by
:mod:`wmr_adp_control.live`, to a channel of a ``foxglove-sdk`` WebSocket server on
``host:port`` (default ``ws://127.0.0.1:8765``, loopback only): ``/tf`` (odom -> base_link from
``odom``), ``/odom`` and ``/reference`` (poses), ``/reference_path`` (the path), and the named
series ``/wheel_effort_controller/commands`` (tau_R, tau_L), ``/controller/disturbance_estimate``,
``/controller/tracking_error``, ``/controller/critic_weights`` and ``/odom/twist`` as JSON with a
JSON schema, so Foxglove plots them by field name. Each message's log time is its ROS stamp (the
header stamp, the ``t`` field of a labelled array, a command's ``for_stamp_ns`` mark), else the
node's clock. Subscriptions are reliable with a deep queue (``queue_depth``) and volatile, except
``reference_path`` (transient local, as published). A message that cannot be converted is
counted and warned about at most once a second. Parameters are read-only.
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the node cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

from typing import Callable, Dict, List  # noqa: E402, I100 - after the signal handlers

import foxglove  # noqa: E402
from foxglove.channels import (FrameTransformsChannel, PoseInFrameChannel,  # noqa: E402
                               PosesInFrameChannel)
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from wmr_adp_control.interfaces import REFERENCE_PATH_TOPIC, REFERENCE_TOPIC  # noqa: E402
from wmr_adp_control.live import channels as lc  # noqa: E402
from wmr_adp_control.live import scene  # noqa: E402
from wmr_sim.interfaces import COMMAND_FIELDS, COMMAND_TOPIC, ODOM_TOPIC  # noqa: E402
from wmr_sim.paramspec import ConfigError, ParamSpec  # noqa: E402
from wmr_sim.ros.clock_guard import guard_time_source  # noqa: E402
from wmr_sim.ros.messages import array_fields, command_from_msg, command_stamp  # noqa: E402
from wmr_sim.ros.node_runner import run_node  # noqa: E402
from wmr_sim.ros.params import declare_specs  # noqa: E402
from wmr_sim.ros.stamps import stamp_to_ns  # noqa: E402

__all__ = ['VIEWER_NODE', 'VIEWER_SPECS', 'ViewerNode', 'main']

VIEWER_NODE = 'viewer'

VIEWER_SPECS = (
    ParamSpec('host', '127.0.0.1', "address the WebSocket server binds to; '0.0.0.0' serves "
              'every interface, i.e. shows the run to the network (no authentication)'),
    ParamSpec('port', 8765, 'TCP port of the WebSocket server; 0 = any free port (the bound '
              'port is logged)', 0, 65535),
    ParamSpec('channels', list(lc.CHANNELS), 'the Foxglove channels to serve, any of '
              + ', '.join(lc.CHANNELS)),
    ParamSpec('queue_depth', 1000, 'subscription history depth per topic: messages kept while '
              'the viewer is busy (reliable, so none is lost below it)', 1, 1000000),
    ParamSpec('message_backlog', 10000, 'messages buffered per Foxglove client; beyond it the '
              'oldest are dropped for that client', 1, 10000000),
)

# Wall-clock period of the check for matched publishers [s].
MATCH_PERIOD_S = 0.2


class _Listener:
    """Server listener: logs the Foxglove clients' subscriptions (the demo waits for one)."""

    def __init__(self, logger) -> None:
        self._logger = logger
        # Off once the node closes: the server's unsubscribe calls then come after rclpy's
        # shutdown, whose logger can no longer publish to rosout.
        self.active = True

    def on_subscribe(self, client, channel) -> None:
        if self.active:
            self._logger.info(f'client {client.id} subscribed to {channel.topic}')

    def on_unsubscribe(self, client, channel) -> None:
        if self.active:
            self._logger.info(f'client {client.id} unsubscribed from {channel.topic}')


class ViewerNode(Node):
    """Live view node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(VIEWER_NODE, start_parameter_services=False)
        p = declare_specs(self, VIEWER_SPECS, VIEWER_NODE, read_only=lambda s: True)
        wanted = list(dict.fromkeys(p['channels']))
        unknown = [c for c in wanted if c not in lc.CHANNELS]
        if unknown:
            raise ConfigError(f"viewer.channels: unknown {', '.join(unknown)} (known: "
                              f"{', '.join(lc.CHANNELS)})")
        self.rejected: Dict[str, int] = {}
        self._matched: Dict[str, bool] = {}
        self._ctx = foxglove.Context()
        self._scene = {}
        typed = {'tf': FrameTransformsChannel, 'odom': PoseInFrameChannel,
                 'reference': PoseInFrameChannel, 'reference_path': PosesInFrameChannel}
        for key in wanted:
            if key in lc.SCENE_CHANNELS:
                self._scene[key] = typed[key](self._topic(lc.SCENE_CHANNELS[key][1]),
                                              context=self._ctx)
        self._series = {key: (lc.SERIES[key], foxglove.Channel(
            self._topic(lc.SERIES[key].topic), schema=lc.series_schema(lc.SERIES[key]),
            context=self._ctx)) for key in wanted if key in lc.SERIES}
        depth = p['queue_depth']
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subs = []
        if {'tf', 'odom', 'odom_twist'} & set(wanted):
            subs.append((Odometry, ODOM_TOPIC, self._on_odom, qos))
        if 'reference' in wanted:
            subs.append((MultiDOFJointTrajectory, REFERENCE_TOPIC, self._on_reference, qos))
        if 'reference_path' in wanted:
            subs.append((Path, REFERENCE_PATH_TOPIC, self._on_path, latched))
        if 'torques' in wanted:
            subs.append((Float64MultiArray, COMMAND_TOPIC, self._on_command, qos))
        for key in ('d_hat', 'tracking_error', 'critic_weights'):
            if key in self._series:
                subs.append((Float64MultiArray, lc.SERIES[key].ros_topic,
                             self._array_callback(key), qos))
        self._subs = [self.create_subscription(*s) for s in subs]
        self._timer = self.create_timer(MATCH_PERIOD_S, self._check_matches,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._clock_guard = guard_time_source(self)     # only with use_sim_time
        self._listener = _Listener(self.get_logger())
        try:
            self.server = foxglove.start_server(
                name='wmr_adp_control', host=p['host'], port=p['port'], context=self._ctx,
                server_listener=self._listener,
                message_backlog_size=p['message_backlog'])
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise ConfigError(f"viewer.port: cannot serve on {p['host']}:{p['port']}: "
                              f'{exc}') from exc
        self.url = f"ws://{p['host']}:{self.server.port}"
        self.get_logger().info(
            f'serving {self.url} ({len(wanted)} channels): open it in Foxglove (Open '
            'connection > Foxglove WebSocket) with the layout config/foxglove/wmr_layout.json')

    def _topic(self, foxglove_topic: str) -> str:
        """Return the Foxglove topic under the node's namespace (as its ROS topics resolve)."""
        ns = self.get_namespace().rstrip('/')
        return ns + foxglove_topic if foxglove_topic != '/tf' else foxglove_topic

    # -- bookkeeping ------------------------------------------------------------------------

    def _check_matches(self) -> None:
        for sub in self._subs:
            if not self._matched.get(sub.topic_name) and sub.get_publisher_count() > 0:
                # Logged once per topic: the demo starts the loop once they are all matched.
                self._matched[sub.topic_name] = True
                self.get_logger().info(f'matched a publisher on {sub.topic_name}')

    def _reject(self, topic: str, why: str) -> None:
        n = self.rejected[topic] = self.rejected.get(topic, 0) + 1
        self.get_logger().warn(f'ignored a message on {topic} ({n} so far): {why}',
                               throttle_duration_sec=1.0)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- callbacks ----------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        ns = stamp_to_ns(msg.header.stamp)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        pose = (p.x, p.y, q.x, q.y, q.z, q.w)
        log_time = lc.clamp_log_time(ns)
        tf = self._scene.get('tf')
        if tf is not None:
            tf.log(scene.frame_transforms(ns, msg.header.frame_id, msg.child_frame_id, pose),
                   log_time=log_time)
        odom = self._scene.get('odom')
        if odom is not None:
            odom.log(scene.pose_in_frame(ns, msg.header.frame_id, pose), log_time=log_time)
        series = self._series.get('odom_twist')
        if series is not None:
            tw = msg.twist.twist
            series[1].log(lc.series_message(series[0], (tw.linear.x, tw.linear.y, tw.angular.z)),
                          log_time=log_time)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        if not msg.points or not msg.points[0].transforms:
            self._reject(REFERENCE_TOPIC, 'no point with a transform')
            return
        tf = msg.points[0].transforms[0]
        t, q = tf.translation, tf.rotation
        ns = stamp_to_ns(msg.header.stamp)
        self._scene['reference'].log(
            scene.pose_in_frame(ns, msg.header.frame_id, (t.x, t.y, q.x, q.y, q.z, q.w)),
            log_time=lc.clamp_log_time(ns))

    def _on_path(self, msg: Path) -> None:
        poses = [(ps.pose.position.x, ps.pose.position.y, ps.pose.orientation.x,
                  ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w)
                 for ps in msg.poses]
        ns = stamp_to_ns(msg.header.stamp)
        self._scene['reference_path'].log(scene.poses_in_frame(ns, msg.header.frame_id, poses),
                                          log_time=lc.clamp_log_time(ns))

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            tau, _ = command_from_msg(msg)
        except ValueError as exc:     # Rejected
            self._reject(COMMAND_TOPIC, str(exc))
            return
        fields = array_fields(msg)
        if fields == COMMAND_FIELDS[::-1]:    # a left-first driver's order (DESIGN 17.1)
            tau = tau[::-1]
        mark = command_stamp(msg)     # the stamp of the state it answers (8.3, 22)
        series, channel = self._series['torques']
        channel.log(lc.series_message(series, tau), log_time=lc.clamp_log_time(
            mark if mark is not None and mark >= 0 else self._now_ns()))

    def _array_callback(self, key: str) -> Callable[[Float64MultiArray], None]:
        series, channel = self._series[key]

        def on_array(msg: Float64MultiArray) -> None:
            try:
                values = lc.labelled_values(series, array_fields(msg), msg.data)
            except ValueError as exc:
                self._reject(series.ros_topic, str(exc))
                return
            channel.log(values, log_time=lc.series_log_time_ns(values, self._now_ns()))

        return on_array

    def close(self) -> None:
        """Stop the WebSocket server (the clients see the connection close)."""
        self._listener.active = False
        self.server.stop()


def main(args: List[str] = None) -> int:
    """Entry point of ``viewer``."""
    return run_node(ViewerNode, VIEWER_NODE, args)


if __name__ == '__main__':
    raise SystemExit(main())
