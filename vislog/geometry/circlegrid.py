"""Circle grids: OpenCV's ``findCirclesGrid`` targets, as Kalibr's ``circlegrid`` (numpy only).

Layout (OpenCV's calibration sample and Kalibr's ``GridCalibrationTargetCirclegrid`` for the
asymmetric grid): ``cols`` circles a row, ``rows`` rows, centre ``k = r cols + c`` (row ``r``,
column ``c``, OpenCV's order) at, in OpenCV's object frame (x along a row, y down the rows,
origin at circle 0)::

    symmetric:   (c s, r s)
    asymmetric:  ((2 c + r % 2) s, r s)        # odd rows shifted by s, circles 2 s apart

``s`` the spacing. Kalibr's symmetric grid has ``(r s, c s)`` instead: the same print seen
mirrored, the same features. In ``w`` (north up the print, east to the right, centred on the
circles): ``x = y_max / 2 - y``, ``y = x - x_max / 2``.

A symmetric grid looks the same turned by 180 degrees, and ``findCirclesGrid`` returns its
centres in any of four orders (the grid's own, reversed, or either mirrored); the front end
(:mod:`vislog.video.circlegrid_frontend`) keeps the two that are not mirrored and chooses
between them by the chessboard's rule (``docs/conventions.md``). A square symmetric grid
(``cols == rows``) also looks the same turned by 90 degrees and is refused. An asymmetric grid
with an odd number of rows has one order; with an even number it looks the same turned by 180
degrees and ``findCirclesGrid`` (OpenCV 5.1) returns orders at some angles that fit neither
labelling (measured on rendered grids), so it is refused too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["CircleGrid"]


@dataclass(frozen=True, slots=True, kw_only=True)
class CircleGrid:
    """A grid of circles (module docstring) whose centres are the features ``0 .. N - 1``.

    Attributes
    ----------
    cols, rows : int
        Circles per row and rows (``findCirclesGrid``'s ``patternSize = (cols, rows)``).
    spacing_m : float
        ``s``: the distance between neighbouring circles of a symmetric grid; of an asymmetric
        one, between rows (and half the distance between circles of a row), m.
    asymmetric : bool
        OpenCV's asymmetric grid (``CALIB_CB_ASYMMETRIC_GRID``).

    Raises
    ------
    ValueError
        Fewer than 2 circles a row or rows (3 rows for an asymmetric grid), a non-positive
        spacing, a square symmetric grid or an asymmetric one with an even number of rows
        (module docstring); the message names the field.
    """

    cols: int
    rows: int
    spacing_m: float
    asymmetric: bool = False

    def __post_init__(self) -> None:
        low = {"cols": 2, "rows": 3 if self.asymmetric else 2}
        for name, n in low.items():
            if int(getattr(self, name)) < n:
                raise ValueError(f"{name} must be at least {n} circles")
        if not (np.isfinite(self.spacing_m) and self.spacing_m > 0):
            raise ValueError("spacing must be a positive number of metres")
        if not self.asymmetric and self.cols == self.rows:
            raise ValueError(
                f"a symmetric grid of {self.cols} x {self.rows} circles looks the same turned by "
                "90 degrees, so its circles cannot be told apart; use cols != rows"
            )
        if self.asymmetric and self.rows % 2 == 0:
            raise ValueError(
                f"rows is {self.rows}: an asymmetric grid needs an odd number of rows (with an "
                "even number it looks the same turned by 180 degrees, and OpenCV's "
                "findCirclesGrid orders it wrongly at some angles); OpenCV's pattern is 4 x 11"
            )

    @property
    def symmetric(self) -> bool:
        """True when the grid looks the same turned by 180 degrees (a symmetric grid)."""
        return not self.asymmetric

    def feature_ids(self) -> NDArray[np.int64]:
        """Feature ids ``0 .. cols rows - 1``, ``(N,)``, in OpenCV's order."""
        return np.arange(self.cols * self.rows, dtype=np.int64)

    def opencv_xy(self) -> NDArray[np.float64]:
        """Circle centres in OpenCV's object frame (module docstring), ``(N, 2)`` m."""
        r, c = np.divmod(self.feature_ids(), self.cols)
        x = (2 * c + r % 2) if self.asymmetric else c
        return np.stack([x, r], axis=1).astype(np.float64) * self.spacing_m

    def corners_m(self) -> NDArray[np.float64]:
        """Circle centres in ``w``, ``(N, 2)`` m (north, east), centred."""
        xy = self.opencv_xy()
        x_max, y_max = xy.max(axis=0)
        return np.stack([y_max / 2 - xy[:, 1], xy[:, 0] - x_max / 2], axis=1)
