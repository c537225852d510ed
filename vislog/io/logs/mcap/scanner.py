"""The record scanner: one linear pass over an MCAP file's records, lenient to damage.

The scan relies on nothing but the records themselves (not on the summary section or the
chunk indexes), so a file cut mid-chunk, or never finished by its writer, still yields every
complete message, with ``truncated`` set and a warning. Chunks are unpacked with ``struct``;
message records are collected per channel as undecoded payloads (:class:`Store`), which the
decoders (:mod:`vislog.io.logs.mcap.decode`, :mod:`vislog.io.logs.mcap.ros2`) then turn into arrays.

Why not the ``mcap`` library's reader
-------------------------------------
Measured on a 100,000-frame log (25 features a frame, 92.8 MB, 93 zstd chunks; written by
``benchmarks/bench_estimate_e2e.py``) on a shared 2-core Intel Xeon, mcap 1.6.0, best of 3:

============================== ========== ================ =============== ==================
reader                         whole file cut at 60 %       cut at 99.9 %   64 bytes damaged
                                          (mid-chunk)      (in last chunk) mid-file
============================== ========== ================ =============== ==================
this scanner (messages stored) 0.73 s     59,786, flagged  99,726, flagged 99,890, flagged
``StreamReader(...).records``  1.50 s     59,786, then     99,726, then    99,890, no error
(messages stored as here)                 ``EndOfFile``    ``EndOfFile``
``make_reader`` (seeking)      1.64 s     0 (error: no     0               --
                                          summary)
``NonSeekingReader``           1.51 s     0, ``EndOfFile`` 0               --
============================== ========== ================ =============== ==================

The library's ``StreamReader`` recovers as much as this scanner (every complete message before
a cut), but takes twice the time (a ``Message`` object with its own payload copy per message,
and a Python-level record parser for the 31-byte message headers that the scanner unpacks with
one ``struct`` call), and it passes over a damaged chunk without a sign; ``make_reader`` needs
the summary section, which a cut file lacks. So the scanner stays: it is the fast path for
every ``vislog estimate`` of an MCAP log, and it tells the user when a file was cut or damaged.
The library's record classes are still used to *write* (:mod:`vislog.io.logs.mcap.writer`), and
its reader is the independent oracle in the tests (``tests/io/test_io_mcap.py``).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from typing import IO

from vislog.errors import InputError
from vislog.io.logs.mcap.records import (
    MCAP_MAGIC,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    RawAttachment,
)


@dataclass
class Store:
    log_time: list[int] = field(default_factory=list)
    publish_time: list[int] = field(default_factory=list)
    sequence: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)


@dataclass
class Scan:
    profile: str = ""
    library: str = ""
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    stores: dict[int, Store] = field(default_factory=dict)
    attachments: list[RawAttachment] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    data_end: bool = False
    footer: bool = False
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)
    orphans: int = 0


class _Cursor:
    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: memoryview, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def take(self, n: int) -> memoryview:
        if self.pos + n > self.end:
            raise ValueError("record overruns its length")
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        return int.from_bytes(self.take(8), "little")

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode("utf-8")

    def blob32(self) -> bytes:
        return bytes(self.take(self.u32()))

    def blob64(self) -> bytes:
        return bytes(self.take(self.u64()))

    def str_map(self) -> dict[str, str]:
        n = self.u32()
        sub = _Cursor(self.buf, self.pos, self.pos + n)
        self.take(n)
        out = {}
        while sub.pos < sub.end:
            k = sub.string()
            out[k] = sub.string()
        return out


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.decompress(data))
    if compression == "":
        return data
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _handle_record(scan: Scan, op: int, buf: memoryview, start: int, end: int) -> None:
    """Schema, channel, attachment, metadata or header record in ``buf[start:end]``."""
    c = _Cursor(buf, start, end)
    if op == OP_SCHEMA:
        sid = c.u16()
        name = c.string()
        enc = c.string()
        scan.schemas[sid] = (name, enc, c.blob32())
    elif op == OP_CHANNEL:
        cid = c.u16()
        sid = c.u16()
        topic = c.string()
        enc = c.string()
        scan.channels[cid] = (sid, topic, enc, c.str_map())
        scan.stores.setdefault(cid, Store())
    elif op == OP_ATTACHMENT:
        log_time = c.u64()
        create_time = c.u64()
        name = c.string()
        media = c.string()
        scan.attachments.append(RawAttachment(name, media, log_time, create_time, c.blob64()))
    elif op == OP_METADATA:
        name = c.string()
        scan.metadata[name] = c.str_map()
    elif op == OP_HEADER:
        scan.profile = c.string()
        scan.library = c.string()


_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log, publish time
_REC_HEAD = struct.Struct("<BQ")


def _scan_chunk(scan: Scan, records: bytes) -> None:
    """Messages (and schemas/channels) of one decompressed chunk, appended to ``scan``."""
    buf = memoryview(records)
    n = len(records)
    pos = 0
    stores = scan.stores
    unpack_msg = _MSG_HEAD.unpack_from
    unpack_head = _REC_HEAD.unpack_from
    current: int = -1
    st: Store | None = None
    while pos < n:
        if pos + 31 <= n:
            op, length, cid, seq, log_time, pub = unpack_msg(records, pos)
        elif pos + 9 <= n:
            op, length = unpack_head(records, pos)
            cid = seq = log_time = pub = 0
        else:
            raise ValueError("chunk ends inside a record header")
        end = pos + 9 + length
        if end > n:
            raise ValueError("chunk record overruns the chunk")
        if op == OP_MESSAGE and length >= 22:
            if cid != current:
                st = stores.get(cid) if cid in scan.channels else None
                current = cid
            if st is None:
                scan.orphans += 1
            else:
                st.log_time.append(log_time)
                st.publish_time.append(pub)
                st.sequence.append(seq)
                st.data.append(records[pos + 31 : end])
        elif op in (OP_SCHEMA, OP_CHANNEL):
            _handle_record(scan, op, buf, pos + 9, end)
            current = -1
        pos = end


def scan_records(data: bytes, name: str) -> Scan:
    scan = Scan()
    n = len(data)
    buf = memoryview(data)
    pos = len(MCAP_MAGIC)
    unpack_head = struct.Struct("<BQ").unpack_from
    while True:
        if pos == n:
            if not scan.data_end:
                scan.truncated = True
                scan.warnings.append(
                    f"{name}: the log ends without its closing records (the writer never "
                    "finished); every complete message was read"
                )
            elif not scan.footer:
                scan.warnings.append(f"{name}: the summary section is incomplete (data intact)")
            break
        if pos + 9 > n:
            _cut(scan, name, pos)
            break
        op, length = unpack_head(data, pos)
        body = pos + 9
        end = body + length
        if end > n:
            _cut(scan, name, pos)
            break
        if scan.data_end:
            # Summary section: repeats of schemas/channels, indexes, statistics; skip them.
            if op == OP_FOOTER:
                scan.footer = True
                if data[end : end + len(MCAP_MAGIC)] != MCAP_MAGIC:
                    scan.warnings.append(f"{name}: the closing magic is missing (data intact)")
                break
            pos = end
            continue
        if op == OP_CHUNK:
            try:
                c = _Cursor(buf, body, end)
                c.u64()
                c.u64()
                size = c.u64()
                c.u32()
                compression = c.string()
                records_len = c.u64()
                raw = bytes(c.take(records_len))
                _scan_chunk(scan, _decompress(compression, raw, size))
            except Exception as err:  # damaged chunk: keep what it gave, go on
                scan.truncated = True
                scan.warnings.append(
                    f"{name}: damaged chunk at byte {pos} ({type(err).__name__}: {err}); "
                    "messages after the damage in that chunk are lost"
                )
        elif op == OP_MESSAGE:
            cid, seq, log_time, pub = struct.unpack_from("<HIQQ", data, body)
            st = scan.stores.get(cid)
            if st is None:
                scan.orphans += 1
            else:
                st.log_time.append(log_time)
                st.publish_time.append(pub)
                st.sequence.append(seq)
                st.data.append(data[body + 22 : end])
        elif op == OP_DATA_END:
            scan.data_end = True
        elif op == OP_FOOTER:
            scan.footer = True
            scan.data_end = True
            break
        else:
            try:
                _handle_record(scan, op, buf, body, end)
            except (ValueError, UnicodeDecodeError) as err:
                scan.truncated = True
                scan.warnings.append(f"{name}: damaged record at byte {pos} ({err}); skipped")
        pos = end
    if scan.orphans:
        scan.warnings.append(f"{name}: {scan.orphans} messages of unknown channels were skipped")
    return scan


def _cut(scan: Scan, name: str, pos: int) -> None:
    scan.truncated = True
    scan.warnings.append(
        f"{name}: the log is truncated at byte {pos} (cut inside a record); every complete "
        "message before the cut was read"
    )


def load_mcap(
    source: str | os.PathLike[str] | IO[bytes] | bytes, label: str | None = None
) -> tuple[bytes, str]:
    """The bytes of an MCAP file and its name in messages, opened by
    :func:`vislog.io.inputs.open_input` (``LOG`` wording).

    Raises
    ------
    InputError
        Missing, a directory, unreadable, empty, or not MCAP (bad magic; a hint for a CSV).
    """
    from vislog.io.inputs import LOG, InputKind, open_input

    opened = open_input(source, wording=LOG, name=label)
    data, name = opened.content(), opened.name
    if opened.kind is not InputKind.MCAP:
        hint = (
            "it looks like a CSV: use `vislog export TRACKS.csv --calib CAM.yaml "
            "--reference REF.yaml -o LOG.mcap` to convert it"
            if data[:64].lstrip()[:1].isalpha()
            else "give a log written by vislog (or another MCAP writer)"
        )
        raise InputError(f"log {name} is not an MCAP file (bad magic); {hint}")
    return data, name


def scan_source(
    source: str | os.PathLike[str] | IO[bytes] | bytes, label: str | None = None
) -> tuple[Scan, str]:
    data, name = load_mcap(source, label)
    return scan_records(data, name), name
