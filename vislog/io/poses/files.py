"""Pose files: estimate and truth poses read from tables, TUM and MCAP files, and written as
TUM files and column CSVs (the inputs and outputs of ``vislog report``).

(Formerly ``vislog.io.trajectory``, which stays as an alias; not to be confused with
:class:`vislog.data.Trajectory`, the time-stamped pose arrays, nor with the simulator's
reference trajectories.)

Readers return :class:`vislog.evaluation.series.PoseSeries` (positions in the pad frame ``w``,
NED, m; quaternions ``(qw, qx, qy, qz)``; velocities in the body frame, FRD; ``d``/``n`` in the
camera frame).

Accepted inputs:

- **tables** (CSV, Parquet, JSON Lines) with the estimate table's column names: ``t_s, x_m, y_m,
  z_m, qw, qx, qy, qz`` required; ``frame``, ``pose_status``, ``velocity_status``, ``vx_mps,
  vy_mps, vz_mps``, ``wx_radps, wy_radps, wz_radps``, ``d_m``, ``nx, ny, nz`` optional (a group
  is used only when all of its columns are present);
- **TUM** (``t x y z qx qy qz qw``, space separated, ``#`` comments; ``.tum``/``.txt`` or sniffed);
- **MCAP** through ``read_log(path, require_tracks=False)`` (looked up as
  ``vislog.io.mcap_log.read_log`` when called): its ``truth`` and ``estimates`` trajectories
  (and ``estimate_status``).

What a file is (table, TUM or MCAP) is decided by its suffix, else by
:func:`vislog.io.inputs.sniff_input`.

All writers are atomic (:mod:`vislog.io.atomic`).
"""

from __future__ import annotations

import importlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.errors import InputError, shown_value
from vislog.evaluation.series import PoseSeries
from vislog.io.atomic import write_bytes_atomic
from vislog.io.inputs import HEAD_BYTES, InputKind, sniff_input

PathLike = str | os.PathLike[str]


@dataclass
class ReadNotes:
    """What reading a recording found, for the CLI: notes for stderr, and truncation."""

    messages: list[str] = field(default_factory=list)
    truncated: bool = False


#: Columns every estimate or truth table needs.
REQUIRED_COLUMNS: tuple[str, ...] = ("t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz")

#: Optional column groups: PoseSeries field -> columns.
OPTIONAL_GROUPS: dict[str, tuple[str, ...]] = {
    "v_b": ("vx_mps", "vy_mps", "vz_mps"),
    "omega_b": ("wx_radps", "wy_radps", "wz_radps"),
    "n_c": ("nx", "ny", "nz"),
    "d_m": ("d_m",),
}

_TABLE_EXT = {".csv", ".parquet", ".pq", ".jsonl", ".ndjson"}
_TUM_EXT = {".tum", ".txt"}


def _csv_field(text: str) -> str:
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _format_column(values: ArrayLike) -> list[str]:
    """CSV fields of one column: shortest round-trip floats, NaN/None empty, strings quoted."""
    arr = np.asarray(values)
    if arr.dtype.kind == "f":
        return ["" if v != v else repr(v) for v in arr.astype(np.float64).tolist()]
    if arr.dtype.kind in "iub":
        return [str(v) for v in arr.tolist()]
    return [
        "" if v is None or (isinstance(v, float) and v != v) else _csv_field(str(v))
        for v in arr.tolist()
    ]


def write_columns_csv(path: PathLike, columns: Mapping[str, ArrayLike]) -> None:
    """Write equal-length 1-D columns as CSV (header line; shortest round-trip floats; NaN empty)."""
    names = list(columns)
    cols = [_format_column(columns[k]) for k in names]
    lengths = {len(c) for c in cols}
    if len(lengths) > 1:
        raise ValueError(f"columns differ in length: {sorted(lengths)}")
    lines = [",".join(_csv_field(n) for n in names)]
    lines += [",".join(row) for row in zip(*cols, strict=True)]
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode("utf-8"))


# --------------------------------------------------------------------------- TUM


def write_tum(path: PathLike, t_s: ArrayLike, p_w_b: ArrayLike, q_w_b: ArrayLike) -> int:
    """Write a TUM trajectory ``t x y z qx qy qz qw`` (evo, rpg_trajectory_evaluation).

    Rows with a non-finite time, position or quaternion are skipped (TUM has no NaN).
    Quaternions are normalised and written with ``qw >= 0``. Returns the number of rows written.

    Parameters
    ----------
    t_s : (F,) float
        Stamps, s.
    p_w_b : (F, 3) float
        Positions, m.
    q_w_b : (F, 4) float
        Hamilton quaternions, scalar first ``(qw, qx, qy, qz)``.
    """
    t = np.asarray(t_s, dtype=np.float64).ravel()
    p = np.asarray(p_w_b, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q_w_b, dtype=np.float64).reshape(-1, 4)
    qn = np.linalg.norm(q, axis=-1)
    ok = np.isfinite(t) & np.all(np.isfinite(p), axis=-1) & np.isfinite(qn) & (qn > 1e-12)
    q = q[ok] / qn[ok, None]
    q = np.where(q[:, :1] < 0, -q, q)
    data = np.column_stack([t[ok], p[ok], q[:, 1], q[:, 2], q[:, 3], q[:, 0]])
    lines = ["# t x y z qx qy qz qw  (vislog; frame w: pad, NED; times s)"]
    lines += [" ".join(repr(float(v)) for v in row) for row in data]
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode("ascii"))
    return int(data.shape[0])


def read_tum(path: PathLike) -> PoseSeries:
    """Read a TUM trajectory (``t x y z qx qy qz qw``; ``#`` comments) into a PoseSeries.

    Raises :class:`vislog.errors.InputError` for a missing file or a line without 8 numbers.
    """
    p = _existing(path, "TUM trajectory")
    rows: list[list[float]] = []
    with p.open("r", encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            parts = text.replace(",", " ").split()
            if len(parts) != 8:
                raise InputError(
                    f"{p} line {lineno}: a TUM row needs 8 values 't x y z qx qy qz qw', "
                    f"got {len(parts)}"
                )
            try:
                rows.append([float(v) for v in parts])
            except ValueError:
                raise InputError(f"{p} line {lineno}: non-numeric value in a TUM row") from None
    if not rows:
        raise InputError(f"{p} has no TUM rows ('t x y z qx qy qz qw')")
    a = np.asarray(rows)
    return PoseSeries(t_s=a[:, 0], p_w_b=a[:, 1:4], q_w_b=a[:, [7, 4, 5, 6]])


# --------------------------------------------------------------------------- tables


def _existing(path: PathLike, what: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {p} does not exist; check the path")
    if p.is_dir():
        raise InputError(f"{what} {p} is a directory; give a file")
    return p


def _read_columns(path: Path) -> dict[str, NDArray[Any]]:
    """Columns of a CSV/Parquet/JSON Lines table (``vislog.io.tables`` when present)."""
    try:
        tables = importlib.import_module("vislog.io.tables")
    except ModuleNotFoundError:
        tables = None
    if tables is not None and hasattr(tables, "read_table"):
        cols: dict[str, NDArray[Any]] = tables.read_table(path)
        return cols
    import pandas as pd

    try:
        if path.suffix.lower() in {".parquet", ".pq"}:
            df = pd.read_parquet(path)
        elif path.suffix.lower() in {".jsonl", ".ndjson"}:
            df = pd.read_json(path, lines=True)
        else:
            df = pd.read_csv(path)
    except (ValueError, OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(f"cannot read table {path}: {first}") from None
    return {str(c): df[c].to_numpy() for c in df.columns}


def _numeric(cols: Mapping[str, NDArray[Any]], name: str, where: Path) -> NDArray[np.float64]:
    arr = cols[name]
    try:
        return np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError):
        bad = next((v for v in arr if not _is_number(v)), None)
        raise InputError(
            f"{where}: column {name} has a non-numeric value {shown_value(bad)}; expected numbers "
            "(empty for NaN)"
        ) from None


def _is_number(v: Any) -> bool:
    if v is None:
        return True
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def _strings(arr: NDArray[Any]) -> NDArray[np.str_]:
    out = ["" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v) for v in arr]
    return np.asarray(out, dtype=np.str_)


#: Largest |t_ns * 1e-9 - t_s| (s) for a table's ``t_ns`` column to count as the same stamps.
_NS_AGREE_S = 1e-6


def _exact_ns(col: NDArray[Any] | None, t_s: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """A table's integer ``t_ns`` column when it holds the stamps of ``t_s`` (within 1 us).

    ``vislog estimate`` writes both (``t_s = t_ns * 1e-9``); association then uses the exact
    ns. A float column (a NaN in it, or a writer that lost the integers) or one that disagrees
    with ``t_s`` (a table whose ``t_s`` was shifted or made relative) is not used.
    """
    if col is None or np.asarray(col).dtype.kind not in "iu":
        return None
    ns = np.asarray(col, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        ok = np.abs(ns * 1e-9 - t_s) <= _NS_AGREE_S
    return ns if bool(np.all(ok | ~np.isfinite(t_s))) else None


def series_from_columns(cols: Mapping[str, NDArray[Any]], where: Path, what: str) -> PoseSeries:
    """A PoseSeries from table columns (see the module docstring for the names).

    Raises :class:`vislog.errors.InputError` naming the missing required columns.
    """
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise InputError(
            f"{what} {where} lacks the column(s) {', '.join(missing)}; "
            f"it needs {', '.join(REQUIRED_COLUMNS)}"
        )
    n = len(cols["t_s"])
    if n == 0:
        raise InputError(f"{what} {where} has no rows")

    def num(names: tuple[str, ...]) -> NDArray[np.float64]:
        return np.column_stack([_numeric(cols, c, where) for c in names])

    kwargs: dict[str, Any] = {}
    for field_name, names in OPTIONAL_GROUPS.items():
        if all(c in cols for c in names):
            val = num(names)
            kwargs[field_name] = val[:, 0] if field_name == "d_m" else val
    for name in ("pose_status", "velocity_status"):
        if name in cols:
            kwargs[name] = _strings(cols[name])
    if "frame" in cols:
        fr = _numeric(cols, "frame", where)
        if np.all(np.isfinite(fr)):
            kwargs["frame"] = fr.astype(np.int64)
    t_s = _numeric(cols, "t_s", where)
    t_ns = _exact_ns(cols.get("t_ns"), t_s)
    if t_ns is not None:
        kwargs["t_ns"] = t_ns
    return PoseSeries(
        t_s=t_s,
        p_w_b=num(("x_m", "y_m", "z_m")),
        q_w_b=num(("qw", "qx", "qy", "qz")),
        **kwargs,
    )


def _kind(p: Path) -> str:
    ext = p.suffix.lower()
    if ext == ".mcap":
        return "mcap"
    if ext in _TUM_EXT:
        return "tum"
    if ext in _TABLE_EXT:
        return "table"
    with p.open("rb") as fh:
        head = fh.read(HEAD_BYTES)
    kind = sniff_input(head)  # the one sniffing function of vislog's inputs
    if kind is InputKind.MCAP:
        return "mcap"
    return "tum" if kind is InputKind.TUM else "table"


def _read_mcap(p: Path) -> Any:
    """``vislog.io.mcap_log.read_log(p, require_tracks=False)`` (truth-only logs are fine)."""
    try:
        mcap_log = importlib.import_module("vislog.io.mcap_log")
    except ModuleNotFoundError:
        raise InputError(
            f"{p} is an MCAP, but this vislog has no MCAP reader (vislog.io.mcap_log); "
            "give a CSV or TUM file"
        ) from None
    return mcap_log.read_log(p, require_tracks=False)


def read_estimates(path: PathLike) -> PoseSeries:
    """Read an estimate table (CSV, Parquet, JSON Lines), a TUM file, or an MCAP with estimates.

    MCAP estimates come from ``vislog.io.mcap_log.read_log(path).estimates`` (poses and
    twists; statuses from ``estimate_status`` when it has one entry per estimate; no ``d``/``n``).

    Raises :class:`vislog.errors.InputError` for a missing file, missing columns (named) or
    non-numeric values.
    """
    p = _existing(path, "estimates file")
    kind = _kind(p)
    if kind == "tum":
        return read_tum(p)
    if kind == "mcap":
        log = _read_mcap(p)
        traj = getattr(log, "estimates", None)
        if traj is None:
            raise InputError(
                f"MCAP {p} has no estimates (/vislog/estimate/pose); run the estimator on it "
                "first, or give the estimate table (CSV/Parquet)"
            )
        series = PoseSeries.from_trajectory(traj)
        status = getattr(log, "estimate_status", None)
        if status is not None and len(status[0]) == len(series):
            series = PoseSeries(
                t_s=series.t_s,
                p_w_b=series.p_w_b,
                q_w_b=series.q_w_b,
                v_b=series.v_b,
                omega_b=series.omega_b,
                frame=np.asarray(status[0], dtype=np.int64),
                pose_status=_strings(np.asarray(status[1], dtype=object)),
                velocity_status=_strings(np.asarray(status[2], dtype=object)),
                t_ns=series.t_ns,
            )
        return series
    return series_from_columns(_read_columns(p), p, "estimates file")


def read_truth(
    path: PathLike,
    *,
    truth_topic: str | None = None,
    truth_frame: str | None = None,
    notes: ReadNotes | None = None,
) -> PoseSeries:
    """Read a ground truth: a table with the estimate table's names, a TUM file, an MCAP log,
    or a flight recording.

    MCAP truth comes from ``vislog.io.mcap_log.read_log(path).truth`` (a
    :class:`vislog.data.Trajectory`). A recording (:func:`vislog.io.recording.is_recording`: a
    rosbag2 directory, a ROS 1 bag, a ``.db3``, an MCAP of camera images) gives the poses of
    its truth topic (:meth:`vislog.io.recording.Recording.truth`) at their ``header.stamp``,
    converted from ENU/FLU to the pad frame (NED/FRD); the series carries those stamps as
    exact ``t_ns``.

    Parameters
    ----------
    path : str or PathLike
        The truth file, bag directory or bag file.
    truth_topic, truth_frame : str, optional
        A recording's truth topic and the child frame of its transforms (``--truth-topic``,
        ``--truth-frame``); given for any other input they are a :class:`UsageError`.
    notes : ReadNotes, optional
        Filled from a recording: its notes (conversion applied, choices, damage found), for
        stderr, and whether it was truncated (the CLI then exits 3).

    Raises
    ------
    InputError
        The file is missing, lacks columns (named), or the MCAP or recording has no truth.
    """
    if _recording(path):
        return _recording_truth(Path(path), truth_topic, truth_frame, notes)
    if truth_topic is not None or truth_frame is not None:
        from vislog.errors import UsageError

        flag = "--truth-topic" if truth_topic is not None else "--truth-frame"
        raise UsageError(f"{flag} applies to a recording (bag) as --truth; {path} is not one")
    p = _existing(path, "truth file")
    kind = _kind(p)
    if kind == "tum":
        return read_tum(p)
    if kind == "mcap":
        traj = getattr(_read_mcap(p), "truth", None)
        if traj is None:
            raise InputError(f"MCAP {p} has no ground-truth trajectory; give --truth as CSV or TUM")
        return PoseSeries.from_trajectory(traj)
    return series_from_columns(_read_columns(p), p, "truth file")


def _recording(path: PathLike) -> bool:
    from vislog.io.recording import is_recording

    try:
        return is_recording(Path(path))
    except (OSError, InputError):
        return False  # the file readers report it


def _recording_truth(
    path: Path, topic: str | None, frame: str | None, notes: ReadNotes | None
) -> PoseSeries:
    """The truth of a recording as a series with exact ``t_ns`` (see :func:`read_truth`)."""
    from vislog.io.recording import open_recording

    with open_recording(path, truth_topic=topic, truth_frame=frame) as rec:
        try:
            traj = rec.truth()
        finally:
            if notes is not None:
                notes.messages.extend(rec.notes)
                notes.truncated = notes.truncated or rec.truncated
        if traj is None:
            tf = rec.transform_topics
            how = (
                f"; follow a child frame of its transforms ({', '.join(tf)}) with --truth-frame"
                if tf
                else "; give --truth as CSV or TUM"
            )
            raise InputError(
                f"recording {path} has no truth topic (PoseStamped, PoseWithCovarianceStamped, "
                f"Odometry, PoseInFrame){how}"
            )
    return PoseSeries.from_trajectory(traj)
