"""
``recorder``: a rosbag2 writer node (sqlite3 or mcap, metadata version 9) in pure Python.

It stands in for ``ros2 bag record`` on installs without rosbag2 (the PyPI route); DESIGN 8.7
states what it records and how: raw subscriptions with the QoS the publishers offer, stamps at
the middleware's reception time (mapped onto ``/clock`` with ``use_sim_time``), a flush every
``flush_period_s`` (after SIGKILL :func:`wmr_adp_control.bag.recovery.recover_bag` rebuilds
the bag), and on SIGINT or SIGTERM a drain of the queues before the bag is closed. Its
parameters are read-only; it offers no parameter services.
"""
from __future__ import annotations

import datetime
import signal
import sys
import time
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from wmr_adp_control.bag.clock_map import clock_ns_of_cdr, ClockMap
from wmr_adp_control.bag.storage import STORAGES
from wmr_adp_control.bag.writer import BagWriter
from wmr_adp_control.interfaces import (DEFAULT_RECORD_TOPICS, RECORDER_NODE, REFERENCE_PATH_TOPIC,
                                        TOPICS)
from wmr_adp_control.ros.recorder_topics import (message_class, offered_qos, RecordedTopic,
                                                 subscription_qos)
from wmr_sim.interfaces import CLOCK_TOPIC
from wmr_sim.paramspec import ConfigError, ParamSpec
from wmr_sim.ros.params import declare_specs

__all__ = ['Recorder', 'RECORDER_SPECS', 'main']

CLOCK_TYPE = TOPICS[CLOCK_TOPIC.lstrip('/')]

RECORDER_SPECS = (
    ParamSpec('topics', list(DEFAULT_RECORD_TOPICS),
              "topics to record (relative names resolve in the recorder's namespace)"),
    ParamSpec('output', '', "bag directory to create (must not exist); '' = "
              'rosbag2_<date>-<time> in the working directory'),
    ParamSpec('storage', 'mcap', 'storage plugin (mcap: the rosbag2 default since Iron)',
              choices=STORAGES),
    ParamSpec('flush_period_s', 1.0,
              'wall-clock period of the flush to disk [s]: what a SIGKILL can lose', 0.01, 3600.0),
    ParamSpec('discovery_period_s', 0.2,
              'wall-clock period of the graph poll for late topics and publishers [s]',
              0.01, 60.0),
    ParamSpec('queue_depth', 2000,
              'subscription history depth per topic (messages buffered while the writer is busy)',
              1, 1000000),
)


class Recorder(Node):
    """The recorder node: :meth:`spin_once` records, :meth:`close` finishes the bag."""

    def __init__(self, **kwargs) -> None:
        super().__init__(RECORDER_NODE, start_parameter_services=False, **kwargs)
        p = declare_specs(self, RECORDER_SPECS, 'recorder', read_only=lambda s: True)
        self.storage_id: str = p['storage']
        self.output: str = p['output'] or datetime.datetime.now().strftime(
            'rosbag2_%Y_%m_%d-%H_%M_%S')
        self.depth: int = p['queue_depth']
        self.flush_period = p['flush_period_s']
        self.discovery_period = p['discovery_period_s']
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_topic = self.resolve_topic_name(CLOCK_TOPIC)
        try:
            self.writer = BagWriter(self.output, self.storage_id)
        except Exception as exc:  # noqa: BLE001 - report any failure to open as a parameter error
            raise ConfigError(f'recorder.output: cannot create bag {self.output!r}: '
                              f'{exc}') from exc
        self.topics: Dict[str, RecordedTopic] = {}
        for t in p['topics']:
            name = self.resolve_topic_name(t)
            if name not in self.topics:
                self.topics[name] = RecordedTopic(name, self._known_type(name), True,
                                                  name == self._clock_topic)
        if self._sim_time and self._clock_topic not in self.topics:
            # Not recorded, but needed for the stamps in simulated time.
            self.topics[self._clock_topic] = RecordedTopic(self._clock_topic, CLOCK_TYPE, False,
                                                           True)
        self._clock_ts: Optional[RecordedTopic] = self.topics.get(self._clock_topic)
        self._clock_map = ClockMap()           # sim time: /clock samples and unstamped messages
        self.messages = 0
        self._last_activity = time.monotonic()
        self._wait_set = None
        self._wait_subs: List[RecordedTopic] = []
        now = time.monotonic()
        self._next_flush = now + self.flush_period
        self._next_discovery = now
        self._discover()
        self.get_logger().info(
            f'recording {sum(t.record for t in self.topics.values())} topics to {self.output} '
            f'({self.storage_id}), flush every {self.flush_period} s'
            + (', stamps in simulated time (/clock)' if self._sim_time else ''))

    # -- parameters ------------------------------------------------------------------------

    # -- discovery and subscriptions ---------------------------------------------------------

    @staticmethod
    def _known_type(name: str) -> Optional[str]:
        rel = name.strip('/')
        for topic, msgtype in TOPICS.items():
            if rel == topic or rel.endswith('/' + topic):
                return msgtype
        return None

    def _discover(self) -> None:
        """Subscribe to topics whose type became known; adapt the QoS to the publishers."""
        graph = None
        for ts in list(self.topics.values()):
            if ts.sub is not None and not ts.matched and ts.sub.get_publisher_count() > 0:
                # Logged once per topic: the demo starts the last node once the others' topics
                # are all matched, so that nothing they publish is missed.
                ts.matched = True
                self.get_logger().info(f'matched a publisher on {ts.name}')
            if ts.msgtype is None:
                graph = dict(self.get_topic_names_and_types()) if graph is None else graph
                types = graph.get(ts.name)
                if not types:
                    continue
                if len(types) > 1:
                    self.get_logger().warn(f'{ts.name} has several types {types}; '
                                           f'recording {types[0]}')
                ts.msgtype = types[0]
            infos = [i for i in self.get_publishers_info_by_topic(ts.name)
                     if i.topic_type == ts.msgtype]
            ts.publishers = len(infos)
            if infos and ts.record and not self.writer.has_topic(ts.name):
                if not self._register(ts, infos):
                    continue
            if infos:
                qos = subscription_qos(infos, self.depth)
            elif ts.sub is None:
                qos = QoSProfile(depth=self.depth, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL
                                 if ts.name.endswith(REFERENCE_PATH_TOPIC)
                                 else DurabilityPolicy.VOLATILE)
            else:
                continue
            if ts.sub is None or (ts.qos.reliability, ts.qos.durability) != (
                    qos.reliability, qos.durability):
                self._subscribe(ts, qos)

    def _drop(self, ts: RecordedTopic, why: str) -> None:
        self.get_logger().error(f'not recording {ts.name} ({ts.msgtype}): {why}')
        if ts.sub is not None:
            self.destroy_subscription(ts.sub)
        del self.topics[ts.name]
        if ts is self._clock_ts:
            self._clock_ts = None
        self._wait_set = None

    def _register(self, ts: RecordedTopic, infos=None) -> bool:
        """
        Add the topic to the bag with the publishers' offered QoS.

        At the latest on its first message.
        """
        if infos is None:
            infos = [i for i in self.get_publishers_info_by_topic(ts.name)
                     if i.topic_type == ts.msgtype]
        try:
            self.writer.add_topic(ts.name, ts.msgtype, [offered_qos(i) for i in infos],
                                  rihs01=str(infos[0].topic_type_hash) if infos else None)
        except Exception as exc:  # noqa: BLE001 - a topic we cannot record is skipped
            self._drop(ts, str(exc))
            return False
        self.get_logger().info(f'recording {ts.name} [{ts.msgtype}]')
        return True

    def _subscribe(self, ts: RecordedTopic, qos: QoSProfile) -> None:
        try:
            cls = message_class(ts.msgtype)
        except Exception as exc:  # noqa: BLE001 - message package not installed
            self._drop(ts, f'cannot import the message type ({exc})')
            return
        old = ts.sub
        if old is not None:
            self._take_all(ts)                 # nothing queued in the old one is lost
        # The callback is never called: the wait loop takes the messages itself.
        ts.sub = self.create_subscription(cls, ts.name, _no_callback, qos, raw=True)
        ts.qos = qos
        self._wait_set = None
        if old is not None:
            self.destroy_subscription(old)
            self.get_logger().info(
                f"{ts.name}: subscription adapted to the publishers' QoS "
                f'({qos.reliability.name.lower()}, {qos.durability.name.lower()})')

    # -- the wait loop -----------------------------------------------------------------------

    def spin_once(self, timeout_s: float = 0.1) -> int:
        """
        Record what comes within ``timeout_s``; return the number of messages recorded.

        Waits up to ``timeout_s`` for messages, records all that are queued and runs the flush
        and discovery timers.
        """
        now = time.monotonic()
        timeout = max(0.0, min(timeout_s, self._next_flush - now, self._next_discovery - now,
                               0.02 if self._clock_map.pending else timeout_s))
        if self._wait_set is None:
            self._wait_subs = [t for t in self.topics.values() if t.sub is not None]
            self._wait_set = _rclpy.WaitSet(len(self._wait_subs), 0, 0, 0, 0, 0,
                                            self.context.handle)
        ws = self._wait_set
        ws.clear_entities()
        for ts in self._wait_subs:
            ws.add_subscription(ts.sub.handle)
        ws.wait(int(timeout * 1e9))
        ready = ws.get_ready_entities('subscription')
        n = 0
        if ready:
            n += self._pump_clock()            # /clock first: the stamps of the others need it
            for ts in self._wait_subs:
                if not ts.is_clock and ts.sub is not None and ts.sub.handle.pointer in ready:
                    n += self._take_all(ts)
        if n:
            self.messages += n
            self._last_activity = time.monotonic()
        self._write_pending()
        now = time.monotonic()
        if now >= self._next_flush:
            self._next_flush = now + self.flush_period
            self.writer.flush()
            # Debug level: tests read it to know what a SIGKILL cannot lose.
            self.get_logger().debug(f'flushed: {self.writer.message_count} messages on disk')
        if now >= self._next_discovery:
            self._next_discovery = now + self.discovery_period
            self._discover()
        return n

    def _take_all(self, ts: RecordedTopic) -> int:
        if ts.is_clock:
            return self._pump_clock()
        sub = ts.sub
        n = 0
        with sub.handle:
            take, mt = sub.handle.take_message, sub.msg_type
            got = take(mt, True)
            if got is None:
                return 0
            if not self.writer.has_topic(ts.name) and not self._register(ts):
                return 0
            if self._sim_time:
                hold = self._clock_map.hold
                while got is not None:
                    hold(ts, got[1].get('received_timestamp', 0), got)
                    n += 1
                    got = take(mt, True)
            else:
                write, name, now = self.writer.write, ts.name, self.get_clock().now
                while got is not None:
                    data, info = got
                    write(name, info.get('received_timestamp', 0) or now().nanoseconds, data)
                    self._sequence(ts, info)
                    n += 1
                    got = take(mt, True)
        return n

    def _write_pending(self, everything: bool = False) -> None:
        """Sim time: write the held messages whose /clock is known (all with ``everything``)."""
        if not self._clock_map.pending:
            return
        self._pump_clock()
        self._clock_map.release(time.time_ns(), self._write_stamped, everything)

    def _write_stamped(self, ts: RecordedTopic, stamp: int, got) -> None:
        data, info = got
        if ts.name in self.topics:
            self.writer.write(ts.name, stamp, data)
            self._sequence(ts, info)

    def _pump_clock(self) -> int:
        ts = self._clock_ts
        if ts is None or ts.sub is None:
            return 0
        sub = ts.sub
        n = 0
        with sub.handle:
            take, mt = sub.handle.take_message, sub.msg_type
            got = take(mt, True)
            while got is not None:
                data, info = got
                sim = clock_ns_of_cdr(data)
                recv = info.get('received_timestamp', 0)
                self._clock_map.add_clock(recv, sim)
                if ts.record and (self.writer.has_topic(ts.name) or self._register(ts)):
                    self.writer.write(ts.name, sim if self._sim_time else
                                      (recv or self.get_clock().now().nanoseconds), data)
                    self._sequence(ts, info)
                    n += 1
                if self._clock_ts is None:     # dropped by _register
                    break
                got = take(mt, True)
        return n

    @staticmethod
    def _sequence(ts: RecordedTopic, info) -> None:
        # Gaps in the publisher's sequence numbers are messages the middleware dropped
        # (only meaningful with a single publisher on the topic).
        if ts.publishers != 1:
            return
        seq = info.get('publication_sequence_number', 0)
        if seq and ts.last_seq and seq > ts.last_seq + 1:
            ts.gaps += seq - ts.last_seq - 1
        if seq:
            ts.last_seq = seq

    # -- shutdown --------------------------------------------------------------------------

    def drain(self, quiet_s: float = 0.3, limit_s: float = 5.0,
              hurry: Callable[[], bool] = lambda: False) -> None:
        """Record what is still queued or in flight until nothing came for ``quiet_s``."""
        end = time.monotonic() + limit_s
        self._last_activity = time.monotonic()
        while (time.monotonic() < end and not hurry()
               and time.monotonic() - self._last_activity < quiet_s):
            self.spin_once(0.05)
        self._write_pending(everything=True)

    @property
    def gaps(self) -> int:
        return sum(t.gaps for t in self.topics.values())

    def close(self) -> None:
        """Close the bag (metadata.yaml written) and log what it holds."""
        if self.writer.closed:
            return
        self._write_pending(everything=True)
        self.writer.close()
        counts = self.writer.counts
        missing = sorted(t for t, s in self.topics.items()
                         if s.record and not self.writer.has_topic(t))
        self.get_logger().info(
            f'closed {self.output}: {self.writer.message_count} messages '
            f"({', '.join(f'{k} {v}' for k, v in counts.items()) or 'none'}); "
            f'dropped by the middleware: {self.gaps} (publisher sequence gaps)'
            + (f"; never published: {', '.join(missing)}" if missing else ''))


def _no_callback(_msg) -> None:  # pragma: no cover - never called
    pass


_stop_requests = 0


def _request_stop(signum, _frame) -> None:
    global _stop_requests
    _stop_requests += 1


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``recorder``: record until SIGINT/SIGTERM, drain, close the bag."""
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
        except ConfigError as exc:
            print(f'recorder: invalid parameter {exc}', file=sys.stderr)
            return 2
        while not _stop_requests:
            node.spin_once(0.1)
        first = _stop_requests
        node.drain(hurry=lambda: _stop_requests != first)   # a second signal: close at once
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - the bag must still be closed
        print(f'recorder: {type(exc).__name__}: {exc}', file=sys.stderr)
        rc = 1
    finally:
        if node is not None:
            try:
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
