"""A chessboard target on real photographs: OpenCV's calibration sample set (tests/data/photos).

Independent route: OpenCV's own pipeline, ``findChessboardCorners`` + ``cornerSubPix`` (11 x 11)
in every photo and ``calibrateCamera`` over the whole set; its per-photo extrinsics are the
board's pose that the calibration fitted. vislog, with that calibration, finds the corners
itself (``chessboard:`` reference, the photos in name order) and estimates each photo's pose
from them. Tolerances: the two routes fit the same corners through the same intrinsics, so they
differ by the corner noise (about 0.2 px on a board about 250 px wide seen from about 0.3 m:
a millimetre); a wrong corner order is a half turn (the board's size, 0.2 m, off), a wrong
scale or axis is off by its own size too.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.config.reference import reference_from_mapping
from vislog.video.pipeline import track_frames

PHOTOS = Path(__file__).parents[1] / "data" / "photos" / "opencv_chessboard"
COLS, ROWS, SQUARE_M = 9, 6, 0.025


@pytest.fixture(scope="module")
def photo_set() -> dict:
    files = sorted(PHOTOS.glob("left*.jpg"))
    assert len(files) == 13
    images = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    obj = np.zeros((COLS * ROWS, 3), np.float32)
    obj[:, :2] = np.mgrid[0:COLS, 0:ROWS].T.reshape(-1, 2) * SQUARE_M
    pts = []
    for img in images:
        ok, c = cv2.findChessboardCorners(img, (COLS, ROWS))
        assert ok
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
        pts.append(cv2.cornerSubPix(img, c, (11, 11), (-1, -1), crit))
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        [obj] * len(images), pts, (640, 480), None, None
    )
    return {"images": images, "K": K, "dist": dist, "rms": rms, "rvecs": rvecs, "tvecs": tvecs}


def test_every_photo_gives_a_pose_that_agrees_with_opencvs_calibration(photo_set: dict) -> None:
    d = photo_set
    cam = CameraModel(K=d["K"], D=d["dist"].ravel(), model="plumb_bob", width=640, height=480)
    doc = {"distance_m": 0.5, "chessboard": {"cols": COLS, "rows": ROWS, "square_m": SQUARE_M}}
    res = track_frames(Frames(d["images"]), cam, reference_from_mapping(doc))
    assert (res.status == "ok").all()  # detection rate 13/13
    est = estimate_tracks(res.tracks, cam, res.reference)
    assert est.pose_ok.all()
    # OpenCV's board frame (x along a row, y down the printed board, origin at corner 0) in w
    # (x north = up the printed board, y east, origin at the board's centre): docs/conventions.md
    M = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    off = np.array([(ROWS - 1) * SQUARE_M / 2, -(COLS - 1) * SQUARE_M / 2, 0.0])
    dp, ang, dist_m = [], [], []
    for k in range(len(d["images"])):
        R = cv2.Rodrigues(d["rvecs"][k])[0]
        p_w = M @ (-R.T @ d["tvecs"][k].ravel()) + off
        R_w_c = M @ R.T
        R_est = est.R_w_b[k] @ R_B_C_DOWN  # the camera at the body origin, the default mount
        dp.append(np.linalg.norm(est.p_w_b[k] - p_w))
        ang.append(np.degrees(np.arccos(np.clip((np.trace(R_est.T @ R_w_c) - 1) / 2, -1, 1))))
        dist_m.append(np.linalg.norm(p_w))
    dp, ang, dist_m = np.array(dp), np.array(ang), np.array(dist_m)
    assert np.all(dp < 0.01 * dist_m) and np.all(ang < 1.0), (dp, ang)
    assert np.median(dp) < 0.001 * np.median(dist_m), dp
    # a per-photo fit is no worse than the calibration's joint fit over the set
    rms = est.columns()["reproj_rms_px"]
    assert np.median(rms) <= d["rms"], (rms, d["rms"])
