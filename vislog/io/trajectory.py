"""Old name of :mod:`vislog.io.poses.files` (estimate and truth pose files), kept as an alias.

New code imports from :mod:`vislog.io.poses.files`; the name "trajectory" is
:class:`vislog.data.Trajectory`'s.
"""

from vislog.io.atomic import write_bytes_atomic
from vislog.io.poses.files import (
    OPTIONAL_GROUPS,
    REQUIRED_COLUMNS,
    read_estimates,
    read_truth,
    read_tum,
    series_from_columns,
    write_columns_csv,
    write_tum,
)

__all__ = [
    "OPTIONAL_GROUPS",
    "REQUIRED_COLUMNS",
    "read_estimates",
    "read_truth",
    "read_tum",
    "series_from_columns",
    "write_bytes_atomic",
    "write_columns_csv",
    "write_tum",
]
