"""
Writing a rosbag2 (metadata version 9, sqlite3 or mcap) with crash-safe flushes.

:class:`BagWriter` produces what ``ros2 bag info`` / ``ros2 bag play`` on Jazzy accept: the
Jazzy type names, message definitions and RIHS01 type hashes, and the publishers' offered QoS
profiles of every topic. ``rosbags`` commits the sqlite3 database and writes metadata.yaml
only when the bag is closed, so :meth:`BagWriter.flush`

- sqlite3: switches the database to write-ahead logging and commits at every flush; a killed
  process leaves every row committed up to the last flush and no metadata.yaml;
- mcap: closes the pending chunk and flushes the file; a killed process leaves the complete
  chunks up to the last flush, no summary, no footer and no metadata.yaml.

:func:`wmr_adp_control.bag.recovery.recover_bag` completes such a bag. No rclpy import.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, Optional, Sequence

from ament_index_python.packages import get_package_share_directory
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg

from wmr_adp_control.bag.storage import jazzy_typestore, METADATA_VERSION, PathLike, STORAGES
from wmr_sim.timebase import NS_PER_S

__all__ = ['BagWriter', 'qos_from_fields']

_INFINITE_NS = 2**63 - 1


def _qos_time(ns: int) -> QosTime:
    ns = int(ns)
    if ns < 0 or ns >= _INFINITE_NS:
        ns = _INFINITE_NS
    return QosTime(ns // NS_PER_S, ns % NS_PER_S)


def qos_from_fields(history: int, depth: int, reliability: int, durability: int,
                    deadline_ns: int = _INFINITE_NS, lifespan_ns: int = _INFINITE_NS,
                    liveliness: int = 1, liveliness_lease_duration_ns: int = _INFINITE_NS,
                    avoid_ros_namespace_conventions: bool = False) -> Qos:
    """
    Build a rosbags ``Qos`` from the integer policy values of rmw (= rclpy's enum values).

    Durations in nanoseconds; infinite (rmw's ``RMW_DURATION_INFINITE``) is written as
    ``sec: 9223372036, nsec: 854775807`` like rosbag2 does.
    """
    def enum(cls, value, unknown):
        try:
            return cls(int(value))
        except ValueError:
            return unknown

    return Qos(enum(QosHistory, history, QosHistory.UNKNOWN), int(depth),
               enum(QosReliability, reliability, QosReliability.UNKNOWN),
               enum(QosDurability, durability, QosDurability.UNKNOWN),
               _qos_time(deadline_ns), _qos_time(lifespan_ns),
               enum(QosLiveliness, liveliness, QosLiveliness.UNKNOWN),
               _qos_time(liveliness_lease_duration_ns), bool(avoid_ros_namespace_conventions))


def _ensure_type(typestore, msgtype: str, _seen: Optional[set] = None) -> None:
    """Register ``msgtype`` (and the types it uses) from its installed ``.msg`` if unknown."""
    if msgtype in typestore.fielddefs:
        return
    _seen = set() if _seen is None else _seen
    if msgtype in _seen:
        return
    _seen.add(msgtype)
    pkg, _, name = msgtype.split('/')
    try:
        text = (Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg').read_text()
    except Exception as exc:  # noqa: BLE001 - any lookup failure means: type unknown
        raise KeyError(f'message type {msgtype!r} is neither in the Jazzy typestore nor '
                       f'installed ({exc})') from None
    types = get_types_from_msg(text, msgtype)
    typestore.register(types)
    for fields in types.values():
        for _fname, desc in fields[1]:
            for sub in _nested_names(desc):
                _ensure_type(typestore, sub, _seen)


def _nested_names(desc) -> Iterable[str]:
    # rosbags field descriptors: (Nodetype.NAME, 'pkg/msg/T') or (Nodetype.ARRAY/SEQUENCE, (sub,
    # n))
    kind, rest = desc
    if isinstance(rest, str) and rest.count('/') == 2:
        yield rest
    elif isinstance(rest, tuple) and rest:
        yield from _nested_names(rest[0])


@dataclass
class _Topic:
    connection: Any
    count: int = 0


class BagWriter:
    """
    A rosbag2 (version 9) being written, with periodic :meth:`flush` for crash safety.

    Parameters
    ----------
    path : directory of the bag (must not exist).
    storage : ``'sqlite3'`` or ``'mcap'``.

    """

    def __init__(self, path: PathLike, storage: str = 'sqlite3') -> None:
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self.storage = storage
        self.typestore = jazzy_typestore()
        plugin = StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP
        self._writer = Writer(self.path, version=METADATA_VERSION, storage_plugin=plugin)
        self._writer.open()
        if storage == 'sqlite3':
            conn = self._writer.storage.conn
            conn.execute('PRAGMA journal_mode=WAL')
            conn.execute('PRAGMA synchronous=NORMAL')
        self._topics: Dict[str, _Topic] = {}
        self._unflushed = 0
        self.closed = False

    # -- writing -------------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  rihs01: Optional[str] = None) -> None:
        """
        Register a topic.

        ``rihs01`` (the publisher's type hash) is checked against the typestore's; a mismatch
        raises ValueError (the definition would not fit the data).
        """
        if topic in self._topics:
            raise ValueError(f'topic {topic!r} already added')
        _ensure_type(self.typestore, msgtype)
        own = self.typestore.hash_rihs01(msgtype)
        if rihs01 and rihs01 != own:
            raise ValueError(f'{topic}: publisher type hash {rihs01} of {msgtype} differs from '
                             f"the Jazzy definition's {own}")
        conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                           serialization_format='cdr',
                                           offered_qos_profiles=list(offered_qos))
        self._topics[topic] = _Topic(conn)

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Write one serialized (CDR) message received at ``t_ns`` [ns]."""
        tp = self._topics[topic]
        self._writer.write(tp.connection, int(t_ns), data)
        tp.count += 1
        self._unflushed += 1

    @property
    def counts(self) -> Dict[str, int]:
        return {k: v.count for k, v in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(v.count for v in self._topics.values())

    def flush(self) -> int:
        """Make everything written so far survive a crash. Returns the messages flushed."""
        if self.closed:
            return 0
        n, self._unflushed = self._unflushed, 0
        st = self._writer.storage
        if self.storage == 'sqlite3':
            st.conn.commit()
        else:
            if st.chunk.msgs:
                st.close_chunk()
            st.bio.flush()
        return n

    def close(self) -> None:
        """Finish the bag: storage closed, metadata.yaml written (idempotent)."""
        if self.closed:
            return
        self.closed = True
        if self.storage == 'sqlite3':
            conn = self._writer.storage.conn
            conn.commit()
            # Back to a self-contained database file (no -wal/-shm), as rosbag2 leaves it.
            conn.execute('PRAGMA journal_mode=DELETE')
        self._writer.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
