"""The 1σ columns of an estimate table (``x_std_m`` ... ``wz_std_radps``), for the report page."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vislog.io.poses.files import _kind, _read_columns

#: The standard-deviation columns of an estimate table (``docs/cli.md``): position in the pad
#: frame (NED, m), attitude as a body rotation vector (rad), body velocities (m/s, rad/s).
STD_COLUMNS = (
    "x_std_m", "y_std_m", "z_std_m", "rx_std_rad", "ry_std_rad", "rz_std_rad",
    "vx_std_mps", "vy_std_mps", "vz_std_mps", "wx_std_radps", "wy_std_radps", "wz_std_radps",
)  # fmt: skip


def read_std_columns(path: str | Path) -> dict[str, NDArray[np.float64]] | None:
    """The table's ``*_std_*`` columns (rows in the table's order; empty cells NaN), or None.

    None for TUM and MCAP files and for tables without any finite standard deviation (an
    in-loop estimate table leaves them empty).
    """
    p = Path(path)
    if _kind(p) != "table":
        return None
    cols = _read_columns(p)
    out: dict[str, NDArray[np.float64]] = {}
    for name in STD_COLUMNS:
        if name in cols:
            try:
                out[name] = np.asarray(cols[name], dtype=np.float64)
            except (TypeError, ValueError):
                continue
    if not any(np.any(np.isfinite(v)) for v in out.values()):
        return None
    return out
