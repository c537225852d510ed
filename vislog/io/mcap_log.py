"""Old import path of :mod:`vislog.io.logs.mcap` (kept so that existing code keeps working).

``from vislog.io.mcap_log import read_log, write_log, log_info, is_mcap, LogData, ...`` is
the same as importing from :mod:`vislog.io.logs.mcap`; new code should import from there. The
private names that the decoder tests use are re-exported under their old names too.
"""

from vislog.io.logs.mcap import (
    CHUNK_SIZE,
    LIBRARY,
    MCAP_MAGIC,
    LogData,
    Passthrough,
    RawAttachment,
    RawChannel,
    TopicInfo,
    is_mcap,
    log_info,
    read_log,
    write_log,
)
from vislog.io.logs.mcap.decode import arrow_tracks as _arrow_tracks
from vislog.io.logs.mcap.decode import decode_track_payloads as _decode_track_payloads
from vislog.io.logs.mcap.decode import decode_tracks_orjson as _decode_tracks_impl
from vislog.io.logs.mcap.decode import json_batch as _json_batch

__all__ = [
    "CHUNK_SIZE",
    "LIBRARY",
    "MCAP_MAGIC",
    "LogData",
    "Passthrough",
    "RawAttachment",
    "RawChannel",
    "TopicInfo",
    "_arrow_tracks",
    "_decode_track_payloads",
    "_decode_tracks_impl",
    "_json_batch",
    "is_mcap",
    "log_info",
    "read_log",
    "write_log",
]
