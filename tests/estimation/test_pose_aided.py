"""Pose-aided velocity (eq. 6 linear in ``(v, ω)`` at the frame's pose) and per-frame covariances.

Truth is the synthetic flight's (:func:`vislog.testing.synthetic_flight`: exact projections and
image velocities, independent Gaussian noise added per frame), and the Cramér-Rao bound of the
6-unknown velocity problem at the true pose comes from ``tests/_crlb.py`` (independent of the
estimators: only the camera, the pad points and the true states enter).

- Noise-free: the pose-aided velocity is exact, in the estimator and through the pipeline.
- With flow noise only the pose is exact, and the linear least squares is the efficient
  estimator of the 6 unknowns: its mean squared error over frames is the bound's within the
  sampling spread (300 frames: each per-frame ratio ``|e|²/tr C`` has mean 1 and a variance of
  at most 2/3, so the mean over 300 frames has a standard deviation below 0.05; the band
  [0.8, 1.25] is about 4 of them). The paper's 8-parameter route cannot attain the 6-unknown
  bound: its ratio is larger.
- NEES: ``e^T C^{-1} e`` against truth, ``e`` the 6-vector error in the contract's error state
  (``R_true = R_est exp(δθ_b)``, ``p_true = p_est + δp_w``; ``[v_b, ω_b]``). With the known noise
  levels passed, the sum over ``F`` independent frames is ``χ²(6F)``: its mean must lie within
  the two-sided 99.9 % chi-square interval. With the noise estimated per frame from ``2N - 6``
  residual degrees of freedom the NEES is ``6 F(6, 2N - 6)``-distributed, mean
  ``6 m / (m - 2)``; the band is 3.29 standard deviations of the mean from its variance.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _crlb import pose_velocity_crlb
from numpy.typing import NDArray

from vislog.estimation.pipeline import estimate_tracks
from vislog.estimation.pose_aided import estimate_velocity_pose_aided
from vislog.estimation.status import Status
from vislog.geometry.so3 import log_so3, matrix_from_quat_wxyz
from vislog.testing import SyntheticFlight, synthetic_flight

FloatArray = NDArray[np.float64]
NOISE_PX = 1.0
FLOW_NOISE_PXPS = 3.0
FRAMES = 300


def _truth_table(fl: SyntheticFlight) -> dict[str, NDArray[np.generic]]:
    tr = fl.truth
    cols: dict[str, NDArray[np.generic]] = {"t_s": tr.t_ns * 1e-9}
    for i, k in enumerate(("x_m", "y_m", "z_m")):
        cols[k] = tr.p_w_b[:, i]
    for i, k in enumerate(("qw", "qx", "qy", "qz")):
        cols[k] = tr.q_w_b[:, i]
    return cols


def _errors(est: object, fl: SyntheticFlight) -> tuple[FloatArray, FloatArray]:
    """``(F, 6)`` pose errors ``[δθ_b, δp_w]`` and velocity errors ``[δv_b, δω_b]``."""
    R_t = matrix_from_quat_wxyz(fl.truth.q_w_b)
    dth = log_so3(np.swapaxes(est.R_w_b, 1, 2) @ R_t)  # type: ignore[attr-defined]
    e_pose = np.concatenate([dth, fl.truth.p_w_b - est.p_w_b], axis=1)  # type: ignore[attr-defined]
    e_vel = np.concatenate(
        [fl.truth.v_b - est.v_b, fl.truth.omega_b - est.omega_b],  # type: ignore[attr-defined]
        axis=1,
    )
    return e_pose, e_vel


def _nees(e: FloatArray, cov: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("fi,fij,fj->f", e, np.linalg.inv(cov), e), dtype=np.float64)


@pytest.fixture(scope="module")
def noisy() -> SyntheticFlight:
    return synthetic_flight(
        FRAMES, noise_px=NOISE_PX, flow_noise_pxps=FLOW_NOISE_PXPS, rng=np.random.default_rng(11)
    )


def test_noise_free_exact_in_the_estimator() -> None:
    rng = np.random.default_rng(5)
    F, N = 50, 12
    n = rng.normal(size=(F, 3)) * 0.2 + np.array([0.0, 0.0, 1.0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = rng.uniform(1.0, 20.0, F)
    x = rng.uniform(-0.5, 0.5, (F, N, 2))
    xh = np.concatenate([x, np.ones((F, N, 1))], axis=2)
    X = xh * (d[:, None] / np.einsum("fnk,fk->fn", xh, n))[..., None]  # on n^T X = d
    v = rng.normal(size=(F, 3))
    w = rng.normal(size=(F, 3)) * 0.5
    Xd = -(np.cross(w[:, None, :], X) + v[:, None, :])  # eq. (2)
    xd = (Xd[..., :2] - x * Xd[..., 2:]) / X[..., 2:]
    est = estimate_velocity_pose_aided(x, xd, n=n, d=d, focal_px=(500.0, 480.0))
    assert est.ok.all()
    np.testing.assert_allclose(est.v, v, atol=1e-9 * np.abs(v).max())
    np.testing.assert_allclose(est.omega, w, atol=1e-10)
    # Zero residuals: the covariance estimated from them vanishes.
    assert np.nanmax(est.sigma2_px) < 1e-16


def test_noise_free_exact_through_the_pipeline() -> None:
    fl = synthetic_flight(60)
    est = estimate_tracks(fl.tracks, fl.camera, fl.reference)
    assert est.ok.all()
    np.testing.assert_allclose(est.v_b, fl.truth.v_b, atol=1e-7)
    np.testing.assert_allclose(est.omega_b, fl.truth.omega_b, atol=1e-7)


def test_attains_the_six_unknown_cramer_rao_bound() -> None:
    fl = synthetic_flight(
        FRAMES, flow_noise_pxps=FLOW_NOISE_PXPS, rng=np.random.default_rng(3)
    )  # exact pixels: the pose is exact, only the flow is noisy
    crlb = pose_velocity_crlb(
        fl.tracks, fl.camera, fl.reference, _truth_table(fl), noise_px=1.0,
        flow_noise_pxps=FLOW_NOISE_PXPS,
    )  # fmt: skip
    ratios = {}
    for method in ("pose-aided", "planar"):
        est = estimate_tracks(fl.tracks, fl.camera, fl.reference, velocity_method=method)
        assert est.velocity_ok.all()
        _, e = _errors(est, fl)
        ratios[method] = (
            float(np.mean(np.sum(e[:, :3] ** 2, 1) / crlb["vel_lin"])),
            float(np.mean(np.sum(e[:, 3:] ** 2, 1) / crlb["vel_rot"])),
        )
    lin, rot = ratios["pose-aided"]
    assert 0.8 < lin < 1.25 and 0.8 < rot < 1.25, ratios
    # The paper's B route estimates 8 parameters: it is above the 6-unknown bound.
    assert ratios["planar"][0] > lin and ratios["planar"][1] > rot, ratios


def _chi2_band(F: int) -> tuple[float, float]:
    """Two-sided 99.9 % interval of ``χ²(6F) / F`` (Wilson-Hilferty: exact to < 0.1 % here)."""
    k = 6.0 * F
    q = [k * (1 - 2 / (9 * k) + z * np.sqrt(2 / (9 * k))) ** 3 / F for z in (-3.29, 3.29)]
    return float(q[0]), float(q[1])


def test_nees_with_known_noise(noisy: SyntheticFlight) -> None:
    est = estimate_tracks(
        noisy.tracks, noisy.camera, noisy.reference, noise_px=NOISE_PX,
        flow_noise_pxps=FLOW_NOISE_PXPS,
    )  # fmt: skip
    assert est.ok.all() and est.pose_cov is not None and est.velocity_cov is not None
    e_pose, e_vel = _errors(est, noisy)
    lo, hi = _chi2_band(len(est))
    assert lo < _nees(e_pose, est.pose_cov).mean() < hi
    assert lo < _nees(e_vel, est.velocity_cov).mean() < hi


def test_nees_with_noise_estimated_from_residuals(noisy: SyntheticFlight) -> None:
    est = estimate_tracks(noisy.tracks, noisy.camera, noisy.reference)
    assert est.ok.all() and est.pose_cov is not None and est.velocity_cov is not None
    e_pose, e_vel = _errors(est, noisy)
    m = 2.0 * est.n_features - 6.0
    mean = 6.0 * m / (m - 2.0)
    var = 36.0 * 2.0 * m**2 * (6.0 + m - 2.0) / (6.0 * (m - 2.0) ** 2 * (m - 4.0))
    half = 3.29 * np.sqrt(var.sum()) / len(est)
    for nees in (_nees(e_pose, est.pose_cov), _nees(e_vel, est.velocity_cov)):
        assert abs(nees.mean() - mean.mean()) < half, (nees.mean(), mean.mean(), half)


def test_std_columns_are_the_covariance_diagonals(noisy: SyntheticFlight) -> None:
    est = estimate_tracks(noisy.tracks, noisy.camera, noisy.reference)
    cols = est.columns()
    assert est.pose_cov is not None and est.velocity_cov is not None
    pd = np.sqrt(np.diagonal(est.pose_cov, axis1=1, axis2=2))
    vd = np.sqrt(np.diagonal(est.velocity_cov, axis1=1, axis2=2))
    for i, k in enumerate(("rx_std_rad", "ry_std_rad", "rz_std_rad", "x_std_m", "y_std_m")):
        np.testing.assert_array_equal(cols[k], pd[:, i])
    np.testing.assert_array_equal(cols["z_std_m"], pd[:, 5])
    for i, k in enumerate(("vx_std_mps", "vy_std_mps", "vz_std_mps")):
        np.testing.assert_array_equal(cols[k], vd[:, i])
    np.testing.assert_array_equal(cols["wz_std_radps"], vd[:, 5])
    # The 1-sigma of a coordinate is its spread about the truth (pooled over the flight).
    e_pose, _ = _errors(est, noisy)
    ratio = np.sqrt(np.mean(e_pose[:, 3:] ** 2, 0) / np.mean(pd[:, 3:] ** 2, 0))
    assert np.all((ratio > 0.8) & (ratio < 1.25)), ratio


def test_frame_without_pose_falls_back_with_a_status() -> None:
    fl = synthetic_flight(30)
    tk = fl.tracks
    sel = np.flatnonzero(tk.frame == 10)  # frame 10: features swapped, no consistent pose
    perm = np.random.default_rng(0).permutation(sel)
    tk = dataclasses.replace(tk, u_px=tk.u_px.copy(), v_px=tk.v_px.copy())
    tk.u_px[sel] = fl.tracks.u_px[perm]
    tk.v_px[sel] = fl.tracks.v_px[perm]
    est = estimate_tracks(tk, fl.camera, fl.reference)
    assert not est.pose_ok[10]
    assert est.velocity_code[10] == Status.PLANAR_FALLBACK
    assert est.velocity_status[10] == "planar_fallback"
    assert "pose-aided" in est.reason()[10]
    assert np.isnan(est.v_b[10]).all() and np.isnan(est.velocity_cov[10]).all()  # type: ignore[index]
    assert np.isnan(est.pose_cov[10]).all()  # type: ignore[index]
    others = np.arange(30) != 10
    assert est.ok[others].all()
    # The paper's method keeps its own status for the same frame.
    planar = estimate_tracks(tk, fl.camera, fl.reference, velocity_method="planar")
    assert planar.velocity_code[10] == Status.NO_POSE


@pytest.mark.parametrize("method", ["pose-aided", "planar"])
def test_covariances_off_changes_no_estimate(noisy: SyntheticFlight, method: str) -> None:
    on = estimate_tracks(noisy.tracks, noisy.camera, noisy.reference, velocity_method=method)
    off = estimate_tracks(
        noisy.tracks, noisy.camera, noisy.reference, velocity_method=method, covariances=False
    )
    assert off.pose_cov is None and off.velocity_cov is None
    assert on.pose_cov is not None and np.isfinite(on.pose_cov).all()
    a, b = on.columns(), off.columns()
    assert list(a) == list(b)
    for k in ("x_m", "qw", "vx_mps", "wz_radps", "velocity_cond", "reproj_rms_px"):
        np.testing.assert_array_equal(a[k], b[k])
    assert np.isnan(b["x_std_m"]).all() and np.isnan(b["wz_std_radps"]).all()
