"""One entry point for a track input that may be an MCAP log or a tracks CSV (also on stdin)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import IO

from vislog.errors import InputError
from vislog.io.mcap import LogData, is_mcap, read_log
from vislog.io.tracks_csv import read_tracks_csv

__all__ = ["read_input"]


def read_input(source: str | os.PathLike[str] | IO[bytes] | bytes) -> LogData:
    """Read tracks from an MCAP log or a long-format tracks CSV, told apart by content.

    Parameters
    ----------
    source : str, PathLike, binary stream or bytes
        A path, ``"-"`` for standard input (read once, then sniffed), a stream or bytes.

    Returns
    -------
    LogData
        For MCAP, everything :func:`vislog.io.mcap.read_log` found; for CSV, only
        ``tracks`` (calibration and reference come from their own files).

    Raises
    ------
    InputError
        As :func:`read_log` or :func:`vislog.io.tracks_csv.read_tracks_csv`.
    """
    if isinstance(source, bytes | bytearray | memoryview):
        data, name = bytes(source), "<bytes>"
    elif isinstance(source, str | os.PathLike):
        if isinstance(source, str) and source == "-":
            data, name = sys.stdin.buffer.read(), "stdin"
        else:
            p = Path(source)
            if not p.is_file():
                raise InputError(f"input {p} does not exist or is not a file; check the path")
            data, name = p.read_bytes(), str(p)
    else:
        data, name = source.read(), str(getattr(source, "name", "<stream>"))
    if not data:
        raise InputError(f"input {name} is empty; give an MCAP log or a tracks CSV")
    if is_mcap(data[:8]):
        return read_log(data, name=name)
    return LogData(tracks=read_tracks_csv(data, name=name))
