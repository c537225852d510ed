"""Video front end against rendered videos with exact truth (projections of the true poses).

Tolerances: the scenes, their rendering (seeded noise) and OpenCV's mp4v encoding are
deterministic, so each accuracy bound is 1.5 x the value measured now (OpenCV 5.1, numpy 2.4,
written beside it), or a bound derived from the problem where one is given.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest
from _video_scenes import Scene, level_poses, render_scene, sweep_poses, truth_pixels

from vislog.estimation.planar import estimate_tracks
from vislog.estimation.status import Status
from vislog.geometry.camera import CameraModel
from vislog.sim.camera_sim import project_points
from vislog.sim.pad import default_pad
from vislog.video.frontend import (
    NO_FEATURE_ID,
    FrontEndConfig,
    PadTracker,
    detect_reference_features,
)
from vislog.video.pipeline import VideoTrackResult, track_video


def _errors(scene: Scene, result: VideoTrackResult) -> tuple[np.ndarray, np.ndarray]:
    """Per-observation pixel error against the truth, and the observations' frames."""
    tr = result.tracks
    ok = tr.feature_id != NO_FEATURE_ID
    idx = np.searchsorted(result.reference.feature_ids, tr.feature_id[ok])
    truth = truth_pixels(scene, tr.frame[ok], result.reference.uv_px[idx])
    err = np.linalg.norm(np.column_stack([tr.u_px[ok], tr.v_px[ok]]) - truth, axis=1)
    return err, tr.frame[ok]


def _in_view(scene: Scene, result: VideoTrackResult) -> np.ndarray:
    """(F,) number of reference features whose truth pixel is inside each frame."""
    uv = result.reference.uv_px
    out = np.zeros(len(scene.p_w_c), dtype=np.int64)
    for f in range(len(scene.p_w_c)):
        px = truth_pixels(scene, np.full(len(uv), f), uv)
        out[f] = int(np.count_nonzero(scene.camera.in_image(px)))
    return out


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Scene, VideoTrackResult]:
    p, R = sweep_poses()
    scene = render_scene(tmp_path_factory.mktemp("sweep"), p, R)
    return scene, track_video(scene.video, scene.camera, scene.reference)


def test_tracks_match_the_truth_projection(sweep: tuple[Scene, VideoTrackResult]) -> None:
    scene, result = sweep
    err, _ = _errors(scene, result)
    assert err.size > 500
    # mp4v artefacts, blur and 2 grey levels of noise; the renderer's texture pyramid adds a
    # bias of up to about 0.4 px at 3 m (docs/video.md).
    assert np.median(err) < 0.4  # measured 0.292 px
    assert np.percentile(err, 99) < 0.8  # measured 0.570 px
    assert err.max() < 1.19  # measured 0.794 px


def test_reference_features_detected_and_ids_consistent(
    sweep: tuple[Scene, VideoTrackResult],
) -> None:
    _, result = sweep
    assert result.features_detected
    ids = result.reference.feature_ids
    assert 20 <= ids.size <= 50 and np.array_equal(ids, np.arange(ids.size))
    # Every observation's id is a reference id (or the lost-frame placeholder).
    tr = result.tracks
    assert np.isin(tr.feature_id, np.r_[ids, NO_FEATURE_ID]).all()
    # One row per (frame, id).
    keys = tr.frame * 1000 + tr.feature_id
    assert np.unique(keys).size == keys.size


def test_out_of_view_frames_are_status_rows_and_the_pad_is_redetected(
    sweep: tuple[Scene, VideoTrackResult],
) -> None:
    scene, result = sweep
    n = len(scene.p_w_c)
    assert np.array_equal(result.frame, np.arange(n))
    visible = _in_view(scene, result)
    lost = result.status == "too_few_features"
    # The pad leaves the view completely in the middle of the sweep: those frames are rows
    # with the status, and each has exactly one placeholder observation with NaN pixels.
    assert (visible == 0).sum() >= 10
    assert lost[visible == 0].all()
    tr = result.tracks
    for f in np.flatnonzero(lost):
        sel = tr.frame == f
        assert tr.feature_id[sel].tolist() == [NO_FEATURE_ID]
        assert np.isnan(tr.u_px[sel]).all()
    # Fully in view at both ends: tracked before leaving and again after coming back.
    assert (result.status[:15] == "ok").all()
    assert (result.status[-8:] == "ok").all()
    assert result.detected[0] and result.detected[-10:].sum() == 0
    # Tracks after the re-detection are as accurate as before (the right homography, not an
    # aliased one from the pad's repeated markers or its 180-degree symmetry).
    err, frames = _errors(scene, result)
    assert np.percentile(err[frames > n - 10], 99) < 0.19  # measured 0.126 px


def test_time_stamps_and_velocities(sweep: tuple[Scene, VideoTrackResult]) -> None:
    scene, result = sweep
    np.testing.assert_allclose(result.t_ns, np.arange(len(scene.p_w_c)) / 30.0 * 1e9, atol=1e6)
    tr = result.tracks
    ok = (tr.feature_id >= 0) & np.isfinite(tr.du_pxps)  # type: ignore[arg-type]
    # Truth image velocity by central differences of the truth projection (independent of
    # the tracks).
    idx = np.searchsorted(result.reference.feature_ids, tr.feature_id[ok])
    uv_ref = result.reference.uv_px[idx]
    fr = tr.frame[ok]
    inner = (fr > 0) & (fr < len(scene.p_w_c) - 1)
    dt = 1.0 / 30.0
    up = truth_pixels(scene, fr[inner] + 1, uv_ref[inner])
    um = truth_pixels(scene, fr[inner] - 1, uv_ref[inner])
    truth_v = (up - um) / (2 * dt)
    assert tr.du_pxps is not None and tr.dv_pxps is not None
    meas = np.column_stack([tr.du_pxps[ok][inner], tr.dv_pxps[ok][inner]])
    good = np.isfinite(meas).all(axis=1)
    diff = np.linalg.norm(meas[good] - truth_v[good], axis=1)
    speed = np.linalg.norm(truth_v[good], axis=1)
    assert speed.max() > 300  # the sweep moves fast (px/s)
    # Central differences of tracks with ~0.03 px frame-to-frame jitter (docs/video.md): per
    # axis (u[k+1] - u[k-1]) / (2 dt) has std 0.03 px * sqrt(2) / (2 / 30 s) = 0.64 px/s, so the
    # error norm of a 2-D Gaussian has median 1.1774 * 0.64 = 0.75 px/s; one-sided differences
    # at the ends of tracks add a few. Bound: 1.5 x the measured median (0.540 px/s).
    assert np.median(diff) < 0.81


def test_lens_distortion(tmp_path: Path) -> None:
    """A distorted camera: the homography is fit in undistorted pixels, the output pixels are
    the measured (distorted) ones."""
    K = np.array([[400.0, 0.0, 319.5], [0.0, 400.0, 239.5], [0.0, 0.0, 1.0]])
    cam = CameraModel(K=K, D=np.array([-0.25, 0.08, 0.0, 0.0, 0.0]), model="plumb_bob",
                      width=640, height=480)  # fmt: skip
    n = 20
    s = np.linspace(0, 1, n)
    p, R = level_poses(0.4 * s, -0.3 * s, 2.6 - 0.3 * s, np.radians(5 + 20 * s))
    scene = render_scene(tmp_path, p, R, camera=cam, name="dist")
    result = track_video(scene.video, cam, scene.reference)
    assert (result.status == "ok").all()
    err, _ = _errors(scene, result)
    assert np.median(err) < 0.08 and err.max() < 1.36  # measured 0.053 px and 0.907 px
    # Features where the lens moves the pixel by more than 5 px are tracked as well: the
    # prediction is distorted, the homography is fit undistorted.
    tr = result.tracks
    uv = np.column_stack([tr.u_px, tr.v_px])
    xy = cam.normalized_from_pixel(uv)
    shift = np.linalg.norm(uv - (xy * 400.0 + [319.5, 239.5]), axis=1)
    assert (shift > 5.0).sum() >= 50
    assert err[shift > 5.0].max() < 1.36  # measured 0.907 px


def test_detect_reference_features_finds_pad_corners(
    sweep: tuple[Scene, VideoTrackResult],
) -> None:
    scene, _ = sweep
    img = cv2.imread(str(scene.reference_image), cv2.IMREAD_GRAYSCALE)
    assert img is not None
    ids, uv = detect_reference_features(np.asarray(img, np.uint8), FrontEndConfig(max_features=30))
    assert ids.size == 30
    # The pad's corners projected into c0: the X-corners of the markers and the H corners,
    # and the outer corners and edge midpoints of each 2x2 checker marker.
    ref = scene.reference
    assert ref.p_w_c0 is not None and ref.R_w_c0 is not None
    pad = default_pad()
    offs = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], dtype=np.float64)
    pts = (pad.points_w[:, None, :2] + pad.marker_half_m[:, None, None] * offs).reshape(-1, 2)
    pts3 = np.column_stack([pts, np.zeros(len(pts))])
    corners, _ = project_points(scene.camera, pts3, ref.p_w_c0, ref.R_w_c0)
    d = np.linalg.norm(uv[:, None, :] - corners[None, :, :], axis=2).min(axis=1)
    # Within the renderer's ~0.3 px texture bias and the sub-pixel refinement.
    assert d.max() < 1.0
    xc, _ = project_points(scene.camera, pad.points_w, ref.p_w_c0, ref.R_w_c0)
    d_x = np.linalg.norm(uv[:, None, :] - xc[None, :, :], axis=2).min(axis=1)
    assert np.mean(d_x < 1.0) >= 0.5  # most are the pad's X- and H-corners themselves
    margin = FrontEndConfig().lk_window_px // 2
    assert (uv >= margin).all() and (uv[:, 0] <= 639 - margin).all()


def test_blank_frames_never_track() -> None:
    """A frame without the pad (uniform ground and noise) is lost, not a crash."""
    rng = np.random.default_rng(3)
    ref = np.full((480, 640), 110, np.uint8)
    cv2.rectangle(ref, (200, 150), (440, 330), 235, -1)
    cv2.rectangle(ref, (260, 200), (380, 280), 20, -1)
    ids, uv = detect_reference_features(ref)
    tracker = PadTracker(ref, ids, uv, CameraModel.pinhole(400.0, 640, 480))
    for _ in range(3):
        frame = np.clip(110 + rng.normal(0, 2, (480, 640)), 0, 255).astype(np.uint8)
        ft = tracker.track(frame)
        assert ft.status == 1 and ft.feature_id.size == 0 and np.isnan(ft.H).all()


def test_estimator_rows_for_every_frame(sweep: tuple[Scene, VideoTrackResult]) -> None:
    """Lost frames reach the estimators as rows with a status, not as gaps or failures."""
    scene, result = sweep
    est = estimate_tracks(result.tracks, scene.camera, result.reference)
    assert np.array_equal(est.frame, result.frame)
    np.testing.assert_array_equal(est.t_ns, result.t_ns)
    lost = result.status == "too_few_features"
    assert (est.pose_code[lost] == Status.TOO_FEW_POINTS).all()
    assert est.pose_ok[~lost].all()
    assert np.isnan(est.p_w_b[lost]).all()


def test_tracks_in_batches_equal_the_whole_run(sweep: tuple[Scene, VideoTrackResult]) -> None:
    """Batches of 7 frames (the pad leaves the view in between) give, joined, exactly the tracks
    and image velocities of one pass over the whole video: each batch holds whole frames, and the
    velocities at its edges use the neighbouring batches' frames."""
    from vislog.estimation.stacking import concat_tracks
    from vislog.video.pipeline import TrackingRun
    from vislog.video.reader import VideoReader

    scene, whole = sweep
    run = TrackingRun(VideoReader(scene.video), scene.camera, scene.reference)
    parts = list(run.batches(batch_frames=7))
    assert len(parts) == -(-whole.frame.size // 7)
    for a, b in itertools.pairwise(parts):
        assert a.frame[-1] < b.frame[0]  # whole frames, in order
    joined = concat_tracks(parts)
    for name in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        np.testing.assert_array_equal(getattr(joined, name), getattr(whole.tracks, name), name)
    res = run.result(joined)
    np.testing.assert_array_equal(res.status, whole.status)
    np.testing.assert_array_equal(res.n_tracks, whole.n_tracks)
