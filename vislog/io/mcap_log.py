"""vislog track logs in MCAP: writing, lenient reading, and a summary for ``vislog info``.

Layout (``docs/log-format.md``; ecosystem.md §7.1): profile ``""``, JSON messages with
``jsonschema`` schemas, zstd chunks of 1 MiB, ``library = "vislog <version>"``, messages in
time order with ``log_time = publish_time = t_ns``:

========================== ============================== =======================================
topic                      schema                         content
========================== ============================== =======================================
``/vislog/tracks``         ``vislog.FeatureTracks``       one message per camera frame
``/camera/calibration``    ``foxglove.CameraCalibration`` one message (K, D, R, P row-major)
``/vislog/reference``      ``vislog.Reference``           one message; image as a PNG attachment
``/vislog/truth/pose``     ``foxglove.PoseInFrame``       ``pad_ned``: p_w_b, q_w_b (xyzw)
``/vislog/truth/twist``    ``vislog.TwistInFrame``        ``body_frd``: v_b, omega_b
``/vislog/estimate/pose``  ``foxglove.PoseInFrame``       as truth
``/vislog/estimate/twist`` ``vislog.TwistInFrame``        as truth
``/vislog/estimate/status`` ``vislog.EstimateStatus``     frame, pose_status, velocity_status
``/vislog/controls``       ``vislog.HelicopterControls``  simulator inputs
========================== ============================== =======================================

Foxglove quaternions are ``(x, y, z, w)``; vislog's are ``(w, x, y, z)``: the conversion happens
here only. NaN values are written as JSON ``null`` and read back as NaN.

Reading is one linear pass over the records (no reliance on the summary section), so a file cut
mid-chunk or never finished still yields every complete message, with ``truncated=True``
(ecosystem.md §1 "Pattern for vislog"). Chunks are unpacked here with ``struct``; the tracks
are decoded by pyarrow's JSON reader (C++, on its thread pool) when their messages have the plain
``vislog.FeatureTracks`` layout, and every other JSON message (and any tracks that don't) with
``orjson`` while the garbage collector is paused. ROS 2 bags (profile ``ros2``, ``cdr``) are read for
``sensor_msgs/msg/CameraInfo`` (camera) and ``geometry_msgs/msg/PoseStamped`` (truth poses).
"""

from __future__ import annotations

import contextlib
import gc
import io
import os
import struct
import sys
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson

from vislog import __version__
from vislog.data import Reference, TrackLog, Trajectory, in_frame_order
from vislog.errors import InputError
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_FRD_FLU, R_NED_ENU
from vislog.geometry.so3 import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from vislog.io import schemas as S
from vislog.io._arrow import to_numpy
from vislog.io.atomic import CountingWriter, atomic_output, is_stdio

__all__ = [
    "MCAP_MAGIC",
    "LogData",
    "Passthrough",
    "RawAttachment",
    "RawChannel",
    "TopicInfo",
    "is_mcap",
    "log_info",
    "read_log",
    "write_log",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
CHUNK_SIZE = 1024 * 1024
LIBRARY = f"vislog {__version__}"

# MCAP opcodes (mcap spec).
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = 0x09, 0x0C, 0x0F

_ROS_CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
_ROS_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"

# Frame ids taken as ENU (REP-103/105); the body is then FLU.
_ENU_NAMES = frozenset({"map", "odom", "world", "earth", "enu"})


# --------------------------------------------------------------------------------------------
# Records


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


# --------------------------------------------------------------------------------------------
# Writing


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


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
        from vislog.io._mcap_writer import write_mcap

        if self.times:
            t = np.concatenate(self.times)
            order = np.argsort(t, kind="stable")
            data = self.data
            write_mcap(
                stream,
                profile="",
                library=LIBRARY,
                schemas=self.schema_list,
                channels=self.channels,
                log_time=t[order],
                publish_time=np.concatenate(self.pub)[order],
                sequence=np.concatenate(self.seq)[order],
                channel=np.concatenate(self.chan)[order],
                data=[data[i] for i in order.tolist()],
                attachments=attachments,
                metadata=metadata,
                chunk_size=CHUNK_SIZE,
            )
        else:
            z = np.zeros(0, dtype=np.int64)
            write_mcap(
                stream,
                profile="",
                library=LIBRARY,
                schemas=self.schema_list,
                channels=self.channels,
                log_time=z,
                publish_time=z,
                sequence=z,
                channel=z,
                data=[],
                attachments=attachments,
                metadata=metadata,
                chunk_size=CHUNK_SIZE,
            )


def _tracks_payloads(tracks: TrackLog) -> tuple[np.ndarray, list[bytes]]:
    order = np.lexsort((tracks.feature_id, tracks.frame))
    frame = tracks.frame[order]
    n = frame.shape[0]
    if n == 0:
        return np.zeros(0, np.int64), []
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    ends = np.r_[starts[1:], n]
    t_frame = tracks.t_ns[order][starts]
    ids = tracks.feature_id[order].tolist()
    cols = {"u_px": tracks.u_px[order], "v_px": tracks.v_px[order]}
    if tracks.du_pxps is not None and tracks.dv_pxps is not None:
        cols["du_pxps"] = tracks.du_pxps[order]
        cols["dv_pxps"] = tracks.dv_pxps[order]
    # Python lists slice and serialise faster than numpy views; orjson writes NaN as null
    # (inf is made NaN first).
    lists = [(k, np.where(np.isfinite(v), v, np.nan).tolist()) for k, v in cols.items()]
    frames = frame[starts].tolist()
    times = t_frame.tolist()
    dumps = orjson.dumps
    out = []
    for j, (a, b) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        msg: dict[str, Any] = {"timestamp": _stamp(times[j]), "frame": frames[j], "ids": ids[a:b]}
        for k, v in lists:
            msg[k] = v[a:b]
        out.append(dumps(msg))
    return t_frame, out


def _finite_rows(a: np.ndarray) -> list[list[float]]:
    """Rows as Python lists with inf made NaN (orjson writes NaN as null)."""
    return np.where(np.isfinite(a), a, np.nan).tolist()


def _sec_nsec(t_ns: np.ndarray) -> tuple[list[int], list[int]]:
    t = np.asarray(t_ns, dtype=np.int64)
    return (t // 1_000_000_000).tolist(), (t % 1_000_000_000).tolist()


def _pose_payloads(traj: Trajectory) -> list[bytes]:
    rows = _finite_rows(np.column_stack([traj.p_w_b, traj.q_w_b]))  # x y z qw qx qy qz
    secs, nsecs = _sec_nsec(traj.t_ns)
    frame_id = S.FRAME_PAD
    dumps = orjson.dumps
    return [
        dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": frame_id,
                "pose": {
                    "position": {"x": r[0], "y": r[1], "z": r[2]},
                    # Foxglove's order is x, y, z, w.
                    "orientation": {"x": r[4], "y": r[5], "z": r[6], "w": r[3]},
                },
            }
        )
        for sec, nsec, r in zip(secs, nsecs, rows, strict=True)
    ]


def _twist_payloads(traj: Trajectory) -> list[bytes]:
    n = len(traj)
    v = traj.v_b if traj.v_b is not None else np.full((n, 3), np.nan)
    w = traj.omega_b if traj.omega_b is not None else np.full((n, 3), np.nan)
    rows = _finite_rows(np.column_stack([v, w]))
    secs, nsecs = _sec_nsec(traj.t_ns)
    frame_id = S.FRAME_BODY
    dumps = orjson.dumps
    return [
        dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": frame_id,
                "linear": {"x": r[0], "y": r[1], "z": r[2]},
                "angular": {"x": r[3], "y": r[4], "z": r[5]},
            }
        )
        for sec, nsec, r in zip(secs, nsecs, rows, strict=True)
    ]


def _camera_payload(camera: CameraModel, t_ns: int) -> bytes:
    model = {"none": "plumb_bob", "equidistant": "kannala_brandt"}.get(camera.model, camera.model)
    D = camera.D if camera.model != "none" else np.zeros(5)
    P = np.zeros((3, 4))
    P[:, :3] = camera.K
    return orjson.dumps(
        {
            "timestamp": _stamp(t_ns),
            "frame_id": "camera_optical",
            "width": int(camera.width),
            "height": int(camera.height),
            "distortion_model": model,
            "D": D.tolist(),
            "K": camera.K.ravel().tolist(),
            "R": np.eye(3).ravel().tolist(),
            "P": P.ravel().tolist(),
        }
    )


def _reference_payload(ref: Reference, t_ns: int, image_name: str | None) -> bytes:
    assert ref.R_w_c0 is not None and ref.p_w_c0 is not None
    return orjson.dumps(
        {
            "timestamp": _stamp(t_ns),
            "distance_m": float(ref.distance_m),
            "normal_c0": ref.normal_c0.tolist(),
            "ids": ref.feature_ids.tolist(),
            "u_px": ref.uv_px[:, 0].tolist(),
            "v_px": ref.uv_px[:, 1].tolist(),
            "p_w_c0_m": ref.p_w_c0.tolist(),
            "q_w_c0": quat_wxyz_from_matrix(ref.R_w_c0).tolist(),
            "R_w_c0": ref.R_w_c0.ravel().tolist(),
            "q_b_c": quat_wxyz_from_matrix(ref.R_b_c).tolist(),
            "R_b_c": ref.R_b_c.ravel().tolist(),
            "p_b_c_m": ref.p_b_c.tolist(),
            "image_name": image_name,
        }
    )


def _frame_times(
    frames: np.ndarray, tracks: TrackLog | None, estimates: Trajectory | None
) -> np.ndarray:
    """Time stamps (ns) of per-frame status rows.

    Frames that have observations take the tracks' time; if some have none, the estimates'
    times are used when they match the rows 1:1, else the missing frames' times are
    interpolated (extrapolated linearly at the ends) from the tracks' frame -> time map.
    """
    if tracks is not None and tracks.n_observations:
        uf, idx = np.unique(tracks.frame, return_index=True)
        tf = tracks.t_ns[idx]
        pos = np.clip(np.searchsorted(uf, frames), 0, uf.size - 1)
        hit = uf[pos] == frames
        if np.all(hit):
            return np.asarray(tf[pos], dtype=np.int64)
        if estimates is not None and len(estimates) == frames.shape[0]:
            return estimates.t_ns
        out = np.asarray(tf[pos], dtype=np.int64).copy()
        miss = ~hit
        if uf.size == 1:
            raise ValueError("estimate_status has frames without tracks and no time base for them")
        fx, tx = uf.astype(np.float64), tf.astype(np.float64)
        t_miss = np.interp(frames[miss], fx, tx)
        lo, hi = frames[miss] < fx[0], frames[miss] > fx[-1]
        t_miss[lo] = tx[0] + (frames[miss][lo] - fx[0]) * (tx[1] - tx[0]) / (fx[1] - fx[0])
        t_miss[hi] = tx[-1] + (frames[miss][hi] - fx[-1]) * (tx[-1] - tx[-2]) / (fx[-1] - fx[-2])
        out[miss] = np.rint(t_miss).astype(np.int64)
        return out
    if estimates is not None and len(estimates) == frames.shape[0]:
        return estimates.t_ns
    raise ValueError(
        "estimate_status needs tracks (its frames' times) or estimates that match it 1:1"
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
    """
    out = _Out()
    first = []
    if tracks is not None and tracks.n_observations:
        first.append(int(tracks.t_ns.min()))
    for tr in (truth, estimates):
        if tr is not None and len(tr):
            first.append(int(tr.t_ns.min()))
    if controls is not None and len(controls["t_ns"]):
        first.append(int(np.min(controls["t_ns"])))
    t0 = max(min(first), 0) if first else 0

    written: set[str] = set()
    if camera is not None:
        ch = out.json_channel(S.TOPIC_CALIBRATION)
        out.messages(ch, np.array([t0]), [_camera_payload(camera, t0)])
        written.add(S.TOPIC_CALIBRATION)
    image_name: str | None = None
    attachments: list[RawAttachment] = []
    if reference is not None:
        if reference.image_path is not None:
            image_name = Path(reference.image_path).name
        if reference_image_png is not None:
            image_name = image_name or "pad_reference.png"
            attachments.append(
                RawAttachment(image_name, "image/png", t0, t0, bytes(reference_image_png))
            )
        ch = out.json_channel(S.TOPIC_REFERENCE)
        out.messages(ch, np.array([t0]), [_reference_payload(reference, t0, image_name)])
        written.add(S.TOPIC_REFERENCE)
    elif reference_image_png is not None:
        attachments.append(
            RawAttachment("pad_reference.png", "image/png", t0, t0, bytes(reference_image_png))
        )
    if tracks is not None:
        t_frame, payloads = _tracks_payloads(tracks)
        out.messages(out.json_channel(S.TOPIC_TRACKS), t_frame, payloads)
        written.add(S.TOPIC_TRACKS)
    for traj, tp, tt in (
        (truth, S.TOPIC_TRUTH_POSE, S.TOPIC_TRUTH_TWIST),
        (estimates, S.TOPIC_ESTIMATE_POSE, S.TOPIC_ESTIMATE_TWIST),
    ):
        if traj is None:
            continue
        out.messages(out.json_channel(tp), traj.t_ns, _pose_payloads(traj))
        written.add(tp)
        if traj.v_b is not None or traj.omega_b is not None:
            out.messages(out.json_channel(tt), traj.t_ns, _twist_payloads(traj))
            written.add(tt)
    if estimate_status is not None:
        frames = np.asarray(estimate_status[0], dtype=np.int64)
        time_base = tracks
        if time_base is None and isinstance(passthrough, LogData):
            time_base = passthrough.tracks  # the input's tracks, copied raw
        t_st = _frame_times(frames, time_base, estimates)
        ps = [str(s) for s in estimate_status[1]]
        vs = [str(s) for s in estimate_status[2]]
        payloads = [
            orjson.dumps(
                {"timestamp": _stamp(t), "frame": f, "pose_status": p, "velocity_status": v}
            )
            for t, f, p, v in zip(t_st.tolist(), frames.tolist(), ps, vs, strict=True)
        ]
        out.messages(out.json_channel(S.TOPIC_ESTIMATE_STATUS), t_st, payloads)
        written.add(S.TOPIC_ESTIMATE_STATUS)
    if controls is not None:
        tc = np.asarray(controls["t_ns"], dtype=np.int64)
        keys = ("T_M_N", "T_T_N", "a1s_rad", "b1s_rad")
        vals = [np.asarray(controls[k], dtype=np.float64).tolist() for k in keys]
        payloads = [
            orjson.dumps(
                {
                    "timestamp": _stamp(t),
                    **{k: _none_if_nan(v) for k, v in zip(keys, row, strict=True)},
                }
            )
            for t, *row in zip(tc.tolist(), *vals, strict=True)
        ]
        out.messages(out.json_channel(S.TOPIC_CONTROLS), tc, payloads)
        written.add(S.TOPIC_CONTROLS)

    md: dict[str, dict[str, str]] = {}
    pt = passthrough.passthrough if isinstance(passthrough, LogData) else passthrough
    if pt is not None:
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
    vislog_md = {"version": __version__}
    if metadata is not None:
        vislog_md.update({str(k): str(v) for k, v in metadata.get("vislog", {}).items()})
        for name, values in metadata.items():
            if name != "vislog":
                md[name] = {str(k): str(v) for k, v in values.items()}
    md["vislog"] = vislog_md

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


def _none_if_nan(v: float) -> float | None:
    return v if np.isfinite(v) else None


# --------------------------------------------------------------------------------------------
# Reading: one linear pass over the records


@dataclass
class _Store:
    log_time: list[int] = field(default_factory=list)
    publish_time: list[int] = field(default_factory=list)
    sequence: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)


@dataclass
class _Scan:
    profile: str = ""
    library: str = ""
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    stores: dict[int, _Store] = field(default_factory=dict)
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


def _handle_record(scan: _Scan, op: int, buf: memoryview, start: int, end: int) -> None:
    """Schema, channel, attachment, metadata or header record in ``buf[start:end]``."""
    c = _Cursor(buf, start, end)
    if op == _OP_SCHEMA:
        sid = c.u16()
        name = c.string()
        enc = c.string()
        scan.schemas[sid] = (name, enc, c.blob32())
    elif op == _OP_CHANNEL:
        cid = c.u16()
        sid = c.u16()
        topic = c.string()
        enc = c.string()
        scan.channels[cid] = (sid, topic, enc, c.str_map())
        scan.stores.setdefault(cid, _Store())
    elif op == _OP_ATTACHMENT:
        log_time = c.u64()
        create_time = c.u64()
        name = c.string()
        media = c.string()
        scan.attachments.append(RawAttachment(name, media, log_time, create_time, c.blob64()))
    elif op == _OP_METADATA:
        name = c.string()
        scan.metadata[name] = c.str_map()
    elif op == _OP_HEADER:
        scan.profile = c.string()
        scan.library = c.string()


_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log, publish time
_REC_HEAD = struct.Struct("<BQ")


def _scan_chunk(scan: _Scan, records: bytes) -> None:
    """Messages (and schemas/channels) of one decompressed chunk, appended to ``scan``."""
    buf = memoryview(records)
    n = len(records)
    pos = 0
    stores = scan.stores
    unpack_msg = _MSG_HEAD.unpack_from
    unpack_head = _REC_HEAD.unpack_from
    current: int = -1
    st: _Store | None = None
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
        if op == _OP_MESSAGE and length >= 22:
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
        elif op in (_OP_SCHEMA, _OP_CHANNEL):
            _handle_record(scan, op, buf, pos + 9, end)
            current = -1
        pos = end


def _scan(data: bytes, name: str) -> _Scan:
    scan = _Scan()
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
            if op == _OP_FOOTER:
                scan.footer = True
                if data[end : end + len(MCAP_MAGIC)] != MCAP_MAGIC:
                    scan.warnings.append(f"{name}: the closing magic is missing (data intact)")
                break
            pos = end
            continue
        if op == _OP_CHUNK:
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
        elif op == _OP_MESSAGE:
            cid, seq, log_time, pub = struct.unpack_from("<HIQQ", data, body)
            st = scan.stores.get(cid)
            if st is None:
                scan.orphans += 1
            else:
                st.log_time.append(log_time)
                st.publish_time.append(pub)
                st.sequence.append(seq)
                st.data.append(data[body + 22 : end])
        elif op == _OP_DATA_END:
            scan.data_end = True
        elif op == _OP_FOOTER:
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


def _cut(scan: _Scan, name: str, pos: int) -> None:
    scan.truncated = True
    scan.warnings.append(
        f"{name}: the log is truncated at byte {pos} (cut inside a record); every complete "
        "message before the cut was read"
    )


def _load(
    source: str | os.PathLike[str] | IO[bytes] | bytes, label: str | None = None
) -> tuple[bytes, str]:
    data, name = _load_raw(source)
    name = label or name
    if not data:
        raise InputError(f"log {name} is empty; expected an MCAP file")
    if not is_mcap(data[:8]):
        hint = (
            "it looks like a CSV: use `vislog export TRACKS.csv --calib CAM.yaml "
            "--reference REF.yaml -o LOG.mcap` to convert it"
            if data[:64].lstrip()[:1].isalpha()
            else "give a log written by vislog (or another MCAP writer)"
        )
        raise InputError(f"log {name} is not an MCAP file (bad magic); {hint}")
    return data, name


def _load_raw(source: str | os.PathLike[str] | IO[bytes] | bytes) -> tuple[bytes, str]:
    if isinstance(source, bytes | bytearray | memoryview):
        data, name = bytes(source), "<bytes>"
    elif isinstance(source, str | os.PathLike):
        if is_stdio(source):
            data, name = sys.stdin.buffer.read(), "stdin"
        else:
            p = Path(source)
            if not p.exists():
                raise InputError(f"log {p} does not exist; check the path")
            if p.is_dir():
                raise InputError(f"log {p} is a directory; give an MCAP file")
            try:
                data, name = p.read_bytes(), str(p)
            except OSError as err:
                raise InputError(f"cannot read log {p}: {err.strerror}") from None
    else:
        data, name = source.read(), str(getattr(source, "name", "<stream>"))
    return data, name


def _scan_source(
    source: str | os.PathLike[str] | IO[bytes] | bytes, label: str | None = None
) -> tuple[_Scan, str]:
    data, name = _load(source, label)
    return _scan(data, name), name


# --------------------------------------------------------------------------------------------
# Decoding


@contextlib.contextmanager
def _no_gc() -> Iterator[None]:
    """Pause the cyclic garbage collector while millions of small objects are created.

    Decoding builds lists of floats only (no reference cycles); with the collector running,
    its repeated full passes over the young objects cost 3-4x the decoding itself.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _json_batch(datas: list[bytes], topic: str, warnings: list[str]) -> list[Any]:
    loads = orjson.loads
    with _no_gc():
        try:
            return [loads(d) for d in datas]
        except orjson.JSONDecodeError:
            pass
        out = []
        bad = 0
        for d in datas:
            try:
                out.append(loads(d))
            except orjson.JSONDecodeError:
                bad += 1
    warnings.append(f"{topic}: {bad} messages are not valid JSON and were skipped")
    return out


def _stamp_ns(msgs: list[Any], log_time: list[int]) -> np.ndarray:
    try:
        return np.array(
            [m["timestamp"]["sec"] * 1_000_000_000 + m["timestamp"]["nsec"] for m in msgs],
            dtype=np.int64,
        )
    except (KeyError, TypeError):
        return np.asarray(log_time[: len(msgs)], dtype=np.int64)


def _floats(values: Iterable[Any], count: int | None = None) -> np.ndarray:
    """float64 array of numbers where ``None`` (JSON null) becomes NaN."""
    if count is not None:
        items = list(values) if not isinstance(values, list) else values
        try:
            return np.fromiter(items, dtype=np.float64, count=count)
        except TypeError:
            return np.array(items, dtype=np.float64)
    vals = list(values)
    return np.array(vals, dtype=np.float64) if vals else np.zeros(0)


def _chain_floats(msgs: list[Any], key: str, count: int) -> np.ndarray:
    from itertools import chain

    try:
        return np.fromiter(chain.from_iterable(m[key] for m in msgs), dtype=np.float64, count=count)
    except TypeError:  # nulls (NaN) present
        return np.array(list(chain.from_iterable(m[key] for m in msgs)), dtype=np.float64)


def _decode_tracks_impl(msgs: list[Any], log_time: list[int]) -> TrackLog:
    from itertools import chain

    t_msg = _stamp_ns(msgs, log_time)
    counts = np.fromiter((len(m["ids"]) for m in msgs), dtype=np.int64, count=len(msgs))
    frames = np.fromiter((m["frame"] for m in msgs), dtype=np.int64, count=len(msgs))
    ids = np.fromiter(
        chain.from_iterable(m["ids"] for m in msgs), dtype=np.int64, count=int(counts.sum())
    )
    total = int(counts.sum())
    u = _chain_floats(msgs, "u_px", total)
    v = _chain_floats(msgs, "v_px", total)
    du = dv = None
    if msgs and all("du_pxps" in m and "dv_pxps" in m for m in msgs):
        du = _chain_floats(msgs, "du_pxps", total)
        dv = _chain_floats(msgs, "dv_pxps", total)
    return _track_log(t_msg, counts, frames, ids, u, v, du, dv)


def _track_log(
    t_msg: np.ndarray,
    counts: np.ndarray,
    frames: np.ndarray,
    ids: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    du: np.ndarray | None,
    dv: np.ndarray | None,
) -> TrackLog:
    """A :class:`TrackLog` from per-message columns (``counts`` observations each), sorted by
    (frame, id) when the messages were not."""
    frame = np.repeat(frames, counts)
    t_ns = np.repeat(t_msg, counts)
    if not in_frame_order(frame, ids):
        order = np.lexsort((ids, frame))
        frame, ids, t_ns, u, v = frame[order], ids[order], t_ns[order], u[order], v[order]
        if du is not None and dv is not None:
            du, dv = du[order], dv[order]
    return TrackLog(t_ns=t_ns, frame=frame, feature_id=ids, u_px=u, v_px=v, du_pxps=du, dv_pxps=dv)


_ARROW_JSON: tuple[Any, Any] | None = None


def _arrow_json() -> tuple[Any, Any]:
    """pyarrow's JSON reader with the ``vislog.FeatureTracks`` schema (built on first use)."""
    global _ARROW_JSON
    if _ARROW_JSON is None:
        import pyarrow as pa
        import pyarrow.json as pj

        floats = pa.list_(pa.float64())
        schema = pa.schema(
            [
                ("timestamp", pa.struct([("sec", pa.int64()), ("nsec", pa.int64())])),
                ("frame", pa.int64()),
                ("ids", pa.list_(pa.int64())),
                ("u_px", floats),
                ("v_px", floats),
                ("du_pxps", floats),
                ("dv_pxps", floats),
            ]
        )
        parse = pj.ParseOptions(
            explicit_schema=schema, unexpected_field_behavior="ignore", newlines_in_values=False
        )
        _ARROW_JSON = (pj, parse)
    return _ARROW_JSON


def _arrow_tracks(datas: list[bytes], log_time: list[int]) -> TrackLog | None:
    """``vislog.FeatureTracks`` payloads decoded by pyarrow's JSON reader, or ``None``.

    The fast path for the common case: one compact JSON object per message (no newline inside),
    every message with ``frame``, ``ids``, ``u_px`` and ``v_px`` of matching lengths, and image
    velocities in all messages or in none. The payloads are joined into newline-delimited JSON
    and parsed in C++ on pyarrow's thread pool, without the GIL and without a Python object per
    number (about 1.7x faster than orjson on two cores, and it overlaps with estimation). Any
    other input returns ``None``, and the caller decodes with orjson, whose result (warnings and
    errors included) is the reference: ``tests/io/test_mcap_arrow_decode.py`` checks that both
    agree.
    """
    if not datas:
        return None
    buf = b"\n".join(datas)
    pj, parse = _arrow_json()
    import pyarrow as pa
    import pyarrow.compute as pc

    # Blocks of 1-16 MiB: several per batch for the thread pool, few enough for the whole log.
    read = pj.ReadOptions(block_size=min(max(len(buf) // 8, 1 << 20), 16 << 20), use_threads=True)
    try:
        tab = pj.read_json(pa.BufferReader(buf), read_options=read, parse_options=parse)
    except (pa.ArrowException, ValueError):
        # Also where a message spans lines: the part before its first newline is not a JSON
        # object. (Empty lines are skipped, so an empty message shows in the row count.)
        return None
    if tab.num_rows != len(datas):
        return None
    cols = {name: tab.column(name).combine_chunks() for name in tab.column_names}

    def lengths(name: str) -> np.ndarray | None:
        arr = cols[name]
        if arr.null_count:
            return None
        return to_numpy(pc.list_value_length(arr)).astype(np.int64)

    def values(name: str) -> np.ndarray:
        return to_numpy(cols[name].flatten())

    frames = cols["frame"]
    counts = lengths("ids")
    ids_flat = cols["ids"].flatten()
    if frames.null_count or counts is None or ids_flat.null_count:
        return None
    for name in ("u_px", "v_px"):
        n = lengths(name)
        if n is None or not np.array_equal(n, counts):
            return None
    du = dv = None
    vel_nulls = cols["du_pxps"].null_count + cols["dv_pxps"].null_count
    if vel_nulls == 0:
        for name in ("du_pxps", "dv_pxps"):
            n = lengths(name)
            if n is None or not np.array_equal(n, counts):
                return None
        du, dv = values("du_pxps"), values("dv_pxps")
    elif vel_nulls != 2 * len(datas):  # velocities in some messages only: orjson's rules apply
        return None
    ts = cols["timestamp"]
    sec, nsec = ts.field("sec"), ts.field("nsec")
    if ts.null_count or sec.null_count or nsec.null_count:
        t_msg = np.asarray(log_time[: len(datas)], dtype=np.int64)
    else:
        t_msg = to_numpy(sec) * 1_000_000_000 + to_numpy(nsec)
    ids = to_numpy(ids_flat)
    return _track_log(t_msg, counts, to_numpy(frames), ids, values("u_px"), values("v_px"), du, dv)


def _decode_track_payloads(
    datas: list[bytes], log_time: list[int], topic: str, warnings: list[str]
) -> TrackLog:
    """``vislog.FeatureTracks`` payloads as a :class:`TrackLog` (pyarrow, else orjson)."""
    fast = _arrow_tracks(datas, log_time)
    if fast is not None:
        return fast
    with _no_gc():
        msgs = _json_batch(datas, topic, warnings)
        return _decode_tracks_impl(msgs, log_time)


def _enu_frame(frame_id: str) -> bool:
    f = frame_id.strip().lstrip("/").lower()
    return f in _ENU_NAMES or f.endswith("_enu")


def _ned_frame(frame_id: str) -> bool:
    f = frame_id.strip().lstrip("/").lower()
    return f.endswith("ned")


def _to_ned(p: np.ndarray, q_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ENU world / FLU body -> NED world / FRD body (REP-103): ``R_ned_frd = M R_enu_flu F``."""
    R = matrix_from_quat_wxyz(q_wxyz)
    R_ned = R_NED_ENU @ R @ R_FRD_FLU
    return p @ R_NED_ENU.T, quat_wxyz_from_matrix(R_ned)


def _decode_poses(
    msgs: list[Any], log_time: list[int], topic: str, warnings: list[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = _stamp_ns(msgs, log_time)
    p = np.array(
        [[m["pose"]["position"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64
    ).reshape(-1, 3)
    q = np.array(
        [[m["pose"]["orientation"].get(k) for k in "wxyz"] for m in msgs], dtype=np.float64
    ).reshape(-1, 4)
    frame_ids = {str(m.get("frame_id", "")) for m in msgs}
    if any(_enu_frame(f) for f in frame_ids):
        warnings.append(
            f"{topic}: frame_id {sorted(frame_ids)[0]!r} taken as ENU with an FLU body; "
            "converted to NED/FRD"
        )
        enu = np.array([_enu_frame(str(m.get("frame_id", ""))) for m in msgs])
        p[enu], q[enu] = _to_ned(p[enu], q[enu])
    return t, p, q


def _decode_twists(
    msgs: list[Any], log_time: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = _stamp_ns(msgs, log_time)
    lin = np.array([[m["linear"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64)
    ang = np.array([[m["angular"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64)
    return t, lin.reshape(-1, 3), ang.reshape(-1, 3)


def _trajectory(
    poses: tuple[np.ndarray, np.ndarray, np.ndarray],
    twists: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
) -> Trajectory:
    t, p, q = poses
    order = np.argsort(t, kind="stable")
    t, p, q = t[order], p[order], q[order]
    v = w = None
    if twists is not None:
        tt, lin, ang = twists
        o2 = np.argsort(tt, kind="stable")
        tt, lin, ang = tt[o2], lin[o2], ang[o2]
        v = np.full((t.size, 3), np.nan)
        w = np.full((t.size, 3), np.nan)
        if tt.size:
            k = np.clip(np.searchsorted(tt, t), 0, tt.size - 1)
            hit = tt[k] == t
            v[hit], w[hit] = lin[k[hit]], ang[k[hit]]
        if np.all(np.isnan(v)):
            v = None
        if np.all(np.isnan(w)):
            w = None
    return Trajectory(t_ns=t, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)


def _decode_camera(msg: Mapping[str, Any], topic: str, warnings: list[str]) -> CameraModel | None:
    K = msg.get("K", msg.get("k"))
    D = msg.get("D", msg.get("d", []))
    try:
        K_arr = np.asarray(K, dtype=np.float64).ravel()
        if K_arr.size != 9 or K_arr[0] == 0:
            warnings.append(f"{topic}: the camera is uncalibrated (K[0] == 0); ignored")
            return None
        model = str(msg.get("distortion_model") or "")
        D_arr = np.asarray(D if D is not None else [], dtype=np.float64).ravel()
        if not model:
            model = (
                "plumb_bob"
                if D_arr.size in (4, 5)
                else ("none" if D_arr.size == 0 else "rational_polynomial")
            )
        return CameraModel(
            K=K_arr.reshape(3, 3),
            D=D_arr,
            model=model,
            width=int(msg.get("width", 0) or 0),
            height=int(msg.get("height", 0) or 0),
        )
    except (TypeError, ValueError) as err:
        warnings.append(f"{topic}: unusable camera calibration ({err}); ignored")
        return None


def _decode_reference(msg: Mapping[str, Any], topic: str, warnings: list[str]) -> Reference | None:
    try:
        R_w_c0 = (
            np.asarray(msg["R_w_c0"], dtype=np.float64).reshape(3, 3)
            if msg.get("R_w_c0") is not None
            else (matrix_from_quat_wxyz(msg["q_w_c0"]) if msg.get("q_w_c0") is not None else None)
        )
        R_b_c = (
            np.asarray(msg["R_b_c"], dtype=np.float64).reshape(3, 3)
            if msg.get("R_b_c") is not None
            else (matrix_from_quat_wxyz(msg["q_b_c"]) if msg.get("q_b_c") is not None else None)
        )
        kwargs: dict[str, Any] = {}
        if R_b_c is not None:
            kwargs["R_b_c"] = R_b_c
        if msg.get("p_b_c_m") is not None:
            kwargs["p_b_c"] = msg["p_b_c_m"]
        if msg.get("normal_c0") is not None:
            kwargs["normal_c0"] = msg["normal_c0"]
        return Reference(
            distance_m=float(msg["distance_m"]),
            feature_ids=np.asarray(msg.get("ids", []), dtype=np.int64),
            uv_px=np.column_stack([_floats(msg.get("u_px", [])), _floats(msg.get("v_px", []))]),
            R_w_c0=R_w_c0,
            p_w_c0=msg.get("p_w_c0_m"),
            **kwargs,
        )
    except (KeyError, TypeError, ValueError) as err:
        warnings.append(f"{topic}: unusable reference message ({err}); ignored")
        return None


def _ros_decoder(schema: tuple[str, str, bytes]) -> Any:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    name, enc, data = schema
    return DecoderFactory().decoder_for("cdr", Schema(id=1, name=name, encoding=enc, data=data))


def _ros_time(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _read_ros2(
    scan: _Scan, ros: dict[str, list[int]], warnings: list[str]
) -> tuple[CameraModel | None, Trajectory | None]:
    camera = None
    truth = None
    for cid in ros.get(_ROS_CAMERA_INFO, []):
        sid, topic = scan.channels[cid][0], scan.channels[cid][1]
        st = scan.stores[cid]
        if not st.data:
            continue
        dec = _ros_decoder(scan.schemas[sid])
        m = dec(st.data[0])
        camera = _decode_camera(
            {
                "K": list(m.k),
                "D": list(m.d),
                "distortion_model": m.distortion_model,
                "width": m.width,
                "height": m.height,
            },
            topic,
            warnings,
        )
        if camera is not None:
            break
    pose_channels = [c for c in ros.get(_ROS_POSE_STAMPED, []) if scan.stores[c].data]
    if pose_channels:

        def rank(c: int) -> tuple[int, str]:
            t = scan.channels[c][1].lower()
            return (0 if any(k in t for k in ("truth", "ground", "gt")) else 1, t)

        pose_channels.sort(key=rank)
        cid = pose_channels[0]
        sid, topic = scan.channels[cid][0], scan.channels[cid][1]
        if len(pose_channels) > 1:
            warnings.append(
                f"several PoseStamped topics; {topic} taken as the truth "
                f"(others: {', '.join(scan.channels[c][1] for c in pose_channels[1:])})"
            )
        dec = _ros_decoder(scan.schemas[sid])
        decoded = [dec(d) for d in scan.stores[cid].data]
        t = np.array([_ros_time(m.header.stamp) for m in decoded], dtype=np.int64)
        p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in decoded])
        q = np.array(
            [
                [
                    m.pose.orientation.w,
                    m.pose.orientation.x,
                    m.pose.orientation.y,
                    m.pose.orientation.z,
                ]
                for m in decoded
            ]
        )
        frames = [str(m.header.frame_id) for m in decoded]
        enu = np.array([_enu_frame(f) for f in frames])
        if np.any(enu):
            p[enu], q[enu] = _to_ned(p[enu], q[enu])
            warnings.append(
                f"{topic}: frame_id {frames[int(np.argmax(enu))]!r} taken as ENU with an FLU body "
                "(REP-103/105); converted to NED/FRD"
            )
        other = sorted({f for f, e in zip(frames, enu, strict=True) if not e and not _ned_frame(f)})
        if other:
            warnings.append(
                f"{topic}: frame_id {other[0]!r} is neither ENU nor NED by name; taken as NED "
                "(pad frame) with an FRD body, unconverted"
            )
        truth = _trajectory((t, p.reshape(-1, 3), q.reshape(-1, 4)), None)
    return camera, truth


def _pick(scan: _Scan, topic: str, schema_name: str) -> int | None:
    """Channel id of ``topic``, or else of the first JSON channel with ``schema_name``."""
    by_schema = None
    for cid, (sid, t, enc, _md) in scan.channels.items():
        sname = scan.schemas.get(sid, ("", "", b""))[0]
        if t == topic and enc == "json":
            return cid
        if by_schema is None and sname == schema_name and enc == "json":
            by_schema = cid
    return by_schema


def _topics(scan: _Scan) -> tuple[TopicInfo, ...]:
    out = []
    for cid, (sid, topic, enc, _md) in scan.channels.items():
        st = scan.stores[cid]
        name, senc, _ = scan.schemas.get(sid, ("", "", b""))
        out.append(
            TopicInfo(
                topic=topic,
                schema_name=name,
                schema_encoding=senc,
                message_encoding=enc,
                message_count=len(st.data),
                first_ns=min(st.log_time) if st.log_time else None,
                last_ns=max(st.log_time) if st.log_time else None,
            )
        )
    return tuple(out)


def _passthrough(scan: _Scan) -> Passthrough:
    chans = []
    for cid, (sid, topic, enc, md) in scan.channels.items():
        st = scan.stores[cid]
        name, senc, sdata = scan.schemas.get(sid, ("", "", b""))
        chans.append(
            RawChannel(
                topic=topic,
                message_encoding=enc,
                schema_name=name,
                schema_encoding=senc,
                schema_data=sdata,
                metadata=dict(md),
                log_time=np.asarray(st.log_time, dtype=np.int64),
                publish_time=np.asarray(st.publish_time, dtype=np.int64),
                sequence=np.asarray(st.sequence, dtype=np.int64),
                data=st.data,
            )
        )
    return Passthrough(tuple(chans), tuple(scan.attachments), dict(scan.metadata))


def read_log(
    source: str | os.PathLike[str] | IO[bytes] | bytes,
    *,
    require_tracks: bool = True,
    name: str | None = None,
    stream_tracks: bool = False,
    batch_frames: int = 4096,
) -> LogData:
    """Read a vislog MCAP log (or a ROS 2 bag) leniently.

    Parameters
    ----------
    source : str, PathLike, binary stream or bytes
        A path, ``"-"`` for stdin, a readable stream or the file's bytes.
    require_tracks : bool
        Raise when there is no ``/vislog/tracks`` channel (default). ``False`` reads logs
        without tracks (ROS 2 bags, truth-only logs).
    name : str, optional
        How messages name the source (default: the path, ``stdin`` or ``<bytes>``).
    stream_tracks : bool
        Leave ``tracks`` None and decode them lazily through ``track_batches`` instead, so a
        consumer can estimate one batch while the next is decoded (and memory stays bounded).
    batch_frames : int
        Messages per batch with ``stream_tracks``.

    Returns
    -------
    LogData
        ``truncated=True`` with a warning when the file was cut or damaged; every complete
        message is still in it.

    Raises
    ------
    InputError
        Missing or empty file, not MCAP (bad magic), no tracks topic (the message lists the
        topics that exist).
    """
    scan, name = _scan_source(source, name)
    # One pause of the cyclic collector for the whole decode: the temporaries (lists of
    # floats) are freed by reference counting before it runs again.
    with _no_gc():
        return _read_scanned(scan, name, require_tracks, stream_tracks, batch_frames)


def _read_scanned(
    scan: _Scan,
    name: str,
    require_tracks: bool,
    stream_tracks: bool = False,
    batch_frames: int = 4096,
) -> LogData:
    warnings = list(scan.warnings)
    topics = _topics(scan)

    def channel_msgs(cid: int | None) -> tuple[list[Any], list[int]] | None:
        if cid is None:
            return None
        st = scan.stores[cid]
        topic = scan.channels[cid][1]
        return _json_batch(st.data, topic, warnings), st.log_time

    tracks_cid = _pick(scan, S.TOPIC_TRACKS, "vislog.FeatureTracks")
    if tracks_cid is None and require_tracks:
        listing = ", ".join(f"{t.topic} ({t.schema_name or 'no schema'})" for t in topics)
        raise InputError(
            f"log {name} has no {S.TOPIC_TRACKS} topic (vislog.FeatureTracks); topics found: "
            f"{listing or '(none)'}; convert tracks with `vislog export TRACKS.csv ...`"
        )
    tracks = None
    batches: Iterator[TrackLog] | None = None
    if stream_tracks and tracks_cid is not None:
        batches = _track_batches(scan.stores[tracks_cid], name, warnings, batch_frames)
    else:
        if tracks_cid is not None:
            st = scan.stores[tracks_cid]
            try:
                tracks = _decode_track_payloads(st.data, st.log_time, S.TOPIC_TRACKS, warnings)
            except (KeyError, TypeError, ValueError) as err:
                raise InputError(_malformed(name, err)) from None

    camera = None
    got = channel_msgs(_pick(scan, S.TOPIC_CALIBRATION, "foxglove.CameraCalibration"))
    if got is not None and got[0]:
        camera = _decode_camera(got[0][0], S.TOPIC_CALIBRATION, warnings)
    reference = None
    got = channel_msgs(_pick(scan, S.TOPIC_REFERENCE, "vislog.Reference"))
    reference_png = None
    if got is not None and got[0]:
        reference = _decode_reference(got[0][0], S.TOPIC_REFERENCE, warnings)
        image_name = got[0][0].get("image_name")
        for att in scan.attachments:
            if att.name == image_name:
                reference_png = att.data
    if reference_png is None:
        pngs = [a for a in scan.attachments if a.media_type == "image/png"]
        if len(pngs) == 1:
            reference_png = pngs[0].data

    def traj(pose_topic: str, twist_topic: str) -> Trajectory | None:
        cid = next(
            (c for c, ch in scan.channels.items() if ch[1] == pose_topic and ch[2] == "json"), None
        )
        got_p = channel_msgs(cid)
        if got_p is None:
            return None
        try:
            poses = _decode_poses(*got_p, pose_topic, warnings)
            tcid = next(
                (c for c, ch in scan.channels.items() if ch[1] == twist_topic and ch[2] == "json"),
                None,
            )
            got_t = channel_msgs(tcid)
            twists = _decode_twists(*got_t) if got_t is not None else None
            return _trajectory(poses, twists)
        except (KeyError, TypeError, AttributeError, ValueError) as err:
            warnings.append(f"{pose_topic}: malformed messages ({err}); ignored")
            return None

    truth = traj(S.TOPIC_TRUTH_POSE, S.TOPIC_TRUTH_TWIST)
    estimates = traj(S.TOPIC_ESTIMATE_POSE, S.TOPIC_ESTIMATE_TWIST)

    status = None
    got = channel_msgs(_pick(scan, S.TOPIC_ESTIMATE_STATUS, "vislog.EstimateStatus"))
    if got is not None:
        msgs = got[0]
        status = (
            np.array([m.get("frame", -1) for m in msgs], dtype=np.int64),
            np.array([str(m.get("pose_status", "")) for m in msgs], dtype=object),
            np.array([str(m.get("velocity_status", "")) for m in msgs], dtype=object),
        )
    controls = None
    got = channel_msgs(_pick(scan, S.TOPIC_CONTROLS, "vislog.HelicopterControls"))
    if got is not None:
        msgs = got[0]
        controls = {"t_ns": _stamp_ns(msgs, got[1])}
        for k in ("T_M_N", "T_T_N", "a1s_rad", "b1s_rad"):
            controls[k] = _floats([m.get(k) for m in msgs])

    ros: dict[str, list[int]] = {}
    for cid, (sid, _topic, enc, _md) in scan.channels.items():
        if enc == "cdr" and sid in scan.schemas:
            ros.setdefault(scan.schemas[sid][0], []).append(cid)
    if ros:
        try:
            ros_camera, ros_truth = _read_ros2(scan, ros, warnings)
        except Exception as err:  # a broken CDR payload must not stop the JSON content
            warnings.append(f"ROS 2 messages could not be decoded ({type(err).__name__}: {err})")
            ros_camera, ros_truth = None, None
        camera = camera if camera is not None else ros_camera
        truth = truth if truth is not None else ros_truth

    return LogData(
        tracks=tracks,
        camera=camera,
        reference=reference,
        truth=truth,
        estimates=estimates,
        estimate_status=status,
        controls=controls,
        truncated=scan.truncated,
        warnings=warnings,
        topics=topics,
        metadata=dict(scan.metadata),
        attachments=tuple(scan.attachments),
        reference_image_png=reference_png,
        profile=scan.profile,
        library=scan.library,
        passthrough=_passthrough(scan),
        track_batches=batches,
    )


def _malformed(name: str, err: Exception) -> str:
    return (
        f"log {name}: {S.TOPIC_TRACKS} messages are malformed ({type(err).__name__}: "
        f"{err}); expected vislog.FeatureTracks"
    )


def _track_batches(st: Any, name: str, warnings: list[str], batch: int) -> Iterator[TrackLog]:
    """Decode the tracks channel ``batch`` messages at a time (each batch sorted by frame, id).

    Decoding in batches also keeps the decoded Python objects small and short-lived, which is
    faster than decoding everything at once (the allocator reuses the same memory).
    """
    n = len(st.data)
    for a in range(0, n, max(1, batch)):
        try:
            part = _decode_track_payloads(
                st.data[a : a + batch], st.log_time[a : a + batch], S.TOPIC_TRACKS, warnings
            )
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(_malformed(name, err)) from None
        yield part


def log_info(
    source: str | os.PathLike[str] | IO[bytes] | bytes, *, name: str | None = None
) -> dict[str, Any]:
    """Summary of a log for ``vislog info``; works on truncated and damaged files.

    Returns
    -------
    dict
        ``file, size_bytes, profile, library, truncated, warnings, message_count, start_s,
        end_s, duration_s, frames_with_tracks, observations, has_calibration, has_reference,
        has_truth, has_estimates, topics`` (list of ``{topic, schema, schema_encoding,
        message_encoding, messages, first_s, last_s}``), ``attachments`` (``{name, media_type,
        size_bytes}``), ``metadata``.
    """
    data, name = _load(source, name)
    scan = _scan(data, name)
    warnings = list(scan.warnings)
    topics = _topics(scan)
    firsts = [t.first_ns for t in topics if t.first_ns is not None]
    lasts = [t.last_ns for t in topics if t.last_ns is not None]
    frames_with_tracks = 0
    observations = 0
    cid = _pick(scan, S.TOPIC_TRACKS, "vislog.FeatureTracks")
    if cid is not None:
        msgs = _json_batch(scan.stores[cid].data, S.TOPIC_TRACKS, warnings)
        lens = [len(m.get("ids", ())) if isinstance(m, dict) else 0 for m in msgs]
        frames_with_tracks = sum(1 for n in lens if n)
        observations = sum(lens)

    def has(topic: str, *ros_schemas: str) -> bool:
        return any(
            t.message_count and (t.topic == topic or t.schema_name in ros_schemas) for t in topics
        )

    def s(ns: int | None) -> float | None:
        return None if ns is None else ns / 1e9

    start, end = (min(firsts), max(lasts)) if firsts else (None, None)
    return {
        "file": name,
        "size_bytes": len(data),
        "profile": scan.profile,
        "library": scan.library,
        "truncated": scan.truncated,
        "warnings": warnings,
        "message_count": sum(t.message_count for t in topics),
        "start_s": s(start),
        "end_s": s(end),
        "duration_s": None if start is None or end is None else (end - start) / 1e9,
        "frames_with_tracks": frames_with_tracks,
        "observations": observations,
        "has_calibration": has(S.TOPIC_CALIBRATION, _ROS_CAMERA_INFO),
        "has_reference": has(S.TOPIC_REFERENCE),
        "has_truth": has(S.TOPIC_TRUTH_POSE, _ROS_POSE_STAMPED),
        "has_estimates": has(S.TOPIC_ESTIMATE_POSE),
        "topics": [
            {
                "topic": t.topic,
                "schema": t.schema_name,
                "schema_encoding": t.schema_encoding,
                "message_encoding": t.message_encoding,
                "messages": t.message_count,
                "first_s": s(t.first_ns),
                "last_s": s(t.last_ns),
            }
            for t in sorted(topics, key=lambda t: t.topic)
        ],
        "attachments": [
            {"name": a.name, "media_type": a.media_type, "size_bytes": len(a.data)}
            for a in scan.attachments
        ],
        "metadata": dict(scan.metadata),
    }
