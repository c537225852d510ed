"""The frame-by-frame pipeline over track logs: stacking, body pose in w, velocities, statuses."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.data import Reference, TrackLog
from vislog.estimation.flow import velocities_from_tracks
from vislog.estimation.planar import COLUMNS, estimate_tracks, reference_rows, stack_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz
from vislog.testing import synthetic_flight


def test_noise_free_flight_is_recovered_exactly() -> None:
    fl = synthetic_flight(120)
    est = estimate_tracks(fl.tracks, fl.camera, fl.reference)
    assert est.pose_ok.all() and est.velocity_ok.all()
    np.testing.assert_allclose(est.p_w_b, fl.truth.p_w_b, atol=1e-10)
    np.testing.assert_allclose(est.R_w_b, fl.R_w_b, atol=1e-10)
    np.testing.assert_allclose(est.q_w_b, fl.truth.q_w_b, atol=1e-10)
    # The truth's omega_b comes from a central difference (h = 1e-6 s) of the attitude.
    np.testing.assert_allclose(est.v_b, fl.truth.v_b, atol=1e-6)
    np.testing.assert_allclose(est.omega_b, fl.truth.omega_b, atol=1e-6)
    # d and n in the camera frame: n_c = R_w_c^T n_w, d = -z of the camera.
    R_w_c = fl.R_w_b @ fl.reference.R_b_c
    np.testing.assert_allclose(est.n_c, np.einsum("fji,j->fi", R_w_c, [0, 0, 1.0]), atol=1e-10)
    np.testing.assert_allclose(est.d_m, -fl.truth.p_w_b[:, 2], atol=1e-10)
    cols = est.columns()
    assert list(cols)[: len(COLUMNS)] == list(COLUMNS)
    assert all(len(v) == 120 for v in cols.values())


def test_mount_offset_and_paper_mount() -> None:
    fl = synthetic_flight(60)
    # Same flight seen by a camera mounted as in the paper (R_b_c = I) with a lever arm.
    from vislog.testing import project_points

    R_b_c = np.eye(3)
    p_b_c = np.array([0.1, -0.05, 0.2])
    pts = fl.pad_points_w
    F = len(fl.truth)
    p_w_c = fl.truth.p_w_b + np.einsum("fij,j->fi", fl.R_w_b, p_b_c)
    uv, _, _ = project_points(fl.camera, p_w_c, fl.R_w_b, pts, R_b_c=R_b_c)
    N = pts.shape[0]
    tracks = TrackLog(
        t_ns=np.repeat(fl.truth.t_ns, N),
        frame=np.repeat(np.arange(F), N),
        feature_id=np.tile(np.arange(N), F),
        u_px=uv[..., 0].ravel(),
        v_px=uv[..., 1].ravel(),
    )
    p_w_c0 = np.array([0.0, 0.0, -2.0])
    uv0, _, _ = project_points(fl.camera, p_w_c0[None], np.eye(3)[None], pts, R_b_c=np.eye(3))
    ref = Reference(
        distance_m=2.0,
        feature_ids=np.arange(N),
        uv_px=uv0[0],
        R_b_c=R_b_c,
        p_b_c=p_b_c,
        R_w_c0=np.eye(3),
    )
    est = estimate_tracks(tracks, fl.camera, ref)
    ok = est.pose_ok
    assert ok.mean() > 0.9
    np.testing.assert_allclose(est.p_w_b[ok], fl.truth.p_w_b[ok], atol=1e-9)
    np.testing.assert_allclose(est.R_w_b[ok], fl.R_w_b[ok], atol=1e-9)


@pytest.mark.parametrize("refine", [True, False])
def test_noisy_flight_accuracy_scales_with_noise(refine: bool) -> None:
    errs = []
    for noise in (0.5, 2.0):
        fl = synthetic_flight(
            300, noise_px=noise, flow_noise_pxps=2 * noise, rng=np.random.default_rng(1)
        )
        est = estimate_tracks(fl.tracks, fl.camera, fl.reference, refine=refine)
        ok = est.pose_ok
        assert ok.all()
        e = np.sqrt(np.mean(np.sum((est.p_w_b - fl.truth.p_w_b) ** 2, axis=1)))
        errs.append(e)
        att = np.degrees(angle_between_rotations(est.R_w_b, fl.R_w_b))
        assert np.median(att) < 1.5 * noise
    assert errs[0] < errs[1] < 0.15
    assert errs[1] / errs[0] > 2.0  # roughly linear in the noise


def test_refinement_beats_linear_on_a_flight() -> None:
    fl = synthetic_flight(300, noise_px=2.0, rng=np.random.default_rng(4))
    lin = estimate_tracks(fl.tracks, fl.camera, fl.reference, refine=False)
    ref = estimate_tracks(fl.tracks, fl.camera, fl.reference, refine=True)

    def rmse(e):
        return np.sqrt(np.mean(np.sum((e.p_w_b - fl.truth.p_w_b) ** 2, axis=1)))

    assert rmse(ref) < rmse(lin)
    assert np.nanmean(ref.diagnostics["reproj_rms_px"]) < np.nanmean(
        lin.diagnostics["reproj_rms_px"]
    )


def test_robust_rejects_outlier_tracks() -> None:
    fl = synthetic_flight(100, noise_px=0.5, rng=np.random.default_rng(3))
    tr = fl.tracks
    rng = np.random.default_rng(5)
    out = rng.random(tr.n_observations) < 0.2
    u = tr.u_px.copy()
    v = tr.v_px.copy()
    u[out] += rng.uniform(20, 60, out.sum()) * rng.choice([-1, 1], out.sum())
    v[out] += rng.uniform(20, 60, out.sum()) * rng.choice([-1, 1], out.sum())
    bad = TrackLog(
        t_ns=tr.t_ns,
        frame=tr.frame,
        feature_id=tr.feature_id,
        u_px=u,
        v_px=v,
        du_pxps=tr.du_pxps,
        dv_pxps=tr.dv_pxps,
    )
    plain = estimate_tracks(bad, fl.camera, fl.reference)
    robust = estimate_tracks(bad, fl.camera, fl.reference, robust=True)
    e_plain = np.sqrt(np.nanmean(np.sum((plain.p_w_b - fl.truth.p_w_b) ** 2, axis=1)))
    e_rob = np.sqrt(np.nanmean(np.sum((robust.p_w_b - fl.truth.p_w_b) ** 2, axis=1)))
    assert e_rob < 0.05 < e_plain
    # Inlier counts: the outliers of each frame are gone.
    stack = stack_tracks(bad, fl.reference)
    n_out = np.bincount(bad.frame[out], minlength=100)
    assert np.mean(robust.diagnostics["n_inliers"] <= stack.mask.sum(axis=1) - n_out + 1) > 0.95
    # Deterministic for a seed.
    again = estimate_tracks(bad, fl.camera, fl.reference, robust=True)
    np.testing.assert_array_equal(again.p_w_b, robust.p_w_b)


def test_degenerate_frames_are_rows_with_status() -> None:
    fl = synthetic_flight(10)
    tr = fl.tracks
    keep = ~((tr.frame == 2) & (tr.feature_id < 22))  # frame 2: 3 features only
    u = tr.u_px[keep].copy()
    fr = tr.frame[keep]
    ids = tr.feature_id[keep].copy()
    u[fr == 4] = np.nan  # frame 4: all NaN
    ids[(fr == 6) & (ids == 10)] = 11  # frame 6: duplicated id
    log = TrackLog(
        t_ns=tr.t_ns[keep],
        frame=fr,
        feature_id=ids,
        u_px=u,
        v_px=tr.v_px[keep],
        du_pxps=tr.du_pxps[keep],
        dv_pxps=tr.dv_pxps[keep],
    )
    est = estimate_tracks(log, fl.camera, fl.reference)
    st = dict(zip(est.frame.tolist(), est.pose_status.tolist(), strict=True))
    assert st[2] == "too_few_points"
    assert st[4] == "too_few_points"
    assert st[6] == "duplicate_ids"
    assert est.velocity_status[est.frame == 6][0] == "duplicate_ids"
    assert st[0] == "ok"
    for f in (2, 4, 6):
        row = est.frame == f
        assert np.isnan(est.p_w_b[row]).all() and np.isnan(est.q_w_b[row]).all()


def test_velocities_from_tracks_are_exact_for_quadratic_motion() -> None:
    t = np.array([0.0, 0.03, 0.07, 0.1, 0.16])
    u = 3.0 + 2.0 * t - 5.0 * t**2
    du, dv = velocities_from_tracks(
        (t * 1e9).astype(np.int64), np.arange(5), np.zeros(5, np.int64), u, 2 * u
    )
    np.testing.assert_allclose(du[1:4], 2.0 - 10.0 * t[1:4], atol=1e-9)
    np.testing.assert_allclose(dv[1:4], 2 * (2.0 - 10.0 * t[1:4]), atol=1e-9)
    # One-sided at the ends, NaN for a lone observation.
    assert np.isfinite(du[[0, 4]]).all()
    du1, _ = velocities_from_tracks(
        np.array([0]), np.array([0]), np.array([7]), np.array([1.0]), np.array([1.0])
    )
    assert np.isnan(du1).all()


def test_velocities_from_tracks_do_not_depend_on_the_time_origin() -> None:
    """Epoch stamps (ROS header.stamp, ~1.7e18 ns) give the same velocities as stamps from 0:
    float64 seconds near 1.7e9 s resolve only 0.24 us, so the steps come from the integers."""
    t = np.array([0, 33_333_333, 66_666_667, 100_000_000, 133_333_333], dtype=np.int64)
    u = np.array([10.0, 11.5, 13.25, 14.0, 16.5])
    args = (np.arange(5), np.zeros(5, np.int64), u, 2 * u)
    du0, dv0 = velocities_from_tracks(t, *args)
    du1, dv1 = velocities_from_tracks(t + 1_700_000_000_123_456_789, *args)
    np.testing.assert_array_equal(du1, du0)
    np.testing.assert_array_equal(dv1, dv0)
    np.testing.assert_allclose(du0[0], 1.5 / 0.033333333, rtol=1e-15)


def test_log_without_velocities_uses_track_differences() -> None:
    fl = synthetic_flight(200)
    tr = fl.tracks
    no_v = TrackLog(
        t_ns=tr.t_ns, frame=tr.frame, feature_id=tr.feature_id, u_px=tr.u_px, v_px=tr.v_px
    )
    est = estimate_tracks(no_v, fl.camera, fl.reference)
    ok = est.velocity_ok
    assert ok.mean() > 0.95
    # Central differences at 30 Hz are accurate to a few mm/s on this smooth flight.
    assert np.nanmax(np.abs(est.v_b - fl.truth.v_b)[ok]) < 0.05


def test_quaternion_columns_match_rotation() -> None:
    fl = synthetic_flight(30)
    est = estimate_tracks(fl.tracks, CameraModel.pinhole(400.0, 640, 480), fl.reference)
    np.testing.assert_allclose(matrix_from_quat_wxyz(est.q_w_b), est.R_w_b, atol=1e-12)


@pytest.mark.parametrize("robust", [False, True])
def test_threaded_chunks_give_identical_results(robust: bool) -> None:
    fl = synthetic_flight(200, noise_px=1.0, flow_noise_pxps=2.0, rng=np.random.default_rng(8))
    kw = {"robust": robust, "chunk_frames": 32, "seed": 5}
    one = estimate_tracks(fl.tracks, fl.camera, fl.reference, workers=1, **kw)
    two = estimate_tracks(fl.tracks, fl.camera, fl.reference, workers=2, **kw)
    big = estimate_tracks(
        fl.tracks, fl.camera, fl.reference, workers=2, **{**kw, "chunk_frames": 4096}
    )
    # Same chunks: bit-identical whatever the threads. Other chunk sizes: the same frames and
    # statuses; without RANSAC (whose streams are per chunk) also the same numbers.
    np.testing.assert_array_equal(two.p_w_b, one.p_w_b)
    np.testing.assert_array_equal(two.v_b, one.v_b)
    np.testing.assert_array_equal(two.pose_code, one.pose_code)
    np.testing.assert_array_equal(big.frame, one.frame)
    if not robust:
        np.testing.assert_allclose(big.p_w_b, one.p_w_b, rtol=0, atol=1e-12)
    calls: list[tuple[int, int]] = []
    estimate_tracks(
        fl.tracks,
        fl.camera,
        fl.reference,
        workers=2,
        chunk_frames=64,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls == [(64, 200), (128, 200), (192, 200), (200, 200)]


def _batches(tr: TrackLog, size: int, order: list[int] | None = None):
    starts = list(range(0, int(tr.frame.max()) + 1, size))
    for a in starts if order is None else [starts[i] for i in order]:
        m = (tr.frame >= a) & (tr.frame < a + size)
        yield TrackLog(
            t_ns=tr.t_ns[m],
            frame=tr.frame[m],
            feature_id=tr.feature_id[m],
            u_px=tr.u_px[m],
            v_px=tr.v_px[m],
            du_pxps=None if tr.du_pxps is None else tr.du_pxps[m],
            dv_pxps=None if tr.dv_pxps is None else tr.dv_pxps[m],
        )


@pytest.mark.parametrize("robust", [False, True])
def test_batches_give_the_whole_log_result(robust: bool) -> None:
    from vislog.estimation.planar import estimate_track_batches

    fl = synthetic_flight(300, noise_px=1.0, flow_noise_pxps=2.0, rng=np.random.default_rng(2))
    whole = estimate_tracks(fl.tracks, fl.camera, fl.reference, robust=robust, chunk_frames=64)
    streamed = estimate_track_batches(
        _batches(fl.tracks, 64), fl.camera, fl.reference, robust=robust
    )
    np.testing.assert_array_equal(streamed.frame, whole.frame)
    np.testing.assert_array_equal(streamed.pose_code, whole.pose_code)
    np.testing.assert_array_equal(streamed.diagnostics["n_inliers"], whole.diagnostics["n_inliers"])
    # Batches pad to their own widest frame: equal to rounding.
    np.testing.assert_allclose(streamed.p_w_b, whole.p_w_b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(streamed.v_b, whole.v_b, rtol=0, atol=1e-12)


def test_batches_fall_back_to_the_whole_log_when_not_independent() -> None:
    from vislog.estimation.planar import estimate_track_batches

    fl = synthetic_flight(200, noise_px=1.0, rng=np.random.default_rng(3))
    tr = fl.tracks
    no_vel = TrackLog(
        t_ns=tr.t_ns, frame=tr.frame, feature_id=tr.feature_id, u_px=tr.u_px, v_px=tr.v_px
    )
    # Without velocities, central differences need neighbours across batch boundaries.
    whole = estimate_tracks(no_vel, fl.camera, fl.reference)
    streamed = estimate_track_batches(_batches(no_vel, 50), fl.camera, fl.reference)
    np.testing.assert_array_equal(streamed.v_b, whole.v_b)
    # Batches out of frame order are joined and sorted like one log.
    shuffled = estimate_track_batches(_batches(tr, 50, order=[2, 0, 3, 1]), fl.camera, fl.reference)
    ref = estimate_tracks(tr, fl.camera, fl.reference)
    np.testing.assert_array_equal(shuffled.frame, ref.frame)
    np.testing.assert_array_equal(shuffled.p_w_b, ref.p_w_b)


def test_promised_independent_batches_are_not_kept_and_checked() -> None:
    """``independent_batches=True`` (the video/recording front ends): same result as the
    default, no batch kept (a batch is freed once estimated), a broken promise raises."""
    import gc
    import weakref

    from vislog.estimation.planar import estimate_track_batches

    fl = synthetic_flight(200, noise_px=1.0, flow_noise_pxps=2.0, rng=np.random.default_rng(5))
    default = estimate_track_batches(_batches(fl.tracks, 50), fl.camera, fl.reference)

    def watched(alive: list[int]):
        refs: list[weakref.ref] = []
        for b in _batches(fl.tracks, 50):
            gc.collect()
            # Batches handed out two or more steps ago that something still holds.
            alive.append(sum(r() is not None for r in refs[:-1]))
            refs.append(weakref.ref(b.u_px))
            yield b

    alive_default: list[int] = []
    estimate_track_batches(watched(alive_default), fl.camera, fl.reference, workers=1)
    assert alive_default == [0, 0, 1, 2]  # the default keeps every batch for its fallback
    alive: list[int] = []
    promised = estimate_track_batches(
        watched(alive), fl.camera, fl.reference, independent_batches=True, workers=1
    )
    assert alive == [0, 0, 0, 0]
    np.testing.assert_array_equal(promised.p_w_b, default.p_w_b)
    np.testing.assert_array_equal(promised.v_b, default.v_b)
    tr = fl.tracks
    no_vel = TrackLog(
        t_ns=tr.t_ns, frame=tr.frame, feature_id=tr.feature_id, u_px=tr.u_px, v_px=tr.v_px
    )
    with pytest.raises(ValueError, match="not independent"):
        estimate_track_batches(
            _batches(no_vel, 50), fl.camera, fl.reference, independent_batches=True
        )


def test_streamed_mcap_tracks_equal_the_whole_decode(tmp_path) -> None:
    from vislog.estimation.planar import concat_tracks
    from vislog.io.mcap_log import read_log, write_log

    fl = synthetic_flight(150, noise_px=1.0, rng=np.random.default_rng(4))
    path = tmp_path / "log.mcap"
    write_log(path, tracks=fl.tracks, camera=fl.camera, reference=fl.reference)
    whole = read_log(path)
    lazy = read_log(path, stream_tracks=True, batch_frames=40)
    assert lazy.tracks is None and lazy.track_batches is not None
    batches = list(lazy.track_batches)
    assert len(batches) == 4
    joined = concat_tracks(batches)
    assert whole.tracks is not None
    for name in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        np.testing.assert_array_equal(getattr(joined, name), getattr(whole.tracks, name))


@pytest.mark.parametrize(
    "ref_ids",
    [
        [3, 0, 7, 1],  # small ids: the lookup table
        [10**9, 5, -4, 77],  # large and negative ids: the binary search
        [2, 5, 2, 9],  # a repeated id: its first row
        [],
    ],
)
def test_reference_rows_matches_a_dictionary(ref_ids: list[int]) -> None:
    rng = np.random.default_rng(4)
    ids = np.concatenate([np.asarray(ref_ids, dtype=np.int64), rng.integers(-10, 12, 200)])
    ids = np.concatenate([ids, [10**9, 10**12, -(10**12)]])
    first: dict[int, int] = {}
    for row, i in enumerate(ref_ids):
        first.setdefault(i, row)
    want = np.array([first.get(int(i), -1) for i in ids])
    got = reference_rows(np.asarray(ref_ids, dtype=np.int64), ids)
    np.testing.assert_array_equal(got, want)
    assert got.dtype == np.int64


def _one_frame_log(uv: np.ndarray, duv: np.ndarray, ids: np.ndarray, frame: int) -> TrackLog:
    k = ids.size
    return TrackLog(
        t_ns=np.full(k, 1000 * frame, dtype=np.int64), frame=np.full(k, frame, dtype=np.int64),
        feature_id=ids, u_px=uv[:, 0], v_px=uv[:, 1], du_pxps=duv[:, 0], dv_pxps=duv[:, 1],
    )  # fmt: skip


@pytest.mark.parametrize("robust", [False, True])
def test_stack_frame_is_the_one_frame_log_stack_bit_for_bit(robust: bool) -> None:
    """stack_frame (the closed loop's per-frame call) makes the arrays stack_tracks makes of a
    one-frame log, so estimate_stack on it gives estimate_tracks' results to the last bit:
    shuffled ids, an id the reference lacks, a duplicate id, NaN velocities, three points."""
    from vislog.estimation.pipeline import chunk_rng, estimate_stack
    from vislog.estimation.stacking import stack_frame

    fl = synthetic_flight(6, noise_px=1.0, flow_noise_pxps=2.0, rng=np.random.default_rng(3))
    rng = np.random.default_rng(4)
    for f in range(6):
        sel = fl.tracks.frame == f
        uv = np.column_stack([fl.tracks.u_px[sel], fl.tracks.v_px[sel]])
        duv = np.column_stack([fl.tracks.du_pxps[sel], fl.tracks.dv_pxps[sel]])
        ids = fl.tracks.feature_id[sel].copy()
        if f == 1:
            ids[0] = 10_000  # not in the reference
        if f == 2:
            ids[1] = ids[2]  # duplicate id
        if f == 3:
            duv[::2] = np.nan
        if f == 4:
            uv, duv, ids = uv[:3], duv[:3], ids[:3]
        p = rng.permutation(ids.size)
        uv, duv, ids = uv[p], duv[p], ids[p]
        log = _one_frame_log(uv, duv, ids, f)
        want = stack_tracks(log, fl.reference, width=ids.size)
        got = stack_frame(uv, ids, duv, fl.reference, frame=f, t_ns=1000 * f)
        for name in ("frame", "t_ns", "uv_px", "ref_index", "duv_pxps", "mask", "duplicate"):
            a, b = getattr(want, name), getattr(got, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.flags.c_contiguous
            assert b.flags.c_contiguous
            np.testing.assert_array_equal(a, b, err_msg=name)
        opts = {"refine": True, "robust": robust, "velocity_method": "planar", "covariances": False}
        ref_cols = estimate_tracks(log, fl.camera, fl.reference, **opts).columns()  # type: ignore[arg-type]
        gen = chunk_rng(0, 0) if robust else None
        cols = estimate_stack(got, fl.camera, fl.reference, rng=gen, **opts).columns()  # type: ignore[arg-type]
        assert list(cols) == list(ref_cols)
        for k, v in ref_cols.items():
            np.testing.assert_array_equal(np.asarray(cols[k]), np.asarray(v), err_msg=k)
