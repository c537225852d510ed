"""The interface of the message sources behind :class:`~vislog.io.recording.Recording`.

:class:`Source` (a topic inventory, raw messages in file order, a decoder per topic) and
:class:`SourceTopic`, the file signatures, and the header stamp of a serialized message. The
readers (:mod:`vislog.io.recording._sources` for MCAP and rosbags,
:mod:`vislog.io.recording._ros1` for ROS 1 bags without an index) implement it.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ROS1_MAGIC", "SQLITE_MAGIC", "Source", "SourceTopic", "raw_stamp_ns"]

ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


@dataclass(frozen=True, slots=True)
class SourceTopic:
    """One topic as the files declare it.

    Attributes
    ----------
    name : str
        Topic name.
    msgtype : str
        ROS type (``sensor_msgs/msg/Image``, also for ROS 1) or schema name
        (``foxglove.RawImage``).
    count : int
        Number of messages (in the readable part of a truncated file).
    encoding : str
        ``cdr``, ``ros1``, ``json`` or ``protobuf``.
    """

    name: str
    msgtype: str
    count: int
    encoding: str


@dataclass
class Source:
    """What the readers share: inventory, time span (recorder ``log_time``, ns) and state."""

    path: Path
    kind: str
    topics: dict[str, SourceTopic] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    truncated: bool = False
    notes: list[str] = field(default_factory=list)

    def iter_raw(self, topics: set[str]) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, log_time_ns, raw bytes)`` of ``topics``, in file order, streamed."""
        raise NotImplementedError

    def decode(self, topic: str, raw: bytes) -> Any:
        """One message of ``topic`` as an object (attributes) or dict (JSON)."""
        raise NotImplementedError

    def _span(self, t_ns: int) -> None:
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)

    def _cut(self, where: str, err: Exception) -> None:
        if not self.truncated:
            self.truncated = True
            why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            self.notes.append(
                f"{where} is truncated or corrupt ({why}); "
                "read every complete message before the damage"
            )


def raw_stamp_ns(encoding: str, raw: bytes) -> int | None:
    """``header.stamp`` of a serialized ROS message whose first field is a ``Header``.

    CDR: 4-byte encapsulation (byte 1 is 1 for little endian), then ``int32 sec``,
    ``uint32 nanosec``. ROS 1: ``uint32 seq``, then ``uint32 secs``, ``uint32 nsecs``.
    ``None`` for other encodings (those are decoded in full).
    """
    if len(raw) < 12:
        return None
    if encoding == "cdr":
        sec, nsec = struct.unpack_from("<iI" if raw[1] & 1 else ">iI", raw, 4)
    elif encoding == "ros1":
        sec, nsec = struct.unpack_from("<II", raw, 4)
    else:
        return None
    return int(sec) * 1_000_000_000 + int(nsec)
