"""Simulated camera and pad: OpenCV as the projection oracle, finite differences for flow."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import exp_so3, matrix_from_euler_zyx
from vislog.sim.camera_sim import (
    CameraSim,
    CameraSimConfig,
    camera_pose,
    default_camera,
    make_reference,
    project_points,
    project_velocities,
    tracklog_from_frames,
)
from vislog.sim.pad import (
    CHECK_DARK,
    CHECK_LIGHT,
    H_PAINT,
    TextureMapping,
    default_pad,
    h_corners,
    render_pad_texture,
)


@dataclass
class _State:
    p_w_b: np.ndarray
    v_w: np.ndarray
    R_w_b: np.ndarray
    omega_b: np.ndarray


def _cv2_project(camera: CameraModel, pts_w: np.ndarray, p_w_c: np.ndarray, R_w_c: np.ndarray):
    R_c_w = R_w_c.T
    rvec, _ = cv2.Rodrigues(R_c_w)
    tvec = -R_c_w @ p_w_c
    D = camera.D if camera.D.size else np.zeros(5)
    uv, _ = cv2.projectPoints(np.ascontiguousarray(pts_w), rvec, tvec, camera.K, D)
    return uv.reshape(-1, 2)


DISTORTED = CameraModel(
    K=np.array([[410.0, 0.0, 322.0], [0.0, 405.0, 236.0], [0.0, 0.0, 1.0]]),
    D=np.array([-0.12, 0.03, 0.001, -0.0015, 0.0]),
    model="plumb_bob",
    width=640,
    height=480,
)


@pytest.mark.parametrize("camera", [default_camera(), DISTORTED], ids=["pinhole", "plumb_bob"])
def test_projection_matches_cv2_project_points(camera: CameraModel) -> None:
    rng = np.random.default_rng(1)
    pad = default_pad()
    for _ in range(10):
        p_w_b = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-7, -2)])
        R_w_b = matrix_from_euler_zyx(*rng.uniform(-0.2, 0.2, 2), rng.uniform(-np.pi, np.pi))
        p_b_c = rng.normal(0, 0.1, 3)
        p_w_c, R_w_c = camera_pose(p_w_b, R_w_b, R_B_C_DOWN, p_b_c)
        uv, Z = project_points(camera, pad.points_w, p_w_c, R_w_c)
        assert np.all(Z > 0)
        np.testing.assert_allclose(uv, _cv2_project(camera, pad.points_w, p_w_c, R_w_c), atol=1e-9)


def test_camera_pose_composition() -> None:
    R_w_b = matrix_from_euler_zyx(0.1, -0.2, 0.7)
    p_w_b = np.array([1.0, 2.0, -3.0])
    p_b_c = np.array([0.1, 0.0, 0.2])
    p_w_c, R_w_c = camera_pose(p_w_b, R_w_b, R_B_C_DOWN, p_b_c)
    # A point at the camera centre, expressed in the body frame, maps to p_w_c.
    np.testing.assert_allclose(p_w_c, R_w_b @ p_b_c + p_w_b)
    # The optical axis of the down-looking camera is the body z axis.
    np.testing.assert_allclose(R_w_c[:, 2], R_w_b[:, 2])
    # Image right (x_c) is body right, image down (y_c) is body aft.
    np.testing.assert_allclose(R_w_c[:, 0], R_w_b[:, 1])
    np.testing.assert_allclose(R_w_c[:, 1], -R_w_b[:, 0])


def test_fov_culling_against_an_independent_projection() -> None:
    camera = default_camera()
    cfg = CameraSimConfig(camera=camera, noise_px=0.0, flow_noise_pxps=0.0, quantum_px=0.0)
    sim = CameraSim(cfg, np.random.default_rng(0))
    pad = sim.pad
    # Low and off-centre: part of the pad is outside the image.
    state = _State(
        p_w_b=np.array([0.9, -0.6, -1.2]),
        v_w=np.zeros(3),
        R_w_b=matrix_from_euler_zyx(0.05, 0.1, 0.3),
        omega_b=np.zeros(3),
    )
    m = sim.measure(0, state)
    p_w_c, R_w_c = camera_pose(state.p_w_b, state.R_w_b)
    uv = _cv2_project(camera, pad.points_w, p_w_c, R_w_c)
    Z = (pad.points_w - p_w_c) @ R_w_c[:, 2]
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= 639.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= 479.5)
    expected = pad.feature_ids[inside & (Z > 0)]
    assert 0 < expected.size < pad.n_features
    np.testing.assert_array_equal(m.feature_id, expected)
    np.testing.assert_allclose(m.uv_px, uv[inside & (Z > 0)], atol=1e-9)


def test_points_behind_the_camera_are_not_seen() -> None:
    sim = CameraSim(CameraSimConfig(noise_px=0.0), np.random.default_rng(0))
    # Upside down above the pad: the camera looks at the sky.
    state = _State(
        np.array([0, 0, -3.0]), np.zeros(3), matrix_from_euler_zyx(np.pi, 0, 0), np.zeros(3)
    )
    assert sim.measure(0, state).n_features == 0
    # On the pad surface: every point has zero depth.
    state = _State(np.array([0, 0, 0.0]), np.zeros(3), np.eye(3), np.zeros(3))
    assert sim.measure(0, state).n_features == 0


def test_noise_statistics_match_the_requested_sigma() -> None:
    cfg = CameraSimConfig(noise_px=2.0, flow_noise_pxps=45.0)
    sim = CameraSim(cfg, np.random.default_rng(7))
    state = _State(
        np.array([0.1, 0.1, -3.0]), np.array([0.3, -0.2, 0.1]), np.eye(3), np.array([0.05, 0, 0.1])
    )
    frames = [sim.measure(i * 33_333_333, state) for i in range(400)]
    du = np.concatenate([f.uv_px - f.uv_true_px for f in frames])
    dflow = np.concatenate([f.duv_pxps - f.duv_true_pxps for f in frames])
    assert du.shape[0] == 400 * sim.pad.n_features
    np.testing.assert_allclose(du.std(axis=0), 2.0, rtol=0.03)
    np.testing.assert_allclose(du.mean(axis=0), 0.0, atol=4 * 2.0 / np.sqrt(du.shape[0]))
    np.testing.assert_allclose(dflow.std(axis=0), 45.0, rtol=0.03)
    # Default flow noise: the pixel noise read in px/s (the paper's "2 pixels" on the flow).
    assert CameraSimConfig(noise_px=2.0, rate_hz=30.0).flow_sigma_pxps == pytest.approx(2.0)


def test_measurements_are_quantized_to_the_tracker_step() -> None:
    state = _State(np.array([0.2, 0.1, -3.0]), np.array([0.3, 0, 0.1]), np.eye(3), np.zeros(3))
    m = CameraSim(CameraSimConfig(noise_px=1.0, quantum_px=1e-4), np.random.default_rng(0)).measure(
        0, state
    )
    for a in (m.uv_px, m.duv_pxps):
        np.testing.assert_allclose(a * 1e4, np.rint(a * 1e4), atol=1e-6)
    assert np.max(np.abs(m.uv_px - m.uv_true_px)) > 1e-3  # the noise is still there


def test_dropout_rate_and_determinism() -> None:
    cfg = CameraSimConfig(noise_px=1.0, dropout_prob=0.2)
    state = _State(np.array([0.0, 0.0, -4.0]), np.zeros(3), np.eye(3), np.zeros(3))
    a = [CameraSim(cfg, np.random.default_rng(3)).measure(0, state) for _ in range(2)]
    np.testing.assert_array_equal(a[0].feature_id, a[1].feature_id)
    np.testing.assert_array_equal(a[0].uv_px, a[1].uv_px)
    sim = CameraSim(cfg, np.random.default_rng(4))
    n = sum(sim.measure(i, state).n_features for i in range(300))
    frac = 1.0 - n / (300 * sim.pad.n_features)
    assert frac == pytest.approx(0.2, abs=0.02)
    sim = CameraSim(CameraSimConfig(frame_dropout_prob=0.25), np.random.default_rng(5))
    counts = np.array([sim.measure(i, state).n_features for i in range(400)])
    assert set(np.unique(counts)) == {0, sim.pad.n_features}
    assert np.mean(counts == 0) == pytest.approx(0.25, abs=0.05)


@pytest.mark.parametrize("camera", [default_camera(), DISTORTED], ids=["pinhole", "plumb_bob"])
def test_image_velocity_is_the_derivative_of_the_projection(camera: CameraModel) -> None:
    pad = default_pad()
    rng = np.random.default_rng(11)
    p_b_c = np.array([0.15, -0.05, 0.1])
    for _ in range(5):
        p0 = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-6, -2.5)])
        v = rng.normal(0, 1.0, 3)
        R0 = matrix_from_euler_zyx(*rng.uniform(-0.15, 0.15, 2), rng.uniform(-3, 3))
        w = rng.normal(0, 0.5, 3)

        def pose(t: float, p0=p0, v=v, R0=R0, w=w):
            # Constant body rates: R(t) = R0 exp(hat(w) t), so hat(omega_b) = R^T dR/dt = hat(w).
            return p0 + v * t, R0 @ exp_so3(w * t)

        h = 1e-5
        uv_p, _ = project_points(camera, pad.points_w, *camera_pose(*pose(h), R_B_C_DOWN, p_b_c))
        uv_m, _ = project_points(camera, pad.points_w, *camera_pose(*pose(-h), R_B_C_DOWN, p_b_c))
        fd = (uv_p - uv_m) / (2 * h)
        _, duv, _ = project_velocities(camera, pad.points_w, p0, v, R0, w, R_B_C_DOWN, p_b_c)
        np.testing.assert_allclose(duv, fd, rtol=1e-5, atol=1e-4)


def test_project_velocities_is_batched_over_frames() -> None:
    camera = default_camera()
    pad = default_pad()
    p = np.array([[0.0, 0.1, -3.0], [0.5, 0.0, -4.0]])
    v = np.array([[0.2, 0.0, 0.3], [0.0, -0.4, 0.1]])
    R = np.stack([matrix_from_euler_zyx(0.1, 0, 0.2), matrix_from_euler_zyx(0, -0.1, 1.0)])
    w = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.3]])
    p_b_c = np.array([0.1, 0.0, 0.05])
    uv, duv, Z = project_velocities(camera, pad.points_w, p, v, R, w, R_B_C_DOWN, p_b_c)
    assert uv.shape == duv.shape == (2, pad.n_features, 2)
    for i in range(2):
        uv_i, duv_i, Z_i = project_velocities(
            camera, pad.points_w, p[i], v[i], R[i], w[i], R_B_C_DOWN, p_b_c
        )
        np.testing.assert_allclose(uv[i], uv_i)
        np.testing.assert_allclose(duv[i], duv_i)
        np.testing.assert_allclose(Z[i], Z_i)


def test_reference_is_the_noise_free_view_from_the_desired_pose() -> None:
    camera = default_camera()
    pad = default_pad()
    ref = make_reference(camera, pad)
    assert ref.distance_m == pytest.approx(2.0)
    np.testing.assert_allclose(ref.normal_c0, [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(ref.R_w_c0, R_B_C_DOWN)
    np.testing.assert_allclose(ref.p_w_c0, [0, 0, -2])
    # The whole default pad is inside the reference image (it was designed to fill it).
    np.testing.assert_array_equal(ref.feature_ids, pad.feature_ids)
    expected = _cv2_project(camera, pad.points_w, np.array([0, 0, -2.0]), R_B_C_DOWN)
    np.testing.assert_allclose(ref.uv_px, expected, atol=1e-9)
    # Pad north (+x) is image up, pad east (+y) is image right.
    top = pad.points_w[:, 0] > 0.9
    right = pad.points_w[:, 1] > 1.3
    assert np.all(ref.uv_px[top, 1] < camera.K[1, 2])
    assert np.all(ref.uv_px[right, 0] > camera.K[0, 2])
    # The H alone from the same pose: all 12 corners visible.
    assert make_reference(camera).uv_px.shape == (pad.n_features, 2)


def test_tracklog_from_frames_keeps_order_and_velocities() -> None:
    sim = CameraSim(CameraSimConfig(noise_px=0.5), np.random.default_rng(0))
    state = _State(np.array([0.0, 0.0, -3.0]), np.array([0.1, 0, 0]), np.eye(3), np.zeros(3))
    frames = [sim.measure(i * 1000, state) for i in range(3)]
    log = tracklog_from_frames(frames)
    assert log.n_observations == sum(f.n_features for f in frames)
    assert log.has_velocities
    np.testing.assert_array_equal(np.unique(log.frame), [0, 1, 2])
    np.testing.assert_allclose(log.u_px[log.frame == 2], frames[2].uv_px[:, 0])
    assert tracklog_from_frames([]).n_observations == 0


def test_pad_layout() -> None:
    pad = default_pad()
    assert 20 <= pad.n_features <= 40
    np.testing.assert_allclose(pad.points_w[:12], h_corners())
    np.testing.assert_allclose(pad.points_w[:, 2], 0.0)
    # General configuration: some 4 points with no three collinear (the H corners 0, 5, 6, 11).
    quad = pad.points_w[[0, 5, 6, 11], :2]
    for i in range(4):
        a, b, c = (quad[j] for j in range(4) if j != i)
        e, f = b - a, c - a
        assert abs(e[0] * f[1] - e[1] * f[0]) > 1e-3


def test_texture_mapping_round_trip_and_content() -> None:
    size = 720
    pad = default_pad()
    tex = render_pad_texture(size, pad)
    assert tex.shape == (size, size)
    assert tex.dtype == np.uint8
    mapping = TextureMapping(size, pad.half_extent_m)
    xy = np.array([[0.3, -0.4], [-1.7, 1.2], [0.0, 0.0]])
    np.testing.assert_allclose(mapping.pad_from_pixel(mapping.pixel_from_pad(xy)), xy)
    M = mapping.matrix_pixel_from_pad()
    hom = (M @ np.column_stack([xy, np.ones(3)]).T).T
    np.testing.assert_allclose(hom[:, :2] / hom[:, 2:], mapping.pixel_from_pad(xy))

    def grey(x: float, y: float) -> int:
        u, v = np.rint(mapping.pixel_from_pad([x, y])).astype(int)
        return int(tex[v, u])

    assert grey(0.5, 0.4) == H_PAINT  # left/right stroke of the H
    assert grey(0.0, 0.15) == H_PAINT  # cross bar
    assert grey(0.5, 0.0) < 100  # between the strokes: background
    # A ring X-corner: light in the (+x, +y) and (-x, -y) quadrants, dark in the others.
    cx, cy = pad.points_w[20, :2]
    d = 0.04
    assert grey(cx + d, cy + d) == CHECK_LIGHT
    assert grey(cx - d, cy - d) == CHECK_LIGHT
    assert grey(cx + d, cy - d) == CHECK_DARK
    assert grey(cx - d, cy + d) == CHECK_DARK


def test_fast_texture_render_equals_the_pointwise_intensity() -> None:
    from vislog.sim.pad import pad_intensity

    pad = default_pad()
    size = 300
    tex = render_pad_texture(size, pad, supersample=1)
    mapping = TextureMapping(size, pad.half_extent_m)
    uu, vv = np.meshgrid(np.arange(size, dtype=float), np.arange(size, dtype=float))
    xy = mapping.pad_from_pixel(np.stack([uu, vv], axis=-1))
    np.testing.assert_array_equal(tex, pad_intensity(pad, xy[..., 0], xy[..., 1]).astype(np.uint8))


def test_light_cross_product_equals_numpy_bit_for_bit() -> None:
    """The camera simulation's cross product (``cross3``, broadcast over the last axis) is
    ``np.cross``."""
    from vislog.estimation._linalg import cross3 as _cross

    rng = np.random.default_rng(11)
    for sa, sb in (((3,), (3,)), ((1, 3), (36, 3)), ((5, 1, 3), (5, 36, 3)), ((3,), (4, 3))):
        for _ in range(50):
            a = rng.normal(size=sa) * 10.0 ** rng.uniform(-8, 8)
            b = rng.normal(size=sb) * 10.0 ** rng.uniform(-8, 8)
            np.testing.assert_array_equal(_cross(a, b), np.cross(a, b))


def test_one_frame_projection_is_the_batched_one_bit_for_bit() -> None:
    """``CameraSim.measure``'s one-state projection equals :func:`project_velocities` exactly:
    random poses (points behind the camera included: NaN alike), mounts with an offset, a
    skewed pinhole, and a distorting camera (which takes the batched function)."""
    from vislog.sim.camera_sim import _project_frame

    rng = np.random.default_rng(23)
    pad = default_pad()
    skewed = CameraModel(K=np.array([[410.0, 1.5, 322.0], [0.0, 405.0, 236.0], [0, 0, 1]]))
    behind = 0
    for camera in (default_camera(), skewed, DISTORTED):
        for _ in range(200):
            p = rng.normal(size=3) * [2.0, 2.0, 3.0] + [0.0, 0.0, -2.0]
            v, w = rng.normal(size=3), rng.normal(size=3) * 10.0 ** rng.uniform(-3, 1)
            R = exp_so3(rng.normal(size=3) * rng.uniform(0.0, 2.0))
            R_b_c = R_B_C_DOWN @ exp_so3(rng.normal(size=3) * 0.1)
            p_b_c = rng.normal(size=3) * 0.1
            got = _project_frame(camera, pad.points_w, p, v, R, w, R_b_c, p_b_c)
            want = project_velocities(camera, pad.points_w, p, v, R, w, R_b_c, p_b_c)
            for a, b in zip(got, want, strict=True):
                assert a.shape == b.shape
                assert a.tobytes() == b.tobytes()  # every bit, signed zeros and NaNs too
            behind += int(np.isnan(want[0]).any())
    assert behind > 50  # the NaN branch is exercised
