"""What the calibration-target front ends (chessboard, ChArUco, circle grid) share: the empty
row of a frame where the target is not found, and the homography check of the found points.

Each detector returns labelled points; the target is planar, so the points' undistorted
positions are related to the target's plane coordinates by a homography (paper eq. 5). A point
farther than the threshold from it (MAGSAC) is a mislabelled or misdetected one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.video.frontend import STATUS_TOO_FEW, FrameTracks

__all__ = ["grid_north", "lost_tracks", "plane_inliers", "sorted_plane_points"]


def lost_tracks() -> FrameTracks:
    """The row of a frame without the target: no points, status ``too_few_features``."""
    return FrameTracks(
        feature_id=np.zeros(0, np.int64), uv_px=np.zeros((0, 2)), status=STATUS_TOO_FEW,
        H=np.full((3, 3), np.nan), detected=True,
    )  # fmt: skip


def plane_inliers(
    plane_xy: NDArray[np.float64],
    xu: NDArray[np.float64],
    camera: CameraModel,
    threshold_px: float,
) -> NDArray[np.bool_]:
    """Inliers ``(n,)`` of the MAGSAC homography from the target's plane to the frame.

    ``plane_xy`` ``(n, 2)`` are the points' plane coordinates (m), ``xu`` ``(n, 2)`` their
    normalized image coordinates; both are scaled by the mean focal length, so
    ``threshold_px`` is in (undistorted) pixels. No homography: every point is an outlier.
    """
    import cv2

    f = float(np.sqrt(camera.fx * camera.fy))
    _, inl = cv2.findHomography(plane_xy * f, xu * f, cv2.USAC_MAGSAC, threshold_px, maxIters=200)
    return np.zeros(xu.shape[0], bool) if inl is None else np.asarray(inl, bool).ravel()


def sorted_plane_points(reference: Reference) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The target's plane coordinates ``(n, 2)`` m and feature ids ``(n,)``, by id."""
    assert reference.xy_c0 is not None
    order = np.argsort(reference.feature_ids)
    xy = np.asarray(reference.xy_c0, dtype=np.float64)[order]
    return xy, np.asarray(reference.feature_ids, dtype=np.int64)[order]


def grid_north(pts: NDArray[np.float64], cols: int) -> NDArray[np.float64]:
    """A grid's north in the image, ``(2,)``: row 0's mean minus the last row's (``pts`` in
    row-major order, ``cols`` points a row)."""
    return np.asarray(pts[:cols].mean(axis=0) - pts[-cols:].mean(axis=0), dtype=np.float64)
