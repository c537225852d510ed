"""Images in the loop: the rendered frames, the features the front end finds, the added noise."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from vislog.io.outputs.simulation import CameraRenderer
from vislog.sim.camera_sim import CameraSim, camera_pose, project_points
from vislog.sim.observers import build_observer, camera_config_from_scenario
from vislog.sim.pad import default_pad
from vislog.sim.scenario import Scenario
from vislog.video.sim_camera import ImageCameraSim, image_measurement_source, render_pinhole


@dataclass
class _State:
    p_w_b: np.ndarray
    v_w: np.ndarray
    R_w_b: np.ndarray
    omega_b: np.ndarray


def _descent(n: int, rate_hz: float = 30.0) -> list[tuple[int, _State]]:
    """A constant-velocity descent from 5 m to 2 m over the pad, drifting and turning (exact
    states)."""
    from vislog.geometry.so3 import exp_so3, matrix_from_euler_zyx

    dt = 1.0 / rate_hz
    T = (n - 1) * dt
    v = np.array([0.15, -0.1, 3.0 / T])
    w = np.array([0.02, -0.03, 0.2])
    R0 = matrix_from_euler_zyx(0.03, -0.02, 0.4)
    out = []
    for k in range(n):
        t = k * dt
        R = R0 @ exp_so3(w * t)
        p = np.array([-0.2, 0.1, -5.0]) + v * t
        out.append((round(t * 1e9), _State(p, v.copy(), R, w.copy())))
    return out


def _source(
    noise_px: float, *, seed: int = 3, **scenario: object
) -> tuple[ImageCameraSim, CameraSim]:
    """An image camera and a point camera with the same seeded draws."""
    sc = replace(
        Scenario(), noise_px=noise_px, flow_noise_pxps=noise_px, vision="images", **scenario
    )  # type: ignore[arg-type]
    setup = build_observer("vision", sc, seed=seed, measurement_source=image_measurement_source())
    cam = setup.vision.camera_sim  # type: ignore[union-attr]
    assert isinstance(cam, ImageCameraSim)
    cfg = camera_config_from_scenario(sc, flow_noise_pxps=noise_px)
    points = CameraSim(cfg, np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0]))
    return cam, points


def test_homography_render_equals_the_ray_cast_renderer() -> None:
    """On the finest texture level the fast warp is the renderer's own image (a coarse 256 px
    texture keeps every pose of the descent on it; coarser levels: the next test)."""
    cfg = camera_config_from_scenario(Scenario())
    renderer = CameraRenderer(cfg.camera, default_pad(), texture_px=256)
    for _, s in _descent(90)[::20]:
        p_w_c, R_w_c = camera_pose(s.p_w_b, s.R_w_b, cfg.R_b_c, cfg.p_b_c)
        a = renderer.render(p_w_c, R_w_c).astype(int)
        b = render_pinhole(renderer, p_w_c, R_w_c).astype(int)
        d = np.abs(a - b)
        assert d.max() <= 1 and d.mean() < 0.01


@pytest.mark.parametrize("height_m", [2.0, 3.0, 4.5, 6.0])
def test_rendered_corners_are_where_they_project_at_every_pyramid_level(height_m: float) -> None:
    """The texture level changes with the height (levels 1-3 here); every level puts the
    X-corners at their projections (``cv2.cornerSubPix`` on the rendered image against the
    camera model). A pyramid misaligned by half a finest texel per level, as the ray cast of
    ``CameraRenderer.render`` maps it, is 0.22-0.51 px off."""
    import cv2

    from vislog.geometry.so3 import matrix_from_euler_zyx

    cfg = camera_config_from_scenario(Scenario())
    pad = default_pad()
    renderer = CameraRenderer(cfg.camera, pad, texture_px=2048)
    p_w_b = np.array([0.01, -0.02, -height_m])
    p_w_c, R_w_c = camera_pose(p_w_b, matrix_from_euler_zyx(0.03, -0.02, 0.3), cfg.R_b_c)
    img = cv2.GaussianBlur(render_pinhole(renderer, p_w_c, R_w_c), (0, 0), 1.0)
    uv, _ = project_points(cfg.camera, pad.points_w, p_w_c, R_w_c)
    half_px = pad.marker_half_m * cfg.camera.fx / height_m
    use = cfg.camera.in_image(uv, margin_px=12) & (half_px > 4)  # checkers of 4 px or more
    assert use.sum() >= 6
    guess = (uv[use] + np.array([0.8, -0.6])).astype(np.float32).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    found = cv2.cornerSubPix(img, guess, (3, 3), (-1, -1), crit).reshape(-1, 2)
    err = found - uv[use]
    assert np.median(np.linalg.norm(err, axis=1)) < 0.1
    assert np.all(np.abs(err.mean(axis=0)) < 0.05)  # no bias


def test_found_features_are_the_pad_features_where_they_project() -> None:
    """Without added noise, what the front end finds is the projection of the pad, by id."""
    cam, _ = _source(0.0)
    pad = default_pad()
    errors, vel_errors, n_found = [], [], []
    prev: dict[int, np.ndarray] = {}
    for t_ns, s in _descent(90):
        m = cam.measure(t_ns, s)
        p_w_c, R_w_c = camera_pose(s.p_w_b, s.R_w_b, cam.config.R_b_c, cam.config.p_b_c)
        uv_true, _ = project_points(cam.camera, pad.points_w, p_w_c, R_w_c)
        truth = dict(zip(pad.feature_ids.tolist(), uv_true, strict=True))
        n_found.append(m.n_features)
        for f, uv, duv in zip(m.feature_id.tolist(), m.uv_px, m.duv_pxps, strict=True):
            errors.append(np.linalg.norm(uv - truth[f]))
            if f in prev and np.all(np.isfinite(duv)):
                # a backward difference: the chord of the true track over the last frame
                vel_errors.append(np.linalg.norm(duv - (truth[f] - prev[f]) * 30.0))
        prev = truth
    # the pad stays in view: every frame but at most the first detection is tracked
    assert cam.stats()["frames_lost"] <= 1 and np.median(n_found) >= 25
    # sub-pixel corners (a texture pyramid misaligned by half a texel per level gave 0.24 px)
    assert np.median(errors) < 0.1 and np.percentile(errors, 95) < 0.3
    # the backward difference's error: the found pixels' frame-to-frame error times 30 Hz
    assert np.median(vel_errors) < 0.1 * 30.0


def test_added_noise_is_points_modes_draws() -> None:
    """The correspondence noise added to the found features is the point camera's, draw for draw:
    the same seed gives the same noise in both modes."""
    noisy, points = _source(2.0, seed=5)
    clean, _ = _source(0.0, seed=5)
    for t_ns, s in _descent(30):
        a, b, p = noisy.measure(t_ns, s), clean.measure(t_ns, s), points.measure(t_ns, s)
        # the same images (their noise is not the added noise): the same features found
        np.testing.assert_array_equal(a.feature_id, b.feature_id)
        common, ia, ib = np.intersect1d(a.feature_id, b.feature_id, return_indices=True)
        _, _, ip = np.intersect1d(common, p.feature_id, return_indices=True)
        assert common.size >= 6 and ip.size == common.size
        # images: noisy - clean found pixels; points: measured - true projections
        np.testing.assert_allclose(
            a.uv_px[ia] - b.uv_px[ib], p.uv_px[ip] - p.uv_true_px[ip], rtol=0, atol=2e-4
        )
        ok = np.isfinite(a.duv_pxps[ia, 0]) & np.isfinite(b.duv_pxps[ib, 0])
        np.testing.assert_allclose(
            (a.duv_pxps[ia] - b.duv_pxps[ib])[ok],
            (p.duv_pxps[ip] - p.duv_true_pxps[ip])[ok],
            rtol=0,
            atol=2e-4,
        )


def test_a_dropped_frame_is_not_seen_and_breaks_the_velocities() -> None:
    cam, _ = _source(0.0, dropout_prob=0.3)
    frames = [cam.measure(t, s) for t, s in _descent(40)]
    dropped = [i for i, st in enumerate(cam.status) if st == -1]
    assert 4 <= len(dropped) <= 24
    for i in dropped:
        assert frames[i].n_features == 0
        if i + 1 < len(frames) and i + 1 not in dropped:
            # no previous frame: no backward difference
            assert not np.any(np.isfinite(frames[i + 1].duv_pxps))
    assert cam.stats()["frames_dropped"] == len(dropped)


def test_points_mode_ignores_the_image_source() -> None:
    """``vision = "points"`` measures exactly as before, factory given or not."""
    sc = Scenario()
    a = build_observer("vision", sc, seed=2).vision
    b = build_observer("vision", sc, seed=2, measurement_source=image_measurement_source()).vision
    assert a is not None and b is not None
    assert type(a.camera_sim) is CameraSim and type(b.camera_sim) is CameraSim
    for t_ns, s in _descent(5):
        ma, mb = a.camera_sim.measure(t_ns, s), b.camera_sim.measure(t_ns, s)
        np.testing.assert_array_equal(ma.uv_px, mb.uv_px)


def test_images_without_a_source_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="image measurement source"):
        build_observer("vision", replace(Scenario(), vision="images"), seed=0)


def test_sensor_image_is_the_blurred_render_plus_noise_of_the_stated_std() -> None:
    """Against the formula written out: GaussianBlur(sigma) of the render, plus N(0, sigma_n²),
    rounded and clipped to 8 bits."""
    import cv2

    from vislog.geometry.frames import R_B_C_DOWN
    from vislog.video.sim_camera import SensorImage

    rng = np.random.default_rng(0)
    scene = cv2.GaussianBlur((rng.random((480, 640)) * 200 + 20).astype(np.uint8), (0, 0), 2)
    s = _State(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    quiet = SensorImage(R_b_c=R_B_C_DOWN, p_b_c=np.zeros(3), noise_grey=0.0)
    img = quiet.image(lambda p, R: scene, 0, s, rng)
    want = np.clip(np.rint(cv2.GaussianBlur(scene.astype(np.float32), (0, 0), 0.7)), 0, 255)
    np.testing.assert_array_equal(img, want.astype(np.uint8))
    noisy = SensorImage(R_b_c=R_B_C_DOWN, p_b_c=np.zeros(3), noise_grey=2.0)
    diffs = [noisy.image(lambda p, R: scene, k, s, rng).astype(float) - want for k in range(20)]
    d = np.array(diffs)
    # rounding adds 1/12 grey² to the variance
    assert abs(d.std() - np.sqrt(4 + 1 / 12)) < 0.05 and abs(d.mean()) < 0.02
    # frames are independent at a pixel (correlation of two frames' noise)
    assert abs(np.corrcoef(d[0].ravel(), d[1].ravel())[0, 1]) < 0.02
