"""Writing vislog MCAP logs: :func:`write_log` and the batch record writer under it.

Layout (``docs/log-format.md``): profile ``""``, JSON messages with ``jsonschema`` schemas,
zstd chunks of 1 MiB, ``library = "vislog <version>"``, messages in time order with
``log_time = publish_time = t_ns``. The topics and schemas are listed in
:mod:`vislog.io.logs.mcap.schemas`; the payloads are built by :mod:`vislog.io.logs.mcap.encode`.

The record writer (:func:`write_mcap`) produces the same file layout as
``mcap.writer.Writer``, 3-5x faster. ``mcap.writer.Writer.add_message`` costs about 15 µs per
message in Python (record builder, per-message index bookkeeping). vislog writes its messages
in one batch, already time-ordered, so this writer builds all message record headers as one
packed numpy array, joins each chunk's records in one call, builds the message indexes with
numpy, and serialises every other record (header, schemas, channels, chunk indexes,
statistics, summary offsets, footer) with the ``mcap.records`` classes themselves. It tracks
its own byte offsets, so it never calls ``tell()`` and writes to pipes.

File layout: magic, header, schemas, channels, chunks (zstd, each followed by its message
indexes), attachments, metadata, data end, summary (schemas, channels, statistics, chunk
indexes, attachment indexes, metadata indexes), summary offsets, footer, magic; CRCs are
computed.
"""

from __future__ import annotations

import io
import os
import struct
import sys
import zlib
from collections.abc import Mapping, Sequence
from itertools import chain
from pathlib import Path
from typing import IO, Any

import numpy as np

from vislog import __version__
from vislog.data import Reference, TrackLog, Trajectory
from vislog.errors import InputError
from vislog.geometry.camera import CameraModel
from vislog.io.atomic import CountingWriter, atomic_output, is_stdio
from vislog.io.logs.mcap import encode as E
from vislog.io.logs.mcap import schemas as S
from vislog.io.logs.mcap.records import (
    CHUNK_SIZE,
    LIBRARY,
    MCAP_MAGIC,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    LogData,
    Passthrough,
    RawAttachment,
)

__all__ = ["write_log", "write_mcap"]

_HEAD_DTYPE = np.dtype(
    [
        ("op", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)  # packed: 31 bytes, the message record header


# --------------------------------------------------------------------------------------------
# Records


class _Sink:
    """A stream and the number of bytes written to it (the offsets the indexes need)."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.pos = 0
        self.crc = 0  # CRC-32 of the data section written so far

    def write(self, data: bytes | bytearray | memoryview, *, data_section: bool = True) -> None:
        self.stream.write(data)
        self.pos += len(data)
        if data_section:
            self.crc = zlib.crc32(data, self.crc)


def _records(*recs: Any) -> bytes:
    from mcap.data_stream import RecordBuilder

    rb = RecordBuilder()
    for r in recs:
        r.write(rb)
    return bytes(rb.end())


def _message_heads(
    lens: np.ndarray,
    channel: np.ndarray,
    sequence: np.ndarray,
    log_time: np.ndarray,
    publish_time: np.ndarray,
) -> np.ndarray:
    """All message record headers at once (opcode, length, channel, sequence, log, publish)."""
    heads = np.empty(lens.shape[0], dtype=_HEAD_DTYPE)
    heads["op"] = OP_MESSAGE
    heads["length"] = lens + 22
    heads["channel"] = channel
    heads["sequence"] = np.asarray(sequence, dtype=np.int64)
    heads["log_time"] = log_time
    heads["publish_time"] = np.asarray(publish_time, dtype=np.int64)
    return heads


def _message_indexes(
    sink: _Sink, c_chunk: np.ndarray, t_chunk: np.ndarray, off: np.ndarray
) -> tuple[dict[int, int], int]:
    """Write one chunk's message indexes: per channel, (log_time, offset in the chunk) pairs."""
    index_offsets: dict[int, int] = {}
    idx_parts: list[bytes] = []
    idx_pos = sink.pos
    for cid in sorted(set(c_chunk.tolist())):  # np.unique's order; it would import numpy.ma
        m = c_chunk == cid
        pairs = np.empty((int(m.sum()), 2), dtype="<u8")
        pairs[:, 0] = t_chunk[m]
        pairs[:, 1] = off[m]
        body = pairs.tobytes()
        rec = struct.pack("<BQHI", OP_MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
        index_offsets[cid] = idx_pos
        idx_pos += len(rec)
        idx_parts.append(rec)
    idx_bytes = b"".join(idx_parts)
    sink.write(idx_bytes)
    return index_offsets, len(idx_bytes)


def _write_chunks(
    sink: _Sink,
    heads: np.ndarray,
    lens: np.ndarray,
    data: Sequence[bytes],
    chunk_size: int,
    level: int,
) -> list[Any]:
    """Write the messages as zstd chunks, each followed by its message indexes."""
    import zstandard
    from mcap.records import Chunk, ChunkIndex

    n = len(data)
    lt = heads["log_time"].astype(np.int64)
    ch = heads["channel"].astype(np.int64)
    rec_end = np.cumsum(lens + 31)  # end of each message record in the concatenated stream
    compressor = zstandard.ZstdCompressor(level=level)
    chunk_indexes: list[Any] = []
    start = 0
    while start < n:
        base = int(rec_end[start - 1]) if start else 0
        # A chunk closes with the message that brings it to chunk_size (as mcap's writer does).
        stop = min(int(np.searchsorted(rec_end, base + chunk_size, side="left")) + 1, n)
        hb = heads[start:stop].tobytes()
        parts = [hb[k : k + 31] for k in range(0, 31 * (stop - start), 31)]
        raw = b"".join(chain.from_iterable(zip(parts, data[start:stop], strict=True)))
        comp = compressor.compress(raw)
        t_chunk = lt[start:stop]
        chunk = Chunk(
            compression="zstd",
            data=comp,
            message_start_time=int(t_chunk.min()),
            message_end_time=int(t_chunk.max()),
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_bytes = _records(chunk)
        chunk_start = sink.pos
        sink.write(chunk_bytes)
        off = (rec_end[start:stop] - (lens[start:stop] + 31) - base).astype(np.uint64)
        index_offsets, index_length = _message_indexes(sink, ch[start:stop], t_chunk, off)
        chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=len(chunk_bytes),
                message_index_offsets=index_offsets,
                message_index_length=index_length,
                compression="zstd",
                compressed_size=len(comp),
                uncompressed_size=len(raw),
            )
        )
        start = stop
    return chunk_indexes


def _write_attachments_metadata(
    sink: _Sink, attachments: Sequence[Any], metadata: Mapping[str, Mapping[str, str]] | None
) -> tuple[list[Any], list[Any]]:
    """Write the attachment and metadata records; returns their index records."""
    from mcap.records import Attachment, AttachmentIndex, Metadata, MetadataIndex

    attachment_indexes = []
    for a in attachments:
        rec = _records(
            Attachment(
                create_time=int(a.create_time),
                log_time=int(a.log_time),
                name=a.name,
                media_type=a.media_type,
                data=bytes(a.data),
            )
        )
        attachment_indexes.append(
            AttachmentIndex(
                offset=sink.pos,
                length=len(rec),
                log_time=int(a.log_time),
                create_time=int(a.create_time),
                data_size=len(a.data),
                name=a.name,
                media_type=a.media_type,
            )
        )
        sink.write(rec)
    metadata_indexes = []
    for name, values in (metadata or {}).items():
        rec = _records(Metadata(name=name, metadata={str(k): str(v) for k, v in values.items()}))
        metadata_indexes.append(MetadataIndex(offset=sink.pos, length=len(rec), name=name))
        sink.write(rec)
    return attachment_indexes, metadata_indexes


def _write_summary(sink: _Sink, groups: list[tuple[int, bytes]]) -> None:
    """Write the summary section (non-empty ``groups``), summary offsets, footer and magic."""
    from mcap.records import Footer, SummaryOffset

    summary_start = sink.pos
    summary = b""
    offsets_recs = []
    for opcode, blob in groups:
        if blob:
            offsets_recs.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + len(summary),
                    group_length=len(blob),
                )
            )
            summary += blob
    summary_offset_start = summary_start + len(summary)
    summary += _records(*offsets_recs)
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start), crc)
    sink.write(summary, data_section=False)
    footer = Footer(
        summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc
    )
    sink.write(_records(footer) + MCAP_MAGIC, data_section=False)


def write_mcap(
    stream: Any,
    *,
    profile: str,
    library: str,
    schemas: Sequence[tuple[str, str, bytes]],
    channels: Sequence[tuple[str, str, int, Mapping[str, str]]],
    log_time: np.ndarray,
    publish_time: np.ndarray,
    sequence: np.ndarray,
    channel: np.ndarray,
    data: Sequence[bytes],
    attachments: Sequence[Any] = (),
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    chunk_size: int = CHUNK_SIZE,
    level: int = 1,
) -> None:
    """Write a complete MCAP file to ``stream``.

    Parameters
    ----------
    stream : writable binary stream
        Need not be seekable.
    profile, library : str
        Header fields.
    schemas : sequence of (name, encoding, data)
        Schema ``i`` gets id ``i + 1``.
    channels : sequence of (topic, message_encoding, schema_id, metadata)
        Channel ``j`` gets id ``j``; ``schema_id`` 0 means schemaless.
    log_time, publish_time, sequence, channel : (N,) int arrays
        Per message; messages are written in this order (sort by ``log_time`` first).
    data : sequence of N bytes
        Message payloads.
    attachments : sequence of objects with name, media_type, log_time, create_time, data
    metadata : mapping of record name to str -> str
    chunk_size : int
        Target uncompressed chunk size, bytes.
    level : int
        zstd compression level (1: about twice as fast as 3 and, for track data, within a few
        per cent of its size).
    """
    from mcap.records import Channel, DataEnd, Header, Schema, Statistics

    sink = _Sink(stream)
    schema_recs = [
        Schema(id=i + 1, name=n, encoding=e, data=d) for i, (n, e, d) in enumerate(schemas)
    ]
    channel_recs = [
        Channel(id=j, topic=t, message_encoding=e, metadata=dict(md), schema_id=s)
        for j, (t, e, s, md) in enumerate(channels)
    ]
    sink.write(
        MCAP_MAGIC + _records(Header(profile=profile, library=library), *schema_recs, *channel_recs)
    )
    n = len(data)
    lt = np.asarray(log_time, dtype=np.int64)
    ch = np.asarray(channel, dtype=np.int64)
    lens = np.fromiter(map(len, data), dtype=np.int64, count=n)
    heads = _message_heads(lens, ch, sequence, lt, publish_time)
    chunk_indexes = _write_chunks(sink, heads, lens, data, chunk_size, level)
    attachment_indexes, metadata_indexes = _write_attachments_metadata(sink, attachments, metadata)
    sink.write(_records(DataEnd(data_section_crc=sink.crc)), data_section=False)

    counts: dict[int, int] = {}
    if n:
        ids, cnt = np.unique(ch, return_counts=True)
        counts = dict(zip(ids.tolist(), cnt.tolist(), strict=True))
    stats = Statistics(
        message_count=n,
        schema_count=len(schema_recs),
        channel_count=len(channel_recs),
        attachment_count=len(attachment_indexes),
        metadata_count=len(metadata_indexes),
        chunk_count=len(chunk_indexes),
        message_start_time=int(lt.min()) if n else 0,
        message_end_time=int(lt.max()) if n else 0,
        channel_message_counts=counts,
    )
    _write_summary(
        sink,
        [
            (OP_SCHEMA, _records(*schema_recs)),
            (OP_CHANNEL, _records(*channel_recs)),
            (OP_STATISTICS, _records(stats)),
            (OP_CHUNK_INDEX, _records(*chunk_indexes)),
            (OP_ATTACHMENT_INDEX, _records(*attachment_indexes)),
            (OP_METADATA_INDEX, _records(*metadata_indexes)),
        ],
    )
    flush = getattr(stream, "flush", None)
    if flush is not None:
        flush()


# --------------------------------------------------------------------------------------------
# Logs


class _Out:
    """Accumulates channels and messages, then writes them time-ordered."""

    def __init__(self) -> None:
        self.schemas: dict[tuple[str, str, bytes], int] = {}
        self.schema_list: list[tuple[str, str, bytes]] = []
        self.channels: list[tuple[str, str, int, dict[str, str]]] = []
        self.times: list[np.ndarray] = []
        self.pub: list[np.ndarray] = []
        self.seq: list[np.ndarray] = []
        self.chan: list[np.ndarray] = []
        self.data: list[bytes] = []

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        key = (name, encoding, bytes(data))
        if key not in self.schemas:
            self.schema_list.append(key)
            self.schemas[key] = len(self.schema_list)
        return self.schemas[key]

    def channel(
        self, topic: str, encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        self.channels.append((topic, encoding, schema_id, dict(metadata or {})))
        return len(self.channels) - 1

    def json_channel(self, topic: str) -> int:
        name = S.TOPIC_SCHEMAS[topic]
        return self.channel(topic, "json", self.schema(name, "jsonschema", S.schema_bytes(name)))

    def messages(
        self,
        channel: int,
        t_ns: np.ndarray,
        payloads: list[bytes],
        publish: np.ndarray | None = None,
        sequence: np.ndarray | None = None,
    ) -> None:
        t = np.asarray(t_ns, dtype=np.int64)
        if t.shape[0] != len(payloads):
            raise ValueError("one time stamp per message is needed")
        if t.size and t.min() < 0:
            topic = self.channels[channel][0]
            raise InputError(
                f"cannot write {topic}: negative time stamp {int(t.min())} ns; MCAP stores "
                "unsigned nanoseconds, shift the times to start at or after 0"
            )
        self.times.append(t)
        self.pub.append(t if publish is None else np.asarray(publish, dtype=np.int64))
        self.seq.append(
            np.zeros(t.shape[0], np.int64) if sequence is None else np.asarray(sequence, np.int64)
        )
        self.chan.append(np.full(t.shape[0], channel, dtype=np.int64))
        self.data.extend(payloads)

    def write(
        self, stream: Any, metadata: dict[str, dict[str, str]], attachments: list[RawAttachment]
    ) -> None:
        """Write everything added, in time order (stable), as one MCAP file to ``stream``."""
        if self.times:
            t = np.concatenate(self.times)
            order = np.argsort(t, kind="stable")
            log_time = t[order]
            publish = np.concatenate(self.pub)[order]
            sequence = np.concatenate(self.seq)[order]
            channel = np.concatenate(self.chan)[order]
            data = [self.data[i] for i in order.tolist()]
        else:
            log_time = publish = sequence = channel = np.zeros(0, dtype=np.int64)
            data = []
        write_mcap(
            stream,
            profile="",
            library=LIBRARY,
            schemas=self.schema_list,
            channels=self.channels,
            log_time=log_time,
            publish_time=publish,
            sequence=sequence,
            channel=channel,
            data=data,
            attachments=attachments,
            metadata=metadata,
            chunk_size=CHUNK_SIZE,
        )


def write_log(
    target: str | os.PathLike[str] | IO[bytes],
    *,
    tracks: TrackLog | None,
    camera: CameraModel | None = None,
    reference: Reference | None = None,
    truth: Trajectory | None = None,
    estimates: Trajectory | None = None,
    estimate_status: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    controls: Mapping[str, np.ndarray] | None = None,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    reference_image_png: bytes | None = None,
    passthrough: Passthrough | LogData | None = None,
    estimate_tf: bool = False,
    camera_mount: tuple[np.ndarray, np.ndarray] | None = None,
    deck: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> None:
    """Write a vislog MCAP log (module docstring for the layout).

    Parameters
    ----------
    target : str, PathLike or binary stream
        A path (written atomically), ``"-"`` for stdout, or a writable binary stream (a pipe
        works: ``tell()`` is counted when the stream cannot tell).
    tracks : TrackLog or None
        One ``/vislog/tracks`` message per frame, at the frame's ``t_ns``.
    camera, reference : optional
        One message each at the first time stamp of the log.
    truth, estimates : Trajectory, optional
        Pose messages; twist messages when ``v_b`` or ``omega_b`` is present (a missing one is
        written as nulls).
    estimate_status : (frame (F,), pose_status (F,) str, velocity_status (F,) str), optional
        Time stamps from the frames of ``tracks`` (or of ``passthrough.tracks`` when
        ``tracks`` is None and ``passthrough`` is a :class:`LogData`); frames without
        observations take the estimates' times when they match 1:1, else interpolated ones.
    controls : mapping with ``t_ns, T_M_N, T_T_N, a1s_rad, b1s_rad`` (N,) arrays, optional
    metadata : mapping of record name to str -> str, optional
        Merged into the ``vislog`` record (``version``, ...) or written as further records.
    reference_image_png : bytes, optional
        Attached as ``image_name`` (``image/png``).
    passthrough : Passthrough or LogData, optional
        Raw channels, attachments and metadata of an input log, copied as they are, except the
        topics (and same-named attachments/metadata) that the typed arguments replace. For
        ``vislog estimate in.mcap -o out.mcap`` pass ``tracks=None, passthrough=read_log(...)``:
        the input's tracks are then copied without re-encoding (fast).
    estimate_tf : bool
        Also write ``/vislog/estimate/tf`` (``foxglove.FrameTransforms``: ``pad_ned ->
        body_frd`` from ``estimates`` at each time with a valid pose, and ``body_frd ->
        camera_optical`` from ``camera_mount``), for Foxglove's 3D panel.
    camera_mount : (R_b_c (3, 3), p_b_c (3,) m), optional
        The camera in the body frame, for ``estimate_tf``.
    deck : (t_ns (N,), p_m (N, 3), q_wxyz (N, 4)), optional
        Ship-deck pose in NED, written as ``foxglove.PoseInFrame`` on ``/vislog/deck/pose``.
    """
    out = _Out()
    t0 = _first_time(tracks, truth, estimates, controls)
    written: set[str] = set()
    attachments: list[RawAttachment] = []
    if camera is not None:
        ch = out.json_channel(S.TOPIC_CALIBRATION)
        out.messages(ch, np.array([t0]), [E.camera_payload(camera, t0)])
        written.add(S.TOPIC_CALIBRATION)
    _add_reference(out, reference, reference_image_png, t0, written, attachments)
    if tracks is not None:
        t_frame, payloads = E.tracks_payloads(tracks)
        out.messages(out.json_channel(S.TOPIC_TRACKS), t_frame, payloads)
        written.add(S.TOPIC_TRACKS)
    for traj, tp, tt in (
        (truth, S.TOPIC_TRUTH_POSE, S.TOPIC_TRUTH_TWIST),
        (estimates, S.TOPIC_ESTIMATE_POSE, S.TOPIC_ESTIMATE_TWIST),
    ):
        if traj is None:
            continue
        out.messages(out.json_channel(tp), traj.t_ns, E.pose_payloads(traj))
        written.add(tp)
        if traj.v_b is not None or traj.omega_b is not None:
            out.messages(out.json_channel(tt), traj.t_ns, E.twist_payloads(traj))
            written.add(tt)
    if estimate_tf and estimates is not None:
        R_b_c, p_b_c = camera_mount if camera_mount is not None else (None, None)
        t_tf, tf_payloads = E.frame_transform_payloads(estimates, R_b_c, p_b_c)
        out.messages(out.json_channel(S.TOPIC_ESTIMATE_TF), t_tf, tf_payloads)
        written.add(S.TOPIC_ESTIMATE_TF)
    if estimate_status is not None:
        frames = np.asarray(estimate_status[0], dtype=np.int64)
        time_base = tracks
        if time_base is None and isinstance(passthrough, LogData):
            time_base = passthrough.tracks  # the input's tracks, copied raw
        t_st = E.frame_times(frames, time_base, estimates)
        payloads = E.status_payloads(t_st, frames, estimate_status[1], estimate_status[2])
        out.messages(out.json_channel(S.TOPIC_ESTIMATE_STATUS), t_st, payloads)
        written.add(S.TOPIC_ESTIMATE_STATUS)
    if controls is not None:
        tc = np.asarray(controls["t_ns"], dtype=np.int64)
        out.messages(out.json_channel(S.TOPIC_CONTROLS), tc, E.controls_payloads(tc, controls))
        written.add(S.TOPIC_CONTROLS)
    if deck is not None:
        td = np.asarray(deck[0], dtype=np.int64)
        out.messages(out.json_channel(S.TOPIC_DECK_POSE), td, E.deck_pose_payloads(td, *deck[1:]))
        written.add(S.TOPIC_DECK_POSE)
    pt = passthrough.passthrough if isinstance(passthrough, LogData) else passthrough
    md = _add_passthrough(out, pt, written, attachments)
    md["vislog"] = _vislog_metadata(metadata, md)
    _write_to(target, out, md, attachments)


def _first_time(
    tracks: TrackLog | None,
    truth: Trajectory | None,
    estimates: Trajectory | None,
    controls: Mapping[str, np.ndarray] | None,
) -> int:
    """The log's first time stamp (ns, at least 0): that of the one-off messages."""
    first = []
    if tracks is not None and tracks.n_observations:
        first.append(int(tracks.t_ns.min()))
    for tr in (truth, estimates):
        if tr is not None and len(tr):
            first.append(int(tr.t_ns.min()))
    if controls is not None and len(controls["t_ns"]):
        first.append(int(np.min(controls["t_ns"])))
    return max(min(first), 0) if first else 0


def _add_reference(
    out: _Out,
    reference: Reference | None,
    reference_image_png: bytes | None,
    t0: int,
    written: set[str],
    attachments: list[RawAttachment],
) -> None:
    """The reference message at ``t0``, and its image as a PNG attachment."""
    image_name: str | None = None
    if reference is not None:
        if reference.image_path is not None:
            image_name = Path(reference.image_path).name
        if reference_image_png is not None:
            image_name = image_name or "pad_reference.png"
            attachments.append(
                RawAttachment(image_name, "image/png", t0, t0, bytes(reference_image_png))
            )
        ch = out.json_channel(S.TOPIC_REFERENCE)
        out.messages(ch, np.array([t0]), [E.reference_payload(reference, t0, image_name)])
        written.add(S.TOPIC_REFERENCE)
    elif reference_image_png is not None:
        attachments.append(
            RawAttachment("pad_reference.png", "image/png", t0, t0, bytes(reference_image_png))
        )


def _add_passthrough(
    out: _Out, pt: Passthrough | None, written: set[str], attachments: list[RawAttachment]
) -> dict[str, dict[str, str]]:
    """Copy the raw channels not in ``written``, the attachments whose names are free, and
    the metadata records of ``pt``; returns the metadata."""
    md: dict[str, dict[str, str]] = {}
    if pt is None:
        return md
    for rc in pt.channels:
        if rc.topic in written:
            continue
        sid = (
            out.schema(rc.schema_name, rc.schema_encoding, rc.schema_data)
            if rc.schema_name or rc.schema_data
            else 0
        )
        ch = out.channel(rc.topic, rc.message_encoding, sid, rc.metadata)
        out.messages(ch, rc.log_time, list(rc.data), rc.publish_time, rc.sequence)
    names = {a.name for a in attachments}
    attachments.extend(a for a in pt.attachments if a.name not in names)
    md.update({k: dict(v) for k, v in pt.metadata.items()})
    return md


def _vislog_metadata(
    metadata: Mapping[str, Mapping[str, str]] | None, md: dict[str, dict[str, str]]
) -> dict[str, str]:
    """The ``vislog`` metadata record; the other records of ``metadata`` are put in ``md``."""
    vislog_md = {"version": __version__}
    if metadata is not None:
        vislog_md.update({str(k): str(v) for k, v in metadata.get("vislog", {}).items()})
        for name, values in metadata.items():
            if name != "vislog":
                md[name] = {str(k): str(v) for k, v in values.items()}
    return vislog_md


def _write_to(
    target: str | os.PathLike[str] | IO[bytes],
    out: _Out,
    md: dict[str, dict[str, str]],
    attachments: list[RawAttachment],
) -> None:
    """A path atomically, ``-`` as stdout, or a stream (counted where it cannot ``tell``)."""
    if isinstance(target, str | os.PathLike) and not is_stdio(target):
        with atomic_output(target) as fh:
            out.write(fh, md, attachments)
        return
    if is_stdio(target):  # type: ignore[arg-type]
        stream: Any = CountingWriter(sys.stdout.buffer)
    else:
        stream = target
        try:
            stream.tell()
        except (OSError, AttributeError, io.UnsupportedOperation):
            stream = CountingWriter(stream)
    out.write(stream, md, attachments)
    stream.flush()
