"""``read_log``: a vislog MCAP log (or a ROS 2 bag in MCAP) as a :class:`LogData`.

One scan of the records (:mod:`vislog.io.logs.mcap.scanner`), then each known topic decoded
(:mod:`vislog.io.logs.mcap.decode`, :mod:`vislog.io.logs.mcap.ros2`); every channel is also kept raw in
``LogData.passthrough`` so that a writer can copy it unchanged. The layout is in
``docs/log-format.md``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import IO, Any

import numpy as np

from vislog.data import Reference, TrackLog, Trajectory
from vislog.errors import InputError
from vislog.geometry.camera import CameraModel
from vislog.io.logs.mcap import schemas as S
from vislog.io.logs.mcap.decode import (
    build_trajectory,
    decode_camera,
    decode_poses,
    decode_reference,
    decode_track_payloads,
    decode_twists,
    float_array,
    json_batch,
    no_gc,
    stamp_ns,
)
from vislog.io.logs.mcap.records import LogData, Passthrough, RawChannel, TopicInfo
from vislog.io.logs.mcap.ros2 import read_ros2
from vislog.io.logs.mcap.scanner import Scan, scan_source

__all__ = ["read_log"]


def pick_channel(scan: Scan, topic: str, schema_name: str) -> int | None:
    """Channel id of ``topic``, or else of the first JSON channel with ``schema_name``."""
    by_schema = None
    for cid, (sid, t, enc, _md) in scan.channels.items():
        sname = scan.schemas.get(sid, ("", "", b""))[0]
        if t == topic and enc == "json":
            return cid
        if by_schema is None and sname == schema_name and enc == "json":
            by_schema = cid
    return by_schema


def topic_infos(scan: Scan) -> tuple[TopicInfo, ...]:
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


def passthrough_of(scan: Scan) -> Passthrough:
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
    scan, name = scan_source(source, name)
    # One pause of the cyclic collector for the whole decode: the temporaries (lists of
    # floats) are freed by reference counting before it runs again.
    with no_gc():
        return _read_scanned(scan, name, require_tracks, stream_tracks, batch_frames)


def _channel_msgs(
    scan: Scan, cid: int | None, warnings: list[str]
) -> tuple[list[Any], list[int]] | None:
    """The JSON messages (decoded) and log times of channel ``cid``; None without a channel."""
    if cid is None:
        return None
    st = scan.stores[cid]
    return json_batch(st.data, scan.channels[cid][1], warnings), st.log_time


def _read_tracks(
    scan: Scan,
    name: str,
    topics: tuple[TopicInfo, ...],
    warnings: list[str],
    require_tracks: bool,
    stream_tracks: bool,
    batch_frames: int,
) -> tuple[TrackLog | None, Iterator[TrackLog] | None]:
    """The tracks, decoded now, or as lazy batches with ``stream_tracks``."""
    tracks_cid = pick_channel(scan, S.TOPIC_TRACKS, "vislog.FeatureTracks")
    if tracks_cid is None:
        if require_tracks:
            listing = ", ".join(f"{t.topic} ({t.schema_name or 'no schema'})" for t in topics)
            raise InputError(
                f"log {name} has no {S.TOPIC_TRACKS} topic (vislog.FeatureTracks); topics "
                f"found: {listing or '(none)'}; convert tracks with `vislog export TRACKS.csv ...`"
            )
        return None, None
    st = scan.stores[tracks_cid]
    if stream_tracks:
        return None, _track_batches(st, name, warnings, batch_frames)
    try:
        return decode_track_payloads(st.data, st.log_time, S.TOPIC_TRACKS, warnings), None
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(_malformed(name, err)) from None


def _read_reference(scan: Scan, warnings: list[str]) -> tuple[Reference | None, bytes | None]:
    """The reference message and its PNG image (the named attachment, else the only PNG)."""
    reference = None
    reference_png = None
    got = _channel_msgs(scan, pick_channel(scan, S.TOPIC_REFERENCE, "vislog.Reference"), warnings)
    if got is not None and got[0]:
        reference = decode_reference(got[0][0], S.TOPIC_REFERENCE, warnings)
        image_name = got[0][0].get("image_name")
        for att in scan.attachments:
            if att.name == image_name:
                reference_png = att.data
    if reference_png is None:
        pngs = [a for a in scan.attachments if a.media_type == "image/png"]
        if len(pngs) == 1:
            reference_png = pngs[0].data
    return reference, reference_png


def _json_channel_id(scan: Scan, topic: str) -> int | None:
    return next((c for c, ch in scan.channels.items() if ch[1] == topic and ch[2] == "json"), None)


def _read_trajectory(
    scan: Scan, pose_topic: str, twist_topic: str, warnings: list[str]
) -> Trajectory | None:
    """Poses of ``pose_topic`` with the velocities of ``twist_topic`` where present."""
    got_p = _channel_msgs(scan, _json_channel_id(scan, pose_topic), warnings)
    if got_p is None:
        return None
    try:
        poses = decode_poses(*got_p, pose_topic, warnings)
        got_t = _channel_msgs(scan, _json_channel_id(scan, twist_topic), warnings)
        twists = decode_twists(*got_t) if got_t is not None else None
        return build_trajectory(poses, twists)
    except (KeyError, TypeError, AttributeError, ValueError) as err:
        warnings.append(f"{pose_topic}: malformed messages ({err}); ignored")
        return None


def _read_status_controls(
    scan: Scan, warnings: list[str]
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray] | None, dict[str, np.ndarray] | None]:
    """``/vislog/estimate/status`` as (frame, pose_status, velocity_status), and the controls."""
    status = None
    got = _channel_msgs(
        scan, pick_channel(scan, S.TOPIC_ESTIMATE_STATUS, "vislog.EstimateStatus"), warnings
    )
    if got is not None:
        msgs = got[0]
        status = (
            np.array([m.get("frame", -1) for m in msgs], dtype=np.int64),
            np.array([str(m.get("pose_status", "")) for m in msgs], dtype=object),
            np.array([str(m.get("velocity_status", "")) for m in msgs], dtype=object),
        )
    controls = None
    got = _channel_msgs(
        scan, pick_channel(scan, S.TOPIC_CONTROLS, "vislog.HelicopterControls"), warnings
    )
    if got is not None:
        msgs = got[0]
        controls = {"t_ns": stamp_ns(msgs, got[1])}
        for k in ("T_M_N", "T_T_N", "a1s_rad", "b1s_rad"):
            controls[k] = float_array([m.get(k) for m in msgs])
    return status, controls


def _read_ros2_content(
    scan: Scan, warnings: list[str]
) -> tuple[CameraModel | None, Trajectory | None]:
    """Camera and truth from the file's ROS 2 (``cdr``) channels, if it has any."""
    ros: dict[str, list[int]] = {}
    for cid, (sid, _topic, enc, _md) in scan.channels.items():
        if enc == "cdr" and sid in scan.schemas:
            ros.setdefault(scan.schemas[sid][0], []).append(cid)
    if not ros:
        return None, None
    try:
        return read_ros2(scan, ros, warnings)
    except Exception as err:  # a broken CDR payload must not stop the JSON content
        warnings.append(f"ROS 2 messages could not be decoded ({type(err).__name__}: {err})")
        return None, None


def _read_scanned(
    scan: Scan,
    name: str,
    require_tracks: bool,
    stream_tracks: bool = False,
    batch_frames: int = 4096,
) -> LogData:
    warnings = list(scan.warnings)
    topics = topic_infos(scan)
    tracks, batches = _read_tracks(
        scan, name, topics, warnings, require_tracks, stream_tracks, batch_frames
    )
    camera = None
    got = _channel_msgs(
        scan, pick_channel(scan, S.TOPIC_CALIBRATION, "foxglove.CameraCalibration"), warnings
    )
    if got is not None and got[0]:
        camera = decode_camera(got[0][0], S.TOPIC_CALIBRATION, warnings)
    reference, reference_png = _read_reference(scan, warnings)
    truth = _read_trajectory(scan, S.TOPIC_TRUTH_POSE, S.TOPIC_TRUTH_TWIST, warnings)
    estimates = _read_trajectory(scan, S.TOPIC_ESTIMATE_POSE, S.TOPIC_ESTIMATE_TWIST, warnings)
    status, controls = _read_status_controls(scan, warnings)
    ros_camera, ros_truth = _read_ros2_content(scan, warnings)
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
        passthrough=passthrough_of(scan),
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
            part = decode_track_payloads(
                st.data[a : a + batch], st.log_time[a : a + batch], S.TOPIC_TRACKS, warnings
            )
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(_malformed(name, err)) from None
        yield part
