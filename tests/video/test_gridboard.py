"""OpenCV's aruco GridBoard as a target (``gridboard:`` in reference.yaml).

Oracles: ``cv2.aruco.GridBoard`` itself, its object points for the layout and its
``generateImage`` for the printed board that the rendered frames show; the truth of the pose is
the rendering's. A marker of the dictionary that is not on the board is printed beside it, and
part of the board is occluded or out of view: vislog must ignore the stray id and still give a
pose from what it sees.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames, camera_60deg
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import DICTIONARIES
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import reference_from_mapping
from vislog.video.pipeline import track_frames

GRID = {"dictionary": "DICT_6X6_250", "markers_x": 5, "markers_y": 4,
        "marker_length_m": 0.06, "separation_m": 0.015}  # fmt: skip


def _cv_board() -> cv2.aruco.GridBoard:
    dic = cv2.aruco.getPredefinedDictionary(DICTIONARIES[GRID["dictionary"]][0])
    return cv2.aruco.GridBoard(
        (GRID["markers_x"], GRID["markers_y"]), GRID["marker_length_m"], GRID["separation_m"], dic
    )


def test_the_layout_is_opencvs() -> None:
    ref = reference_from_mapping({"distance_m": 1.0, "gridboard": GRID})
    obj = np.asarray(_cv_board().getObjPoints(), dtype=np.float64).reshape(-1, 4, 3)
    # OpenCV's board frame (x right, y down the print, origin marker 0's TL) -> w (north up)
    w = GRID["markers_x"] * 0.06 + (GRID["markers_x"] - 1) * 0.015
    h = GRID["markers_y"] * 0.06 + (GRID["markers_y"] - 1) * 0.015
    want = np.stack([h / 2 - obj[..., 1], obj[..., 0] - w / 2], axis=-1)
    np.testing.assert_allclose(ref.board.corners_m(), want, atol=1e-7)  # OpenCV's float32
    np.testing.assert_array_equal(ref.board.marker_ids, _cv_board().getIds().ravel())


def _frames(occlude: bool) -> tuple[list[np.ndarray], np.ndarray, object]:
    k = 4000  # px per m of the print
    w_m = 5 * 0.06 + 4 * 0.015
    h_m = 4 * 0.06 + 3 * 0.015
    side_m = 0.6  # a square sheet holding the board at its centre, and a stray marker
    n = round(side_m * k)
    sheet = np.full((n, n), 255, np.uint8)
    bw, bh = round(w_m * k), round(h_m * k)
    y0, x0 = (n - bh) // 2, (n - bw) // 2
    sheet[y0 : y0 + bh, x0 : x0 + bw] = _cv_board().generateImage((bw, bh), marginSize=0)
    dic = cv2.aruco.getPredefinedDictionary(DICTIONARIES[GRID["dictionary"]][0])
    stray = cv2.aruco.generateImageMarker(dic, 100, 200)  # id 100: not on the board
    sheet[20:220, 20:220] = stray
    cam = camera_60deg()
    s = np.linspace(0.0, 1.0, 12)
    P = np.column_stack([0.05 * s, 0.25 * s if occlude else 0.02 * s, -(0.9 - 0.3 * s)])
    R = matrix_from_euler_zyx(0.04 * s, -0.03 * s, 0.3 * s) @ R_B_C_DOWN
    rng = np.random.default_rng(4)
    images = []
    for p, Rw in zip(P, R, strict=True):
        # the sheet resized to about twice its size in the frame first (no aliasing)
        m = int(2 * side_m * cam.fx / -p[2])
        tex = cv2.resize(sheet, (m, m), interpolation=cv2.INTER_AREA)
        km = m / side_m
        T = np.array(
            [[0, -1 / km, side_m / 2 - 0.5 / km], [1 / km, 0, 0.5 / km - side_m / 2], [0, 0, 1]]
        )
        R_c_w = Rw.T
        H = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], -R_c_w @ p]) @ T
        img = cv2.warpPerspective(tex, H, (640, 480), flags=cv2.INTER_LINEAR, borderValue=180)
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.7)
        img += rng.standard_normal(img.shape).astype(np.float32) * 2
        if occlude:  # a hand over the board's west half
            img[:, :260] = 90
        images.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return images, P, cam


@pytest.mark.parametrize("occlude", [False, True])
def test_pose_from_what_is_seen_and_no_stray_id(occlude: bool) -> None:
    images, P, cam = _frames(occlude)
    ref = reference_from_mapping({"distance_m": 1.0, "gridboard": GRID})
    res = track_frames(Frames(images), cam, ref)
    assert (res.status == "ok").all()
    markers = np.unique(res.tracks.feature_id // 4)
    assert set(markers.tolist()) <= set(range(20))  # id 100 printed beside the board: ignored
    if occlude:  # part of the board hidden: fewer markers than the board has, still a pose
        counts = [
            np.unique(res.tracks.feature_id[res.tracks.frame == f] // 4).size for f in range(12)
        ]
        assert max(counts) < 20, counts
    est = estimate_tracks(res.tracks, cam, res.reference)
    # one marker alone (four corners, the last occluded frame) is a pose only where its corners
    # fix it (vislog.estimation.square_flip), else ambiguous_pose; every other frame is ok
    assert est.pose_ok[est.n_features > 4].all()
    assert set(est.pose_status.tolist()) <= {"ok", "ambiguous_pose"}
    ok = est.pose_ok
    assert ok.sum() >= 11, est.pose_status
    err = np.linalg.norm(est.p_w_b - P, axis=1)
    if not occlude:
        # 0.1-0.3 px corners over a board 200-400 px wide at 0.6-0.9 m: millimetres; a wrong
        # layout or corner order is off by a marker pitch (75 mm) or more
        assert ok.all() and err.max() < 0.01, err
    else:  # down to one or two markers: at least as accurate as OpenCV's route per frame
        peer = np.linalg.norm(_peer(images, cam, ref) - P, axis=1)
        assert np.isfinite(peer).all()
        assert np.sqrt(np.mean(err[ok] ** 2)) <= np.sqrt(np.mean(peer[ok] ** 2)), (err, peer)


def _peer(images: list[np.ndarray], cam, ref) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Per frame: ArucoDetector (default parameters), the board's markers into solvePnP IPPE."""
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    dic = cv2.aruco.getPredefinedDictionary(DICTIONARIES[GRID["dictionary"]][0])
    det = cv2.aruco.ArucoDetector(dic)
    out = np.full((len(images), 3), np.nan)
    for f, img in enumerate(images):
        corners, ids, _ = det.detectMarkers(img)
        obj, uv = [], []
        for c, i in zip(corners, [] if ids is None else ids.ravel(), strict=True):
            if 4 * int(i) in pos:
                obj += [[*pos[4 * int(i) + k], 0.0] for k in range(4)]
                uv += c.reshape(4, 2).tolist()
        if obj:
            _, rvec, tvec = cv2.solvePnP(np.array(obj), np.array(uv), cam.K, None,
                                         flags=cv2.SOLVEPNP_IPPE)  # fmt: skip
            out[f] = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
    return out


@pytest.mark.parametrize(
    ("grid", "field"),
    [
        ({k: v for k, v in GRID.items() if k != "separation_m"}, "gridboard.separation_m"),
        ({**GRID, "marker_length_m": 0}, "gridboard.marker_length_m"),
        ({**GRID, "dictionary": "DICT_9X9_50"}, "dictionary"),
        ({**GRID, "ids": [1, 2]}, "ids"),
        ({**GRID, "markers": 3}, "'markers'"),
    ],
)
def test_a_bad_gridboard_is_one_line_naming_the_field(
    tmp_path: Path, grid: dict, field: str
) -> None:
    import yaml

    from vislog.io.config.calibration import write_camera_yaml

    (tmp_path / "board.yaml").write_text(yaml.safe_dump({"distance_m": 1.0, "gridboard": grid}))
    write_camera_yaml(tmp_path / "cam.yaml", camera_60deg())
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "board.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == 1, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err
