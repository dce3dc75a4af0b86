"""
Complete a bag whose writer was killed (DESIGN 9).

Such a bag has no metadata.yaml, and its sqlite3 rows are in the write-ahead log or its mcap
has no summary and footer.

:func:`recover_bag` checkpoints the WAL into the database, or rewrites the mcap from its last
complete record on, and rebuilds metadata.yaml from what the storage holds. On a ROS install
``ros2 bag reindex`` rebuilds metadata.yaml of a sqlite3 bag too (after the checkpoint).
"""
from __future__ import annotations

from io import StringIO
from pathlib import Path
import shutil
import sqlite3
import struct
from typing import Any, Dict, List, Optional, Tuple

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import decompress, get_qos, McapReader
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
from ruamel.yaml import YAML

from wmr_adp_control.bag.storage import (bag_dir, bag_is_complete, jazzy_typestore,
                                         METADATA_VERSION, PathLike, storage_file)

__all__ = ['recover_bag']

# The bag's custom_data mark of a rebuilt bag.
RECOVERED_BY = 'wmr_adp_control.bag.recovery.recover_bag'
_MCAP_MAGIC = b'\x89MCAP0\r\n'


def _recover_sqlite(db: Path) -> None:
    # A read-write open replays the committed part of the WAL (or rolls back a hot journal);
    # journal_mode=DELETE then checkpoints everything into the .db3 and removes -wal/-shm.
    conn = sqlite3.connect(str(db))
    try:
        conn.execute('PRAGMA journal_mode=DELETE')
        ok = conn.execute('PRAGMA quick_check').fetchone()[0]
        if ok != 'ok':
            raise RuntimeError(f'{db}: database damaged beyond recovery ({ok})')
    finally:
        conn.close()


def _read_record(data, pos: int) -> Optional[Tuple[int, int, int]]:
    """(opcode, body_start, end) of the MCAP record at ``pos``, or None if incomplete."""
    if pos + 9 > len(data):
        return None
    op = data[pos]
    (size,) = struct.unpack_from('<Q', data, pos + 1)
    end = pos + 9 + size
    if end > len(data):
        return None
    return op, pos + 9, end


def _mcap_str(data, pos: int) -> Tuple[str, int]:
    (n,) = struct.unpack_from('<I', data, pos)
    return bytes(data[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


def _chunk_records(data, body: int, end: int) -> Optional[bytes]:
    """Return the decompressed records of a chunk, or None if the chunk is damaged."""
    try:
        _start, _stop, usize, crc = struct.unpack_from('<QQQI', data, body)
        comp, pos = _mcap_str(data, body + 28)
        (csize,) = struct.unpack_from('<Q', data, pos)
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
                (sid,) = struct.unpack_from('<H', buf, body)
                name, q = _mcap_str(buf, body + 2)
                enc, q = _mcap_str(buf, q)
                (n,) = struct.unpack_from('<I', buf, q)
                schemas[sid] = (name, enc, bytes(buf[q + 4:q + 4 + n]).decode())
            elif op == 0x04:                                 # Channel
                cid, sid = struct.unpack_from('<HH', buf, body)
                topic, q = _mcap_str(buf, body + 4)
                enc, q = _mcap_str(buf, q)
                (n,) = struct.unpack_from('<I', buf, q)
                channels[cid] = (topic, sid, enc, bytes(buf[q + 4:q + 4 + n]))
            elif op == 0x05:                                 # Message
                cid, _seq, log_time, _pub = struct.unpack_from('<HIQQ', buf, body)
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
        raise RuntimeError('not an MCAP file')
    scan(data, 8, True)
    return schemas, channels, messages


def _type_hash(msgtype: str, encoding: str, msgdef: str) -> str:
    """RIHS01 hash of a message definition as stored in a bag ('' if it cannot be parsed)."""
    try:
        store = get_typestore(Stores.EMPTY)
        if encoding == 'ros2msg':
            store.register(get_types_from_msg(msgdef, msgtype))
        else:
            sep = '=' * 80 + '\n'
            for part in (msgdef.split(sep)[1:] if msgdef.startswith(sep) else [msgdef]):
                store.register(get_types_from_idl(part.split('\n', 1)[1]
                                                  if part.startswith('IDL: ') else part))
        return store.hash_rihs01(msgtype)
    except Exception:  # noqa: BLE001 - fall back to the Jazzy definition
        try:
            return jazzy_typestore().hash_rihs01(msgtype)
        except Exception:  # noqa: BLE001
            return ''


def _recover_mcap(path: Path, fpath: Path) -> bool:
    """
    Rewrite a killed writer's MCAP as a complete bag.

    The messages come in time order, indexed, with metadata.yaml. Returns False when the file
    already has its footer (nothing to do).
    """
    data = fpath.read_bytes()
    if len(data) >= 8 + 37 and data.endswith(_MCAP_MAGIC) and data[-37] == 0x02:
        return False
    schemas, channels, messages = _salvage_mcap(memoryview(data))
    del data
    tmp_root = path / '.recovering'
    if tmp_root.exists():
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
    w.set_custom_data('recovered_by', RECOVERED_BY)
    w.close()
    new_file = target / f'{path.name}.mcap'
    new_file.replace(path / new_file.name)
    if fpath.name != new_file.name:
        fpath.unlink()
    (target / 'metadata.yaml').replace(path / 'metadata.yaml')
    target.rmdir()
    tmp_root.rmdir()
    return True


def _digest(typestore, conn) -> str:
    if conn.digest:
        return conn.digest
    try:
        return typestore.hash_rihs01(conn.msgtype)
    except Exception:  # noqa: BLE001 - unknown type: leave the hash empty
        return ''


def recover_bag(path: PathLike) -> Dict[str, Any]:
    """
    Rebuild an incomplete bag (recorder killed) in place.

    Returns a summary ``{'storage', 'file', 'message_count', 'topics': {topic: count}}``.
    Messages up to the recorder's last flush are kept; anything after it is dropped.
    A bag that has its metadata.yaml is left untouched.
    """
    path = bag_dir(path)
    sid, fpath = storage_file(path)
    if sid == 'sqlite3':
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
    summary = {'storage': sid, 'file': fpath.name, 'message_count': count,
               'topics': {c.topic: counts[c.id] for c in conns}}
    if bag_is_complete(path):
        return summary
    ts = jazzy_typestore()
    info = {
        'version': METADATA_VERSION,
        'storage_identifier': sid,
        'relative_file_paths': [fpath.name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': c.topic, 'type': c.msgtype,
                'serialization_format': c.ext.serialization_format,
                'offered_qos_profiles': dump_qos_v9(list(c.ext.offered_qos_profiles)),
                'type_description_hash': _digest(ts, c)},
             'message_count': counts[c.id]}
            for c in conns],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': fpath.name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': {'recovered_by': RECOVERED_BY},
        'ros_distro': 'rosbags',
    }
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    yaml.width = 4096  # one line per value, as rosbag2 writes it
    if sid == 'sqlite3':
        text = StringIO()
        yaml.dump(info, text)
        conn = sqlite3.connect(str(fpath))
        try:
            has_table = conn.execute("SELECT count(*) FROM sqlite_master WHERE type='table' "
                                     "AND name='metadata'").fetchone()[0]
            if has_table:
                conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)',
                             (METADATA_VERSION, text.getvalue().strip()))
                conn.commit()
        finally:
            conn.close()
    out = StringIO()
    yaml.dump({'rosbag2_bagfile_information': info}, out)
    tmp = path / 'metadata.yaml.tmp'
    tmp.write_text(out.getvalue(), 'utf8')
    tmp.replace(path / 'metadata.yaml')
    return summary
