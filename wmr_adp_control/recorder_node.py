"""``recorder``: a rosbag2 writer node (sqlite3 or mcap, metadata version 9) in pure Python.

It stands in for ``ros2 bag record`` on installs without rosbag2 (the PyPI route). Each topic of
``topics`` is subscribed as soon as a publisher of it shows up in the graph (polled), with a QoS
that every publisher's offer satisfies (reliable only if all publishers are reliable, transient
local only if all are, so ``reference_path`` is recorded from its latched history), in raw mode:
the serialized CDR bytes are written unchanged, stamped with the receive time of the node clock
(``use_sim_time:=true`` gives simulated time in lockstep runs). The bag is flushed every
``flush_period_s`` of wall time; SIGINT or SIGTERM drain what has been received and close it
(metadata.yaml written). After SIGKILL, the messages up to the last flush are in the storage
file and :func:`wmr_adp_control.bag_io.recover_bag` rebuilds the bag.
"""
from __future__ import annotations

import bisect
import datetime
import importlib
import signal
import struct
import sys
import time
from typing import Dict, List, Optional

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from wmr_adp_control.bag_io import STORAGES, BagWriter, qos_from_fields
from wmr_adp_control.interfaces import DEFAULT_RECORD_TOPICS, TOPICS

__all__ = ["Recorder", "main", "subscription_qos"]


class ParameterError(ValueError):
    """An invalid recorder parameter (the message names it)."""


def _clock_ns(data: bytes) -> int:
    """Time of a serialized rosgraph_msgs/Clock (CDR: 4-byte encapsulation, int32, uint32)."""
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def _message_class(msgtype: str):
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def subscription_qos(infos, depth: int) -> QoSProfile:
    """A QoS that every offered QoS in ``infos`` (TopicEndpointInfo) is compatible with."""
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _offered(info):
    q = info.qos_profile
    return qos_from_fields(int(q.history), int(q.depth), int(q.reliability), int(q.durability),
                           q.deadline.nanoseconds, q.lifespan.nanoseconds, int(q.liveliness),
                           q.liveliness_lease_duration.nanoseconds,
                           q.avoid_ros_namespace_conventions)


class _TopicState:
    __slots__ = ("name", "sub", "publishers", "last_seq", "gaps", "record", "msgtype", "qos")

    def __init__(self, name: str, record: bool = True, msgtype: Optional[str] = None) -> None:
        self.name = name
        self.record = record
        self.msgtype = msgtype
        self.qos: Optional[QoSProfile] = None
        self.sub = None
        self.publishers = 0
        self.last_seq = 0
        self.gaps = 0


class Recorder(Node):
    """The recorder node; :meth:`close` finishes the bag."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        p = self._declare_parameters()
        self.storage_id: str = p["storage"]
        self.output: str = p["output"] or datetime.datetime.now().strftime(
            "rosbag2_%Y_%m_%d-%H_%M_%S")
        self.depth: int = p["queue_depth"]
        try:
            self.writer = BagWriter(self.output, self.storage_id)
        except Exception as exc:  # noqa: BLE001 - report any failure to open as a parameter error
            raise ParameterError(f"output: cannot create bag {self.output!r}: {exc}") from exc
        self.topics: Dict[str, _TopicState] = {}
        for t in p["topics"]:
            name = self.resolve_topic_name(t)
            self.topics.setdefault(name, _TopicState(name, msgtype=self._known_type(name)))
        self.lost = 0
        self.messages_received = 0
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._clock_topic = self.resolve_topic_name("/clock")
        self._clock_sub = None
        self._clock_recv: List[int] = []
        self._clock_sim: List[int] = []
        self._latest_sim = 0
        self._pumped_at = 0
        # /clock is subscribed for the time stamps in simulated time even when not recorded.
        self._clock_ts = self.topics.get(self._clock_topic)
        if self._sim_time and self._clock_ts is None:
            self.topics[self._clock_topic] = _TopicState(self._clock_topic, record=False,
                                                         msgtype="rosgraph_msgs/msg/Clock")
        self._last_activity = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discover()
        self.create_timer(p["discovery_period_s"], self._discover, clock=steady)
        self.create_timer(p["flush_period_s"], self._flush, clock=steady)
        self.get_logger().info(
            f"recording {sum(t.record for t in self.topics.values())} topics to {self.output} ({self.storage_id}), "
            f"flush every {p['flush_period_s']} s")

    # -- parameters ------------------------------------------------------------------------

    def _declare_parameters(self) -> dict:
        def desc(text, **kw):
            return ParameterDescriptor(description=text, read_only=True, **kw)

        specs = [
            ("topics", list(DEFAULT_RECORD_TOPICS),
             desc("topics to record (relative names resolve in the recorder's namespace)")),
            ("output", "", desc("bag directory to create (must not exist); '' = "
                                "rosbag2_<date>-<time> in the working directory")),
            ("storage", "sqlite3", desc("storage plugin: " + " or ".join(STORAGES),
                                        additional_constraints="one of " + ", ".join(STORAGES))),
            ("flush_period_s", 1.0, desc(
                "wall-clock period of the flush to disk [s]: what a SIGKILL can lose",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)])),
            ("discovery_period_s", 0.2, desc(
                "wall-clock period of the graph poll for late topics [s]",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)])),
            ("queue_depth", 2000, desc(
                "subscription history depth per topic (messages buffered while the writer is busy)",
                integer_range=[IntegerRange(from_value=1, to_value=1000000, step=1)])),
        ]
        values = {}
        for name, default, d in specs:
            try:
                values[name] = self.declare_parameter(name, default, d).value
            except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds
                raise ParameterError(f"{name}: {exc}") from exc
        if values["storage"] not in STORAGES:
            raise ParameterError(f"storage: must be one of {', '.join(STORAGES)}, "
                                 f"got {values['storage']!r}")
        if not isinstance(values["topics"], (list, tuple)) or not values["topics"] or not all(
                isinstance(t, str) and t for t in values["topics"]):
            raise ParameterError(f"topics: expected a non-empty list of topic names, "
                                 f"got {values['topics']!r}")
        return values

    # -- discovery and subscriptions ---------------------------------------------------------
    #
    # A topic is subscribed as soon as its type is known: from interfaces.TOPICS for this
    # package's topics (at start-up, so that nothing published after the recorder started is
    # missed) or from the graph (any endpoint). The first QoS is reliable and volatile
    # (transient local for reference_path); once publishers are seen it is adapted to what all
    # of them offer, and re-created if it has to change (its queue is drained first).

    def _known_type(self, name: str) -> Optional[str]:
        rel = name.strip("/")
        for topic, msgtype in TOPICS.items():
            if rel == topic or rel.endswith("/" + topic):
                return msgtype
        return None

    def _discover(self) -> None:
        graph = None
        for ts in list(self.topics.values()):
            if ts.msgtype is None:
                graph = dict(self.get_topic_names_and_types()) if graph is None else graph
                types = graph.get(ts.name)
                if not types:
                    continue
                if len(types) > 1:
                    self.get_logger().warn(f"{ts.name} has several types {types}; "
                                           f"recording {types[0]}")
                ts.msgtype = types[0]
            infos = [i for i in self.get_publishers_info_by_topic(ts.name)
                     if i.topic_type == ts.msgtype]
            ts.publishers = len(infos)
            if infos and ts.record and not self.writer.has_topic(ts.name):
                if not self._add_connection(ts, infos):
                    continue
            if infos:
                qos = subscription_qos(infos, self.depth)
            elif ts.sub is None:
                qos = QoSProfile(depth=self.depth, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL
                                 if ts.name.endswith("reference_path")
                                 else DurabilityPolicy.VOLATILE)
            else:
                continue
            if ts.sub is not None and (ts.qos.reliability, ts.qos.durability) == (
                    qos.reliability, qos.durability):
                continue
            self._resubscribe(ts, qos)

    def _add_connection(self, ts: _TopicState, infos=None) -> bool:
        """Register the topic in the bag with the publishers' offered QoS (first message)."""
        if infos is None:
            infos = [i for i in self.get_publishers_info_by_topic(ts.name)
                     if i.topic_type == ts.msgtype]
        try:
            self.writer.add_topic(ts.name, ts.msgtype, [_offered(i) for i in infos],
                                  rihs01=str(infos[0].topic_type_hash) if infos else None)
        except Exception as exc:  # noqa: BLE001 - a topic we cannot record is skipped
            self.get_logger().error(f"not recording {ts.name} ({ts.msgtype}): {exc}")
            if ts.sub is not None:
                self.destroy_subscription(ts.sub)
            del self.topics[ts.name]
            return False
        self.get_logger().info(f"recording {ts.name} [{ts.msgtype}]")
        return True

    def _resubscribe(self, ts: _TopicState, qos: QoSProfile) -> None:
        try:
            cls = _message_class(ts.msgtype)
        except Exception as exc:  # noqa: BLE001 - message package not installed
            self.get_logger().error(f"not recording {ts.name} ({ts.msgtype}): {exc}")
            del self.topics[ts.name]
            return
        old = ts.sub
        if old is not None:
            self._drain(ts)
        if ts.record:
            ts.sub = self._subscribe(ts, cls, qos)
        else:
            ts.sub = self._subscribe_clock_only(cls, qos)
        ts.qos = qos
        if old is not None:
            self.destroy_subscription(old)
            self.get_logger().info(
                f"{ts.name}: subscription adapted to the publishers' QoS "
                f"({qos.reliability.name.lower()}, {qos.durability.name.lower()})")

    def _drain(self, ts: _TopicState) -> None:
        if ts.name == self._clock_topic:
            self._pump_clock()
        elif ts.sub is not None:
            ts.sub.callback(None, None)

    def _subscribe(self, ts: _TopicState, cls, qos: QoSProfile):
        writer, stamp = self.writer, self._stamp
        name = ts.name
        is_clock = name == self._clock_topic
        holder: List = []

        def on_message(data, info) -> None:
            if not writer.has_topic(name) and not self._add_connection(ts):
                return
            n = 0
            if data is not None:
                writer.write(name, stamp(data, info, is_clock), data)
                n = 1
                self._sequence(ts, info)
            # Drain the backlog in one go: cheaper than one executor round per message.
            sub = holder[0]
            with sub.handle:
                while True:
                    got = sub.handle.take_message(sub.msg_type, True)
                    if got is None:
                        break
                    writer.write(name, stamp(got[0], got[1], is_clock), got[0])
                    self._sequence(ts, got[1])
                    n += 1
            self.messages_received += n
            self._last_activity = time.monotonic()

        def on_lost(event) -> None:
            self.lost += event.total_count_change
            self.get_logger().warn(f"{name}: {event.total_count_change} message(s) lost "
                                   f"(total {self.lost})")

        def on_incompatible(event) -> None:
            self.get_logger().warn(f"{name}: a publisher offers an incompatible QoS "
                                   f"(policy {event.last_policy_kind}); its messages are missed")

        sub = self.create_subscription(
            cls, name, on_message, qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost,
                                                       incompatible_qos=on_incompatible))
        holder.append(sub)
        if is_clock:
            self._clock_sub = sub
        return sub

    def _subscribe_clock_only(self, cls, qos: QoSProfile):
        # /clock not recorded, but needed for the stamps in simulated time.
        def on_clock(data, info) -> None:
            self._stamp(data, info, True)
            self._pump_clock()

        sub = self.create_subscription(cls, self._clock_topic, on_clock, qos, raw=True)
        self._clock_sub = sub
        return sub

    # -- receive time ------------------------------------------------------------------------
    #
    # The receive time is the middleware's reception stamp of the message (system time), not
    # the time the executor gets round to it, so a backlog does not smear the stamps. With
    # use_sim_time the node clock is simulated time: a message is stamped with the /clock value
    # that was current when it was received (the /clock messages are kept with their own
    # reception stamps and taken before any other message, so none is missed).

    def _stamp(self, data: bytes, info, is_clock: bool) -> int:
        recv = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        if not self._sim_time:
            return recv or self.get_clock().now().nanoseconds
        if is_clock:
            sim = _clock_ns(data)
            if recv and (not self._clock_recv or recv >= self._clock_recv[-1]):
                self._clock_recv.append(recv)
                self._clock_sim.append(sim)
                if len(self._clock_recv) > 200000:
                    del self._clock_recv[:100000], self._clock_sim[:100000]
            self._latest_sim = sim
            return sim
        if recv >= self._pumped_at:
            self._pump_clock()  # /clock messages received since the last pump come first
        if recv and self._clock_recv:
            i = bisect.bisect_right(self._clock_recv, recv) - 1
            return self._clock_sim[i] if i >= 0 else 0
        return self._latest_sim

    def _pump_clock(self) -> None:
        sub = self._clock_sub
        if sub is None:
            return
        self._pumped_at = time.time_ns()  # the clock of the middleware's reception stamps
        n = 0
        with sub.handle:
            while True:
                got = sub.handle.take_message(sub.msg_type, True)
                if got is None:
                    break
                data, info = got
                if self._clock_ts is not None and (
                        self.writer.has_topic(self._clock_topic)
                        or (self._clock_topic in self.topics
                            and self._add_connection(self._clock_ts))):
                    self.writer.write(self._clock_topic, self._stamp(data, info, True), data)
                    self._sequence(self._clock_ts, info)
                else:
                    self._stamp(data, info, True)
                n += 1
        self.messages_received += n

    @staticmethod
    def _sequence(ts: _TopicState, info) -> None:
        # Gaps in the publisher's sequence numbers are messages the middleware dropped
        # (only meaningful with a single publisher on the topic).
        if ts.publishers != 1 or not isinstance(info, dict):
            return
        seq = info.get("publication_sequence_number", 0)
        if seq and ts.last_seq and seq > ts.last_seq + 1:
            ts.gaps += seq - ts.last_seq - 1
        if seq:
            ts.last_seq = seq

    # -- storage ---------------------------------------------------------------------------

    def _flush(self) -> None:
        self.writer.flush()
        # Debug level: tests read it to know what a SIGKILL cannot lose.
        self.get_logger().debug(f"flushed: {self.writer.message_count} messages on disk")

    @property
    def gaps(self) -> int:
        return sum(t.gaps for t in self.topics.values())

    def idle_for(self) -> float:
        return time.monotonic() - self._last_activity

    def close(self) -> None:
        """Close the bag (metadata.yaml written) and log what it holds."""
        if self.writer.closed:
            return
        self.writer.close()
        counts = self.writer.counts
        missing = sorted(t for t, s in self.topics.items() if s.sub is None and s.record)
        self.get_logger().info(
            f"closed {self.output}: {self.writer.message_count} messages "
            f"({', '.join(f'{k} {v}' for k, v in counts.items()) or 'none'}); "
            f"dropped by the middleware: {self.gaps} (sequence gaps), {self.lost} (lost events)"
            + (f"; never published: {', '.join(missing)}" if missing else ""))


_stop_requests = 0


def _request_stop(signum, _frame) -> None:
    global _stop_requests
    _stop_requests += 1


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``recorder``: spin until SIGINT/SIGTERM, drain, close the bag."""
    # Own signal handling: the context must stay valid after the signal so that the messages
    # still queued can be taken and the bag closed.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    node: Optional[Recorder] = None
    rc = 0
    try:
        try:
            node = Recorder()
        except ParameterError as exc:
            print(f"recorder: invalid parameter {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not _stop_requests:
            executor.spin_once(timeout_sec=0.1)
        # Drain: take what is still queued or in flight until the topics are quiet for 0.3 s
        # (bounded: 5 s, or a second signal).
        first = _stop_requests
        deadline = time.monotonic() + 5.0
        node._last_activity = time.monotonic()
        while (_stop_requests == first and time.monotonic() < deadline
               and node.idle_for() < 0.3):
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - the bag must still be closed
        print(f"recorder: {type(exc).__name__}: {exc}", file=sys.stderr)
        rc = 1
    finally:
        if node is not None:
            try:
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
