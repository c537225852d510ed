"""Feature-track logs, whatever their format: :func:`read_input` tells an MCAP log from a CSV.

The one reader that ``vislog estimate``, ``export`` and ``info`` call for a log of feature tracks:
it opens the input at the boundary (:func:`vislog.io.inputs.open_input`), then hands it to the
MCAP reader (:func:`vislog.io.logs.mcap.read_log`) or the tracks CSV reader
(:func:`vislog.io.logs.tracks_csv.read_tracks_csv`).
"""

from __future__ import annotations

from vislog.errors import InputError
from vislog.io.inputs import INPUT, InputKind, InputWording, OpenedInput, Source, open_input
from vislog.io.logs.mcap import read_log
from vislog.io.logs.mcap.records import LogData
from vislog.io.logs.tracks_csv import read_tracks_csv

__all__ = ["read_input"]


def read_input(
    source: Source | OpenedInput,
    *,
    stream_tracks: bool = False,
    batch_frames: int = 4096,
    wording: InputWording = INPUT,
) -> LogData:
    """Read tracks from an MCAP log or a long-format tracks CSV, told apart by content.

    Parameters
    ----------
    source : str, PathLike, binary stream, bytes or OpenedInput
        A path, ``"-"`` for standard input (read once, then sniffed), a pipe, a stream, bytes,
        or an input :func:`open_input` opened already.
    stream_tracks : bool
        MCAP only: decode the tracks lazily, ``batch_frames`` messages at a time, through
        ``LogData.track_batches`` (``tracks`` is then None); a CSV is read whole into
        ``tracks`` (its reader maps a regular file into memory).
    batch_frames : int
        Messages per batch with ``stream_tracks``.
    wording : InputWording
        The messages of the calling command (for ``source`` not yet opened).

    Returns
    -------
    LogData
        For MCAP, everything :func:`vislog.io.logs.mcap.read_log` found; for CSV, only
        ``tracks`` (calibration and reference come from their own files).

    Raises
    ------
    InputError
        As :func:`open_input`, :func:`read_log` or :func:`vislog.io.logs.tracks_csv.read_tracks_csv`;
        for a video (it needs the video front end: ``vislog track``).
    """
    opened = source if isinstance(source, OpenedInput) else open_input(source, wording=wording)
    if opened.kind is InputKind.MCAP:
        return read_log(
            opened.content(),
            name=opened.name,
            stream_tracks=stream_tracks,
            batch_frames=batch_frames,
        )
    if opened.kind is InputKind.VIDEO:
        raise InputError(
            f"{opened.name} is a video; track it first (`vislog track VIDEO ...`) or give it "
            "to `vislog estimate` with --calib and --reference"
        )
    if opened.kind is InputKind.RECORDING:
        raise InputError(
            f"{opened.name} is a flight recording (camera images, no feature tracks); track it "
            "first (`vislog track REC --reference ...`) or give it to `vislog estimate` with "
            "--reference"
        )
    return LogData(tracks=read_tracks_csv(opened.source(), name=opened.name))
