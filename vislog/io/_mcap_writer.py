"""A batch MCAP writer: the same file layout as ``mcap.writer.Writer``, 3-5x faster.

``mcap.writer.Writer.add_message`` costs about 15 µs per message in Python (record builder,
per-message index bookkeeping). vislog writes its messages in one batch, already time-ordered,
so this writer builds all message record headers as one packed numpy array, joins each chunk's
records in one call, builds the message indexes with numpy, and serialises every other record (header, schemas, channels,
chunk indexes, statistics, summary offsets, footer) with the ``mcap.records`` classes
themselves. It tracks its own byte offsets, so it never calls ``tell()`` and writes to pipes.

Layout: magic, header, schemas, channels, chunks (zstd, each followed by its message indexes),
attachments, metadata, data end, summary (schemas, channels, statistics, chunk indexes,
attachment indexes, metadata indexes), summary offsets, footer, magic; CRCs are computed.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from itertools import chain
from typing import Any

import numpy as np

MAGIC = b"\x89MCAP0\r\n"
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
_OP_MESSAGE = 0x05
_OP_MESSAGE_INDEX = 0x07


class _Sink:
    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> None:
        self.stream.write(data)
        self.pos += len(data)


def _records(*recs: Any) -> bytes:
    from mcap.data_stream import RecordBuilder

    rb = RecordBuilder()
    for r in recs:
        r.write(rb)
    return bytes(rb.end())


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
    chunk_size: int = 1024 * 1024,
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
    import zstandard
    from mcap.records import (
        Attachment,
        AttachmentIndex,
        Channel,
        Chunk,
        ChunkIndex,
        DataEnd,
        Footer,
        Header,
        Metadata,
        MetadataIndex,
        Schema,
        Statistics,
        SummaryOffset,
    )

    sink = _Sink(stream)
    schema_recs = [
        Schema(id=i + 1, name=n, encoding=e, data=d) for i, (n, e, d) in enumerate(schemas)
    ]
    channel_recs = [
        Channel(id=j, topic=t, message_encoding=e, metadata=dict(md), schema_id=s)
        for j, (t, e, s, md) in enumerate(channels)
    ]
    head = MAGIC + _records(Header(profile=profile, library=library), *schema_recs, *channel_recs)
    data_crc = zlib.crc32(head)
    sink.write(head)

    n = len(data)
    lt = np.asarray(log_time, dtype=np.int64)
    ch = np.asarray(channel, dtype=np.int64)
    # All message record headers at once (opcode, length, channel, sequence, log, publish).
    lens = np.fromiter(map(len, data), dtype=np.int64, count=n)
    heads = np.empty(n, dtype=_HEAD_DTYPE)
    heads["op"] = _OP_MESSAGE
    heads["length"] = lens + 22
    heads["channel"] = ch
    heads["sequence"] = np.asarray(sequence, dtype=np.int64)
    heads["log_time"] = lt
    heads["publish_time"] = np.asarray(publish_time, dtype=np.int64)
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
        data_crc = zlib.crc32(chunk_bytes, data_crc)
        sink.write(chunk_bytes)
        # Message indexes: per channel, (log_time, offset in the uncompressed chunk) pairs.
        c_chunk = ch[start:stop]
        off = (rec_end[start:stop] - (lens[start:stop] + 31) - base).astype(np.uint64)
        index_offsets: dict[int, int] = {}
        idx_parts: list[bytes] = []
        idx_pos = sink.pos
        for cid in np.unique(c_chunk).tolist():
            m = c_chunk == cid
            pairs = np.empty((int(m.sum()), 2), dtype="<u8")
            pairs[:, 0] = t_chunk[m]
            pairs[:, 1] = off[m]
            body = pairs.tobytes()
            rec = struct.pack("<BQHI", _OP_MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
            index_offsets[cid] = idx_pos
            idx_pos += len(rec)
            idx_parts.append(rec)
        idx_bytes = b"".join(idx_parts)
        data_crc = zlib.crc32(idx_bytes, data_crc)
        sink.write(idx_bytes)
        chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=len(chunk_bytes),
                message_index_offsets=index_offsets,
                message_index_length=len(idx_bytes),
                compression="zstd",
                compressed_size=len(comp),
                uncompressed_size=len(raw),
            )
        )
        start = stop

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
        data_crc = zlib.crc32(rec, data_crc)
        sink.write(rec)
    metadata_indexes = []
    for name, values in (metadata or {}).items():
        rec = _records(Metadata(name=name, metadata={str(k): str(v) for k, v in values.items()}))
        metadata_indexes.append(MetadataIndex(offset=sink.pos, length=len(rec), name=name))
        data_crc = zlib.crc32(rec, data_crc)
        sink.write(rec)
    sink.write(_records(DataEnd(data_section_crc=data_crc)))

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
    summary_start = sink.pos
    groups: list[tuple[int, bytes]] = [
        (0x03, _records(*schema_recs)),
        (0x04, _records(*channel_recs)),
        (0x0B, _records(stats)),
        (0x08, _records(*chunk_indexes)),
        (0x0A, _records(*attachment_indexes)),
        (0x0D, _records(*metadata_indexes)),
    ]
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
    crc = zlib.crc32(struct.pack("<BQQQ", 0x02, 20, summary_start, summary_offset_start), crc)
    sink.write(summary)
    footer = Footer(
        summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc
    )
    sink.write(_records(footer) + MAGIC)
    flush = getattr(stream, "flush", None)
    if flush is not None:
        flush()
