"""Pad geometry (vislog.geometry.board) against OpenCV and closed forms."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vislog.geometry.board import (
    DICTIONARIES,
    Board,
    board_corners_m,
    corner_feature_ids,
    dictionary_name,
    place_c0,
    project_pad_points,
)
from vislog.geometry.frames import N_W_LEVEL, R_B_C_DOWN, R_B_C_PAPER
from vislog.geometry.so3 import matrix_from_euler_zyx


def test_dictionary_table_matches_opencv() -> None:
    names = {n for n in dir(cv2.aruco) if n.startswith("DICT_")}
    # every OpenCV name is known (case-insensitively: OpenCV has both 36h11 and 36H11 aliases)
    assert {n.upper() for n in names} == {n.upper() for n in DICTIONARIES}
    for name, (value, count, bits) in DICTIONARIES.items():
        assert getattr(cv2.aruco, name) == value
        d = cv2.aruco.getPredefinedDictionary(value)
        assert d.bytesList.shape[0] == count
        assert d.markerSize == bits


def test_dictionary_names_case_insensitive_and_close_names() -> None:
    assert dictionary_name("dict_apriltag_36H11") == "DICT_APRILTAG_36h11"
    assert dictionary_name("4x4_50") == "DICT_4X4_50"
    with pytest.raises(ValueError, match=r"closest: DICT_APRILTAG_36h11"):
        dictionary_name("DICT_APRILTAG_36h12")


def test_corner_order_and_ids() -> None:
    c = board_corners_m([[1.0, 2.0]], [0.2])[0]
    np.testing.assert_allclose(c, [[1.1, 1.9], [1.1, 2.1], [0.9, 2.1], [0.9, 1.9]])
    np.testing.assert_array_equal(corner_feature_ids([0, 7]), [[0, 1, 2, 3], [28, 29, 30, 31]])


def test_board_default_pad_size_is_bounding_square() -> None:
    b = Board(
        dictionary="DICT_4X4_50",
        marker_ids=np.array([0, 1]),
        centres_m=np.array([[0.0, 0.0], [0.0, 0.6]]),
        sizes_m=np.array([0.4, 0.2]),
    )
    assert b.pad_size_m == pytest.approx(1.4)  # |y| reaches 0.6 + 0.1


@pytest.mark.parametrize(
    ("R_b_c", "normal"),
    [
        (R_B_C_DOWN, [0.0, 0.0, 1.0]),
        (R_B_C_PAPER, [0.0, 0.0, 1.0]),
        (R_B_C_DOWN, [0.1, -0.2, 1.0]),
        (R_B_C_DOWN, [0.0, 0.3, 1.0]),
    ],
)
def test_projection_equals_cv2_projectpoints(R_b_c: np.ndarray, normal: list[float]) -> None:
    d0 = 2.5
    R_w_c0, p_w_c0 = place_c0(d0, normal, R_b_c)
    n = np.asarray(normal) / np.linalg.norm(normal)
    np.testing.assert_allclose(R_w_c0.T @ N_W_LEVEL, n, atol=1e-12)  # the normal seen in c0
    np.testing.assert_allclose(R_w_c0.T @ R_w_c0, np.eye(3), atol=1e-12)
    assert np.linalg.det(R_w_c0) == pytest.approx(1.0)
    gen = np.random.default_rng(4)
    xy = gen.uniform(-1.0, 1.0, (30, 2))
    x0 = project_pad_points(xy, R_w_c0, p_w_c0)
    X_w = np.concatenate([xy, np.zeros((30, 1))], axis=1)
    R_c_w = R_w_c0.T
    rvec, _ = cv2.Rodrigues(R_c_w)
    tvec = -R_c_w @ p_w_c0
    K = np.array([[400.0, 0, 320], [0, 410.0, 240], [0, 0, 1]])
    uv, _ = cv2.projectPoints(X_w, rvec, tvec, K, np.zeros(5))
    uv = uv.reshape(-1, 2)
    np.testing.assert_allclose(x0 * [400.0, 410.0] + [320, 240], uv, atol=1e-9)
    # the plane is at distance d0 from c0 along the normal
    X_c = (X_w - p_w_c0) @ R_w_c0
    np.testing.assert_allclose(X_c @ n, d0, atol=1e-12)


def test_level_closed_form_and_upright() -> None:
    """Level c0, default mount, yaw 0: x0 = (y, -x) / d0 (east right, north up)."""
    d0 = 2.0
    R_w_c0, p_w_c0 = place_c0(d0, [0, 0, 1], R_B_C_DOWN)
    np.testing.assert_allclose(R_w_c0, R_B_C_DOWN)
    np.testing.assert_allclose(p_w_c0, [0, 0, -d0])
    xy = np.array([[0.3, -0.2], [-1.0, 0.5]])
    np.testing.assert_allclose(
        project_pad_points(xy, R_w_c0, p_w_c0), np.stack([xy[:, 1], -xy[:, 0]], 1) / d0
    )
    # marker 0's TL corner appears up-left of its centre, TR up-right, BR down-right
    corners = board_corners_m([[0.4, 0.3]], [0.2])[0]
    x0 = project_pad_points(corners, R_w_c0, p_w_c0)
    ctr = project_pad_points([[0.4, 0.3]], R_w_c0, p_w_c0)[0]
    d = x0 - ctr
    assert d[0, 0] < 0 and d[0, 1] < 0  # TL: left (u smaller), up (v smaller)
    assert d[1, 0] > 0 and d[1, 1] < 0  # TR
    assert d[2, 0] > 0 and d[2, 1] > 0  # BR
    assert d[3, 0] < 0 and d[3, 1] > 0  # BL


def test_behind_camera_is_an_error() -> None:
    R = matrix_from_euler_zyx(0.0, 1.4, 0.0) @ R_B_C_DOWN
    with pytest.raises(ValueError, match="not in front of c0"):
        project_pad_points([[0.0, 0.0], [-30.0, 0.0]], R, [0, 0, -1.0])


@pytest.mark.parametrize(
    ("ids", "centres", "sizes", "pad", "pattern"),
    [
        ([0, 0], [[0, 0], [1, 0]], [0.5, 0.5], 0.0, "appears more than once"),
        ([0, 50], [[0, 0], [1, 0]], [0.5, 0.5], 0.0, r"50 is not in DICT_4X4_50 \(ids 0..49\)"),
        ([0, 1], [[0, 0], [0.4, 0.1]], [0.5, 0.5], 0.0, "markers 0 and 1 overlap"),
        ([0, 1], [[0, 0], [0.9, 0]], [0.5, 0.5], 2.0, "marker 1 reaches beyond the 2 m pad"),
        ([0], [[0, 0]], [-0.5], 0.0, "sizes positive"),
    ],
)
def test_board_errors(
    ids: list[int], centres: list[list[float]], sizes: list[float], pad: float, pattern: str
) -> None:
    with pytest.raises(ValueError, match=pattern):
        Board(
            dictionary="DICT_4X4_50",
            marker_ids=np.array(ids),
            centres_m=np.array(centres, dtype=float),
            sizes_m=np.array(sizes),
            pad_size_m=pad,
        )


def test_touching_markers_do_not_overlap() -> None:
    Board(
        dictionary="DICT_4X4_50",
        marker_ids=np.array([0, 1]),
        centres_m=np.array([[0.0, 0.0], [0.5, 0.0]]),
        sizes_m=np.array([0.5, 0.5]),
    )
