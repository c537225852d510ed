"""A linear reader of ROS 1 bags whose index is missing or cut off (a truncated recording).

``rosbags`` (and ``rosbag``) read a bag through the index at its end, so a bag cut short by a
crash or a full disk cannot be opened ("Bag index looks damaged"). This reader walks the records
from the start instead (ROS bag format 2.0: ``u32`` header length, header fields
``u32 len, name=value``, ``u32`` data length, data), unpacking each chunk (``none``, ``bz2``,
``lz4``) and taking the connections from the connection records inside the chunks; it stops at
the first incomplete record. Messages are deserialized by ``rosbags`` with types built from
the bag's own message definitions.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from vislog.io.recording._source import ROS1_MAGIC, Source, SourceTopic

__all__ = ["Ros1LinearSource"]

_MSGDATA, _BAGHEADER, _IDXDATA, _CHUNK, _CHUNK_INFO, _CONNECTION = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")


class _Incomplete(Exception):
    """The file ends inside a record."""


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(header):
        (n,) = _U32.unpack_from(header, pos)
        kv = header[pos + 4 : pos + 4 + n]
        pos += 4 + n
        key, _, value = kv.partition(b"=")
        out[key.decode("ascii", errors="replace")] = value
    return out


def _records(buf: bytes | memoryview) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """``(header fields, data)`` of the complete records in ``buf``."""
    pos = 0
    while pos + 4 <= len(buf):
        (hl,) = _U32.unpack_from(buf, pos)
        if pos + 8 + hl > len(buf):
            raise _Incomplete("a chunk ends inside a record")
        header = bytes(buf[pos + 4 : pos + 4 + hl])
        (dl,) = _U32.unpack_from(buf, pos + 4 + hl)
        start = pos + 8 + hl
        if start + dl > len(buf):
            raise _Incomplete("a chunk ends inside a record")
        yield _fields(header), bytes(buf[start : start + dl])
        pos = start + dl
    if pos != len(buf):
        raise _Incomplete("a chunk ends inside a record")


def _file_records(fh: IO[bytes]) -> Iterator[tuple[dict[str, bytes], bytes]]:
    while True:
        head = fh.read(4)
        if not head:
            return
        if len(head) < 4:
            raise _Incomplete("the file ends inside a record")
        (hl,) = _U32.unpack(head)
        header = fh.read(hl)
        size = fh.read(4)
        if len(header) < hl or len(size) < 4:
            raise _Incomplete("the file ends inside a record")
        (dl,) = _U32.unpack(size)
        data = fh.read(dl)
        if len(data) < dl:
            fields = _fields(header)
            if fields.get("op") == bytes([_CHUNK]) and fields.get("compression") == b"none":
                yield fields, data  # the complete messages at its start are still usable
            raise _Incomplete("the file ends inside a record")
        yield _fields(header), data


def _decompress(fields: dict[str, bytes], data: bytes) -> bytes:
    comp = fields.get("compression", b"none").decode()
    if comp == "none":
        return data
    if comp == "bz2":
        return bz2.decompress(data)
    if comp == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.decompress(data))
    raise ValueError(f"unknown chunk compression {comp!r}")


class Ros1LinearSource(Source):
    """A ROS 1 bag read record by record (see the module docstring)."""

    def __init__(self, path: Path) -> None:
        super().__init__(path=path, kind="ros1")
        self._conns: dict[int, tuple[str, str, str]] = {}  # id -> topic, type, definition
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        counts: dict[int, int] = {}
        for conn, t_ns, _raw in self._walk():
            counts[conn] = counts.get(conn, 0) + 1
            self._span(t_ns)
        by_topic: dict[str, int] = {}
        for cid, (topic, _typ, _d) in self._conns.items():
            by_topic[topic] = by_topic.get(topic, 0) + counts.get(cid, 0)
        for topic, typ, _d in self._conns.values():
            self.topics.setdefault(topic, SourceTopic(topic, typ, by_topic[topic], "ros1"))
        self.notes.append(f"{path}: the bag's index is missing or damaged; read it linearly")

    def _connection(self, fields: dict[str, bytes], data: bytes) -> None:
        from rosbags.typesys.msg import normalize_msgtype

        (cid,) = _U32.unpack(fields["conn"])
        conn = _fields(data)
        typ = normalize_msgtype(conn.get("type", b"").decode())
        topic = fields.get("topic", conn.get("topic", b"")).decode()
        self._conns.setdefault(cid, (topic, typ, conn.get("message_definition", b"").decode()))

    def _walk(self) -> Iterator[tuple[int, int, bytes]]:
        with self.path.open("rb") as fh:
            if fh.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
                return
            try:
                for fields, data in _file_records(fh):
                    op = fields.get("op", b"\0")[0]
                    if op == _CHUNK:
                        yield from self._chunk(fields, data)
                    elif op == _CONNECTION:
                        self._connection(fields, data)
                    elif op == _MSGDATA:
                        yield self._message(fields, data)
            except (_Incomplete, ValueError, OSError, KeyError, struct.error) as err:
                self._cut(str(self.path), err)

    def _chunk(self, fields: dict[str, bytes], data: bytes) -> Iterator[tuple[int, int, bytes]]:
        inner = _decompress(fields, data)
        try:
            for f, d in _records(inner):
                op = f.get("op", b"\0")[0]
                if op == _CONNECTION:
                    self._connection(f, d)
                elif op == _MSGDATA:
                    yield self._message(f, d)
        except _Incomplete:
            if len(inner) >= _U32.unpack(fields["size"])[0]:
                raise ValueError("a chunk's records overrun it") from None
            raise

    @staticmethod
    def _message(fields: dict[str, bytes], data: bytes) -> tuple[int, int, bytes]:
        (cid,) = _U32.unpack(fields["conn"])
        sec, nsec = struct.unpack("<II", fields["time"])
        return cid, sec * 1_000_000_000 + nsec, data

    def iter_raw(self, topics: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for cid, t_ns, raw in self._walk():
            topic = self._conns[cid][0] if cid in self._conns else None
            if topic in topics:
                yield topic, t_ns, raw

    def decode(self, topic: str, raw: bytes) -> Any:
        dec = self._decoders.get(topic)
        if dec is None:
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore

            typ, msgdef = next((t, d) for tp, t, d in self._conns.values() if tp == topic)
            if msgdef.strip():
                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(msgdef, typ))
            else:
                store = get_typestore(Stores.ROS1_NOETIC)
            dec = self._decoders[topic] = lambda b: store.deserialize_ros1(b, typ)
        return dec(raw)
