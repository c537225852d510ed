"""The per-frame (``raw_*``) values of a ``vislog estimate --smooth`` table, for the report plots."""

from __future__ import annotations

from pathlib import Path

from vislog.evaluation.series import PoseSeries
from vislog.io.poses.files import _kind, _read_columns, series_from_columns

RAW_PREFIX = "raw_"


def read_raw_estimates(path: str | Path) -> PoseSeries | None:
    """The ``raw_*`` columns of a smoothed estimate table as a :class:`PoseSeries`, else None.

    None for TUM and MCAP files and for tables without ``raw_x_m`` (not smoothed). The
    statuses, ``t_s``, ``frame`` and ``t_ns`` are the table's own.
    """
    p = Path(path)
    if _kind(p) != "table":
        return None
    cols = _read_columns(p)
    if RAW_PREFIX + "x_m" not in cols:
        return None
    raw = {k: v for k, v in cols.items() if not k.startswith(RAW_PREFIX)}
    raw.update({k[len(RAW_PREFIX) :]: v for k, v in cols.items() if k.startswith(RAW_PREFIX)})
    return series_from_columns(raw, p, "estimates file")
