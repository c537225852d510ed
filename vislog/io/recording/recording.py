"""A flight recording: its topics, the ones vislog uses, and streams of images, calibration, truth.

Time base: every image and truth sample carries its acquisition stamp, ``header.stamp`` for ROS
messages and ``timestamp`` for Foxglove schemas. The recorder's receive time (``log_time``,
rosbags' ``timestamp``) is another clock and is never used as a time base: it only orders the
messages in the files, and is reported in :attr:`ImageMessage.log_time_ns` for diagnostics.
Image frames are numbered 0, 1, ... on their topic in stamp order (ties: file order).

Choosing topics (``image_topic``/``calib_topic``/``truth_topic`` override each rule):

- images: the one image topic; with several, naming one is required (:class:`InputError`
  listing the candidates);
- calibration: ``<ns>/camera_info`` for ``<ns>/<image>`` or ``<ns>/<image>/compressed`` (ROS
  naming), else the one calibration topic in the image's namespace ``<ns>`` (Foxglove's
  ``/cam/calibration`` for ``/cam/image``), else the one whose first message has the image's
  ``frame_id``, else, when the recording has one image topic and one calibration topic, that;
- truth: the one pose topic (PoseStamped, PoseWithCovarianceStamped, Odometry, PoseInFrame);
  transforms (``/tf``, FrameTransform(s)) only with ``truth_frame``, the child frame to follow.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from vislog.data import Trajectory
from vislog.errors import InputError, VislogError, printable
from vislog.geometry.camera import CameraModel
from vislog.io.logs.mcap.records import MCAP_MAGIC
from vislog.io.recording._messages import (
    CALIB_TYPES,
    IMAGE_TYPES,
    TF_TYPES,
    TRUTH_TYPES,
    camera_from_message,
    child_frames,
    frame_id,
    image_fields,
    stamp_ns,
    truth_samples,
)
from vislog.io.recording._source import (
    ROS1_MAGIC,
    SQLITE_MAGIC,
    Source,
    SourceTopic,
    raw_stamp_ns,
)
from vislog.io.recording._sources import McapSource, RosbagsSource, open_source
from vislog.io.recording._truth import trajectory_from_samples

__all__ = ["ImageMessage", "Recording", "is_recording", "open_recording", "require_camera"]

_TRANSPORT_SUFFIXES = ("/compressed", "/compressedDepth", "/theora", "/zstd", "/ffmpeg")


@dataclass(frozen=True, slots=True)
class ImageMessage:
    """One image message, undecoded, with the fields its decoder needs.

    Attributes
    ----------
    frame : int
        0-based index of the message on its topic in stamp order.
    t_ns : int
        Acquisition time, ``header.stamp`` (Foxglove: ``timestamp``), ns.
    log_time_ns : int
        Recorder receive time, ns: diagnostics only, never a time base.
    topic, msgtype : str
        Topic and message type (``sensor_msgs/msg/CompressedImage``, ``foxglove.RawImage``...).
    kind : str
        ``"compressed"`` or ``"raw"``.
    format : str
        CompressedImage ``format`` (``"jpeg"``, ``"png"``, ``"bgr8; jpeg compressed bgr8"``).
    encoding : str
        Raw image ``encoding`` (``"mono8"``, ``"bayer_rggb8"``...).
    width, height, step : int
        Raw image size in px and row length in bytes (0 for compressed images).
    is_bigendian : bool
        Byte order of multi-byte raw pixels.
    frame_id : str
        Camera frame id.
    data : bytes or memoryview
        The encoded (compressed) or raw pixel bytes.
    """

    frame: int
    t_ns: int
    log_time_ns: int
    topic: str
    msgtype: str
    kind: str
    format: str
    encoding: str
    width: int
    height: int
    step: int
    is_bigendian: bool
    frame_id: str
    data: bytes | memoryview


def _candidates(names: list[str]) -> str:
    return ", ".join(names) if names else "none"


def _info_topic(image_topic: str) -> tuple[str, str]:
    """``(namespace, <namespace>/camera_info)`` of an image topic (ROS image_transport naming)."""
    base = image_topic.rstrip("/")
    for suffix in _TRANSPORT_SUFFIXES:
        if base.endswith(suffix):
            base = base[: -len(suffix)]
            break
    ns = base.rsplit("/", 1)[0] if "/" in base else ""
    return ns, f"{ns}/camera_info"


#: The fields of an image message that could not be deserialized: it fails to decode.
_NO_IMAGE: dict[str, Any] = {"format": "", "encoding": "", "width": 0, "height": 0, "step": 0,
                             "is_bigendian": False, "frame_id": "", "data": b""}  # fmt: skip


class Recording:
    """A recording opened by :func:`open_recording` (use as a context manager, or close it).

    Attributes
    ----------
    path : Path
        The bag directory or file.
    kind : str
        ``"rosbag2 (mcap)"``, ``"rosbag2 (sqlite3)"``, ``"mcap"`` or ``"ros1"``.
    topics : tuple of SourceTopic
        Every topic, sorted by name: type, message count, encoding.
    notes : list of str
        Messages for stderr: conversions applied, choices made, damage found.
    """

    def __init__(
        self,
        source: Source,
        *,
        image_topic: str | None = None,
        calib_topic: str | None = None,
        truth_topic: str | None = None,
        truth_frame: str | None = None,
    ) -> None:
        self._src = source
        self.path = source.path
        self.kind = source.kind
        self.topics: tuple[SourceTopic, ...] = tuple(
            source.topics[n] for n in sorted(source.topics)
        )
        self.notes: list[str] = source.notes
        self.truth_frame = truth_frame
        self._image = self._check(image_topic, IMAGE_TYPES.keys(), "image", "--image-topic")
        self._calib = self._check(calib_topic, CALIB_TYPES, "calibration", "--calib-topic")
        self._truth = self._check(truth_topic, TRUTH_TYPES, "truth", "--truth-topic")
        if truth_topic is not None and self._type(truth_topic) in TF_TYPES and not truth_frame:
            raise InputError(
                f"{self.path}: truth topic {truth_topic} holds transforms; name the child frame "
                "to follow with --truth-frame"
            )
        self._calib_reason = ""
        self._calib_resolved = False
        self._damaged: set[str] = set()  # topics with a message that cannot be deserialized

    # ---------------------------------------------------------------------------- inventory

    def __enter__(self) -> Recording:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Release the files."""
        if isinstance(self._src, RosbagsSource):
            self._src.close()

    @property
    def truncated(self) -> bool:
        """Whether a damaged or cut file ended a stream early (the CLI exits 3)."""
        return self._src.truncated

    @property
    def duration_s(self) -> float:
        """Recorder time span of all messages, s (0 for an empty recording)."""
        s, e = self._src.start_ns, self._src.end_ns
        return 0.0 if s is None or e is None else (e - s) / 1e9

    def rate_hz(self, topic: str) -> float | None:
        """Mean message rate of ``topic`` over the recording, Hz (``None`` below 2 messages)."""
        n = self._src.topics[topic].count
        d = self.duration_s
        return (n - 1) / d if n >= 2 and d > 0 else None

    def _type(self, topic: str) -> str:
        return self._src.topics[topic].msgtype

    def _of(self, types: Any) -> list[str]:
        return [t.name for t in self.topics if t.msgtype in types]

    def _check(self, topic: str | None, types: Any, role: str, flag: str) -> str | None:
        if topic is None:
            return None
        if topic not in self._src.topics or self._type(topic) not in types:
            raise InputError(
                f"{self.path}: no {role} topic {topic}; {role} topics there: "
                f"{_candidates(self._of(types))} (choose with {flag})"
            )
        return topic

    @property
    def image_candidates(self) -> list[str]:
        return self._of(IMAGE_TYPES.keys())

    @property
    def calib_candidates(self) -> list[str]:
        return self._of(CALIB_TYPES)

    @property
    def transform_topics(self) -> list[str]:
        """Topics of transforms (``/tf``, FrameTransform(s)): truth only with ``truth_frame``."""
        return self._of(TF_TYPES)

    @property
    def truth_candidates(self) -> list[str]:
        """Pose topics, and transform topics when ``truth_frame`` is set."""
        poses = self._of(TRUTH_TYPES - TF_TYPES)
        if not self.truth_frame:
            return poses
        tf = self._of(TF_TYPES)
        live = [t for t in tf if not t.rstrip("/").endswith("_static")]
        return live or tf

    # ---------------------------------------------------------------------------- selection

    @property
    def image_topic(self) -> str:
        """The image topic vislog uses.

        Raises
        ------
        InputError
            No image topic, or several and none named (the message lists them).
        """
        if self._image is not None:
            return self._image
        cands = self.image_candidates
        if len(cands) == 1:
            return cands[0]
        if not cands:
            raise InputError(
                f"{self.path}: no image topic (sensor_msgs Image/CompressedImage, foxglove "
                "RawImage/CompressedImage); nothing to track"
            )
        raise InputError(
            f"{self.path}: {len(cands)} image topics ({_candidates(cands)}); "
            "choose one with --image-topic"
        )

    @property
    def calib_topic(self) -> str | None:
        """The calibration topic paired with :attr:`image_topic`, or ``None`` when none pairs."""
        if not self._calib_resolved:
            self._calib_resolved = True
            if self._calib is not None:
                self._calib_reason = "named"
            else:
                self._calib, self._calib_reason = self._pair_calibration()
        return self._calib

    def _pair_calibration(self) -> tuple[str | None, str]:
        image = self.image_topic
        cands = self.calib_candidates
        ns, info = _info_topic(image)
        if info in cands:
            return info, "paired by name"
        same_ns = [c for c in cands if (c.rsplit("/", 1)[0] if "/" in c else "") == ns]
        if len(same_ns) == 1:
            return same_ns[0], "same namespace"
        if cands:
            fid = frame_id(self._first(image))
            if fid:
                same = [c for c in cands if frame_id(self._first(c)) == fid]
                if len(same) == 1:
                    return same[0], f"same frame_id {fid!r}"
        if len(cands) == 1 and len(self.image_candidates) == 1:
            return cands[0], "the only calibration topic"
        return None, ""

    @property
    def truth_topic(self) -> str | None:
        """The truth topic, or ``None`` when the recording has none.

        Raises
        ------
        InputError
            Several candidates and none named, or ``truth_frame`` set without a transform topic.
        """
        if self._truth is not None:
            return self._truth
        cands = self.truth_candidates
        if self.truth_frame:
            tf = [c for c in cands if self._type(c) in TF_TYPES]
            if not tf:
                raise InputError(
                    f"{self.path}: --truth-frame {self.truth_frame} given but no transform "
                    "topic (/tf, foxglove FrameTransform) in the recording"
                )
            cands = tf
        if len(cands) <= 1:
            return cands[0] if cands else None
        raise InputError(
            f"{self.path}: {len(cands)} truth topics ({_candidates(cands)}); "
            "choose one with --truth-topic"
        )

    # ---------------------------------------------------------------------------- streams

    def _decode(self, topic: str, raw: Any) -> Any:
        """The message, or ``None`` (noted once per topic) when a damaged message cannot be
        deserialized: skipped, or (an image) a frame with status ``image_decode_failed``."""
        try:
            return self._src.decode(topic, raw)
        except VislogError:
            raise
        except Exception as err:  # rosbags/struct/unicode errors of damaged bytes: no common base
            if topic not in self._damaged:
                self._damaged.add(topic)
                why = printable(str(err).strip().splitlines()[0]) if str(err).strip() else ""
                self.notes.append(
                    f"{topic}: damaged messages that cannot be deserialized "
                    f"({why or type(err).__name__}) are skipped"
                )
            return None

    def _first(self, topic: str) -> Any:
        it = self._src.iter_raw({topic})
        try:
            for _t, _lt, raw in it:
                msg = self._decode(topic, raw)
                if msg is not None:
                    return msg
        finally:
            it.close()  # type: ignore[attr-defined]
        return None

    def _stamps(self, topic: str) -> np.ndarray:
        enc = self._src.topics[topic].encoding
        out: list[int] = []
        for _t, _lt, raw in self._src.iter_raw({topic}):
            s = raw_stamp_ns(enc, raw)
            msg = self._decode(topic, raw) if s is None else None
            out.append(s if s is not None else stamp_ns(msg) if msg is not None else _lt)
        return np.asarray(out, dtype=np.int64)

    def iter_images(self) -> Iterator[ImageMessage]:
        """The messages of :attr:`image_topic` in stamp order, streamed.

        Two passes over the topic: the first reads only the stamps (from the serialized
        header where the encoding allows) and finds how far any message lies after its place
        in stamp order (``depth``); the second yields the messages through a heap holding at
        most ``depth + 1`` of them. In an ordered bag ``depth`` is 0 and one message is held.
        After a truncated file, :attr:`truncated` is set when the stream ends.
        """
        topic = self.image_topic
        msgtype = self._type(topic)
        stamps = self._stamps(topic)
        n = stamps.size
        rank = np.empty(n, dtype=np.int64)
        rank[np.argsort(stamps, kind="stable")] = np.arange(n)
        depth = int(np.max(np.arange(n) - rank)) if n else 0
        if depth:
            moved = int(np.count_nonzero(rank != np.arange(n)))
            self.notes.append(
                f"{topic}: {moved} image messages out of stamp order in the file (up to {depth} "
                "places); reordered by header.stamp"
            )
        dup = n - np.unique(stamps).size
        if dup:
            self.notes.append(
                f"{topic}: {dup} image messages repeat the header.stamp of another (an unset "
                "stamp is 0); they keep their file order"
            )
        heap: list[tuple[int, ImageMessage]] = []
        for i, (_t, log_time, raw) in enumerate(self._src.iter_raw({topic})):
            if i >= n:  # cannot happen: the second pass reads what the first read
                break
            decoded = self._decode(topic, raw)
            f = image_fields(decoded) if decoded is not None else _NO_IMAGE
            r = int(rank[i])
            msg = ImageMessage(
                frame=r,
                t_ns=int(stamps[i]),
                log_time_ns=log_time,
                topic=topic,
                msgtype=msgtype,
                kind=IMAGE_TYPES[msgtype],
                **f,
            )
            heapq.heappush(heap, (r, msg))
            while len(heap) > depth:
                yield heapq.heappop(heap)[1]
        while heap:
            yield heapq.heappop(heap)[1]

    def count_images(self) -> int:
        """Number of messages on :attr:`image_topic` (as the files declare it)."""
        return self._src.topics[self.image_topic].count

    def camera(self) -> CameraModel | None:
        """The camera calibration on :attr:`calib_topic` (its first usable message), or ``None``."""
        topic = self.calib_topic
        if topic is None:
            return None
        for _t, _lt, raw in self._src.iter_raw({topic}):
            msg = self._decode(topic, raw)
            cam = None if msg is None else camera_from_message(msg, topic, self.notes)
            if cam is not None:
                return cam
        return None

    def truth(self) -> Trajectory | None:
        """Truth poses on :attr:`truth_topic` in the pad frame (NED/FRD), or ``None``.

        The conversion applied is appended to :attr:`notes` (to be printed on stderr).

        Raises
        ------
        InputError
            A transform topic without the child frame ``truth_frame`` (the message lists the
            child frames found), or as :attr:`truth_topic`.
        """
        topic = self.truth_topic
        if topic is None:
            return None
        msgtype = self._type(topic)
        samples = []
        children: set[str] = set()
        for _t, _lt, raw in self._src.iter_raw({topic}):
            msg = self._decode(topic, raw)
            if msg is None:
                continue
            got = list(truth_samples(msgtype, msg, self.truth_frame))
            if not got and msgtype in TF_TYPES:
                children.update(child_frames(msgtype, msg))
            samples.extend(got)
        if not samples:
            if msgtype in TF_TYPES:
                raise InputError(
                    f"{self.path}: {topic} has no transform to child frame {self.truth_frame}; "
                    f"child frames there: {_candidates(sorted(children))} (--truth-frame)"
                )
            return None
        return trajectory_from_samples(samples, topic, self.notes)

    # ---------------------------------------------------------------------------- summary

    def choices(self) -> dict[str, dict[str, str | None]]:
        """The topics vislog will use and why: ``{"images", "calibration", "truth"}`` ->
        ``{"topic": name or None, "reason": why}`` (``truth`` also has ``"frame"``, the
        ``--truth-frame``). Where no topic can be chosen, ``topic`` is None and ``reason`` is
        what the command using it would say (no such topic, several: name one with a flag)."""
        images: dict[str, str | None]
        calib: dict[str, str | None]
        try:
            image = self.image_topic
            images = {
                "topic": image,
                "reason": "named (--image-topic)" if self._image else "the only image topic",
            }
            c = self.calib_topic
            calib = {
                "topic": c,
                "reason": (
                    (
                        "named (--calib-topic)"
                        if self._calib_reason == "named"
                        else self._calib_reason
                    )
                    if c
                    else "none pairs with the image topic; give --calib FILE (or --calib-topic)"
                ),
            }
        except InputError as err:
            images = {"topic": None, "reason": str(err).split(": ", 1)[-1]}
            calib = {"topic": None, "reason": "no image topic chosen"}
        truth: dict[str, str | None] = {"topic": None, "reason": "", "frame": self.truth_frame}
        try:
            t = self.truth_topic
            truth["topic"] = t
            if t is None:
                tf = self.transform_topics
                truth["reason"] = "none" + (
                    f"; transforms on {', '.join(tf)}: follow a child frame with --truth-frame"
                    if tf
                    else ""
                )
            elif self._truth is not None:
                truth["reason"] = "named (--truth-topic)"
            elif self.truth_frame:
                truth["reason"] = f"transforms to child frame {self.truth_frame} (--truth-frame)"
            else:
                truth["reason"] = "the only pose topic"
        except InputError as err:
            truth["reason"] = str(err).split(": ", 1)[-1]
        return {"images": images, "calibration": calib, "truth": truth}

    def uses(self) -> dict[str, str]:
        """What vislog will use: ``{"images", "calibration", "truth"}`` -> a topic or a reason."""
        ch = self.choices()
        out: dict[str, str] = {}
        im = ch["images"]
        out["images"] = im["topic"] or str(im["reason"])
        c = ch["calibration"]
        if im["topic"] is None:
            out["calibration"] = "-"
        elif c["topic"]:
            why = "named" if c["reason"] == "named (--calib-topic)" else c["reason"]
            out["calibration"] = f"{c['topic']} ({why})"
        else:
            out["calibration"] = "none in the recording (--calib)"
        t = ch["truth"]
        if t["topic"]:
            out["truth"] = str(t["topic"]) + (
                f" (child frame {self.truth_frame})" if self.truth_frame else ""
            )
        else:
            out["truth"] = str(t["reason"])
        return out

    def describe(self) -> dict[str, Any]:
        """What ``vislog info --json`` prints for a recording (keys: ``docs/log-format.md``).

        Returns
        -------
        dict
            ``file``, ``kind``, ``truncated``, ``message_count``, ``start_ns``/``end_ns``
            (recorder time of the first and last message, ns, or None), ``duration_s``,
            ``topics`` (``topic``, ``type``, ``count``, ``rate_hz``, ``encoding``), ``uses``
            (:meth:`choices`) and ``notes``.
        """
        return {
            "file": str(self.path),
            "kind": self.kind,
            "truncated": bool(self.truncated),
            "message_count": int(sum(t.count for t in self.topics)),
            "start_ns": self._src.start_ns,
            "end_ns": self._src.end_ns,
            "duration_s": self.duration_s,
            "topics": [
                {
                    "topic": t.name,
                    "type": t.msgtype,
                    "count": t.count,
                    "rate_hz": self.rate_hz(t.name),
                    "encoding": t.encoding,
                }
                for t in self.topics
            ],
            "uses": self.choices(),
            "notes": list(self.notes),
        }

    def summary(self) -> str:
        """A concise text for ``vislog info``: topics, types, counts, rates, duration, uses.

        The lines ``images: ...``, ``calibration: ...``, ``truth: ...`` say what vislog will
        use (:meth:`uses`); an indented line under images and truth says why.
        """
        lines = [
            f"recording: {self.path} ({self.kind})",
            f"duration: {self.duration_s:.3f} s (recorder time), "
            f"{sum(t.count for t in self.topics)} messages"
            + (", truncated" if self.truncated else ""),
        ]
        w_t = max([len("topic"), *(len(t.name) for t in self.topics)])
        w_y = max([len("type"), *(len(t.msgtype) for t in self.topics)])
        lines.append(f"{'topic':<{w_t}}  {'type':<{w_y}}  {'count':>7}  {'rate_hz':>8}")
        for t in self.topics:
            r = self.rate_hz(t.name)
            rate = f"{r:8.2f}" if r is not None else f"{'-':>8}"
            lines.append(f"{t.name:<{w_t}}  {t.msgtype:<{w_y}}  {t.count:>7}  {rate}")
        ch = self.choices()
        for role, what in self.uses().items():
            lines.append(f"{role}: {what}")
            c = ch[role]
            if role != "calibration" and c["topic"]:
                lines.append(f"  ({c['reason']})")
        return "\n".join(lines)


def open_recording(
    path: str | Path,
    *,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    truth_topic: str | None = None,
    truth_frame: str | None = None,
) -> Recording:
    """Open a rosbag2 directory, a ``.mcap``, ``.db3`` or ROS 1 ``.bag`` file.

    Parameters
    ----------
    path : str or Path
        The recording.
    image_topic, calib_topic, truth_topic : str, optional
        Topics to use in place of the automatic choice (the CLI's ``--image-topic``,
        ``--calib-topic``, ``--truth-topic``).
    truth_frame : str, optional
        Child frame id whose transforms (``/tf``, FrameTransform) are the truth
        (``--truth-frame``).

    Raises
    ------
    InputError
        Missing or unreadable recording, a missing split file, a named topic that is absent.
    """
    return Recording(
        open_source(path),
        image_topic=image_topic,
        calib_topic=calib_topic,
        truth_topic=truth_topic,
        truth_frame=truth_frame,
    )


def require_camera(rec: Recording) -> CameraModel:
    """The recording's calibration for its image topic, or the error that names ``--calib``.

    Raises
    ------
    InputError
        No calibration topic pairs with the image topic, or its messages are unusable.
    """
    cam = rec.camera()
    if cam is not None:
        return cam
    topic = rec.calib_topic
    why = (
        f"its calibration topic {topic} holds no usable calibration"
        if topic
        else "no CameraInfo/CameraCalibration topic pairs with it"
    )
    raise InputError(
        f"{rec.path}: no camera calibration for image topic {rec.image_topic} ({why}); "
        "give a calibration file with --calib (or the topic with --calib-topic)"
    )


def is_recording(path: str | Path) -> bool:
    """Whether ``path`` is a recording for :func:`open_recording` rather than a vislog log.

    True for a directory with ``metadata.yaml``, a ROS 1 bag, a sqlite3 file, and an MCAP
    file with an image topic (:data:`~vislog.io.recording._messages.IMAGE_TYPES`) but no
    ``vislog.FeatureTracks`` topic (that is a vislog track log; the annotated video of
    ``vislog track --annotate`` has images only, and is a recording).
    Reads the signature, and for MCAP its summary (the whole file only when it has none).
    """
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    if not p.is_file():
        return False
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith((ROS1_MAGIC, SQLITE_MAGIC)):
        return True
    if not head.startswith(MCAP_MAGIC):
        return False
    types = {t.msgtype for t in McapSource(p, [p], kind="mcap").topics.values()}
    return bool(types & IMAGE_TYPES.keys()) and "vislog.FeatureTracks" not in types
