"""The camera renderer against OpenCV: a homography warp as oracle, corners where projected."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.outputs.simulation import CameraRenderer
from vislog.sim.camera_sim import camera_pose, default_camera, project_points
from vislog.sim.pad import TextureMapping, default_pad


@pytest.fixture(scope="module")
def renderer() -> CameraRenderer:
    return CameraRenderer(default_camera(), default_pad(), texture_px=2048)


POSES = [
    (np.array([0.0, 0.0, -2.0]), (0.0, 0.0, 0.0)),
    (np.array([0.3, -0.2, -2.6]), (0.08, -0.05, 0.4)),
]


@pytest.mark.parametrize(("p_w_b", "euler"), POSES)
def test_ray_cast_equals_the_plane_homography_warp(renderer: CameraRenderer, p_w_b, euler) -> None:
    cam = renderer.camera
    p_w_c, R_w_c = camera_pose(p_w_b, matrix_from_euler_zyx(*euler))
    img = renderer.render(p_w_c, R_w_c)
    # Oracle: pixel ~ K [r1 r2 t] (x, y, 1) for pad points, composed with texture pixel -> pad.
    R_c_w = R_w_c.T
    t = -R_c_w @ p_w_c
    H_img_pad = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], t])
    height = -p_w_c[2]
    texel = 2 * renderer.pad.half_extent_m / renderer.texture_px
    level = int(np.floor(np.log2(max(height / cam.fx / texel, 1.0))))
    tex = renderer.levels[level]
    M = TextureMapping(tex.shape[0], renderer.pad.half_extent_m).matrix_pixel_from_pad()
    H = H_img_pad @ np.linalg.inv(M)
    oracle = cv2.warpPerspective(tex, H, (cam.width, cam.height), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=110)  # fmt: skip
    diff = np.abs(img.astype(float) - oracle.astype(float))
    assert np.mean(diff) < 1.0
    assert np.percentile(diff, 99) < 30  # edges may differ by sub-pixel interpolation


def test_rendered_x_corners_are_where_the_camera_projects_them(renderer: CameraRenderer) -> None:
    cam = renderer.camera
    pad = renderer.pad
    p_w_c, R_w_c = camera_pose(np.array([0.2, 0.1, -2.2]), matrix_from_euler_zyx(0.05, -0.04, 0.3))
    img = cv2.GaussianBlur(renderer.render(p_w_c, R_w_c), (0, 0), 1.0)
    uv, _ = project_points(cam, pad.points_w, p_w_c, R_w_c)
    ring = pad.marker_half_m > 0.05  # the large checkers around the H
    inside = cam.in_image(uv, margin_px=12) & ring
    assert inside.sum() >= 12
    guess = (uv[inside] + np.array([1.5, -1.2])).astype(np.float32).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    found = cv2.cornerSubPix(img, guess, (7, 7), (-1, -1), crit).reshape(-1, 2)
    err = np.linalg.norm(found - uv[inside], axis=1)
    assert np.median(err) < 0.3
    assert np.max(err) < 0.6


def test_render_outside_the_pad_is_ground(renderer: CameraRenderer) -> None:
    # Looking at the horizon from a steep bank: rays that miss the plane show the ground grey.
    p_w_c, R_w_c = camera_pose(np.array([0.0, 0.0, -2.0]), matrix_from_euler_zyx(1.4, 0.0, 0.0))
    img = renderer.render(p_w_c, R_w_c)
    assert img.shape == (480, 640)
    assert np.mean(img == 110) > 0.3


def test_pinhole_rays_are_the_back_projected_pixels_bit_for_bit() -> None:
    """The renderer's separable pinhole rays equal ``normalized_from_pixel`` of every pixel
    (the general path, which distorting and skewed cameras take), with ``z = 1``."""
    from vislog.geometry.camera import CameraModel

    pad = default_pad()
    for camera in (
        default_camera(),
        CameraModel(
            K=np.array([[410.0, 0, 322.3], [0, 405.0, 236.9], [0, 0, 1]]), width=97, height=61
        ),
    ):
        W, H = camera.width, camera.height
        uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        xy = camera.normalized_from_pixel(np.stack([uu, vv], axis=-1))
        want = np.concatenate([xy, np.ones((H, W, 1))], axis=-1)
        got = CameraRenderer(camera, pad, texture_px=64).rays_c
        assert got.shape == want.shape
        assert got.tobytes() == want.tobytes()
