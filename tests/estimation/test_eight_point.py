"""Differential 8-point algorithm: recovery against synthetic ground truth, batching, degeneracy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vislog.estimation.eight_point import EightPointEstimate, estimate_velocity_eight_point
from vislog.estimation.status import Status

TAN30 = np.tan(np.pi / 6)


def flow_of(X: np.ndarray, omega: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalized points and exact image velocities of static points ``X (F, N, 3)``.

    Paper convention: ``Ẋ = −(ω̂X + v)``; ``ẋ = (Ẋ − x Ż) / Z``. Independent of the estimator.
    """
    Z = X[..., 2]
    x = X[..., :2] / Z[..., None]
    Xd = -(np.cross(omega[:, None, :], X) + v[:, None, :])
    xd = (Xd[..., :2] - x * Xd[..., 2:3]) / Z[..., None]
    return x, xd


def unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.sum(unit(a) * unit(b), axis=-1)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


@st.composite
def scenes(
    draw: st.DrawFn, max_frames: int = 1, min_points: int = 8, min_speed: float = 0.05
) -> dict[str, np.ndarray]:
    """Random motions and scenes: FOV points with Z ~ U[1, 4] or general 3-D points."""
    F = draw(st.integers(1, max_frames))
    N = draw(st.integers(min_points, 200))
    seed = draw(st.integers(0, 2**32 - 1))
    general = draw(st.booleans())
    rng = np.random.default_rng(seed)
    if general:
        # general 3-D points in front of the camera, wide spread
        X = np.stack(
            [rng.uniform(-2, 2, (F, N)), rng.uniform(-2, 2, (F, N)), rng.uniform(1, 6, (F, N))], -1
        )
    else:
        xy = rng.uniform(-TAN30, TAN30, (F, N, 2))
        Z = rng.uniform(1.0, 4.0, (F, N))
        X = np.concatenate([xy, np.ones((F, N, 1))], axis=-1) * Z[..., None]
    omega = unit(rng.normal(size=(F, 3))) * rng.uniform(0.05, 1.0, (F, 1))
    v = unit(rng.normal(size=(F, 3))) * rng.uniform(min_speed, 1.0, (F, 1))
    return {"X": X, "omega": omega, "v": v}


def out_of_plane_spread(X: np.ndarray) -> np.ndarray:
    """``σ3/σ1`` of each frame's centred 3-D points ``(F, N, 3)``: 0 when they are coplanar."""
    s = np.linalg.svd(X - X.mean(axis=1, keepdims=True), compute_uv=False)
    return s[:, 2] / s[:, 0]


@settings(max_examples=150, deadline=None)
@given(scenes(min_points=16, min_speed=0.2))
def test_noise_free_recovery(scene: dict[str, np.ndarray]) -> None:
    omega, v = scene["omega"], scene["v"]
    # Well-conditioned by construction, decided from the truth alone: at least 16 points (twice
    # the minimum: 8 points can lie on a critical surface), a translation of at least 0.2 per unit
    # depth (depths 1-6), points spread out of any plane (coplanar points are the 8-point
    # algorithm's degeneracy, tested below), and ω not parallel to v (the algorithm's
    # repeated-eigenvalue case, paper §4: tested on its own below).
    assume(np.all(angle_deg(omega, v) > 3.0) and np.all(angle_deg(omega, v) < 177.0))
    assume(np.all(out_of_plane_spread(scene["X"]) > 0.05))
    x, xd = flow_of(scene["X"], omega, v)
    est = estimate_velocity_eight_point(x, xd)
    assert np.all(est.status == Status.OK)
    w_rel = np.linalg.norm(est.omega - omega, axis=1) / np.linalg.norm(omega, axis=1)
    v_rel = np.linalg.norm(est.v_dir - unit(v), axis=1)
    assert np.all(w_rel < 1e-8), (w_rel, est.cond)
    assert np.all(v_rel < 1e-8), (v_rel, est.cond)
    assert np.allclose(np.linalg.norm(est.v_dir, axis=1), 1.0)
    assert np.all(est.depth_positive == 1.0)
    assert np.all(est.residual < 1e-6)


@settings(max_examples=40, deadline=None)
@given(scenes(max_frames=6), st.integers(0, 2**32 - 1))
def test_batch_equals_single_frames(scene: dict[str, np.ndarray], seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, xd = flow_of(scene["X"], scene["omega"], scene["v"])
    x = x + rng.normal(0.0, 1e-3, x.shape)
    xd = xd + rng.normal(0.0, 1e-3, xd.shape)
    F, N, _ = x.shape
    mask = rng.random((F, N)) > 0.2
    batch = estimate_velocity_eight_point(x, xd, mask)
    for i in range(F):
        # a frame alone, with its masked points physically removed: ragged counts via the mask
        keep = mask[i]
        one = estimate_velocity_eight_point(x[i : i + 1, keep], xd[i : i + 1, keep])
        assert one.status[0] == batch.status[i]
        assert one.n_points[0] == batch.n_points[i]
        np.testing.assert_allclose(one.omega[0], batch.omega[i], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(one.v_dir[0], batch.v_dir[i], rtol=1e-9, atol=1e-12)


def _one_scene(F: int = 1, N: int = 40, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-TAN30, TAN30, (F, N, 2))
    Z = rng.uniform(1.0, 4.0, (F, N))
    X = np.concatenate([xy, np.ones((F, N, 1))], axis=-1) * Z[..., None]
    omega = unit(rng.normal(size=(F, 3))) * 0.5
    v = unit(rng.normal(size=(F, 3))) * 0.7
    return X, omega, v


def test_masked_rows_contribute_nothing() -> None:
    X, omega, v = _one_scene(N=40)
    x, xd = flow_of(X, omega, v)
    mask = np.ones((1, 40), dtype=bool)
    mask[0, 30:] = False
    garbage_x, garbage_xd = x.copy(), xd.copy()
    garbage_x[0, 30:] = 123.0
    garbage_xd[0, 30:] = -77.0
    est = estimate_velocity_eight_point(garbage_x, garbage_xd, mask)
    assert est.status[0] == Status.OK
    assert est.n_points[0] == 30
    np.testing.assert_allclose(est.omega[0], omega[0], rtol=1e-9)
    np.testing.assert_allclose(est.v_dir[0], unit(v)[0], rtol=1e-9)


def test_parallel_translation_and_rotation() -> None:
    """ω ∥ v: repeated eigenvalues of s (paper §4); still recovered, with ~sqrt(eps) accuracy."""
    X, _, v = _one_scene(F=3, N=60, seed=3)
    omega = np.array([0.5, -0.8, 1.0])[:, None] * unit(v)  # parallel and antiparallel
    x, xd = flow_of(X, omega, v)
    est = estimate_velocity_eight_point(x, xd)
    assert np.all(est.status == Status.OK)
    np.testing.assert_allclose(est.omega, omega, atol=1e-6)
    np.testing.assert_allclose(est.v_dir, unit(v), atol=1e-6)


def test_pure_translation_gives_zero_omega() -> None:
    X, _, v = _one_scene(F=2, N=30, seed=4)
    x, xd = flow_of(X, np.zeros((2, 3)), v)
    est = estimate_velocity_eight_point(x, xd)
    assert np.all(est.status == Status.OK)
    np.testing.assert_allclose(est.omega, 0.0, atol=1e-12)
    np.testing.assert_allclose(est.v_dir, unit(v), atol=1e-12)


def _assert_nan_outputs(est: EightPointEstimate, i: int, omega_nan: bool = True) -> None:
    assert np.all(np.isnan(est.v_dir[i]))
    assert np.all(np.isnan(est.omega[i])) == omega_nan


def test_degenerate_frames_are_data() -> None:
    F, N = 7, 30
    X, omega, v = _one_scene(F=F, N=N, seed=5)
    # frame 1: pure rotation -> NO_TRANSLATION with the rotation-only ω
    v[1] = 0.0
    # frame 2: zero motion -> NO_TRANSLATION with ω = 0
    v[2] = 0.0
    omega[2] = 0.0
    # frame 3: all points on one plane (the 8-point algorithm's known degeneracy) -> DEGENERATE
    n = unit(np.array([0.2, -0.1, 1.0]))
    X[3] = X[3] * (2.5 / (X[3] @ n))[:, None]
    x, xd = flow_of(X, omega, v)
    # frame 4: collinear image points -> DEGENERATE
    t = np.linspace(-0.5, 0.5, N)
    x[4] = np.stack([t, 0.4 * t + 0.1], axis=-1)
    # frame 5: only 7 points in the mask -> TOO_FEW_POINTS
    mask = np.ones((F, N), dtype=bool)
    mask[5, 7:] = False
    # frame 6: NaN/inf leave 6 finite points -> NONFINITE
    x[6, :20] = np.nan
    xd[6, 20:24] = np.inf
    est = estimate_velocity_eight_point(x, xd, mask)
    expected = [
        Status.OK,
        Status.NO_TRANSLATION,
        Status.NO_TRANSLATION,
        Status.DEGENERATE,
        Status.DEGENERATE,
        Status.TOO_FEW_POINTS,
        Status.NONFINITE,
    ]
    assert [Status(s) for s in est.status] == expected
    np.testing.assert_allclose(est.omega[0], omega[0], rtol=1e-9)
    np.testing.assert_allclose(est.omega[1], omega[1], rtol=1e-9)
    np.testing.assert_array_equal(est.omega[2], 0.0)
    for i in (1, 2):
        _assert_nan_outputs(est, i, omega_nan=False)
    for i in (3, 4, 5, 6):
        _assert_nan_outputs(est, i)
        assert est.reason(i) != "ok"
    assert est.n_points.tolist() == [N, N, N, N, N, 7, 6]
    assert np.isinf(est.cond[3])
    assert np.isinf(est.cond[4])


def test_empty_and_bad_shapes() -> None:
    est = estimate_velocity_eight_point(np.zeros((0, 10, 2)), np.zeros((0, 10, 2)))
    assert est.status.shape == (0,)
    assert est.omega.shape == (0, 3)
    est = estimate_velocity_eight_point(np.zeros((2, 0, 2)), np.zeros((2, 0, 2)))
    assert np.all(est.status == Status.TOO_FEW_POINTS)
    with pytest.raises(ValueError, match="xdot"):
        estimate_velocity_eight_point(np.zeros((2, 10, 2)), np.zeros((2, 9, 2)))
    with pytest.raises(ValueError, match="mask"):
        estimate_velocity_eight_point(np.zeros((2, 10, 2)), np.zeros((2, 10, 2)), np.ones((2, 9)))


def test_noise_degrades_gracefully() -> None:
    """Error grows with noise, stays small at small noise, and never crashes or returns NaN."""
    rng = np.random.default_rng(11)
    F, N = 400, 50
    xy = rng.uniform(-TAN30, TAN30, (F, N, 2))
    Z = rng.uniform(1.0, 4.0, (F, N))
    X = np.concatenate([xy, np.ones((F, N, 1))], axis=-1) * Z[..., None]
    omega = unit(rng.normal(size=(F, 3))) * 0.5
    v = unit(rng.normal(size=(F, 3))) * 1.0
    x, xd = flow_of(X, omega, v)
    zx, zxd = rng.normal(size=x.shape), rng.normal(size=x.shape)
    med_t, med_w = [], []
    for sigma in (1e-5, 1e-4, 1e-3, 1e-2):
        est = estimate_velocity_eight_point(x + sigma * zx, xd + sigma * zxd)
        assert np.all(est.status == Status.OK)
        assert np.all(np.isfinite(est.omega))
        assert np.all(np.isfinite(est.v_dir))
        med_t.append(np.median(angle_deg(est.v_dir, v)))
        med_w.append(np.median(np.linalg.norm(est.omega - omega, axis=1) / 0.5))
    assert med_t[0] < 0.05
    assert med_w[0] < 1e-3
    assert all(a < b for a, b in itertools.pairwise(med_t)), med_t
    assert all(a < b for a, b in itertools.pairwise(med_w)), med_w
    assert med_t[-1] < 45.0
