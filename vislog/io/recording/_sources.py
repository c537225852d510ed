"""Message sources behind :class:`~vislog.io.recording.Recording`: MCAP files and rosbags.

Two readers, one interface (:class:`Source`): a topic inventory, raw messages of chosen topics in
the order they lie in the files (streamed, one chunk at a time), and a decoder per topic.

- :class:`McapSource` (the ``mcap`` library) reads every ``.mcap`` file, a single one or the
  split files of a rosbag2 directory with ``mcap`` storage: ROS 2 ``cdr`` channels (decoded by
  ``rosbags``' typestore built from the file's own ``ros2msg``/``ros2idl`` schemas) and plain
  Foxglove channels in ``json`` or ``protobuf`` (classes built from the FileDescriptorSet in
  the schema with ``google.protobuf``). It reads through the summary when it is sound and
  otherwise linearly, so a file cut mid-chunk or never finished yields every complete message
  and then sets ``truncated`` (rosbags refuses such a file: "File end magic is invalid").
- :class:`RosbagsSource` (``rosbags.highlevel.AnyReader``) reads ROS 1 ``.bag`` files, sqlite3
  ``.db3`` files and rosbag2 directories with sqlite3 storage or whole-file compression. An
  error in the middle of the messages ends the stream with ``truncated`` set.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import orjson
import yaml

from vislog.errors import InputError
from vislog.io.logs.mcap.records import MCAP_MAGIC
from vislog.io.recording._ros1 import Ros1LinearSource
from vislog.io.recording._source import (
    ROS1_MAGIC,
    SQLITE_MAGIC,
    Source,
    SourceTopic,
)

__all__ = ["McapSource", "RosbagsSource", "Source", "SourceTopic", "open_source"]

# --------------------------------------------------------------------------------------------
# MCAP


def _protobuf_class(name: str, data: bytes) -> Callable[[bytes], Any]:
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add files after their dependencies, whatever their order in the set
        added = [fd for fd in pending if all(pool_has(pool, d) for d in fd.dependency)]
        if not added:
            raise ValueError(f"schema {name}: unresolved imports in its FileDescriptorSet")
        for fd in added:
            pool.Add(fd)
            pending.remove(fd)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    return cls.FromString


def pool_has(pool: Any, filename: str) -> bool:
    try:
        pool.FindFileByName(filename)
    except KeyError:
        return False
    return True


def _cdr_decoder(name: str, encoding: str, data: bytes) -> Callable[[bytes], Any]:
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    text = data.decode("utf-8", errors="replace")
    if not text.strip():
        store = get_typestore(Stores.ROS2_HUMBLE)
    else:
        store = get_typestore(Stores.EMPTY)
        if encoding == "ros2idl":
            sep = "=" * 80 + "\n"
            if text.startswith(f"{sep}IDL: "):  # concatenated IDL files, one "IDL: name" each
                for part in text.split(sep)[1:]:
                    store.register(get_types_from_idl(part.split("\n", 1)[1]))
            else:
                store.register(get_types_from_idl(text))
        else:
            store.register(get_types_from_msg(text, name))
    return lambda raw: store.deserialize_cdr(raw, name)


def _json_decoder(raw: bytes) -> Any:
    return orjson.loads(raw)


class McapSource(Source):
    """One or more MCAP files read in order (the split files of one rosbag2 bag)."""

    def __init__(self, path: Path, files: list[Path], kind: str) -> None:
        super().__init__(path=path, kind=kind)
        self.files = files
        self._schemas: dict[str, tuple[str, str, bytes]] = {}  # topic -> schema
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        self._summaries: dict[Path, Any] = {}  # files with a usable summary and chunk index
        counts: dict[str, int] = {}
        enc: dict[str, str] = {}
        for f in files:
            self._inventory(f, counts, enc)
        for topic, (sname, _e, _d) in self._schemas.items():
            self.topics[topic] = SourceTopic(topic, sname, counts.get(topic, 0), enc[topic])

    def _inventory(self, f: Path, counts: dict[str, int], enc: dict[str, str]) -> None:
        from mcap.reader import SeekingReader

        with f.open("rb") as fh:
            try:
                summary = SeekingReader(fh).get_summary()
            except Exception:  # a cut file's "footer" is garbage: any parse error; read linearly
                summary = None
            if summary is not None and summary.statistics is not None and summary.chunk_indexes:
                self._summaries[f] = summary
                for ch in summary.channels.values():
                    sc = summary.schemas.get(ch.schema_id)
                    self._add_channel(ch.topic, ch.message_encoding, sc, enc)
                    n = summary.statistics.channel_message_counts.get(ch.id, 0)
                    counts[ch.topic] = counts.get(ch.topic, 0) + n
                st = summary.statistics
                if st.message_count:
                    self._span(st.message_start_time)
                    self._span(st.message_end_time)
                return
        for sc, ch, msg in self._linear_messages(f, None):
            self._add_channel(ch.topic, ch.message_encoding, sc, enc)
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            self._span(msg.log_time)

    def _add_channel(self, topic: str, msg_enc: str, sc: Any, enc: dict[str, str]) -> None:
        schema = (sc.name, sc.encoding, bytes(sc.data)) if sc is not None else ("", "", b"")
        old = self._schemas.setdefault(topic, schema)
        if old[0] != schema[0]:
            raise InputError(
                f"{self.path}: topic {topic} has two message types ({old[0]}, {schema[0]}); "
                "split it with `mcap filter` or re-record"
            )
        enc[topic] = msg_enc

    def _linear_messages(self, f: Path, topics: set[str] | None) -> Iterator[Any]:
        from mcap.reader import NonSeekingReader

        with f.open("rb") as fh:
            reader = NonSeekingReader(fh, validate_crcs=True)
            try:
                # NonSeekingReader's log-time ordering sorts the whole file in memory: off.
                yield from reader.iter_messages(
                    topics=sorted(topics) if topics else None, log_time_order=False
                )
            except Exception as err:  # McapError, or a damaged chunk's zstd/lz4/struct error
                self._cut(str(f), err)

    def iter_raw(self, topics: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for f in self.files:
            summary = self._summaries.get(f)
            if summary is None:
                for _sc, ch, msg in self._linear_messages(f, topics):
                    yield ch.topic, int(msg.log_time), msg.data
            else:
                yield from self._chunked_messages(f, summary, topics)

    def _chunked_messages(
        self, f: Path, summary: Any, topics: set[str]
    ) -> Iterator[tuple[str, int, bytes]]:
        """Messages of ``topics`` chunk by chunk in file order, skipping chunks without them.

        (``SeekingReader.iter_messages(log_time_order=False)`` unpacks every chunk before it
        yields the first message, and its log-time order is not needed: stamps order frames.)
        """
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk, Message
        from mcap.stream_reader import breakup_chunk

        ids = {cid for cid, ch in summary.channels.items() if ch.topic in topics}
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        with f.open("rb") as fh:
            try:
                for ci in chunks:
                    if ci.message_index_offsets and not ids & ci.message_index_offsets.keys():
                        continue
                    fh.seek(ci.chunk_start_offset + 1 + 8)  # past the opcode and length
                    chunk = Chunk.read(ReadDataStream(fh))
                    for rec in breakup_chunk(chunk, validate_crc=True):
                        if isinstance(rec, Message) and rec.channel_id in ids:
                            yield summary.channels[rec.channel_id].topic, rec.log_time, rec.data
            except Exception as err:  # McapError, or a damaged chunk's zstd/lz4/struct error
                self._cut(str(f), err)

    def decode(self, topic: str, raw: bytes) -> Any:
        dec = self._decoders.get(topic)
        if dec is None:
            name, s_enc, data = self._schemas[topic]
            m_enc = self.topics[topic].encoding
            if m_enc == "json":
                dec = _json_decoder
            elif m_enc == "protobuf":
                dec = _protobuf_class(name, data)
            elif m_enc == "cdr":
                dec = _cdr_decoder(name, s_enc, data)
            else:
                raise InputError(
                    f"{self.path}: topic {topic} has message encoding {m_enc!r}; vislog reads "
                    "cdr (ROS 2), json and protobuf"
                )
            self._decoders[topic] = dec
        return dec(raw)


# --------------------------------------------------------------------------------------------
# rosbags


class RosbagsSource(Source):
    """A ROS 1 bag, a ``.db3`` file or a rosbag2 directory, through ``rosbags``' AnyReader."""

    def __init__(self, path: Path, kind: str) -> None:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        super().__init__(path=path, kind=kind)
        default = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        self._stack = ExitStack()
        try:
            self._reader = self._stack.enter_context(AnyReader([path], default_typestore=default))
        except (AnyReaderError, OSError, ValueError, KeyError) as err:
            hint = (
                "its index is damaged or missing (a truncated bag?); `rosbag reindex` it"
                if kind == "ros1"
                else "check that it is a complete recording"
            )
            raise InputError(f"cannot read recording {path}: {err}; {hint}") from None
        enc = "ros1" if kind == "ros1" else "cdr"
        counts: dict[str, int] = {}
        self._conns: dict[str, list[Any]] = {}
        for c in self._reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
            self._conns.setdefault(c.topic, []).append(c)
        for topic, conns in self._conns.items():
            self.topics[topic] = SourceTopic(topic, conns[0].msgtype, counts[topic], enc)
        if self._reader.message_count:
            self._span(int(self._reader.start_time))
            self._span(int(self._reader.end_time) - 1)  # rosbags' end_time is exclusive

    def close(self) -> None:
        self._stack.close()

    def iter_raw(self, topics: set[str]) -> Iterator[tuple[str, int, bytes]]:
        conns = [c for t in sorted(topics) for c in self._conns.get(t, [])]
        if not conns:
            return
        try:
            for c, t_ns, raw in self._reader.messages(connections=conns):
                yield c.topic, int(t_ns), raw
        except Exception as err:  # sqlite3/rosbags errors of damaged files share no base class
            self._cut(str(self.path), err)

    def decode(self, topic: str, raw: bytes) -> Any:
        return self._reader.deserialize(raw, self.topics[topic].msgtype)


# --------------------------------------------------------------------------------------------
# Dispatch


def _rosbag2_files(path: Path) -> tuple[str, str, list[Path]]:
    meta_path = path / "metadata.yaml"
    try:
        meta = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        storage = str(info.get("storage_identifier", ""))
        mode = str(info.get("compression_mode") or "").lower()
        rel = [str(p) for p in info.get("relative_file_paths") or []]
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as err:
        raise InputError(
            f"{meta_path}: not a rosbag2 metadata file ({err}); give a bag directory, "
            "a .mcap, .db3 or .bag file"
        ) from None
    files = [path / r for r in rel]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise InputError(
            f"rosbag2 {path}: split file {missing[0]} listed in metadata.yaml is missing"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
            + "; copy the whole bag directory"
        )
    if not files:
        raise InputError(f"rosbag2 {path}: metadata.yaml lists no files")
    return storage, mode, files


def open_source(path: str | Path) -> Source:
    """Open a recording: a rosbag2 directory, a ``.mcap``, ``.db3`` or ROS 1 ``.bag`` file.

    Raises
    ------
    InputError
        Missing path, unknown format, a split file listed in ``metadata.yaml`` but absent, or
        a file that the readers cannot open at all.
    """
    p = Path(path)
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise InputError(f"{p} is a directory without metadata.yaml; give a rosbag2 bag")
        storage, mode, files = _rosbag2_files(p)
        if storage == "mcap" and mode != "file":
            return McapSource(p, files, kind="rosbag2 (mcap)")
        return RosbagsSource(p, kind=f"rosbag2 ({storage or 'sqlite3'})")
    if not p.is_file():
        raise InputError(f"recording {p} does not exist; check the path")
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(MCAP_MAGIC):
        return McapSource(p, [p], kind="mcap")
    if head.startswith(ROS1_MAGIC):
        try:
            return RosbagsSource(p, kind="ros1")
        except InputError:
            linear = Ros1LinearSource(p)  # a bag cut short has no index at its end
            if not linear.topics:
                raise
            return linear
    if head.startswith(SQLITE_MAGIC):
        return RosbagsSource(p, kind="rosbag2 (sqlite3)")
    raise InputError(
        f"{p} is not a recording vislog reads (no MCAP, ROS 1 bag or sqlite3 signature)"
    )
