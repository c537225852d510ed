"""``vislog simulate --pad board.yaml``: a closed-loop landing over a printed fiducial board.

Truth: the simulator's own ``truth.csv`` (camera at the body origin, looking straight down), the
board's corners by the pinned layout convention, OpenCV's ``projectPoints``, and the per-frame
OpenCV peer a user would write on the rendered video (``ArucoDetector`` + ``solvePnP`` IPPE).
Pose tolerance as the board front end's (``tests/video/test_board_frontend.py``): at least as
accurate as the peer (rms within 10 %) over the whole flight and its high and low parts.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from _cli import CliRunner

from vislog.cli.main import app
from vislog.geometry.board import DICTIONARIES, board_corners_m
from vislog.io.config.calibration import load_calibration

DICT = "DICT_APRILTAG_36h11"


def _table(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`vislog pad` (3 m, nested) and one landing over it at 15 Hz with --video."""
    d = tmp_path_factory.mktemp("board_sim")
    runner = CliRunner()
    res = runner.invoke(
        app, ["pad", str(d / "pad.png"), "--dictionary", DICT, "--size-m", "3", "--dpi", "100"]
    )
    assert res.exit_code == 0, res.stderr
    res = runner.invoke(
        app,
        ["simulate", "-o", str(d / "run.mcap"), "--pad", str(d / "pad.yaml"), "--seed", "2",
         "--camera-hz", "15", "--csv-dir", str(d / "run"), "--video", str(d / "run.mp4")],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    return d


def test_lands_and_logs_the_boards_reference(flight: Path) -> None:
    summary = yaml.safe_load((flight / "run" / "summary.json").read_text())
    assert summary["touchdown"]["success"] is True
    board = yaml.safe_load((flight / "pad.yaml").read_text())["board"]
    markers = board["markers"]
    centres = np.array([[m["x_m"], m["y_m"]] for m in markers])
    corners = board_corners_m(centres, [m["size_m"] for m in markers]).reshape(-1, 2)
    ids = np.array([4 * m["id"] + k for m in markers for k in range(4)])
    ref = yaml.safe_load((flight / "run" / "reference.yaml").read_text())
    # c0 as the board YAML places it: distance_m above the centre, looking straight down
    assert ref["distance_m"] == 2.0
    np.testing.assert_allclose(ref["p_w_c0_m"], [0.0, 0.0, -2.0], atol=1e-12)
    feats = {f["id"]: (f["u_px"], f["v_px"]) for f in ref["features"]}
    assert sorted(feats) == sorted(ids.tolist())
    cam = load_calibration(flight / "run" / "camera.yaml")
    R_c_w = np.array(ref["R_w_c0"]).T
    rvec, _ = cv2.Rodrigues(R_c_w)
    tvec = -R_c_w @ np.array(ref["p_w_c0_m"])
    X = np.column_stack([corners, np.zeros(len(corners))])
    uv, _ = cv2.projectPoints(X, rvec, tvec, cam.K, None)
    got = np.array([feats[int(i)] for i in ids])
    np.testing.assert_allclose(got, uv.reshape(-1, 2), atol=1e-6)
    tracks = _table(flight / "run" / "tracks.csv")
    assert np.isin(tracks["feature_id"], ids).all()


def _peer(video: Path, K: np.ndarray, corners: dict[int, np.ndarray]) -> np.ndarray:
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[DICT][0]))
    cap = cv2.VideoCapture(str(video))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        found, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
        obj, uv = [], []
        for c, i in zip(found, [] if ids is None else ids.ravel(), strict=True):
            if 4 * int(i) in corners:
                obj += [[*corners[4 * int(i) + k], 0.0] for k in range(4)]
                uv += c.reshape(4, 2).tolist()
        p = np.full(3, np.nan)
        if len(obj) >= 4:
            ok, rvec, tvec = cv2.solvePnP(np.array(obj), np.array(uv), K, None,
                                          flags=cv2.SOLVEPNP_IPPE)  # fmt: skip
            if ok:
                p = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
        out.append(p)
    return np.array(out)


def test_video_estimated_with_the_board_yaml_matches_truth(flight: Path) -> None:
    res = CliRunner().invoke(
        app,
        ["estimate", str(flight / "run.mp4"), "--calib", str(flight / "run" / "camera.yaml"),
         "--reference", str(flight / "pad.yaml"), "-o", str(flight / "est.csv")],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    est, truth = _table(flight / "est.csv"), _table(flight / "run" / "truth.csv")
    assert len(est) == len(truth) and (est["pose_status"] == "ok").all()
    np.testing.assert_allclose(est["t_s"], truth["t_s"], atol=1e-3)
    P = np.column_stack([truth["x_m"], truth["y_m"], truth["z_m"]])
    err = np.linalg.norm(np.column_stack([est["x_m"], est["y_m"], est["z_m"]]) - P, axis=1)
    board = yaml.safe_load((flight / "pad.yaml").read_text())["board"]["markers"]
    xy = board_corners_m([[m["x_m"], m["y_m"]] for m in board], [m["size_m"] for m in board])
    corners = {4 * m["id"] + k: xy[j, k] for j, m in enumerate(board) for k in range(4)}
    peer = np.linalg.norm(
        _peer(flight / "run.mp4", load_calibration(flight / "run" / "camera.yaml").K, corners) - P,
        axis=1,
    )
    assert np.isfinite(peer).all()
    h = -P[:, 2]
    for part in (h > 0, h > 2.0, h <= 2.0):
        assert part.sum() > 10
        rms, rms_peer = np.sqrt(np.mean(err[part] ** 2)), np.sqrt(np.mean(peer[part] ** 2))
        assert rms <= rms_peer, (rms, rms_peer)  # at least as accurate, in every part


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (None, "does not exist"),
        ("distance_m: 2.0\nfeatures: [{id: 0, u_px: 1.0, v_px: 2.0}]\n", "no board: key"),
        (
            "distance_m: 2.0\nboard:\n  dictionary: DICT_4X4_50\n  markers:\n"
            "    - {id: 1, x_m: 0.0, y_m: 0.0, size_m: 0.1}\n"
            "    - {id: 1, x_m: 0.5, y_m: 0.0, size_m: 0.1}\n",
            "more than once",
        ),
    ],
)
def test_bad_pad_file_is_one_error_line(tmp_path: Path, text: str | None, needle: str) -> None:
    pad = tmp_path / "board.yaml"
    if text is not None:
        pad.write_text(text)
    res = CliRunner().invoke(app, ["simulate", "-o", str(tmp_path / "x.mcap"), "--pad", str(pad)])
    assert res.exit_code == 1
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("vislog: error:"), res.stderr
    assert needle in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x.mcap").exists()
