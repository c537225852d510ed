"""The records of a vislog MCAP log as Python values, and the MCAP magic.

:data:`MCAP_MAGIC` is the one copy of the 8-byte file magic in vislog: the sniffing of inputs
(:mod:`vislog.io.inputs`), the scanner and the writer all take it from here
(``tests/io/test_mcap_package.py`` keeps it so). The dataclasses are what the reader returns
(:class:`LogData`) and what the writer copies through (:class:`Passthrough`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from vislog import __version__
from vislog.data import Reference, TrackLog, Trajectory
from vislog.geometry.camera import CameraModel

__all__ = [
    "CHUNK_SIZE",
    "LIBRARY",
    "MCAP_MAGIC",
    "LogData",
    "Passthrough",
    "RawAttachment",
    "RawChannel",
    "TopicInfo",
    "is_mcap",
]

#: The file magic that opens (and closes) every MCAP file, format version 0 (MCAP spec).
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Target uncompressed size of a chunk written by vislog, bytes.
CHUNK_SIZE = 1024 * 1024
#: The header's ``library`` field of the logs vislog writes.
LIBRARY = f"vislog {__version__}"

# MCAP opcodes (MCAP spec, "Records").
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT = 0x07, 0x08, 0x09
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA = 0x0A, 0x0B, 0x0C
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0D, 0x0E, 0x0F


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One channel of a log: its topic, schema, encoding and message count/time span (ns)."""

    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    message_count: int
    first_ns: int | None
    last_ns: int | None


@dataclass(frozen=True, slots=True)
class RawChannel:
    """A channel with its schema and undecoded messages, to copy into another log.

    ``log_time``, ``publish_time``, ``sequence`` are (N,) int64; ``data`` holds N payloads.
    """

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    metadata: dict[str, str]
    log_time: np.ndarray
    publish_time: np.ndarray
    sequence: np.ndarray
    data: list[bytes]


@dataclass(frozen=True, slots=True)
class RawAttachment:
    """An MCAP attachment (times in ns)."""

    name: str
    media_type: str
    log_time: int
    create_time: int
    data: bytes


@dataclass(frozen=True, slots=True)
class Passthrough:
    """The raw content of an input log, written again by :func:`write_log(passthrough=...)`."""

    channels: tuple[RawChannel, ...] = ()
    attachments: tuple[RawAttachment, ...] = ()
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


@dataclass(frozen=True, slots=True, kw_only=True)
class LogData:
    """Everything :func:`read_log` understood in a log.

    Attributes
    ----------
    tracks : TrackLog or None
        From ``/vislog/tracks``, sorted by (frame, feature_id).
    camera : CameraModel or None
        From ``/camera/calibration`` (or a ROS 2 ``CameraInfo``).
    reference : Reference or None
        From ``/vislog/reference``; ``image_path`` is None (the image is in
        ``reference_image_png``).
    truth, estimates : Trajectory or None
        Poses (and velocities, when the twist topic is present) in the pad frame (NED).
    estimate_status : (frame, pose_status, velocity_status) arrays or None
    controls : dict of (N,) arrays or None
        ``t_ns, T_M_N, T_T_N, a1s_rad, b1s_rad``.
    truncated : bool
        The file ended before its data section was complete (or a chunk was damaged);
        every complete message was still read.
    warnings : list of str
        One line each: damage found, assumptions made.
    topics : tuple of TopicInfo
    metadata : dict of str to dict of str to str
    attachments : tuple of RawAttachment
    reference_image_png : bytes or None
    profile, library : str
        From the MCAP header.
    passthrough : Passthrough
        The raw channels, attachments and metadata, for ``write_log(passthrough=...)``.
    track_batches : iterator of TrackLog or None
        With ``read_log(..., stream_tracks=True)``: the tracks decoded lazily, ``batch_frames``
        messages (frames) at a time, in log order (``tracks`` is then None).
    """

    tracks: TrackLog | None = None
    camera: CameraModel | None = None
    reference: Reference | None = None
    truth: Trajectory | None = None
    estimates: Trajectory | None = None
    estimate_status: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    controls: dict[str, np.ndarray] | None = None
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)
    topics: tuple[TopicInfo, ...] = ()
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: tuple[RawAttachment, ...] = ()
    reference_image_png: bytes | None = None
    profile: str = ""
    library: str = ""
    passthrough: Passthrough = field(default_factory=Passthrough)
    track_batches: Iterator[TrackLog] | None = field(default=None, compare=False, repr=False)

    def topic_names(self) -> list[str]:
        return [t.topic for t in self.topics]


def is_mcap(head: bytes) -> bool:
    """True when ``head`` (the first bytes of a file or stream) starts with the MCAP magic."""
    return bytes(head[: len(MCAP_MAGIC)]) == MCAP_MAGIC
