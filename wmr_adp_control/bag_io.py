"""rosbag2 writing, reading and crash recovery with the pure-Python ``rosbags`` library.

No rclpy import: the recorder node, the report and the tests share this module.

Writing (:class:`BagWriter`) produces what ``ros2 bag info`` / ``ros2 bag play`` on Jazzy
accept: metadata.yaml version 9, the Jazzy type names, message definitions and RIHS01 type
hashes, and the publishers' offered QoS profiles of every topic.

Crash safety. ``rosbags`` commits the sqlite3 database and writes metadata.yaml only when the
bag is closed. :class:`BagWriter` therefore

- sqlite3: switches the database to write-ahead logging and commits at every :meth:`flush`;
  a killed process leaves every row committed up to the last flush in the ``.db3`` and its
  ``-wal`` file, and no metadata.yaml;
- mcap: closes the pending chunk and flushes the file at every :meth:`flush`; a killed process
  leaves the complete chunks up to the last flush, no summary section, no footer and no
  metadata.yaml.

:func:`recover_bag` makes such a bag complete again (checkpoints the WAL into the database, or
cuts the mcap after its last complete record and appends the data-end record and footer) and
rebuilds metadata.yaml from what the storage holds. :func:`read_bag` calls it when
metadata.yaml is missing. On a ROS install ``ros2 bag reindex`` rebuilds metadata.yaml of a
sqlite3 bag too (after the WAL has been checkpointed).
"""
from __future__ import annotations

import os
import sqlite3
import struct
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

__all__ = ["STORAGES", "BagWriter", "Bag", "read_bag", "recover_bag", "bag_is_complete",
           "qos_from_fields", "jazzy_typestore", "storage_file"]

STORAGES = ("sqlite3", "mcap")
METADATA_VERSION = 9
_INFINITE_NS = 2**63 - 1
_MCAP_MAGIC = b"\x89MCAP0\r\n"

PathLike = Union[str, os.PathLike]

_TYPESTORE = None


def jazzy_typestore():
    """The shared ROS 2 Jazzy typestore (message definitions and hashes of the Jazzy msgs)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def _qos_time(ns: int) -> QosTime:
    ns = int(ns)
    if ns < 0 or ns >= _INFINITE_NS:
        ns = _INFINITE_NS
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_from_fields(history: int, depth: int, reliability: int, durability: int,
                    deadline_ns: int = _INFINITE_NS, lifespan_ns: int = _INFINITE_NS,
                    liveliness: int = 1, liveliness_lease_duration_ns: int = _INFINITE_NS,
                    avoid_ros_namespace_conventions: bool = False) -> Qos:
    """A rosbags ``Qos`` from the integer policy values of rmw (= rclpy's enum values).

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
    pkg, _, name = msgtype.split("/")
    try:
        from ament_index_python.packages import get_package_share_directory
        text = (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text()
    except Exception as exc:  # noqa: BLE001 - any lookup failure means: type unknown
        raise KeyError(f"message type {msgtype!r} is neither in the Jazzy typestore nor "
                       f"installed ({exc})") from None
    types = get_types_from_msg(text, msgtype)
    typestore.register(types)
    for fields in types.values():
        for _fname, desc in fields[1]:
            for sub in _nested_names(desc):
                _ensure_type(typestore, sub, _seen)


def _nested_names(desc) -> Iterable[str]:
    # rosbags field descriptors: (Nodetype.NAME, 'pkg/msg/T') or (Nodetype.ARRAY/SEQUENCE, (sub, n))
    kind, rest = desc
    if isinstance(rest, str) and rest.count("/") == 2:
        yield rest
    elif isinstance(rest, tuple) and rest:
        yield from _nested_names(rest[0])


@dataclass
class _Topic:
    connection: Any
    count: int = 0


class BagWriter:
    """A rosbag2 (version 9) being written, with periodic :meth:`flush` for crash safety.

    Parameters
    ----------
    path : directory of the bag (must not exist).
    storage : ``'sqlite3'`` or ``'mcap'``.
    """

    def __init__(self, path: PathLike, storage: str = "sqlite3") -> None:
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self.storage = storage
        self.typestore = jazzy_typestore()
        plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
        self._writer = Writer(self.path, version=METADATA_VERSION, storage_plugin=plugin)
        self._writer.open()
        if storage == "sqlite3":
            conn = self._writer.storage.conn
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
        self._topics: Dict[str, _Topic] = {}
        self._unflushed = 0
        self.closed = False

    # -- writing -------------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  rihs01: Optional[str] = None) -> None:
        """Register a topic. ``rihs01`` (the publisher's type hash) is checked against the
        typestore's; a mismatch raises ValueError (the definition would not fit the data)."""
        if topic in self._topics:
            raise ValueError(f"topic {topic!r} already added")
        _ensure_type(self.typestore, msgtype)
        own = self.typestore.hash_rihs01(msgtype)
        if rihs01 and rihs01 != own:
            raise ValueError(f"{topic}: publisher type hash {rihs01} of {msgtype} differs from "
                             f"the Jazzy definition's {own}")
        conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                           serialization_format="cdr",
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
        if self.storage == "sqlite3":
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
        if self.storage == "sqlite3":
            conn = self._writer.storage.conn
            conn.commit()
            # Back to a self-contained database file (no -wal/-shm), as rosbag2 leaves it.
            conn.execute("PRAGMA journal_mode=DELETE")
        self._writer.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading ---------------------------------------------------------------------------------

def storage_file(path: PathLike) -> Tuple[str, Path]:
    """``(storage_id, file)`` of the bag directory ``path`` (first .db3 or .mcap in it)."""
    path = Path(path)
    for ext, sid in ((".db3", "sqlite3"), (".mcap", "mcap")):
        files = sorted(path.glob(f"*{ext}"))
        if files:
            return sid, files[0]
    raise FileNotFoundError(f"{path}: no .db3 or .mcap file in the bag directory")


def bag_is_complete(path: PathLike) -> bool:
    """True when the bag directory has its metadata.yaml."""
    return (Path(path) / "metadata.yaml").is_file()


@dataclass
class Bag:
    """Messages of a bag, deserialized: ``messages[topic] = [(t_ns, msg), ...]`` in time order."""

    path: Path
    topics: Dict[str, str]
    messages: Dict[str, List[Tuple[int, Any]]] = field(default_factory=dict)
    recovered: bool = False
    counts: Dict[str, int] = field(default_factory=dict)

    def find(self, suffix: str) -> Optional[str]:
        """The recorded topic whose name ends with ``suffix`` (a namespace may precede it).

        ``suffix`` is matched on whole name components; the shortest match wins.
        """
        suffix = suffix.strip("/")
        hits = [t for t in self.topics if t.strip("/") == suffix or t.endswith("/" + suffix)]
        return min(hits, key=len) if hits else None


def _bag_dir(path: PathLike) -> Path:
    path = Path(path)
    if path.is_file():
        path = path.parent
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such bag directory")
    return path


def read_bag(path: PathLike, topics: Optional[Iterable[str]] = None,
             recover: bool = True) -> Bag:
    """Read and deserialize a rosbag2 (sqlite3 or mcap, any writer).

    Parameters
    ----------
    path : bag directory (or a file in it).
    topics : only these topic names (default all).
    recover : when metadata.yaml is missing (a recorder that was killed), rebuild the bag with
        :func:`recover_bag` first instead of failing.
    """
    from rosbags.highlevel import AnyReader

    path = _bag_dir(path)
    recovered = False
    if not bag_is_complete(path):
        if not recover:
            raise FileNotFoundError(f"{path}: metadata.yaml missing (incomplete bag); "
                                    "read it with recover=True")
        recover_bag(path)
        recovered = True
    wanted = None if topics is None else set(topics)
    bag = Bag(path=path, topics={}, recovered=recovered)
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for c in conns:
            bag.topics[c.topic] = c.msgtype
            bag.messages.setdefault(c.topic, [])
        for c, t, raw in reader.messages(connections=conns):
            bag.messages[c.topic].append((t, reader.deserialize(raw, c.msgtype)))
    bag.counts = {k: len(v) for k, v in bag.messages.items()}
    return bag


# -- recovery --------------------------------------------------------------------------------

def _recover_sqlite(db: Path) -> None:
    # A read-write open replays the committed part of the WAL (or rolls back a hot journal);
    # journal_mode=DELETE then checkpoints everything into the .db3 and removes -wal/-shm.
    conn = sqlite3.connect(str(db))
    try:
        conn.execute("PRAGMA journal_mode=DELETE")
        ok = conn.execute("PRAGMA quick_check").fetchone()[0]
        if ok != "ok":
            raise RuntimeError(f"{db}: database damaged beyond recovery ({ok})")
    finally:
        conn.close()


def _read_record(data, pos: int) -> Optional[Tuple[int, int, int]]:
    """(opcode, body_start, end) of the MCAP record at ``pos``, or None if incomplete."""
    if pos + 9 > len(data):
        return None
    op = data[pos]
    (size,) = struct.unpack_from("<Q", data, pos + 1)
    end = pos + 9 + size
    if end > len(data):
        return None
    return op, pos + 9, end


def _mcap_str(data, pos: int) -> Tuple[str, int]:
    (n,) = struct.unpack_from("<I", data, pos)
    return bytes(data[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


def _chunk_records(data, body: int, end: int) -> Optional[bytes]:
    """The decompressed records of a chunk, or None if the chunk is damaged."""
    from rosbags.rosbag2.storage_mcap import decompress

    try:
        _start, _stop, usize, crc = struct.unpack_from("<QQQI", data, body)
        comp, pos = _mcap_str(data, body + 28)
        (csize,) = struct.unpack_from("<Q", data, pos)
        if pos + 8 + csize != end:
            return None
        return decompress(bytes(data[pos + 8:end]), comp, usize, crc)
    except Exception:  # noqa: BLE001 - any decoding error: the chunk is damaged
        return None


def _salvage_mcap(data):
    """Schemas, channels and messages of every complete record of an MCAP file (any writer)."""
    schemas: Dict[int, Tuple[str, str, str]] = {}
    channels: Dict[int, Tuple[str, int, str, bytes]] = {}
    messages: List[Tuple[int, int, bytes]] = []

    def scan(buf, pos: int, top: bool) -> None:
        while True:
            rec = _read_record(buf, pos)
            if rec is None:
                return
            op, body, end = rec
            if op == 0x03:                                   # Schema
                (sid,) = struct.unpack_from("<H", buf, body)
                name, q = _mcap_str(buf, body + 2)
                enc, q = _mcap_str(buf, q)
                (n,) = struct.unpack_from("<I", buf, q)
                schemas[sid] = (name, enc, bytes(buf[q + 4:q + 4 + n]).decode())
            elif op == 0x04:                                 # Channel
                cid, sid = struct.unpack_from("<HH", buf, body)
                topic, q = _mcap_str(buf, body + 4)
                enc, q = _mcap_str(buf, q)
                (n,) = struct.unpack_from("<I", buf, q)
                channels[cid] = (topic, sid, enc, bytes(buf[q + 4:q + 4 + n]))
            elif op == 0x05:                                 # Message
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", buf, body)
                messages.append((log_time, cid, bytes(buf[body + 22:end])))
            elif op == 0x06 and top:                         # Chunk
                inner = _chunk_records(buf, body, end)
                if inner is None:
                    return                                   # torn by the kill: stop here
                scan(inner, 0, False)
            elif op in (0x0F, 0x02) and top:                 # DataEnd / Footer
                return
            pos = end

    if not bytes(data[:8]) == _MCAP_MAGIC:
        raise RuntimeError("not an MCAP file")
    scan(data, 8, True)
    return schemas, channels, messages


def _type_hash(msgtype: str, encoding: str, msgdef: str) -> str:
    """RIHS01 hash of a message definition as stored in a bag ('' if it cannot be parsed)."""
    from rosbags.typesys import get_types_from_idl

    try:
        store = get_typestore(Stores.EMPTY)
        if encoding == "ros2msg":
            store.register(get_types_from_msg(msgdef, msgtype))
        else:
            sep = "=" * 80 + "\n"
            for part in (msgdef.split(sep)[1:] if msgdef.startswith(sep) else [msgdef]):
                store.register(get_types_from_idl(part.split("\n", 1)[1]
                                                  if part.startswith("IDL: ") else part))
        return store.hash_rihs01(msgtype)
    except Exception:  # noqa: BLE001 - fall back to the Jazzy definition
        try:
            return jazzy_typestore().hash_rihs01(msgtype)
        except Exception:  # noqa: BLE001
            return ""


def _recover_mcap(path: Path, fpath: Path) -> bool:
    """Rewrite a killed writer's MCAP as a complete bag (messages in time order, indexed,
    metadata.yaml). Returns False when the file already has its footer (nothing to do)."""
    from rosbags.rosbag2.storage_mcap import get_qos

    data = fpath.read_bytes()
    if len(data) >= 8 + 37 and data.endswith(_MCAP_MAGIC) and data[-37] == 0x02:
        return False
    schemas, channels, messages = _salvage_mcap(memoryview(data))
    del data
    tmp_root = path / ".recovering"
    if tmp_root.exists():
        import shutil

        shutil.rmtree(tmp_root)
    tmp_root.mkdir()
    target = tmp_root / path.name
    w = Writer(target, version=METADATA_VERSION, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns = {}
    for cid, (topic, sid, enc, meta) in sorted(channels.items()):
        if sid not in schemas:
            continue
        name, senc, msgdef = schemas[sid]
        digest = _type_hash(name, senc, msgdef)
        if not digest:
            continue
        conns[cid] = w.add_connection(topic, name, msgdef=msgdef, rihs01=digest,
                                      serialization_format=enc,
                                      offered_qos_profiles=get_qos(meta))
    messages.sort(key=lambda m: m[0])
    for log_time, cid, payload in messages:
        if cid in conns:
            w.write(conns[cid], log_time, payload)
    w.set_custom_data("recovered_by", "wmr_adp_control.bag_io.recover_bag")
    w.close()
    new_file = target / f"{path.name}.mcap"
    new_file.replace(path / new_file.name)
    if fpath.name != new_file.name:
        fpath.unlink()
    (target / "metadata.yaml").replace(path / "metadata.yaml")
    target.rmdir()
    tmp_root.rmdir()
    return True


def _digest(typestore, conn) -> str:
    if conn.digest:
        return conn.digest
    try:
        return typestore.hash_rihs01(conn.msgtype)
    except Exception:  # noqa: BLE001 - unknown type: leave the hash empty
        return ""


def recover_bag(path: PathLike) -> Dict[str, Any]:
    """Rebuild an incomplete bag (recorder killed) in place.

    Returns a summary ``{'storage', 'file', 'message_count', 'topics': {topic: count}}``.
    Messages up to the recorder's last flush are kept; anything after it is dropped.
    A bag that has its metadata.yaml is left untouched.
    """
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader
    from ruamel.yaml import YAML

    path = _bag_dir(path)
    sid, fpath = storage_file(path)
    if sid == "sqlite3":
        _recover_sqlite(fpath)
        reader = Sqlite3Reader(fpath)
    else:
        if not bag_is_complete(path) and _recover_mcap(path, fpath):
            sid, fpath = storage_file(path)
        reader = McapReader(fpath)
    reader.open()
    try:
        conns = list(reader.connections)
        meta = reader.metadata
        counts = {c.id: c.msgcount for c in conns}
        count = int(meta.message_count)
        if count:
            start = int(meta.start_time)
            duration = max(0, int(meta.end_time) - 1 - start)
        else:
            start, duration = 0, 0
    finally:
        reader.close()
    summary = {"storage": sid, "file": fpath.name, "message_count": count,
               "topics": {c.topic: counts[c.id] for c in conns}}
    if bag_is_complete(path):
        return summary
    ts = jazzy_typestore()
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": sid,
        "relative_file_paths": [fpath.name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": c.topic, "type": c.msgtype,
                "serialization_format": c.ext.serialization_format,
                "offered_qos_profiles": dump_qos_v9(list(c.ext.offered_qos_profiles)),
                "type_description_hash": _digest(ts, c)},
             "message_count": counts[c.id]}
            for c in conns],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": fpath.name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": {"recovered_by": "wmr_adp_control.bag_io.recover_bag"},
        "ros_distro": "rosbags",
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    yaml.width = 4096  # one line per value, as rosbag2 writes it
    if sid == "sqlite3":
        text = StringIO()
        yaml.dump(info, text)
        conn = sqlite3.connect(str(fpath))
        try:
            has_table = conn.execute("SELECT count(*) FROM sqlite_master WHERE type='table' "
                                     "AND name='metadata'").fetchone()[0]
            if has_table:
                conn.execute("INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)",
                             (METADATA_VERSION, text.getvalue().strip()))
                conn.commit()
        finally:
            conn.close()
    out = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, out)
    tmp = path / "metadata.yaml.tmp"
    tmp.write_text(out.getvalue(), "utf8")
    tmp.replace(path / "metadata.yaml")
    return summary
