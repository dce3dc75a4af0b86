"""
A test client of the Foxglove WebSocket protocol, and a protobuf decoder without protobuf.

The client speaks the v1 protocol (ws-protocol's ``docs/spec.md``) under the subprotocol
``foxglove.sdk.v1``, the only one foxglove-sdk 0.30 accepts (``foxglove.websocket.v1`` gets
HTTP 400): it subscribes to every channel advertised and keeps each Message Data frame (opcode
0x01: uint32 subscription id, uint64 log time [ns], payload; little endian).

The decoder reads protobuf's wire format (varint, 64-bit, length-delimited, 32-bit) and gives
the fields their names and types from the FileDescriptorSet the server advertises with each
protobuf channel, itself decoded with the few fields of ``google/protobuf/descriptor.proto``
written out below. So the test needs no ``protobuf`` package (none is installed) and takes the
field names from the server, not from the code under test.
"""
from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
from typing import Any, Dict, List, Optional, Tuple

SUBPROTOCOL = 'foxglove.sdk.v1'
OP_MESSAGE_DATA = 0x01

# -- protobuf wire format --------------------------------------------------------------------

VARINT, I64, LEN, I32 = 0, 1, 2, 5


def _varint(buf: bytes, i: int) -> Tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, i
        shift += 7


def wire_fields(buf: bytes) -> List[Tuple[int, int, Any]]:
    """Return ``(field number, wire type, raw value)`` of every field of a message, in order."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wtype = key >> 3, key & 7
        if wtype == VARINT:
            value, i = _varint(buf, i)
        elif wtype == I64:
            value, i = buf[i:i + 8], i + 8
        elif wtype == LEN:
            n, i = _varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wtype == I32:
            value, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f'unsupported wire type {wtype}')
        out.append((number, wtype, value))
    return out


# FieldDescriptorProto.Type values used by the foxglove schemas.
(T_DOUBLE, T_FLOAT, T_INT64, T_UINT64, T_INT32, T_FIXED64, T_FIXED32, T_BOOL,
 T_STRING) = range(1, 10)
T_MESSAGE, T_BYTES, T_UINT32, T_ENUM = 11, 12, 13, 14
LABEL_REPEATED = 3
_DEFAULTS = {T_DOUBLE: 0.0, T_FLOAT: 0.0, T_STRING: '', T_BYTES: b'', T_BOOL: False}


def _scalar(ftype: int, wtype: int, raw: Any) -> Any:
    if ftype == T_DOUBLE:
        return struct.unpack('<d', raw)[0]
    if ftype == T_FLOAT:
        return struct.unpack('<f', raw)[0]
    if ftype == T_STRING:
        return bytes(raw).decode('utf-8')
    if ftype == T_BYTES:
        return bytes(raw)
    if ftype == T_BOOL:
        return bool(raw)
    if ftype in (T_INT64, T_INT32) and raw >= 1 << 63:
        return raw - (1 << 64)
    if ftype == T_FIXED64:
        return struct.unpack('<Q', raw)[0]
    if ftype == T_FIXED32:
        return struct.unpack('<I', raw)[0]
    return raw


class Descriptors:
    """The message types of a FileDescriptorSet: ``'.pkg.Name' -> {number: (name, type, ...)}``."""

    def __init__(self, descriptor_set: bytes) -> None:
        self.types: Dict[str, Dict[int, Tuple[str, int, int, str]]] = {}
        for number, _, raw in wire_fields(descriptor_set):
            if number == 1:                                   # FileDescriptorSet.file
                self._file(raw)

    def _file(self, buf: bytes) -> None:
        fields = wire_fields(buf)
        package = next((bytes(v).decode() for n, _, v in fields if n == 2), '')
        for n, _, v in fields:
            if n == 4:                                        # FileDescriptorProto.message_type
                self._message(v, '.' + package if package else '')

    def _message(self, buf: bytes, scope: str) -> None:
        fields = wire_fields(buf)
        name = next(bytes(v).decode() for n, _, v in fields if n == 1)
        full = f'{scope}.{name}'
        table = self.types[full] = {}
        for n, _, v in fields:
            if n == 2:                                        # DescriptorProto.field
                f = {k: val for k, _, val in wire_fields(v)}
                # FieldDescriptorProto: name 1, number 3, label 4, type 5, type_name 6
                table[f[3]] = (bytes(f[1]).decode(), f[5], f.get(4, 1),
                               bytes(f.get(6, b'')).decode())
            elif n == 3:                                      # DescriptorProto.nested_type
                self._message(v, full)

    def decode(self, type_name: str, buf: bytes) -> Dict[str, Any]:
        """Decode ``buf`` as ``type_name`` ('foxglove.FrameTransform'), proto3 defaults filled."""
        table = self.types['.' + type_name.lstrip('.')]
        out: Dict[str, Any] = {}
        for name, ftype, label, tname in table.values():
            if label == LABEL_REPEATED:
                out[name] = []
            elif ftype == T_MESSAGE:
                out[name] = None
            else:
                out[name] = _DEFAULTS.get(ftype, 0)
        for number, wtype, raw in wire_fields(buf):
            if number not in table:
                continue
            name, ftype, label, tname = table[number]
            if ftype == T_MESSAGE:
                value = self.decode(tname, raw)
            elif wtype == LEN and ftype not in (T_STRING, T_BYTES):     # packed scalars
                size = {T_DOUBLE: 8, T_FIXED64: 8, T_FLOAT: 4, T_FIXED32: 4}.get(ftype)
                if size is not None:
                    items = [raw[k:k + size] for k in range(0, len(raw), size)]
                else:
                    items, k = [], 0
                    while k < len(raw):
                        x, k = _varint(raw, k)
                        items.append(x)
                out[name].extend(_scalar(ftype, I64, x) for x in items)
                continue
            else:
                value = _scalar(ftype, wtype, raw)
            if label == LABEL_REPEATED:
                out[name].append(value)
            else:
                out[name] = value
        return out


# -- the WebSocket client --------------------------------------------------------------------

class Channel:
    """One advertised channel and the messages received on it: ``[(log_time_ns, payload)]``."""

    def __init__(self, info: Dict[str, Any]) -> None:
        self.info = info
        self.id: int = info['id']
        self.topic: str = info['topic']
        self.encoding: str = info['encoding']
        self.schema_name: str = info['schemaName']
        self.messages: List[Tuple[int, bytes]] = []
        self.descriptors: Optional[Descriptors] = None
        if info.get('schemaEncoding') == 'protobuf':
            self.descriptors = Descriptors(base64.b64decode(info['schema']))

    def json_schema(self) -> Dict[str, Any]:
        return json.loads(self.info['schema'])

    def decoded(self) -> List[Tuple[int, Dict[str, Any]]]:
        """Return ``[(log_time_ns, message as a dict)]`` (JSON parsed, protobuf decoded)."""
        if self.encoding == 'json':
            return [(t, json.loads(p)) for t, p in self.messages]
        return [(t, self.descriptors.decode(self.schema_name, p)) for t, p in self.messages]


class Client:
    """
    Connect to ``url`` in a thread, subscribe to every channel, record until the server closes.

    Call :meth:`start`, then :meth:`join` (bounded) after the server has gone. ``error`` holds
    what ended the connection other than a close.
    """

    def __init__(self, url: str, connect_timeout_s: float = 60.0) -> None:
        self.url = url
        self.connect_timeout_s = connect_timeout_s
        self.channels: Dict[int, Channel] = {}
        self.server_info: Optional[Dict[str, Any]] = None
        self.subscribed = threading.Event()
        self.error: Optional[BaseException] = None
        self._subscriptions: Dict[int, Channel] = {}
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> 'Client':
        self._thread.start()
        return self

    def join(self, timeout_s: float) -> bool:
        """Wait for the connection to end; return whether it did within ``timeout_s``."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def by_topic(self) -> Dict[str, Channel]:
        return {c.topic: c for c in self.channels.values()}

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # noqa: B902 - reported to the test
            self.error = exc

    async def _connect(self):
        import websockets

        loop = asyncio.get_running_loop()
        end = loop.time() + self.connect_timeout_s
        while True:
            try:
                return await websockets.connect(self.url, subprotocols=[SUBPROTOCOL],
                                                max_size=None, open_timeout=10)
            except OSError:
                if loop.time() > end:
                    raise
                await asyncio.sleep(0.1)

    async def _main(self) -> None:
        import websockets

        ws = await self._connect()
        try:
            next_id = 1
            async for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg['op'] == 'serverInfo':
                        self.server_info = msg
                    elif msg['op'] == 'advertise':
                        subs = []
                        for info in msg['channels']:
                            ch = self.channels[info['id']] = Channel(info)
                            self._subscriptions[next_id] = ch
                            subs.append({'id': next_id, 'channelId': ch.id})
                            next_id += 1
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
                        self.subscribed.set()
                    continue
                if frame[0] == OP_MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self._subscriptions[sub].messages.append((log_time, bytes(frame[13:])))
        except websockets.ConnectionClosed:
            pass
        finally:
            await ws.close()
