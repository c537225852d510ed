"""Differential planar estimator (corrected eq. (10)): exact recovery, degeneracies, batching."""

from __future__ import annotations

import numpy as np
from _scenes import min_triangle_area, velocity_scene
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vislog.estimation.differential import (
    estimate_continuous_homography,
    estimate_velocity_planar,
)
from vislog.estimation.status import Status, reason
from vislog.geometry.so3 import hat

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_points=st.integers(4, 200))
def test_noise_free_recovery(seed: int, n_points: int) -> None:
    sc = velocity_scene(np.random.default_rng(seed), n_points)
    assume(sc is not None)
    assert sc is not None
    assume(min_triangle_area(sc.x) > 2e-3)
    est = estimate_velocity_planar(sc.x[None], sc.xdot[None], n_prior=sc.n)
    assert est.status[0] == Status.OK
    vd = sc.v / sc.d
    scale_w = max(1.0, np.linalg.norm(sc.omega))
    scale_v = max(1.0, np.linalg.norm(vd))
    # B itself is exact, with the kernel component fixed (λ2(B + B^T) = 0).
    B_true = hat(sc.omega) + np.outer(vd, sc.n)
    np.testing.assert_allclose(est.B[0], B_true, atol=1e-8 * max(scale_w, scale_v))
    # Both candidates are returned, one is the truth, and the prior picks it.
    errs = (
        np.linalg.norm(est.omega_all[0] - sc.omega, axis=1) / scale_w
        + np.linalg.norm(est.v_over_d_all[0] - vd, axis=1) / scale_v
        + np.linalg.norm(est.n_all[0] - sc.n, axis=1)
    )
    k = int(np.argmin(errs))
    assert errs[k] < 3e-8
    # Whether the prior can tell the two solutions apart is decided from the truth: the spurious
    # solution's normal is ±(v/d)/||v/d|| (the paper's n⁺, signed toward the mean image point as
    # the positive-depth test does), so the truth's runner-up score is ||n⁺ - n|| (0 when
    # v ∥ n: then both solutions are the same).
    vd_dir = vd / np.linalg.norm(vd)
    x_mean = np.array([*sc.x.mean(axis=0), 1.0])
    n_plus = vd_dir if vd_dir @ x_mean > 0 else -vd_dir
    if np.linalg.norm(n_plus - sc.n) > 1e-6:
        assert est.choice[0] == k
        assert np.linalg.norm(est.omega[0] - sc.omega) < 1e-8 * scale_w
        assert np.linalg.norm(est.v_over_d[0] - vd) < 1e-8 * scale_v
        assert np.linalg.norm(est.n[0] - sc.n) < 1e-8


def test_spurious_solution_matches_closed_form() -> None:
    # The closed form of the spurious solution: v+/d = s||v/d|| n, n+ = s (v/d)/||v/d||, s = sign(v^T e3).
    rng = np.random.default_rng(4)
    for _ in range(20):
        sc = None
        while sc is None:
            sc = velocity_scene(rng, 30)
        est = estimate_velocity_planar(sc.x[None], sc.xdot[None], n_prior=sc.n)
        vd = sc.v / sc.d
        s = np.sign(vd[2])
        wrong = 1 - est.choice[0]
        n_plus = s * vd / np.linalg.norm(vd)
        if (np.column_stack([sc.x, np.ones(30)]) @ n_plus).min() <= 0:
            continue  # the spurious solution's side test then uses the mean point
        np.testing.assert_allclose(est.n_all[0, wrong], n_plus, atol=1e-8)
        np.testing.assert_allclose(
            est.v_over_d_all[0, wrong], s * np.linalg.norm(vd) * sc.n, atol=1e-8
        )


def test_works_from_a_known_attitude_alone() -> None:
    # No reference image: the normal prior comes from a known attitude, n_c = R_w_c^T n_w.
    rng = np.random.default_rng(9)
    sc = None
    while sc is None:
        sc = velocity_scene(rng, 25)
    prior = sc.n + rng.normal(0, 0.05, 3)  # an IMU-grade attitude is enough to pick the solution
    est = estimate_velocity_planar(sc.x[None], sc.xdot[None], n_prior=prior / np.linalg.norm(prior))
    np.testing.assert_allclose(est.omega[0], sc.omega, atol=1e-9)
    np.testing.assert_allclose(est.v_over_d[0], sc.v / sc.d, atol=1e-9)


def test_batch_equals_single_frame() -> None:
    rng = np.random.default_rng(5)
    F, N = 25, 50
    x = np.zeros((F, N, 2))
    xd = np.zeros((F, N, 2))
    mask = np.zeros((F, N), dtype=bool)
    priors = np.zeros((F, 3))
    for f in range(F):
        sc = None
        while sc is None:
            sc = velocity_scene(rng, int(rng.integers(4, N + 1)))
        k = sc.x.shape[0]
        x[f, :k] = sc.x
        xd[f, :k] = sc.xdot + rng.normal(0, 1e-3, sc.xdot.shape)
        mask[f, :k] = True
        priors[f] = sc.n
    batch = estimate_velocity_planar(x, xd, mask, n_prior=priors)
    for f in range(F):
        k = int(mask[f].sum())
        one = estimate_velocity_planar(x[f : f + 1, :k], xd[f : f + 1, :k], n_prior=priors[f])
        assert batch.status[f] == one.status[0]
        np.testing.assert_allclose(batch.omega[f], one.omega[0], atol=1e-9)
        np.testing.assert_allclose(batch.v_over_d[f], one.v_over_d[0], atol=1e-9)


def test_noise_degrades_gracefully() -> None:
    rng = np.random.default_rng(6)
    errs = []
    for _ in range(100):
        sc = None
        while sc is None:
            sc = velocity_scene(rng, 50)
        noisy = sc.xdot + rng.normal(0, 1e-3, sc.xdot.shape)
        est = estimate_velocity_planar(sc.x[None], noisy[None], n_prior=sc.n)
        errs.append(np.linalg.norm(est.omega[0] - sc.omega))
    assert np.median(errs) < 0.01


# --- degenerate frames -----------------------------------------------------------------------


def _frame(n: int = 12, seed: int = 1):
    sc = None
    rng = np.random.default_rng(seed)
    while sc is None:
        sc = velocity_scene(rng, n)
    return sc


def test_too_few_points_and_nonfinite() -> None:
    sc = _frame()
    x = np.stack([sc.x, sc.x, sc.x])
    xd = np.stack([sc.xdot, sc.xdot, sc.xdot])
    mask = np.ones((3, 12), dtype=bool)
    mask[0, 3:] = False
    xd[1, 2:] = np.nan
    xd[2, 0] = np.inf  # one bad velocity: dropped, the rest is exact
    est = estimate_velocity_planar(x, xd, mask, n_prior=sc.n)
    assert est.status[0] == Status.TOO_FEW_POINTS
    assert est.status[1] == Status.NONFINITE
    assert "non-finite" in reason(est.status[1])
    assert np.isnan(est.omega[:2]).all() and np.isnan(est.v_over_d[:2]).all()
    assert est.status[2] == Status.OK
    np.testing.assert_allclose(est.omega[2], sc.omega, atol=1e-8)


def test_collinear_points_are_degenerate() -> None:
    t = np.linspace(-0.5, 0.5, 10)
    x = np.column_stack([t, 0.5 * t])
    xd = np.random.default_rng(0).normal(0, 0.1, x.shape)
    B, status, cond = estimate_continuous_homography(x[None], xd[None])
    assert status[0] == Status.DEGENERATE
    assert cond[0] < 1e-11
    assert np.isnan(B[0]).all()


def test_no_translation_leaves_omega_and_nan_normal() -> None:
    rng = np.random.default_rng(3)
    omega = np.array([0.1, -0.2, 0.3])
    x = rng.uniform(-0.5, 0.5, (20, 2))
    xh = np.column_stack([x, np.ones(20)])
    Xd = -np.cross(omega, xh)  # unit depth: depth does not matter without translation
    xd = Xd[:, :2] - x * Xd[:, 2:3]
    est = estimate_velocity_planar(x[None], xd[None], n_prior=np.array([0.0, 0.0, 1.0]))
    assert est.status[0] == Status.NO_TRANSLATION
    assert "v ≈ 0" in reason(est.status[0])
    np.testing.assert_allclose(est.omega[0], omega, atol=1e-12)
    np.testing.assert_allclose(est.v_over_d[0], 0.0, atol=1e-12)
    assert np.isnan(est.n[0]).all()


def test_translation_along_the_normal_gives_the_unique_solution() -> None:
    # v ∥ n (descent): λ1 = 0 repeats λ2 and the two candidates coincide.
    rng = np.random.default_rng(8)
    n = np.array([0.0, 0.0, 1.0])
    d = 3.0
    v = 0.5 * n
    omega = np.array([0.05, -0.02, 0.2])
    x = rng.uniform(-0.5, 0.5, (20, 2))
    xh = np.column_stack([x, np.ones(20)])
    Z = d / (xh @ n)
    X = xh * Z[:, None]
    Xd = -(np.cross(omega, X) + v)
    xd = (Xd[:, :2] - x * Xd[:, 2:3]) / Z[:, None]
    est = estimate_velocity_planar(x[None], xd[None], n_prior=n)
    assert est.status[0] == Status.OK
    np.testing.assert_allclose(est.omega_all[0, 0], est.omega_all[0, 1], atol=1e-7)
    np.testing.assert_allclose(est.omega[0], omega, atol=1e-7)
    np.testing.assert_allclose(est.v_over_d[0], v / d, atol=1e-7)
