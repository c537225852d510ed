"""Video front end for a ChArUco board: OpenCV's ``CharucoDetector``, its corner ids as features.

Used by :func:`vislog.video.pipeline.track_frames` when the reference is a ``charuco:``
(``docs/conventions.md``, "Chessboards"). Per frame ``cv2.aruco.CharucoDetector.detectBoard``
finds the board's markers (each decoded id names the squares around it, so the corner ids need
no rule, and a board partly out of view or occluded still gives its visible corners) and
interpolates and refines the ChArUco corners between them; then a homography from the reference
points to the frame's undistorted pixels (MAGSAC, :data:`RANSAC_THRESHOLD_PX`) drops
inconsistent corners. Fewer than 4 corners give ``too_few_features``.

Each corner's ``sigma_px`` is the first-order covariance of ``cornerSubPix`` over the window
``detectBoard`` refined it in and the frame's noise (:mod:`vislog.video.corner_sigma`), as for
the other front ends. That window is OpenCV's (``CharucoDetector``'s
``getMaximumSubPixWindowSizes``): half-side ``clip(int(d - 2), 1, 10)`` px, ``d`` the distance
from the corner to the nearest corner of the detected markers nearest it on the board (the
markers touching its square corners); ``DetectorParameters.cornerRefinementWinSize`` when none
of them is detected.

Features are the ChArUco corner ids (:class:`vislog.geometry.board.Charuco`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.io.tags import aruco_dictionary
from vislog.video._target_tracks import lost_tracks, plane_inliers
from vislog.video.corner_sigma import corner_sigma_px
from vislog.video.frontend import STATUS_OK, FrameTracks, FrontEndConfig

__all__ = ["CharucoTracker"]

#: Homography inlier threshold of the verification, px.
RANSAC_THRESHOLD_PX = 2.0


class CharucoTracker:
    """ChArUco corners of a board through a sequence of frames (module docstring).

    Parameters
    ----------
    reference : Reference
        With ``charuco`` and ``xy_c0`` set (a ``charuco:`` reference YAML).
    camera : CameraModel
        Calibration of the frames.
    config : FrontEndConfig
        Only its type is shared with the other trackers.
    """

    def __init__(self, reference: Reference, camera: CameraModel, config: FrontEndConfig) -> None:
        import cv2

        if reference.charuco is None or reference.xy_c0 is None:
            raise ValueError("CharucoTracker needs a charuco reference (charuco:)")
        b = reference.charuco
        self.camera = camera
        self.cfg = config
        dic = aruco_dictionary(b.dictionary)
        board = cv2.aruco.CharucoBoard((b.squares_x, b.squares_y), b.square_m, b.marker_m, dic)
        board.setLegacyPattern(b.legacy)
        self._detector = cv2.aruco.CharucoDetector(board)
        self._default_half = int(self._detector.getDetectorParameters().cornerRefinementWinSize)
        self._nearest = _nearest_marker_corners(board)
        self._ref_xy = dict(zip(reference.feature_ids.tolist(), reference.xy_c0, strict=True))

    def _window_half(
        self, fid: NDArray[np.int64], uv: NDArray[np.float64], m_corners: Any, m_ids: Any
    ) -> NDArray[np.int64]:
        """``cornerSubPix``'s half-window of each ChArUco corner in ``detectBoard`` (module
        docstring), px ``(n,)``."""
        found: dict[int, NDArray[np.float64]] = {}
        if m_ids is not None:
            for i, c in zip(np.asarray(m_ids).ravel().tolist(), m_corners, strict=True):
                found[int(i)] = np.asarray(c, dtype=np.float64).reshape(4, 2)
        half = np.full(fid.size, self._default_half, dtype=np.int64)
        for k, (i, p) in enumerate(zip(fid.tolist(), uv, strict=True)):
            d = [
                float(np.linalg.norm(found[m][c] - p))
                for m, c in self._nearest.get(int(i), ())
                if m in found
            ]
            if d:
                half[k] = int(np.clip(int(min(d) - 2), 1, 10))
        return half

    def track(self, gray: NDArray[np.uint8]) -> FrameTracks:
        """The verified ChArUco corners in ``gray`` (8-bit, the calibration's size)."""

        nan_h = np.full((3, 3), np.nan)
        lost = lost_tracks()
        corners, ids, m_corners, m_ids = self._detector.detectBoard(gray)
        if ids is None or len(ids) < 4:
            return lost
        fid = np.asarray(ids, dtype=np.int64).ravel()
        uv = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
        known = np.isin(fid, list(self._ref_xy))
        fid, uv = fid[known], uv[known]
        if fid.size < 4:
            return lost
        x0 = np.array([self._ref_xy[int(i)] for i in fid])
        xu = self.camera.normalized_from_pixel(uv)
        keep = plane_inliers(x0, xu, self.camera, RANSAC_THRESHOLD_PX)
        if int(keep.sum()) < 4:
            return lost
        order = np.argsort(fid[keep])
        fid, uv = fid[keep][order], uv[keep][order]
        half = self._window_half(fid, uv, m_corners, m_ids)
        return FrameTracks(
            feature_id=fid, uv_px=uv, status=STATUS_OK, H=nan_h, detected=True,
            sigma_px=corner_sigma_px(gray, uv, half),
        )  # fmt: skip


def _nearest_marker_corners(board: Any) -> dict[int, list[tuple[int, int]]]:
    """ChArUco corner id -> ``(marker id, corner index)`` of its nearest markers' nearest
    corners, from the board's own layout (``getChessboardCorners``, ``getObjPoints``), as
    OpenCV's ``CharucoBoard`` computes its ``nearestMarkerIdx``/``nearestMarkerCorners``: the
    markers whose centres are closest to the corner (the two touching its square corners),
    each with its corner closest to it."""
    chess = np.asarray(board.getChessboardCorners(), dtype=np.float64)[:, :2]
    obj = np.asarray(board.getObjPoints(), dtype=np.float64)[..., :2]  # (K, 4, 2)
    ids = np.asarray(board.getIds()).ravel()
    centres = obj.mean(axis=1)
    tol = float(board.getSquareLength())
    out: dict[int, list[tuple[int, int]]] = {}
    for k, p in enumerate(chess):
        sq = np.sum((centres - p) ** 2, axis=1)
        near = np.flatnonzero(sq - sq.min() < (0.01 * tol) ** 2)  # OpenCV's tie, 1 % of a square
        out[k] = [(int(ids[m]), int(np.argmin(np.linalg.norm(obj[m] - p, axis=1)))) for m in near]
    return out
