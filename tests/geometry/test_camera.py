"""Camera model against OpenCV's projectPoints / undistortPoints / fisheye."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vislog.geometry.camera import CameraModel

K = np.array([[410.0, 0.0, 322.0], [0.0, 405.0, 238.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize(
    ("model", "D"),
    [
        ("none", np.zeros(0)),
        ("plumb_bob", np.array([-0.28, 0.07, 1e-3, -5e-4, -0.01])),
        ("rational_polynomial", np.array([-0.2, 0.05, 1e-3, 2e-4, 0.01, 0.02, -0.01, 0.003])),
    ],
)
def test_projection_and_undistortion_match_opencv(model: str, D: np.ndarray) -> None:
    cam = CameraModel(K=K, D=D, model=model, width=640, height=480)
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-1, 1, (200, 2)), rng.uniform(1.5, 4, 200)])
    uv = cam.project(X)
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, D if D.size else None)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-9)
    xy = cam.normalized_from_pixel(uv)
    np.testing.assert_allclose(xy, X[:, :2] / X[:, 2:3], atol=1e-10)
    cv_xy = cv2.undistortPoints(
        uv.reshape(-1, 1, 2),
        K,
        D if D.size else None,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14),
    )
    np.testing.assert_allclose(xy, cv_xy.reshape(-1, 2), atol=1e-6)


def test_equidistant_matches_cv2_fisheye() -> None:
    D = np.array([0.05, -0.01, 0.003, -0.001])
    cam = CameraModel(K=K, D=D, model="equidistant")
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(-1, 1, (100, 2)), rng.uniform(1.0, 3, 100)])
    ref, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-8)
    np.testing.assert_allclose(
        cam.normalized_from_pixel(cam.project(X)), X[:, :2] / X[:, 2:3], atol=1e-10
    )


def test_pixel_velocity_to_normalized_velocity() -> None:
    D = np.array([-0.25, 0.06, 0.0, 0.0, 0.0])
    cam = CameraModel(K=K, D=D, model="plumb_bob")
    rng = np.random.default_rng(2)
    xy = rng.uniform(-0.5, 0.5, (50, 2))
    xyd = rng.normal(0, 0.3, (50, 2))
    h = 1e-5
    uv = cam.pixel_from_normalized(xy)
    duv = (cam.pixel_from_normalized(xy + h * xyd) - cam.pixel_from_normalized(xy - h * xyd)) / (
        2 * h
    )
    np.testing.assert_allclose(
        cam.normalized_velocity_from_pixel(uv, duv), xyd, rtol=1e-4, atol=1e-6
    )
    pin = CameraModel(K=K)
    duv_p = np.column_stack([K[0, 0] * xyd[:, 0] + K[0, 1] * xyd[:, 1], K[1, 1] * xyd[:, 1]])
    np.testing.assert_allclose(
        pin.normalized_velocity_from_pixel(pin.pixel_from_normalized(xy), duv_p), xyd, atol=1e-12
    )


@pytest.mark.parametrize("skew", [0.0, 3.5])
def test_pinhole_normalization_is_k_inverse(skew: float) -> None:
    """Without distortion, pixels -> normalized points is K^-1 (with skew), velocities too."""
    Ks = K.copy()
    Ks[0, 1] = skew
    cam = CameraModel(K=Ks)
    rng = np.random.default_rng(8)
    uv = rng.uniform(0, 640, (7, 9, 2))
    duv = rng.normal(0, 50, (7, 9, 2))
    h = np.concatenate([uv, np.ones((7, 9, 1))], axis=2)
    want = np.linalg.solve(Ks, h.reshape(-1, 3).T).T.reshape(7, 9, 3)[..., :2]
    np.testing.assert_allclose(cam.normalized_from_pixel(uv), want, rtol=1e-13, atol=1e-15)
    dh = np.concatenate([duv, np.zeros((7, 9, 1))], axis=2)
    dwant = np.linalg.solve(Ks, dh.reshape(-1, 3).T).T.reshape(7, 9, 3)[..., :2]
    got = cam.normalized_velocity_from_pixel(uv, duv)
    np.testing.assert_allclose(got, dwant, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(cam.pixel_from_normalized(cam.normalized_from_pixel(uv)), uv)
    # The input is never modified, the result is a new array.
    before = uv.copy()
    out = cam.normalized_from_pixel(uv)
    out[...] = 0.0
    np.testing.assert_array_equal(uv, before)


def test_invalid_camera_rejected() -> None:
    with pytest.raises(ValueError, match="fx, fy > 0"):
        CameraModel(K=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="4 or 5"):
        CameraModel(K=K, D=np.zeros(3), model="plumb_bob")
    with pytest.raises(ValueError, match="unknown distortion model"):
        CameraModel(K=K, model="weird")


def test_in_image() -> None:
    cam = CameraModel.pinhole(400.0, 640, 480)
    uv = np.array([[0.0, 0.0], [639.4, 479.4], [-1.0, 10.0], [100.0, 480.0]])
    assert cam.in_image(uv).tolist() == [True, True, False, False]
