"""``log_info``: the summary of a log that ``vislog info`` prints; works on damaged files."""

from __future__ import annotations

import os
from typing import IO, Any

from vislog.io.logs.mcap import schemas as S
from vislog.io.logs.mcap.decode import json_batch
from vislog.io.logs.mcap.reader import pick_channel, topic_infos
from vislog.io.logs.mcap.ros2 import ROS_CAMERA_INFO, ROS_POSE_STAMPED
from vislog.io.logs.mcap.scanner import load_mcap, scan_records

__all__ = ["log_info"]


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
    data, name = load_mcap(source, name)
    scan = scan_records(data, name)
    warnings = list(scan.warnings)
    topics = topic_infos(scan)
    firsts = [t.first_ns for t in topics if t.first_ns is not None]
    lasts = [t.last_ns for t in topics if t.last_ns is not None]
    frames_with_tracks = 0
    observations = 0
    cid = pick_channel(scan, S.TOPIC_TRACKS, "vislog.FeatureTracks")
    if cid is not None:
        msgs = json_batch(scan.stores[cid].data, S.TOPIC_TRACKS, warnings)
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
        "has_calibration": has(S.TOPIC_CALIBRATION, ROS_CAMERA_INFO),
        "has_reference": has(S.TOPIC_REFERENCE),
        "has_truth": has(S.TOPIC_TRUTH_POSE, ROS_POSE_STAMPED),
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
