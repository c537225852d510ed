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
