"""OpenCV's ChArUco board as a target (``charuco:`` in reference.yaml), on a real photograph.

Oracles: ``cv2.aruco.CharucoBoard``'s own chessboard corners for the layout; for the pose,
OpenCV's own pipeline on the photograph of its ChArUco tutorial (tests/data/photos, with the
calibration it ships), ``CharucoDetector.detectBoard`` + ``matchImagePoints`` + ``solvePnP``.
Tolerances as for the chessboard photographs (tests/video/test_chessboard_photos.py): the two
routes fit the same corners through the same intrinsics.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.config.reference import reference_from_mapping
from vislog.video.pipeline import track_frames

PHOTO = Path(__file__).parents[1] / "data" / "photos" / "opencv_charuco"
# the board of OpenCV's ChArUco tutorial (samples/cpp/tutorial_code/objectDetection)
SPEC = {"squares_x": 5, "squares_y": 7, "square_m": 0.04, "marker_m": 0.02,
        "dictionary": "DICT_6X6_250"}  # fmt: skip


def _cv_board() -> cv2.aruco.CharucoBoard:
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    return cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, dic)


def _to_w(xy_cv: np.ndarray) -> np.ndarray:
    """OpenCV's board frame (x right, y down the print, origin at its top-left) -> w."""
    return np.stack([7 * 0.04 / 2 - xy_cv[..., 1], xy_cv[..., 0] - 5 * 0.04 / 2], axis=-1)


def test_the_layout_is_opencvs() -> None:
    ref = reference_from_mapping({"distance_m": 1.0, "charuco": SPEC})
    want = _to_w(np.asarray(_cv_board().getChessboardCorners(), np.float64)[:, :2])
    np.testing.assert_allclose(ref.pad_xy_m, want, atol=1e-7)  # OpenCV's float32


@pytest.mark.parametrize("photo", ["choriginal", "chocclusion_original"])
def test_the_photo_gives_opencvs_pose(photo: str) -> None:
    """The whole board, and the same board half hidden by a mouse (the raw photo of the
    tutorial's occlusion figure): the corners OpenCV's route finds, and its pose."""
    img = cv2.imread(str(PHOTO / f"{photo}.jpg"), cv2.IMREAD_GRAYSCALE)
    fs = cv2.FileStorage(str(PHOTO / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    fs.release()
    cam = CameraModel(K=K, D=D, model="plumb_bob", width=640, height=480)
    res = track_frames(
        Frames([img]), cam, reference_from_mapping({"distance_m": 1.0, "charuco": SPEC})
    )
    assert res.status[0] == "ok"
    est = estimate_tracks(res.tracks, cam, res.reference)
    assert est.pose_ok.all()
    # OpenCV's route
    board = _cv_board()
    cc, ci, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(img)
    assert sorted(res.tracks.feature_id.tolist()) == sorted(ci.ravel().tolist())
    if photo == "choriginal":
        assert res.tracks.feature_id.size == 24  # every ChArUco corner of the 5 x 7 board
    else:
        assert 4 <= res.tracks.feature_id.size < 24  # a pose from what is seen
    obj, pts = board.matchImagePoints(cc, ci)
    ok, rvec, tvec = cv2.solvePnP(obj, pts, K, D)
    assert ok
    R = cv2.Rodrigues(rvec)[0]
    M = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    p_w = M @ (-R.T @ tvec.ravel()) + np.array([7 * 0.04 / 2, -5 * 0.04 / 2, 0.0])
    R_w_c = M @ R.T
    dp = np.linalg.norm(est.p_w_b[0] - p_w)
    R_est = est.R_w_b[0] @ R_B_C_DOWN
    ang = np.degrees(np.arccos(np.clip((np.trace(R_est.T @ R_w_c) - 1) / 2, -1, 1)))
    assert dp < 0.01 * np.linalg.norm(p_w) and ang < 1.0, (dp, ang, np.linalg.norm(p_w))


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({**SPEC, "marker_m": 0.05}, "marker_m"),  # a marker larger than its square
        ({k: v for k, v in SPEC.items() if k != "square_m"}, "charuco.square_m"),
        ({**SPEC, "dictionary": "tagStandard99h1"}, "dictionary"),
        ({**SPEC, "legacy": "yes"}, "charuco.legacy"),
        # 17 markers of a 5 x 7 board, and DICT_4X4_50 has 50: 10 x 11 squares need 55
        ({**SPEC, "squares_x": 10, "squares_y": 11, "dictionary": "DICT_4X4_50"}, "55 markers"),
    ],
)
def test_a_contradictory_charuco_is_one_line_naming_the_field(
    tmp_path: Path, spec: dict, field: str
) -> None:
    import yaml

    from vislog.io.config.calibration import write_camera_yaml

    (tmp_path / "board.yaml").write_text(yaml.safe_dump({"distance_m": 1.0, "charuco": spec}))
    cam = CameraModel(K=[[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]], width=640, height=480)
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "board.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == 1, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err


def test_the_printed_board_gives_the_pose_through_vislog_estimate(tmp_path: Path) -> None:
    """``vislog pad --charuco`` as a user runs it, its PNG rendered in three views (the pad
    plane's homography, tests/video/_board_scenes.py), then ``vislog estimate DIR --reference
    OUT.yaml`` as written: every frame ok, every ChArUco corner used, the camera within 1 % of
    its range (24 corners about 0.1 px each fix it to a fraction of that)."""
    import csv
    import io

    from _board_scenes import camera_60deg, render

    from vislog.geometry.so3 import matrix_from_euler_zyx
    from vislog.io.config.calibration import write_camera_yaml

    res = CliRunner().invoke(
        app, ["pad", str(tmp_path / "board.png"), "--charuco", "5x7", "--square-m", "0.04",
              "--marker-m", "0.02", "--dictionary", "DICT_6X6_250", "--dpi", "200"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    tex = cv2.imread(str(tmp_path / "board.png"), cv2.IMREAD_GRAYSCALE)
    page_m = (7 + 4) * 0.04  # the page: the board's 7 squares, a margin of one above, two below
    cam = camera_60deg()
    rng = np.random.default_rng(4)
    P = np.array([[0.02, -0.03, -0.45], [-0.04, 0.05, -0.6], [0.05, 0.02, -0.75]])
    eul = [(0.1, -0.08, 0.3), (-0.12, 0.05, -0.6), (0.05, 0.15, 1.2)]
    R = [matrix_from_euler_zyx(*e) @ R_B_C_DOWN for e in eul]
    frames = tmp_path / "frames"
    frames.mkdir()
    for k, (p, r) in enumerate(zip(P, R, strict=True)):
        cv2.imwrite(str(frames / f"{k:03d}.png"), render(tex, page_m, cam, p, r, rng))
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    res = CliRunner().invoke(
        app, ["estimate", str(frames), "--fps", "10", "--calib", str(tmp_path / "cam.yaml"),
              "--reference", str(tmp_path / "board.yaml"), "-o", "-"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert len(rows) == 3 and all(r["pose_status"] == "ok" for r in rows), rows
    assert all(int(r["n_features"]) == 24 for r in rows)
    est = np.array([[float(r[c]) for c in ("x_m", "y_m", "z_m")] for r in rows])
    err = np.linalg.norm(est - P, axis=1)
    assert np.all(err < 0.01 * np.linalg.norm(P, axis=1)), err
