"""OpenCV's ArUco GridBoard tutorial photographs, through ``vislog estimate`` as a user runs it.

The photos (tests/data/photos/opencv_gridboard, source and licence in its README) show a 5 x 7
GridBoard printed from the tutorial's own dictionary file, whole (``gboriginal.jpg``) and partly
occluded (``gbocclusion.jpg``); the references beside them name that file
(``gridboard: {dictionary: tutorial_dict.yml}``). Independent route: the tutorial's own
``detect_board.cpp``, in Python: ``ArucoDetector`` (default parameters) ``detectMarkers`` +
``refineDetectedMarkers`` with the board and the calibration, ``GridBoard.matchImagePoints``,
``solvePnP``, the dictionary read by OpenCV's ``readDictionary``.

Tolerances, as for the other photo sets (tests/video/test_chessboard_photos.py,
tests/video/test_charuco.py): the two routes fit the same printed corners through the same
intrinsics, so their camera positions agree to 1 % of the range and their attitudes to 1
degree; a wrong layout, scale, corner order or dictionary is off by a marker or more. The
tutorial's calibration does not fit these photos well (OpenCV's own route leaves about 2 px
RMS), so the reprojection bound is OpenCV's: vislog's fit of its corners is no worse than the
tutorial route's fit of its own.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import cv2
import numpy as np
import pytest
from _cli import CliRunner

from vislog.cli.main import app
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz

DATA = Path(__file__).parents[1] / "data" / "photos" / "opencv_gridboard"
#: photo -> the print's separation, m (40 mm markers; the YAMLs beside the photos say why)
PRINTS = {"gboriginal": 0.01, "gbocclusion": 0.004}
#: OpenCV's board frame (x along a row, y down the print, origin at marker 0's top-left) -> w
M_W_CV = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _opencv_route(photo: str) -> dict:
    """The tutorial's detect_board.cpp on ``photo``: its markers, camera pose in w, RMS."""
    fs = cv2.FileStorage(str(DATA / "tutorial_dict.yml"), cv2.FILE_STORAGE_READ)
    dic = cv2.aruco.Dictionary()
    assert dic.readDictionary(fs.root())
    fs = cv2.FileStorage(str(DATA / "tutorial_camera_params.yml"), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    sep = PRINTS[photo]
    board = cv2.aruco.GridBoard((5, 7), 0.04, sep, dic)
    img = cv2.imread(str(DATA / f"{photo}.jpg"), cv2.IMREAD_GRAYSCALE)
    det = cv2.aruco.ArucoDetector(dic, cv2.aruco.DetectorParameters())
    corners, ids, rejected = det.detectMarkers(img)
    corners, ids, _, _ = det.refineDetectedMarkers(img, board, corners, ids, rejected, K, D)
    obj, pts = board.matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(obj, pts, K, D)
    assert ok
    proj = cv2.projectPoints(obj, rvec, tvec, K, D)[0].reshape(-1, 2)
    R = cv2.Rodrigues(rvec)[0]
    off = np.array([(7 * 0.04 + 6 * sep) / 2, -(5 * 0.04 + 4 * sep) / 2, 0.0])
    return {
        "markers": set(ids.ravel().tolist()),
        "p_w": M_W_CV @ (-R.T @ tvec.ravel()) + off,
        "R_w_c": M_W_CV @ R.T,
        "rms": float(np.sqrt(np.mean(np.sum((proj - pts.reshape(-1, 2)) ** 2, axis=1)))),
    }


@pytest.fixture(scope="module")
def estimated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """``vislog estimate PHOTO --calib tutorial_camera_params.yml --reference PHOTO.yaml``
    (one row each) and ``vislog track`` (its features)."""
    out = tmp_path_factory.mktemp("gridboard")
    rows = {}
    for photo in PRINTS:
        args = [str(DATA / f"{photo}.jpg"), "--calib", str(DATA / "tutorial_camera_params.yml"),
                "--reference", str(DATA / f"{photo}.yaml")]  # fmt: skip
        res = CliRunner().invoke(app, ["estimate", *args, "-o", str(out / f"{photo}.csv")])
        assert res.exit_code == 0, res.stderr
        (row,) = list(csv.DictReader(io.StringIO((out / f"{photo}.csv").read_text())))
        res = CliRunner().invoke(app, ["track", *args, "-o", str(out / f"{photo}_tracks.csv")])
        assert res.exit_code == 0, res.stderr
        tracks = list(csv.DictReader(io.StringIO((out / f"{photo}_tracks.csv").read_text())))
        row["markers"] = {int(t["feature_id"]) // 4 for t in tracks}
        row["uv"] = {
            int(t["feature_id"]): np.array([float(t["u_px"]), float(t["v_px"])]) for t in tracks
        }
        rows[photo] = row
    return rows


@pytest.mark.parametrize("photo", list(PRINTS))
def test_vislog_estimate_gives_the_pose_of_opencvs_tutorial_route(
    estimated: dict[str, dict], photo: str
) -> None:
    row, cv = estimated[photo], _opencv_route(photo)
    assert row["pose_status"] == "ok"
    p = np.array([float(row[k]) for k in ("x_m", "y_m", "z_m")])
    R_w_c = matrix_from_quat_wxyz([float(row[k]) for k in ("qw", "qx", "qy", "qz")]) @ R_B_C_DOWN
    dp = float(np.linalg.norm(p - cv["p_w"]))
    ang = float(np.degrees(angle_between_rotations(R_w_c, cv["R_w_c"])))
    assert dp < 0.01 * np.linalg.norm(cv["p_w"]) and ang < 1.0, (dp, ang)
    assert float(row["reproj_rms_px"]) <= cv["rms"], (row["reproj_rms_px"], cv["rms"])
    # vislog's markers are among those OpenCV decodes (no marker of its own invention)
    assert row["markers"] <= cv["markers"]
    assert int(row["n_features"]) == 4 * len(row["markers"])


def test_the_whole_board_is_found_whole_and_the_occluded_one_in_part(
    estimated: dict[str, dict],
) -> None:
    assert estimated["gboriginal"]["markers"] == set(range(35))
    occluded, cv = estimated["gbocclusion"]["markers"], _opencv_route("gbocclusion")["markers"]
    # the mouse, the pen and the lines drawn on the photo hide 15 of the 35 markers from
    # OpenCV's route; vislog keeps at least half of what it decodes (it drops a marker whose
    # corners disagree with the others' homography)
    assert len(cv) < 35 and 2 * len(occluded) >= len(cv), (occluded, cv)


#: Marker corners (TL, TR, BR, BL; u, v px) of markers 0..34 in gboriginal.jpg, as OpenCV's own test
#: of its tutorial asserts them (``modules/objdetect/test/test_aruco_tutorial.cpp``,
#: ``can_find_gboriginal``, within 1 px of an ``ArucoDetector`` without corner refinement).
OPENCV_GOLD_CORNERS = np.array([
    [252, 74, 286, 81, 274, 102, 238, 95], [295, 82, 330, 89, 319, 111, 282, 104], [338, 91, 375, 99, 365, 121, 327, 113],
    [383, 100, 421, 107, 412, 130, 374, 123], [429, 109, 468, 116, 461, 139, 421, 132], [235, 100, 270, 108, 257, 130, 220, 122],
    [279, 109, 316, 117, 304, 140, 266, 133], [324, 119, 362, 126, 352, 150, 313, 143], [371, 128, 410, 136, 400, 161, 360, 152],
    [418, 139, 459, 145, 451, 170, 410, 163], [216, 128, 253, 136, 239, 161, 200, 152], [262, 138, 300, 146, 287, 172, 248, 164],
    [309, 148, 349, 156, 337, 183, 296, 174], [358, 158, 398, 167, 388, 194, 346, 185], [407, 169, 449, 176, 440, 205, 397, 196],
    [196, 158, 235, 168, 218, 195, 179, 185], [243, 170, 283, 178, 269, 206, 228, 197], [293, 180, 334, 190, 321, 218, 279, 209],
    [343, 192, 385, 200, 374, 230, 330, 220], [395, 203, 438, 211, 429, 241, 384, 233], [174, 192, 215, 201, 197, 231, 156, 221],
    [223, 204, 265, 213, 249, 244, 207, 234], [275, 215, 317, 225, 303, 257, 259, 246], [327, 227, 371, 238, 359, 270, 313, 259],
    [381, 240, 426, 249, 416, 282, 369, 273], [151, 228, 193, 238, 173, 271, 130, 260], [202, 241, 245, 251, 228, 285, 183, 274],
    [255, 254, 300, 264, 284, 299, 238, 288], [310, 267, 355, 278, 342, 314, 295, 302], [366, 281, 413, 290, 402, 327, 353, 317],
    [125, 267, 168, 278, 147, 314, 102, 303], [178, 281, 223, 293, 204, 330, 157, 317], [233, 296, 280, 307, 263, 346, 214, 333],
    [291, 310, 338, 322, 323, 363, 274, 349], [349, 325, 399, 336, 386, 378, 335, 366],
]).reshape(35, 4, 2)  # fmt: skip


def test_the_corners_are_those_opencvs_own_test_asserts(estimated: dict[str, dict]) -> None:
    """vislog's refined corners of gboriginal.jpg against OpenCV's unrefined integer ones: each
    within one code cell (a marker's side is 8 cells; a wrong corner, id or order is a side or
    more off)."""
    uv = estimated["gboriginal"]["uv"]
    assert set(uv) == set(range(4 * 35))
    gold = OPENCV_GOLD_CORNERS.astype(np.float64)
    cell = np.linalg.norm(gold - np.roll(gold, 1, axis=1), axis=2).mean(axis=1) / 8
    for fid, p in uv.items():
        err = float(np.linalg.norm(p - gold[fid // 4, fid % 4]))
        assert err < cell[fid // 4], (fid, err, cell[fid // 4])
