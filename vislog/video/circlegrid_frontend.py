"""Video front end for a circle grid: OpenCV's ``findCirclesGrid``, the circle centres as features.

Used by :func:`vislog.video.pipeline.track_frames` when the reference is a ``circlegrid:`` (or a
Kalibr ``circlegrid`` file; ``docs/conventions.md``, "Circle grids"). Per frame:

1. **Detect**: ``cv2.findCirclesGrid(gray, (cols, rows), CALIB_CB_SYMMETRIC_GRID`` or
   ``CALIB_CB_ASYMMETRIC_GRID)``, Kalibr's call: every centre or none (a grid partly out of
   view or occluded gives no features).
2. **Order**: ``findCirclesGrid`` returns a symmetric grid's centres in one of four orders, as
   measured on rendered grids turned through a full turn: the grid's own, reversed (turned by
   180 degrees), or either of the two mirrored ones (rows reversed, or each row reversed). Of
   these four relabellings of the detection, the two whose triangle of circles ``0``,
   ``cols - 1`` and ``(rows - 1) cols`` turns the same way in the frame as in the reference
   view are not mirrored; between them the chessboard's rule chooses (the grid's north, row 0
   minus the last row, within 90 degrees of the previous frame's, else of the reference
   view's; :mod:`vislog.video.chessboard_frontend`). An asymmetric grid (an odd number of
   rows) has one order, checked the same way.
3. **Verify**: a homography from the reference points to the frame's undistorted pixels
   (MAGSAC, :data:`RANSAC_THRESHOLD_PX`) keeps the inliers; fewer than 4 give
   ``too_few_features``.

No per-centre uncertainty (``sigma_px`` unknown: the blob's centroid is not a ``cornerSubPix``
corner, :mod:`vislog.video.corner_sigma`); the refinement weights the centres alike.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.video._target_tracks import (
    grid_north,
    lost_tracks,
    plane_inliers,
    sorted_plane_points,
)
from vislog.video.frontend import STATUS_OK, FrameTracks, FrontEndConfig

__all__ = ["RANSAC_THRESHOLD_PX", "CircleGridTracker"]

FloatArray = NDArray[np.float64]

#: Homography inlier threshold of the verification, px.
RANSAC_THRESHOLD_PX = 2.0


def _turn(pts: FloatArray, k: tuple[int, int, int]) -> float:
    """Signed area (twice) of the triangle of ``pts[k]``: its sense of turning."""
    a, b, c = pts[list(k)]
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


class CircleGridTracker:
    """Circle centres of a grid through a sequence of frames (module docstring).

    Parameters
    ----------
    reference : Reference
        With ``circlegrid`` and ``xy_c0`` set (a ``circlegrid:`` reference).
    camera : CameraModel
        Calibration of the frames.
    config : FrontEndConfig
        Only its type is shared with the other trackers.
    """

    def __init__(self, reference: Reference, camera: CameraModel, config: FrontEndConfig) -> None:
        if reference.circlegrid is None or reference.xy_c0 is None:
            raise ValueError("CircleGridTracker needs a circle grid reference (circlegrid:)")
        self.grid = reference.circlegrid
        self.camera = camera
        self.cfg = config
        self._ref_xy, self._ids = sorted_plane_points(reference)
        c, r = self.grid.cols, self.grid.rows
        self._tri = (0, c - 1, (r - 1) * c)
        self._ref_turn = _turn(self._ref_xy, self._tri)
        idx = np.arange(c * r).reshape(r, c)
        self._orders = [idx.ravel()]  # the detection as it is, then relabelled (module docstring)
        if self.grid.symmetric:
            self._orders += [idx.ravel()[::-1], idx[::-1].ravel(), idx[:, ::-1].ravel()]
        self._north_ref = self._north(self._ref_xy)
        self._north_prev: FloatArray | None = None

    def _north(self, pts: FloatArray) -> FloatArray:
        """The grid's north in the image, ``(2,)`` (:func:`grid_north`)."""
        return grid_north(pts, self.grid.cols)

    def _order(self, xu: FloatArray) -> NDArray[np.int64] | None:
        """The relabelling of the detection (module docstring, 2.), or None when none fits."""
        prior = self._north_prev if self._north_prev is not None else self._north_ref
        best, best_dot = None, -np.inf
        for o in self._orders:
            if _turn(xu[o], self._tri) * self._ref_turn <= 0:  # mirrored
                continue
            dot = float(self._north(xu[o]) @ prior)
            if dot > best_dot:
                best, best_dot = o, dot
        return best

    def track(self, gray: NDArray[np.uint8]) -> FrameTracks:
        """The verified circle centres in ``gray`` (8-bit, the calibration's size)."""
        import cv2

        nan_h = np.full((3, 3), np.nan)
        lost = lost_tracks()
        flags = (
            cv2.CALIB_CB_ASYMMETRIC_GRID if self.grid.asymmetric else cv2.CALIB_CB_SYMMETRIC_GRID
        )
        found, centres = cv2.findCirclesGrid(gray, (self.grid.cols, self.grid.rows), flags=flags)
        if not found or centres is None:
            self._north_prev = None
            return lost
        uv = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        xu = self.camera.normalized_from_pixel(uv)
        order = self._order(xu)
        if order is None:
            self._north_prev = None
            return lost
        uv, xu = uv[order], xu[order]
        keep = plane_inliers(self._ref_xy, xu, self.camera, RANSAC_THRESHOLD_PX)
        if int(keep.sum()) < 4:
            self._north_prev = None
            return lost
        self._north_prev = self._north(xu)
        return FrameTracks(
            feature_id=self._ids[keep], uv_px=uv[keep], status=STATUS_OK, H=nan_h, detected=True
        )
