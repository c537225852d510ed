"""Predicted corner sigmas (vislog.video.corner_sigma) against the scatter of refined corners.

Truth: the rendered pad's corners, projected by the rendering pose. A board with markers of
three sizes (cells 0.8 to 13 px) is rendered at three heights, then given fresh sensor noise
(4 grey levels) 24 times; every true corner is refined by ``cv2.cornerSubPix`` from its true
position (a window of one cell, 2 to 5 px: the Kalibr and chessboard front ends' rule) and its
sigma predicted from the frame alone. Per marker size and height the predicted RMS sigma must
match the corners' scatter over the noise draws within a factor of 3 (first-order theory; on
these scenes the measured ratio is 1.1 to 2.6, the larger with the smaller windows).
The corners' offset from the truth that does not change with the noise (the blurred corner's
bias, 0.1-0.3 px here) is not in the sigma (docs/video.md).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import camera_60deg, render
from test_board_altitude import SIZE_M, three_size_board

from vislog.geometry.board import PadLayout
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.video.corner_sigma import QUANTIZATION_SIGMA, corner_sigma_px, image_noise_sigma
from vislog.viz.pad_page import pad_page, render_png

DRAWS = 24
NOISE = 4.0
SIZES = {"large": [0], "middle": [1, 2, 3, 4], "small": [5, 6, 7, 8]}


@pytest.fixture(scope="module")
def scene() -> dict[str, object]:
    board = three_size_board()
    lay = PadLayout(board=board, ruler_x_m=0.0, ruler_y_m=np.zeros(2), ruler_room_m=0.0)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    ref = reference_from_mapping(yaml.safe_load(board_reference_yaml(board)))
    return {"tex": tex, "ref": ref, "cam": camera_60deg()}


@pytest.mark.parametrize("height", [1.5, 3.0, 5.0])
def test_predicted_sigma_matches_the_scatter_over_noise_draws(scene: dict, height: float) -> None:
    cam, ref = scene["cam"], scene["ref"]
    p = np.array([0.05, 0.04, -height])
    Xw = np.column_stack([ref.pad_xy_m, np.zeros(len(ref.feature_ids))])
    X = (Xw - p) @ R_B_C_DOWN  # in the camera (rows)
    uv = X @ cam.K.T
    uv = uv[:, :2] / uv[:, 2:]
    marker = ref.feature_ids // 4
    side = np.array([np.linalg.norm(np.diff(uv[marker == m], axis=0), axis=1).mean() for m in
                     range(9)])  # fmt: skip
    half = np.clip(np.round(side[marker] / 10), 2, 5).astype(int)  # 36h11: 10 cells a side
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
    rng = np.random.default_rng(int(10 * height))
    clean = render(scene["tex"], SIZE_M, cam, p, R_B_C_DOWN, rng, noise_grey=0.0)
    err, pred = [], []
    for _ in range(DRAWS):  # fresh sensor noise on the one rendering
        img = np.clip(np.rint(clean + rng.normal(0.0, NOISE, clean.shape)), 0, 255)
        img = img.astype(np.uint8)
        got = uv.copy()
        for h in np.unique(half):
            k = half == h
            got[k] = cv2.cornerSubPix(
                img, uv[k].astype(np.float32).reshape(-1, 1, 2), (int(h), int(h)), (-1, -1), crit
            ).reshape(-1, 2)
        err.append(got - uv)
        pred.append(corner_sigma_px(img, got, half))
    E, S = np.array(err), np.array(pred)
    assert np.isfinite(S).all()
    for name, ms in SIZES.items():
        k = np.isin(marker, ms)
        scatter = float(np.sqrt(E[:, k].var(axis=0).mean()))  # per axis, about each mean
        sigma = float(np.sqrt(np.mean(S[:, k] ** 2)))
        assert scatter / 3 < sigma < 3 * scatter, (name, height, scatter, sigma)


def test_noise_estimate_on_a_textured_frame_against_the_noise_drawn() -> None:
    """A ramp with step edges (linear parts cancel, the edges are few) plus white noise."""
    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[0:240, 0:320]
    base = 60 + 0.3 * xx + 0.2 * yy + 80.0 * ((xx // 40 + yy // 40) % 2)
    for sigma in (1.5, 3.0, 6.0):
        img = np.clip(np.rint(base + rng.normal(0, sigma, base.shape)), 0, 255).astype(np.uint8)
        assert 0.9 * sigma < image_noise_sigma(img) < 1.15 * sigma, sigma


def test_a_flat_noise_free_frame_gives_the_quantization_floor_and_no_corner() -> None:
    flat = np.full((60, 80), 128, np.uint8)
    assert image_noise_sigma(flat) == QUANTIZATION_SIGMA
    s = corner_sigma_px(flat, np.array([[40.0, 30.0], [1.0, 1.0], [np.nan, 3.0]]), 3)
    assert np.isnan(s).all()  # no gradient, window off the image, a NaN corner


def _truth(ref, cam, p: np.ndarray, R: np.ndarray, fid: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    X = (np.array([[*pos[int(i)], 0.0] for i in fid]) - p) @ R  # in the camera (rows)
    return X[:, :2] / X[:, 2:] * cam.fx + cam.K[:2, 2]


def _front_end_ratio(clean: np.ndarray, ref, cam, p: np.ndarray, make, draws: int = DRAWS) -> float:  # type: ignore[no-untyped-def]
    """Scatter over noise draws of the front end's corners about their mean, over the RMS of
    their predicted ``sigma_px`` (every corner found in at least half the draws)."""
    rng = np.random.default_rng(0)
    E: dict[int, list] = {}
    S: dict[int, list] = {}
    for _ in range(draws):
        img = np.clip(np.rint(clean + rng.normal(0.0, NOISE, clean.shape)), 0, 255)
        ft = make().track(img.astype(np.uint8))
        if ft.status != 0:
            continue
        e = ft.uv_px - _truth(ref, cam, p, R_B_C_DOWN, ft.feature_id)
        for i, ee, ss in zip(ft.feature_id.tolist(), e, ft.sigma_px, strict=True):
            E.setdefault(i, []).append(ee)
            S.setdefault(i, []).append(ss)
    ids = [i for i in E if len(E[i]) >= draws // 2]
    assert len(ids) >= 12
    scatter = np.sqrt(np.mean([np.var(np.array(E[i]), axis=0).mean() for i in ids]))
    sigma = np.sqrt(np.mean([np.mean(np.array(S[i]) ** 2) for i in ids]))
    return float(scatter / sigma)


@pytest.mark.parametrize("height", [0.6, 1.5])
def test_the_chessboard_front_ends_sigma_matches_its_corners_scatter(height: float) -> None:
    """``ChessboardTracker``'s own corners and sigmas (squares of 37 and 15 px): within a
    factor of 2 (measured 1.54 and 0.97)."""
    from test_chessboard_frontend import SQUARE_M, texture

    from vislog.video.chessboard_frontend import ChessboardTracker
    from vislog.video.frontend import FrontEndConfig

    cam = camera_60deg()
    tex, size = texture(9, 6)
    doc = {"distance_m": 1.0, "chessboard": {"cols": 9, "rows": 6, "square_m": SQUARE_M}}
    ref = reference_from_mapping(doc)
    p = np.array([0.01, 0.02, -height])
    k = tex.shape[0] / size
    T = np.array([[0, -1 / k, size / 2 - 0.5 / k], [1 / k, 0, 0.5 / k - size / 2], [0, 0, 1]])
    R_c_w = R_B_C_DOWN.T
    H = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], -R_c_w @ p]) @ T
    warped = cv2.warpPerspective(tex, H, (640, 480), flags=cv2.INTER_AREA, borderValue=200)
    clean = cv2.GaussianBlur(warped.astype(np.float32), (0, 0), 0.7)
    cfg = FrontEndConfig()
    ratio = _front_end_ratio(clean, ref, cam, p, lambda: ChessboardTracker(ref, cam, cfg))
    assert 0.5 < ratio < 2.0, ratio


@pytest.mark.parametrize("height", [1.0, 3.0])
def test_the_apriltag3_front_ends_sigma_matches_its_corners_scatter(height: float) -> None:
    """``BoardTracker`` on a tagStandard41h12 board (AprilTag's edge refinement; tags of 83 and
    28 px; 12 noise draws): optimistic, within a factor of 5 (measured 4.3 and 1.7 over 24
    draws; docs/video.md)."""
    from test_apriltag3 import _reference

    from vislog.video.board_frontend import BoardTracker
    from vislog.video.frontend import FrontEndConfig

    cam = camera_60deg()
    ref = reference_from_mapping(_reference("tagStandard41h12"))
    assert ref.board is not None
    lay = PadLayout(board=ref.board, ruler_x_m=0.0, ruler_y_m=np.zeros(2), ruler_room_m=0.0)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 100), np.uint8), 0)
    o = round(tex.shape[0] * (1.0 / ref.board.pad_size_m - 1) / 2)
    paper = np.pad(tex, o, constant_values=255)
    pad_m = ref.board.pad_size_m * paper.shape[0] / tex.shape[0]
    p = np.array([0.02, 0.03, -height])
    clean = render(paper, pad_m, cam, p, R_B_C_DOWN, np.random.default_rng(0), noise_grey=0.0)
    cfg = FrontEndConfig()
    ratio = _front_end_ratio(
        clean.astype(np.float32), ref, cam, p, lambda: BoardTracker(ref, cam, cfg), draws=12
    )
    assert 0.5 < ratio < 5.0, ratio


def test_vislog_track_writes_sigma_px_to_csv_and_mcap(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``vislog track`` over a chessboard video: every corner of a tracked frame has a finite
    positive ``sigma_px``; the frame without the board is its placeholder row, sigma empty."""
    from _cli import CliRunner
    from test_chessboard_frontend import board_video_with_a_blank_frame

    from vislog.cli.main import app
    from vislog.io.logs.tracks_csv import read_tracks_csv
    from vislog.io.mcap_log import read_log

    video = board_video_with_a_blank_frame(tmp_path, 4, 2)
    for out in (tmp_path / "tracks.csv", tmp_path / "tracks.mcap"):
        res = CliRunner().invoke(
            app,
            ["track", str(video), "--calib", str(tmp_path / "cam.yaml"),
             "--reference", str(tmp_path / "board.yaml"), "-o", str(out)],
        )  # fmt: skip
        assert res.exit_code == 0, res.stderr
        tr = read_tracks_csv(out) if out.suffix == ".csv" else read_log(out).tracks
        assert tr is not None and tr.sigma_px is not None
        seen = tr.feature_id >= 0
        assert np.all(tr.sigma_px[seen] > 0) and np.all(tr.sigma_px[seen] < 0.5)
        assert np.isnan(tr.sigma_px[~seen]).all() and (tr.frame[~seen] == 2).all()
        assert seen.sum() == 3 * 63


@pytest.mark.parametrize("height", [0.35, 0.7])
def test_the_charuco_front_ends_sigma_matches_its_corners_scatter(height: float) -> None:
    """``CharucoTracker``'s own corners and sigmas (OpenCV's ChArUco tutorial board, 5 x 7
    squares of 40 mm, ``detectBoard``'s windows; squares of 63 and 32 px): within a factor of
    2, as the chessboard's (both are ``cornerSubPix`` saddles; measured 0.99 and 1.22)."""
    from vislog.geometry.board import Charuco
    from vislog.video.charuco_frontend import CharucoTracker
    from vislog.video.frontend import FrontEndConfig
    from vislog.viz.pad_page import charuco_page

    cam = camera_60deg()
    spec = {"squares_x": 5, "squares_y": 7, "square_m": 0.04, "marker_m": 0.02,
            "dictionary": "DICT_6X6_250"}  # fmt: skip
    ref = reference_from_mapping({"distance_m": 1.0, "charuco": spec})
    page = charuco_page(Charuco(**spec))
    tex = cv2.imdecode(np.frombuffer(render_png(page, 300), np.uint8), 0)
    p = np.array([0.01, -0.02, -height])
    clean = render(tex, page.size_m, cam, p, R_B_C_DOWN, np.random.default_rng(0), noise_grey=0.0)
    cfg = FrontEndConfig()
    ratio = _front_end_ratio(
        clean.astype(np.float32), ref, cam, p, lambda: CharucoTracker(ref, cam, cfg)
    )
    assert 0.5 < ratio < 2.0, ratio
