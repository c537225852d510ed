"""Video front end for a chessboard target: OpenCV's chessboard detector, corner ids by a rule.

Used by :func:`vislog.video.pipeline.track_frames` when the reference is a ``chessboard:``
(``docs/conventions.md``, "Chessboards"); no reference image is needed. Per frame:

1. **Detect**: ``cv2.findChessboardCorners`` with ``patternSize = (cols, rows)`` (inner
   corners; adaptive threshold, normalized image, fast check), then ``cv2.cornerSubPix`` (a
   window of half a square's side in the frame, at most 11 px across, zero zone off), as
   OpenCV's calibration tutorial does. The detector needs the whole board in view; a frame
   without it gets the status ``too_few_features`` (its row in ``vislog estimate`` has NaN).
2. **Name the corners**: the detector returns them row by row. On a board without a 180-degree
   symmetry (``cols + rows`` odd) the squares' colours fix where it starts, the top-left inner
   corner of the printed board (feature 0; verified on rendered boards turned by any amount and
   on OpenCV's own calibration photographs, ``tests/video/test_chessboard_photos.py``), and the
   order is taken as it is. A board with the symmetry (``cols + rows`` even) looks the same
   turned by 180 degrees, so the order and its reverse are both candidates (the reverse is the
   board turned by 180 degrees). The rule: the candidate whose board north (row 0 minus the
   last row, in the image) is within 90 degrees of the previous tracked frame's is kept; in the
   first frame (or after the board was lost) the one within 90 degrees of the reference view's
   (``c0``: north up in the image with the default mount). So a flight must first see such a
   board less than 90 degrees from its reference orientation, and may then turn any amount
   while the board stays in view. (The sector-based ``findChessboardCornersSB`` starts at
   another corner; vislog does not use it.)
3. **Verify**: the homography from the reference points to the frame's undistorted pixels
   (``cv2.findHomography``, MAGSAC, ``ransac_threshold_px``) drops inconsistent corners.
4. **Uncertainty**: each corner's ``sigma_px``, the first-order covariance of ``cornerSubPix``
   over its window and the frame's noise (:mod:`vislog.video.corner_sigma`).

Features are the inner corners, id ``r * cols + c`` (:class:`vislog.geometry.board.Chessboard`).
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
from vislog.video.corner_sigma import corner_sigma_px
from vislog.video.frontend import STATUS_OK, FrameTracks, FrontEndConfig

__all__ = ["ChessboardTracker"]

FloatArray = NDArray[np.float64]

#: Homography inlier threshold of the verification, px.
RANSAC_THRESHOLD_PX = 2.0


class ChessboardTracker:
    """Inner corners of a chessboard through a sequence of frames (module docstring).

    Parameters
    ----------
    reference : Reference
        With ``chessboard`` and ``xy_c0`` set (a ``chessboard:`` reference YAML).
    camera : CameraModel
        Calibration of the frames.
    config : FrontEndConfig
        Only its type is shared with the other trackers; the chessboard needs none of it.
    """

    def __init__(self, reference: Reference, camera: CameraModel, config: FrontEndConfig) -> None:
        if reference.chessboard is None or reference.xy_c0 is None:
            raise ValueError("ChessboardTracker needs a chessboard reference (chessboard:)")
        self.board = reference.chessboard
        self.camera = camera
        self.cfg = config
        self._ref_xy, self._ids = sorted_plane_points(reference)
        self._north_ref = self._north(self._ref_xy)
        self._north_prev: FloatArray | None = None

    def _north(self, pts: FloatArray) -> FloatArray:
        """The board's north in the image, ``(2,)`` (:func:`grid_north`)."""
        return grid_north(pts, self.board.cols)

    def _detect(self, gray: NDArray[np.uint8]) -> tuple[FloatArray, int] | None:
        """The refined inner corners ``(n, 2)`` px and ``cornerSubPix``'s half-window, px."""
        import cv2

        size = (self.board.cols, self.board.rows)
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(
            gray, size, flags=flags | cv2.CALIB_CB_FAST_CHECK
        )
        if not found or corners is None:
            return None
        pts = np.asarray(corners, dtype=np.float32).reshape(-1, 2)
        # half a square's side in the frame (the closest two corners), 2 .. 5 px half-window
        d = np.linalg.norm(np.diff(pts[: self.board.cols], axis=0), axis=1)
        half = int(np.clip(np.floor(0.5 * float(np.min(d))), 2, 5))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        refined = cv2.cornerSubPix(gray, pts.reshape(-1, 1, 2), (half, half), (-1, -1), crit)
        return np.asarray(refined, dtype=np.float64).reshape(-1, 2), half

    def track(self, gray: NDArray[np.uint8]) -> FrameTracks:
        """The verified inner corners in ``gray`` (8-bit, the calibration's size)."""

        nan_h = np.full((3, 3), np.nan)
        lost = lost_tracks()
        found = self._detect(gray)
        if found is None:
            self._north_prev = None
            return lost
        uv, half = found
        xu = self.camera.normalized_from_pixel(uv)
        prior = self._north_prev if self._north_prev is not None else self._north_ref
        if self.board.symmetric and float(self._north(xu) @ prior) < 0:  # the other end
            uv, xu = uv[::-1].copy(), xu[::-1].copy()
        keep = plane_inliers(self._ref_xy, xu, self.camera, RANSAC_THRESHOLD_PX)
        if int(keep.sum()) < 4:
            self._north_prev = None
            return lost
        self._north_prev = self._north(xu)
        return FrameTracks(
            feature_id=self._ids[keep], uv_px=uv[keep], status=STATUS_OK, H=nan_h, detected=True,
            sigma_px=corner_sigma_px(gray, uv[keep], half),
        )  # fmt: skip
