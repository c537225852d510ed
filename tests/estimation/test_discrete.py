"""Discrete planar estimator: exact recovery, OpenCV as an oracle, noise, degeneracies, batching."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from _scenes import discrete_scene, min_triangle_area
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vislog.estimation.discrete import (
    decompose_homography,
    estimate_homography,
    estimate_pose_linear,
    reference_points_3d,
    refine_pose,
    reprojection_rms,
    transfer_rms,
)
from vislog.estimation.status import Status, reason
from vislog.geometry.so3 import angle_between_rotations, exp_so3

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _true_runner_up_score(sc) -> float:
    """Disambiguation score ``||n_k - R_k^T n_c0||`` of the wrong candidate, from the truth alone.

    The exact ``A = R + p n^T / d`` of the scene is decomposed by OpenCV (an independent
    oracle, K = I); of its four solutions the two with positive depth at the mean current
    point (the estimator's side test) remain; the one that is not the truth is scored.
    """
    A = sc.R + np.outer(sc.p / sc.d, sc.n)
    _, Rs, _, ns = cv2.decomposeHomographyMat(A / np.linalg.svd(A)[1][1], np.eye(3))
    x_mean = np.array([*sc.x.mean(axis=0), 1.0])
    cands = [(R, n.ravel()) for R, n in zip(Rs, ns, strict=True) if n.ravel() @ x_mean > 0]
    err = [np.abs(R - sc.R).max() + np.linalg.norm(n - sc.n) for R, n in cands]
    assert min(err) < 1e-6, err  # the truth is one of the oracle's solutions
    wrong = [c for c, e in zip(cands, err, strict=True) if e > 1e-6]
    if not wrong:  # one solution (the two coincide): nothing to disambiguate
        return 0.0
    return float(min(np.linalg.norm(n - R.T @ sc.n_c0) for R, n in wrong))


def _scene(seed: int, n_points: int):
    rng = np.random.default_rng(seed)
    sc = discrete_scene(rng, n_points)
    assume(sc is not None)
    assert sc is not None
    # Thin triangles in either image make the exact data ill-conditioned beyond 1e-8.
    assume(min_triangle_area(sc.x) > 2e-3 and min_triangle_area(sc.x0) > 2e-3)
    return sc


def _exact_data_tolerance(sc) -> float:
    """Forward-error bound of the noise-free solve, from the true correspondences.

    The linear estimator takes the null vector of ``MᵀM`` (the normal matrix of the DLT system
    ``M h = 0``, eq. (4) stacked over the points), so rounding moves it by about ``κ(M)² ε``
    (``κ``: the ratio of the largest to the smallest of the 8 nonzero singular values of the
    true ``M``). 1e-8 for well-conditioned scenes; ten times the bound where it is larger (near-
    minimal, near-degenerate sets of 4-5 points reach κ ~ 4e4 and 1e-8 errors).
    """
    rows = []
    for (u, v), (u0, v0) in zip(sc.x, sc.x0, strict=True):
        rows.append([u0, v0, 1.0, 0.0, 0.0, 0.0, -u * u0, -u * v0, -u])
        rows.append([0.0, 0.0, 0.0, u0, v0, 1.0, -v * u0, -v * v0, -v])
    s = np.linalg.svd(np.asarray(rows), compute_uv=False)
    kappa = s[0] / s[7]
    return max(1e-8, 10.0 * kappa**2 * np.finfo(float).eps)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_points=st.integers(4, 200))
def test_noise_free_recovery_and_disambiguation(seed: int, n_points: int) -> None:
    sc = _scene(seed, n_points)
    est = estimate_pose_linear(sc.x[None], sc.x0[None], n_c0=sc.n_c0, d0=sc.d0)
    assert est.status[0] == Status.OK
    scale = max(1.0, np.linalg.norm(sc.p), sc.d)
    tol = _exact_data_tolerance(sc)
    # Both positive-depth candidates are returned and one of them is the truth.
    err_R = np.abs(est.R_all[0] - sc.R).max(axis=(1, 2))
    err_p = np.linalg.norm(est.p_all[0] - sc.p, axis=1) / scale
    err_n = np.linalg.norm(est.n_all[0] - sc.n, axis=1)
    k = int(np.argmin(err_R + err_p + err_n))
    assert err_R[k] < tol and err_p[k] < tol and err_n[k] < tol
    assert abs(est.d[0] - sc.d) < tol * sc.d
    # Disambiguation picks it unless the other candidate is equally consistent with n_c0 (as
    # decided from the true geometry).
    if _true_runner_up_score(sc) > 1e-6:
        assert est.choice[0] == k
        assert np.abs(est.R[0] - sc.R).max() < tol
        assert np.linalg.norm(est.p[0] - sc.p) < tol * scale
        assert np.linalg.norm(est.n[0] - sc.n) < tol


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_points=st.integers(4, 60))
def test_refinement_keeps_exact_solution(seed: int, n_points: int) -> None:
    sc = _scene(seed, n_points)
    est = estimate_pose_linear(sc.x[None], sc.x0[None], n_c0=sc.n_c0, d0=sc.d0)
    assume(_true_runner_up_score(sc) > 1e-6)  # the truth itself is ambiguous otherwise
    ref = refine_pose(est, sc.x[None], sc.x0[None], n_c0=sc.n_c0, d0=sc.d0)
    scale = max(1.0, np.linalg.norm(sc.p), sc.d)
    assert ref.status[0] == Status.OK
    assert np.abs(ref.R[0] - sc.R).max() < 1e-8
    assert np.linalg.norm(ref.p[0] - sc.p) < 1e-8 * scale
    assert np.linalg.norm(ref.n[0] - sc.n) < 1e-8
    assert abs(ref.d[0] - sc.d) < 1e-8 * scale


@pytest.mark.parametrize("seed", range(40))
def test_candidates_equal_two_of_opencv_decompositions(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    sc = None
    while sc is None:
        sc = discrete_scene(rng, 30)
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    A, status, _ = estimate_homography(sc.x[None], sc.x0[None])
    assert status[0] == Status.OK
    H = K @ A[0] @ np.linalg.inv(K)
    _, Rs, ts, ns = cv2.decomposeHomographyMat(H, K)
    xm = np.array([*sc.x.mean(axis=0), 1.0])
    R2, pd2, n2, at_ref = decompose_homography(A, xm[None])
    assert not at_ref[0]
    for k in range(2):
        errs = [
            max(
                np.abs(Rs[i] - R2[0, k]).max(),
                np.abs(ts[i].ravel() - pd2[0, k]).max(),
                np.abs(ns[i].ravel() - n2[0, k]).max(),
            )
            for i in range(len(Rs))
        ]
        assert min(errs) < 1e-8, errs


def _noisy_trials(noise_px: float, trials: int, seed: int):
    rng = np.random.default_rng(seed)
    f = 500.0
    K = np.array([[f, 0, 320], [0, f, 240], [0, 0, 1]])
    xs, x0s, Rs, ps, scenes = [], [], [], [], []
    while len(xs) < trials:
        sc = discrete_scene(rng, 25, rot_scale=0.3)
        if sc is None:
            continue
        xs.append(sc.x + rng.normal(0.0, noise_px / f, sc.x.shape))
        x0s.append(sc.x0)
        Rs.append(sc.R)
        ps.append(sc.p)
        scenes.append(sc)
    return K, np.array(xs), np.array(x0s), np.array(Rs), np.array(ps), scenes


@pytest.mark.parametrize("noise_px", [1.0, 2.0])
def test_refined_at_least_as_accurate_as_ippe_and_better_than_linear(noise_px: float) -> None:
    trials = 250
    K, x, x0, R, p, scenes = _noisy_trials(noise_px, trials, seed=int(noise_px * 7))
    n_c0 = np.stack([s.n_c0 for s in scenes])
    d0 = np.array([s.d0 for s in scenes])
    lin_R, lin_p, ref_R, ref_p = [], [], [], []
    # Scenes have different references, so run frame by frame through the batch API (F = 1).
    for i in range(trials):
        lin = estimate_pose_linear(x[i : i + 1], x0[i : i + 1], n_c0=n_c0[i], d0=d0[i])
        ref = refine_pose(
            lin, x[i : i + 1], x0[i : i + 1], n_c0=n_c0[i], d0=d0[i], focal_px=(500.0, 500.0)
        )
        lin_R.append(lin.R[0])
        lin_p.append(lin.p[0])
        ref_R.append(ref.R[0])
        ref_p.append(ref.p[0])
    ippe_R, ippe_p = [], []
    for i in range(trials):
        X0 = reference_points_3d(x0[i], n_c0[i], d0[i])
        uv = x[i] * 500.0 + np.array([320.0, 240.0])
        ok, rvec, tvec = cv2.solvePnP(
            np.ascontiguousarray(X0), np.ascontiguousarray(uv), K, None, flags=cv2.SOLVEPNP_IPPE
        )
        assert ok
        Rc = cv2.Rodrigues(rvec)[0]  # R_c_c0
        ippe_R.append(Rc.T)
        ippe_p.append(-Rc.T @ tvec.ravel())

    def errors(Re, pe):
        Re, pe = np.array(Re), np.array(pe)
        rot = np.degrees(angle_between_rotations(Re, R))
        pos = np.linalg.norm(pe - p, axis=1) / np.array([s.d0 for s in scenes])
        return np.nanmean(rot), np.nanmean(pos)

    lin_rot, lin_pos = errors(lin_R, lin_p)
    ref_rot, ref_pos = errors(ref_R, ref_p)
    ippe_rot, ippe_pos = errors(ippe_R, ippe_p)
    assert ref_pos <= ippe_pos * 1.001 and ref_rot <= ippe_rot * 1.001, (
        ref_pos,
        ippe_pos,
        ref_rot,
        ippe_rot,
    )
    assert ref_pos < lin_pos and ref_rot < lin_rot, (ref_pos, lin_pos, ref_rot, lin_rot)


def test_batch_equals_single_frame_with_ragged_masks() -> None:
    rng = np.random.default_rng(7)
    F, N = 30, 40
    x = np.full((F, N, 2), np.nan)
    x0 = np.full((F, N, 2), np.nan)
    mask = np.zeros((F, N), dtype=bool)
    scs = []
    for f in range(F):
        sc = None
        while sc is None:
            sc = discrete_scene(rng, int(rng.integers(4, N + 1)))
        # One shared reference plane is not needed: each frame carries its own x0.
        k = sc.x.shape[0]
        x[f, :k] = sc.x + rng.normal(0, 1e-3, sc.x.shape)
        x0[f, :k] = sc.x0
        mask[f, :k] = True
        scs.append(sc)
    n_c0 = np.array([0.0, 0.0, 1.0])
    batch = estimate_pose_linear(x, x0, mask, n_c0=n_c0, d0=3.0)
    batch_r = refine_pose(batch, x, x0, mask, n_c0=n_c0, d0=3.0, focal_px=(400.0, 400.0))
    for f in range(F):
        k = int(mask[f].sum())
        one = estimate_pose_linear(x[f : f + 1, :k], x0[f : f + 1, :k], n_c0=n_c0, d0=3.0)
        one_r = refine_pose(
            one, x[f : f + 1, :k], x0[f : f + 1, :k], n_c0=n_c0, d0=3.0, focal_px=(400.0, 400.0)
        )
        assert batch.status[f] == one.status[0]
        np.testing.assert_allclose(batch.R[f], one.R[0], atol=1e-9)
        np.testing.assert_allclose(batch.p[f], one.p[0], atol=1e-9)
        np.testing.assert_allclose(batch_r.R[f], one_r.R[0], atol=1e-9)
        np.testing.assert_allclose(batch_r.p[f], one_r.p[0], atol=1e-9)


def test_transfer_rms_is_the_reprojection_rms_of_the_back_projected_points() -> None:
    """pi(H x0) with H = R^T (d0 I - p n^T) is the projection of X0 = d0 x0 / (n^T x0)."""
    rng = np.random.default_rng(21)
    F, N = 200, 30
    R = exp_so3(rng.normal(0, 0.3, (F, 3)))
    n_c0 = np.array([0.1, -0.2, 1.0])
    n_c0 = n_c0 / np.linalg.norm(n_c0)
    d0 = 2.5
    p = rng.normal(0, 0.3, (F, 3))
    x0 = rng.uniform(-0.4, 0.4, (F, N, 2))
    X0 = reference_points_3d(x0, n_c0, d0)
    Xc = np.einsum("fji,fnj->fni", R, X0 - p[:, None, :])  # R^T (X0 - p)
    noise = rng.normal(0, 1e-3, (F, N, 2))
    x = Xc[..., :2] / Xc[..., 2:3] + noise
    mask = rng.random((F, N)) > 0.2
    x[~mask] = np.nan
    x0[0, 0] = np.nan  # a masked-in NaN is skipped, as in reprojection_rms
    focal = (400.0, 380.0)
    got = transfer_rms(R, p, x0, x, mask, n_c0, d0, focal)
    X0 = reference_points_3d(x0, n_c0, d0)
    want = reprojection_rms(R, p, X0, x, mask, focal)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # Independent truth: the pixel noise that was added.
    sq = (focal[0] * noise[..., 0]) ** 2 + (focal[1] * noise[..., 1]) ** 2
    m = mask.copy()
    m[0, 0] = False
    truth = np.sqrt(np.where(m, sq, 0.0).sum(axis=1) / m.sum(axis=1))
    np.testing.assert_allclose(got, truth, rtol=1e-6)
    # One set of reference points for all frames, (N, 2), gives the same as its broadcast.
    shared = rng.uniform(-0.4, 0.4, (N, 2))
    full = np.broadcast_to(shared, (F, N, 2))
    np.testing.assert_allclose(
        transfer_rms(R, p, shared, x, mask, n_c0, d0, focal),
        transfer_rms(R, p, full, x, mask, n_c0, d0, focal),
        rtol=1e-12,
    )


def test_shared_reference_points_equal_their_broadcast() -> None:
    """x0 of shape (N, 2) (one set for all frames) gives what its (F, N, 2) broadcast gives."""
    rng = np.random.default_rng(33)
    F, N = 60, 20
    x0 = rng.uniform(-0.4, 0.4, (N, 2))
    R = exp_so3(rng.normal(0, 0.2, (F, 3)))
    p = rng.normal(0, 0.3, (F, 3))
    e3 = np.array([0.0, 0.0, 1.0])
    X0 = reference_points_3d(x0, e3, 2.0)
    Xc = np.einsum("fji,fnj->fni", R, X0[None] - p[:, None, :])
    x = Xc[..., :2] / Xc[..., 2:3] + rng.normal(0, 1e-3, (F, N, 2))
    full = np.ascontiguousarray(np.broadcast_to(x0, (F, N, 2)))
    for mask in (None, rng.random((F, N)) > 0.2):
        a = estimate_pose_linear(x, x0, mask, n_c0=e3, d0=2.0)
        b = estimate_pose_linear(x, full, mask, n_c0=e3, d0=2.0)
        np.testing.assert_array_equal(a.status, b.status)
        np.testing.assert_allclose(a.R, b.R, atol=1e-12)
        np.testing.assert_allclose(a.p, b.p, atol=1e-12)
        ra = refine_pose(a, x, x0, mask, n_c0=e3, d0=2.0, focal_px=(400.0, 400.0))
        rb = refine_pose(b, x, full, mask, n_c0=e3, d0=2.0, focal_px=(400.0, 400.0))
        np.testing.assert_allclose(ra.R, rb.R, atol=1e-12)
        np.testing.assert_allclose(ra.p, rb.p, atol=1e-12)
        np.testing.assert_allclose(a.p, p, atol=0.05)


# --- degenerate frames are data --------------------------------------------------------------


def _good_frame(n: int = 10, seed: int = 3):
    rng = np.random.default_rng(seed)
    sc = None
    while sc is None:
        sc = discrete_scene(rng, n)
    return sc


def _assert_nan_pose(est, f: int) -> None:
    assert np.isnan(est.R[f]).all() and np.isnan(est.p[f]).all() and np.isnan(est.d[f])


def test_too_few_points() -> None:
    sc = _good_frame()
    mask = np.zeros((1, 10), dtype=bool)
    mask[0, :3] = True
    est = estimate_pose_linear(sc.x[None], sc.x0[None], mask, n_c0=sc.n_c0, d0=sc.d0)
    assert est.status[0] == Status.TOO_FEW_POINTS
    assert "too few" in reason(est.status[0])
    _assert_nan_pose(est, 0)


def test_nonfinite_points_dropped_or_reported() -> None:
    sc = _good_frame()
    x = np.stack([sc.x, sc.x])
    x0 = np.stack([sc.x0, sc.x0])
    x[0, 0] = np.nan  # one NaN: dropped, the other 9 points still give the exact pose
    x[1, 3:] = np.inf  # only 3 finite points left
    est = estimate_pose_linear(x, x0, n_c0=sc.n_c0, d0=sc.d0)
    assert est.status[1] == Status.NONFINITE
    assert "non-finite" in reason(est.status[1])
    _assert_nan_pose(est, 1)
    assert est.status[0] == Status.OK
    assert np.isclose(est.d[0], sc.d, rtol=1e-8)


def test_collinear_points_are_degenerate() -> None:
    sc = _good_frame(12)
    t = np.linspace(-0.5, 0.5, 12)
    line = np.column_stack([t, 0.3 * t + 0.1])
    # Map collinear current points through the true homography to the reference image.
    from vislog.geometry.so3 import hat  # noqa: F401  (keeps imports explicit)

    A = sc.R + np.outer(sc.p, sc.n) / sc.d
    xh = np.column_stack([line, np.ones(12)])
    y = xh @ A.T
    x0 = y[:, :2] / y[:, 2:3]
    noisy = line + np.random.default_rng(0).normal(0, 1e-4, line.shape)
    est = estimate_pose_linear(np.stack([line, noisy]), np.stack([x0, x0]), n_c0=sc.n_c0, d0=sc.d0)
    assert list(est.status) == [Status.DEGENERATE, Status.DEGENERATE]
    assert "collinear" in reason(est.status[0])
    _assert_nan_pose(est, 0)


def test_hover_at_reference() -> None:
    rng = np.random.default_rng(11)
    x0 = rng.uniform(-0.5, 0.5, (20, 2))
    est = estimate_pose_linear(x0[None], x0[None], n_c0=np.array([0.0, 0.0, 1.0]), d0=2.0)
    assert est.status[0] == Status.AT_REFERENCE
    assert "A ≈ I" in reason(est.status[0])
    np.testing.assert_allclose(est.R[0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(est.p[0], 0.0, atol=1e-12)
    assert np.isclose(est.d[0], 2.0)
    assert np.isnan(est.n[0]).all()
    # Refinement resolves it: the pose with the known plane is well defined.
    ref = refine_pose(est, x0[None], x0[None], n_c0=np.array([0.0, 0.0, 1.0]), d0=2.0)
    assert ref.status[0] == Status.OK
    np.testing.assert_allclose(ref.n[0], [0, 0, 1], atol=1e-12)


def test_repeated_singular_values_give_the_unique_solution() -> None:
    # Pure approach along the normal (p ∥ R n): sigma1 = sigma2, both candidates coincide.
    n_c0 = np.array([0.0, 0.0, 1.0])
    R = exp_so3(np.array([0.0, 0.0, 0.3]))
    p = np.array([0.0, 0.0, -1.5])  # 1.5 m farther from the pad along the normal
    d0 = 2.0
    n = R.T @ n_c0
    d = d0 - n_c0 @ p
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.5, 0.5, (15, 2))
    xh = np.column_stack([x, np.ones(15)])
    X = d * xh / (xh @ n)[:, None]
    X0 = X @ R.T + p
    x0 = X0[:, :2] / X0[:, 2:3]
    est = estimate_pose_linear(x[None], x0[None], n_c0=n_c0, d0=d0)
    assert est.status[0] == Status.OK
    assert reason(est.status[0]) == "ok"
    np.testing.assert_allclose(est.R_all[0, 0], est.R_all[0, 1], atol=1e-7)
    np.testing.assert_allclose(est.R[0], R, atol=1e-7)
    np.testing.assert_allclose(est.p[0], p, atol=1e-7)
