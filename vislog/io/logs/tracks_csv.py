"""Feature tracks as CSV in long format: one row per (camera frame, feature) observation.

Columns (``docs/log-format.md``)::

    t_s,frame,feature_id,u_px,v_px[,du_pxps,dv_pxps][,sigma_px]

``t_s`` is the acquisition time of the camera frame in seconds (read as ``t_ns =
round(t_s * 1e9)``), ``frame`` the frame index, ``feature_id`` the id of the feature in the
reference image, ``u_px, v_px`` the measured (distorted) pixel coordinates (column, row) and the
optional ``du_pxps, dv_pxps`` the measured image velocities in px/s, the optional ``sigma_px``
the standard deviation of the pixel position per axis in px (empty or NaN: unknown; a log
without the column has none). Rows may come in any order;
extra columns are ignored. Empty, ``nan`` or ``inf`` coordinates are kept as NaN: the estimator
gives such observations a status, they are not an input error.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vislog.data import TrackLog, in_frame_order
from vislog.errors import InputError, printable, shown_value
from vislog.io._arrow import csv_threads, to_numpy
from vislog.io.atomic import is_stdio
from vislog.io.inputs import HEAD_BYTES, InputKind, sniff_input
from vislog.io.tables import write_table

__all__ = [
    "OPTIONAL_COLUMNS",
    "REQUIRED_COLUMNS",
    "SIGMA_COLUMN",
    "count_nonfinite",
    "read_tracks_csv",
    "write_tracks_csv",
]

REQUIRED_COLUMNS = ("t_s", "frame", "feature_id", "u_px", "v_px")
OPTIONAL_COLUMNS = ("du_pxps", "dv_pxps")
#: The optional per-observation pixel standard deviation, px.
SIGMA_COLUMN = "sigma_px"


def _load_bytes(source: str | os.PathLike[str] | bytes) -> tuple[bytes | mmap.mmap, str]:
    """The file's content: a read-only memory map for a regular file, else its bytes.

    Mapping the file instead of reading it saves a copy of it and, on a cold machine, most of the
    page faults of reading a large log (about 60,000 for 240 MB).
    """
    if isinstance(source, bytes | bytearray | memoryview):
        return bytes(source), "<bytes>"
    if is_stdio(source):
        return sys.stdin.buffer.read(), "stdin"
    path = Path(source)
    if not path.exists():
        raise InputError(f"tracks file {path} does not exist; check the path")
    if path.is_dir():
        raise InputError(f"tracks file {path} is a directory; give a CSV file")
    try:
        if path.is_file():
            with path.open("rb") as fh:
                if os.fstat(fh.fileno()).st_size > 0:
                    with contextlib.suppress(OSError, ValueError):  # mmap unsupported: read it
                        return mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ), str(path)
        return path.read_bytes(), str(path)
    except OSError as err:
        raise InputError(f"cannot read tracks file {path}: {err.strerror}") from None


def _where(row: int) -> str:
    """Human position of 0-based data row ``row``: the header is line 1."""
    return f"row {row + 1} (line {row + 2})"


def _first_bad_number(values: list[Any], integer: bool) -> int | None:
    for i, v in enumerate(values):
        if v is None:
            return i
        try:
            x = float(v)
        except (TypeError, ValueError):
            return i
        if integer and (not np.isfinite(x) or x != np.floor(x)):
            return i
    return None


def _numeric_column(table: Any, col: str, name: str, *, integer: bool) -> np.ndarray:
    """One column as float64 (or int64), with an error naming the first bad row."""
    import pyarrow as pa

    arr = table.column(col).combine_chunks()
    kind = arr.type
    if pa.types.is_integer(kind) and arr.null_count == 0:
        values = to_numpy(arr).astype(np.int64, copy=False)
        return values if integer else values.astype(np.float64)
    if pa.types.is_floating(kind) or pa.types.is_integer(kind) or pa.types.is_null(kind):
        values = (
            np.full(len(arr), np.nan)
            if pa.types.is_null(kind)
            else to_numpy(arr.cast(pa.float64()))
        )
        if not integer and col not in ("t_s",):
            return np.asarray(values, dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values) | (integer and (values != np.floor(values))))
        if bad.size:
            i = int(bad[0])
            what = "empty" if np.isnan(values[i]) else repr(float(values[i]))
            need = "an integer" if integer else "a finite number"
            raise InputError(
                f"tracks file {name}: column {col} at {_where(i)} is {what}; {col} must be {need}"
            )
        return values.astype(np.int64) if integer else values
    # Strings: some entry is not a number; find it for the message. Invalid UTF-8 makes arrow
    # read the column as binary: decoded with replacement characters, never cast.
    if pa.types.is_binary(kind) or pa.types.is_large_binary(kind):
        strings: list[Any] = [
            None if b is None else b.decode("utf-8", "replace") for b in arr.to_pylist()
        ]
    else:
        strings = arr.cast(pa.string()).to_pylist()
    bad_row = _first_bad_number(strings, integer)
    if bad_row is None:  # pragma: no cover - arrow keeps numbers numeric
        values = np.array([float(s) for s in strings])
        return values.astype(np.int64) if integer else values
    need = "integers" if integer else "numbers"
    raise InputError(
        f"tracks file {name}: column {col} at {_where(bad_row)} has non-numeric value "
        f"{shown_value(strings[bad_row])}; {col} must hold {need}"
    )


def _sort_and_check(
    frame: np.ndarray, fid: np.ndarray, t_s: np.ndarray, name: str
) -> tuple[np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
    """The rows' order by (frame, feature_id) (None when in order already) and the sorted
    frame, feature_id and t_s columns; raises for duplicate pairs and inconsistent times."""
    n = frame.shape[0]
    # Rows already in (frame, feature_id) order, with no pair twice, need no sort (the common
    # case: trackers and `vislog export` write them so); otherwise sort and look for duplicates.
    order: np.ndarray | None = None
    frame_s, fid_s = frame, fid
    if not in_frame_order(frame, fid):
        order = np.lexsort((fid, frame))
        frame_s, fid_s = frame[order], fid[order]
        same = (frame_s[1:] == frame_s[:-1]) & (fid_s[1:] == fid_s[:-1])
        if np.any(same):
            # The duplicate pair that occurs first in the file.
            k = np.flatnonzero(same)
            rows = np.maximum(order[k], order[k + 1])
            j = int(np.argmin(rows))
            r1, r2 = sorted((int(order[k[j]]), int(order[k[j] + 1])))
            raise InputError(
                f"tracks file {name}: duplicate observation of frame {int(frame[r1])}, "
                f"feature_id {int(fid[r1])} at {_where(r1)} and {_where(r2)}; keep one row per "
                "(frame, feature_id)"
            )
    t_sorted = t_s if order is None else t_s[order]
    starts = np.flatnonzero(np.r_[True, frame_s[1:] != frame_s[:-1]])
    t_first = np.repeat(t_sorted[starts], np.diff(np.r_[starts, n]))
    differ = np.flatnonzero(t_sorted != t_first)
    if differ.size:
        i = int(differ[0])
        raise InputError(
            f"tracks file {name}: frame {int(frame_s[i])} has two different t_s values "
            f"({float(t_first[i])!r} and {float(t_sorted[i])!r}, "
            f"{_where(i if order is None else int(order[i]))}); every row of a "
            "frame must carry the frame's time"
        )
    t_frames = t_sorted[starts]
    back = np.flatnonzero(np.diff(t_frames) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(
            f"tracks file {name}: non-monotonic timestamps: frame {int(frame_s[starts[i]])} has "
            f"t_s={float(t_frames[i])!r}, earlier than frame {int(frame_s[starts[i - 1]])} "
            f"(t_s={float(t_frames[i - 1])!r}); t_s must not decrease as frame increases"
        )
    return order, frame_s, fid_s, t_sorted


def read_tracks_csv(source: str | os.PathLike[str] | bytes, *, name: str | None = None) -> TrackLog:
    """Read feature tracks from a long-format CSV.

    Parameters
    ----------
    source : str, PathLike or bytes
        A CSV path, ``"-"`` for standard input, or the file's bytes.
    name : str, optional
        How messages name the source (default: the path, ``stdin`` or ``<bytes>``).

    Returns
    -------
    TrackLog
        Sorted by ``(frame, feature_id)``; ``t_ns = round(t_s * 1e9)``; non-finite
        coordinates as NaN (see :func:`count_nonfinite`).

    Raises
    ------
    InputError
        Missing, empty or non-CSV file; a missing required column; non-numeric values;
        duplicate ``(frame, feature_id)`` rows; a frame with two different ``t_s``; ``t_s``
        decreasing while ``frame`` increases.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    data, source_name = _load_bytes(source)
    name = name or source_name
    if not data[:4096].strip() and not bytes(data).strip():  # whitespace only
        raise InputError(
            f"tracks file {name} is empty; expected a header line "
            f"'{','.join(REQUIRED_COLUMNS)}' and one row per feature observation"
        )
    kind = sniff_input(bytes(data[:HEAD_BYTES]))  # the one sniffing function of the inputs
    if kind is InputKind.MCAP:
        raise InputError(
            f"tracks file {name} is an MCAP log, not a CSV; pass it where a log is expected"
        )
    if kind in (InputKind.BINARY, InputKind.PARQUET):
        raise InputError(f"tracks file {name} is not a CSV (binary data); give a text CSV file")
    try:
        table = pacsv.read_csv(
            pa.BufferReader(data),
            read_options=pacsv.ReadOptions(use_threads=csv_threads(len(data))),
            convert_options=pacsv.ConvertOptions(
                null_values=[""], strings_can_be_null=True, quoted_strings_can_be_null=True
            ),
        )
    except (pa.ArrowInvalid, UnicodeDecodeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(
            f"tracks file {name} is not a valid CSV ({printable(first)}); expected comma-separated "
            f"columns {','.join(REQUIRED_COLUMNS)}"
        ) from None
    try:
        found = [c.strip() for c in table.column_names]
    except UnicodeDecodeError:
        raise InputError(
            f"tracks file {name}: its header line is not UTF-8 text; expected comma-separated "
            f"columns {','.join(REQUIRED_COLUMNS)}"
        ) from None
    table = table.rename_columns(found)
    missing = [c for c in REQUIRED_COLUMNS if c not in found]
    if missing:
        raise InputError(
            f"tracks file {name} lacks required column {missing[0]}"
            + (f" (and {', '.join(missing[1:])})" if len(missing) > 1 else "")
            + f"; found columns: {', '.join(found) or '(none)'}; "
            f"required: {', '.join(REQUIRED_COLUMNS)}"
        )
    n = table.num_rows
    if n == 0:
        raise InputError(f"tracks file {name} has a header but no rows; expected observations")
    has_vel = [c in found for c in OPTIONAL_COLUMNS]
    if any(has_vel) and not all(has_vel):
        absent = OPTIONAL_COLUMNS[has_vel.index(False)]
        raise InputError(
            f"tracks file {name} has only one image-velocity column; add {absent} or drop both"
        )
    t_s = _numeric_column(table, "t_s", name, integer=False)
    frame = _numeric_column(table, "frame", name, integer=True)
    fid = _numeric_column(table, "feature_id", name, integer=True)
    cols = {c: _numeric_column(table, c, name, integer=False) for c in ("u_px", "v_px")}
    if all(has_vel):
        cols.update({c: _numeric_column(table, c, name, integer=False) for c in OPTIONAL_COLUMNS})
    has_sigma = SIGMA_COLUMN in found
    if has_sigma:
        cols[SIGMA_COLUMN] = _numeric_column(table, SIGMA_COLUMN, name, integer=False)

    order, frame_s, fid_s, t_sorted = _sort_and_check(frame, fid, t_s, name)
    t_ns = np.rint(t_sorted * 1e9).astype(np.int64)

    def clean(values: np.ndarray) -> np.ndarray:
        # The columns are this reader's own new arrays: cleaned in place when not reordered.
        out = values if order is None else values[order]
        out[~np.isfinite(out)] = np.nan
        return out

    return TrackLog(
        t_ns=t_ns,
        frame=frame_s,
        feature_id=fid_s,
        u_px=clean(cols["u_px"]),
        v_px=clean(cols["v_px"]),
        du_pxps=clean(cols["du_pxps"]) if all(has_vel) else None,
        dv_pxps=clean(cols["dv_pxps"]) if all(has_vel) else None,
        sigma_px=clean(cols[SIGMA_COLUMN]) if has_sigma else None,
    )


def count_nonfinite(tracks: TrackLog) -> int:
    """Number of observations with a NaN/inf pixel coordinate (or image velocity)."""
    bad = ~(np.isfinite(tracks.u_px) & np.isfinite(tracks.v_px))
    if tracks.du_pxps is not None and tracks.dv_pxps is not None:
        bad |= ~(np.isfinite(tracks.du_pxps) & np.isfinite(tracks.dv_pxps))
    return int(np.count_nonzero(bad))


def tracks_columns(tracks: TrackLog) -> dict[str, np.ndarray]:
    """The CSV columns of a :class:`TrackLog` (``t_s = t_ns / 1e9``)."""
    cols: dict[str, np.ndarray] = {
        "t_s": tracks.t_ns / 1e9,
        "frame": tracks.frame,
        "feature_id": tracks.feature_id,
        "u_px": tracks.u_px,
        "v_px": tracks.v_px,
    }
    if tracks.du_pxps is not None and tracks.dv_pxps is not None:
        cols["du_pxps"] = tracks.du_pxps
        cols["dv_pxps"] = tracks.dv_pxps
    if tracks.sigma_px is not None:
        cols[SIGMA_COLUMN] = tracks.sigma_px
    return cols


def write_tracks_csv(path: str | os.PathLike[str], tracks: TrackLog) -> None:
    """Write tracks as long-format CSV, atomically, with shortest round-trip floats.

    ``t_s`` is written as ``t_ns / 1e9``, which reads back to the same ``t_ns`` exactly; NaN
    coordinates are written as empty fields. ``path`` may be ``"-"`` (stdout).
    """
    write_table(path, tracks_columns(tracks), "csv")
