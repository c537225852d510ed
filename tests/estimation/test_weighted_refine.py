"""Per-corner sigmas in the refinement: weights 1/sigma², the same in both paths, better poses.

Truth: synthetic frames (exact projections of a pad) with heteroscedastic pixel noise whose
standard deviation per point is known. The weighted least squares is the efficient estimator
there (Gauss-Markov), so it must beat the unweighted refinement on the same frames, and its
covariance ``(J^T W J)^{-1}`` must predict the pose errors (a χ² with 6 dof on average).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vislog.data import Reference, TrackLog
from vislog.estimation import estimate_frame
from vislog.estimation.pipeline import estimate_tracks
from vislog.estimation.weights import effective_sigma
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3, log_so3
from vislog.testing import pad_grid

CAMERA = CameraModel.pinhole(400.0, 640, 480)
PAD = pad_grid(5, 1.0)  # 25 points on the pad (w, z = 0)
REFERENCE = Reference(
    distance_m=2.0, feature_ids=np.arange(25),
    uv_px=CAMERA.project(np.column_stack([PAD[:, 1], -PAD[:, 0], np.full(25, 2.0)])),
)  # fmt: skip
N_FRAMES = 300


@pytest.fixture(scope="module")
def flight() -> dict[str, object]:
    """Random poses 1.5-4 m above the pad; each point's sigma drawn from 0.2-3 px (a few
    points precise, most not: the mix of a large and small markers), noise drawn from it."""
    rng = np.random.default_rng(11)
    uv_all, sig_all, frames, ids, poses = [], [], [], [], []
    for f in range(N_FRAMES):
        p_w_c = np.array([*rng.uniform(-0.5, 0.5, 2), -rng.uniform(1.5, 4.0)])
        R_w_c = exp_so3(rng.normal(0, 0.15, 3)) @ REFERENCE.R_b_c
        X = (PAD - p_w_c) @ R_w_c
        uv = CAMERA.pixel_from_normalized(X[:, :2] / X[:, 2:])
        sigma = np.exp(rng.uniform(np.log(0.2), np.log(3.0), 25))
        uv_all.append(uv + rng.standard_normal((25, 2)) * sigma[:, None])
        sig_all.append(sigma)
        frames.append(np.full(25, f))
        ids.append(np.arange(25))
        poses.append((p_w_c, R_w_c))
    uv = np.concatenate(uv_all)
    fr = np.concatenate(frames)
    tracks = TrackLog(
        t_ns=fr * 33_000_000, frame=fr, feature_id=np.concatenate(ids), u_px=uv[:, 0],
        v_px=uv[:, 1], sigma_px=np.concatenate(sig_all),
    )  # fmt: skip
    return {"tracks": tracks, "poses": poses}


@pytest.fixture(scope="module")
def estimates(flight: dict) -> dict[str, object]:
    tracks = flight["tracks"]
    weighted = estimate_tracks(tracks, CAMERA, REFERENCE)
    unweighted = estimate_tracks(dataclasses.replace(tracks, sigma_px=None), CAMERA, REFERENCE)
    return {"weighted": weighted, "unweighted": unweighted}


def _errors(est: object, poses: list) -> tuple[np.ndarray, np.ndarray]:
    p_true = np.array([p for p, _ in poses])
    R_true = np.array([R for _, R in poses])
    dp = np.linalg.norm(est.p_w_b - p_true, axis=1)
    R_w_b_true = R_true @ REFERENCE.R_b_c.T
    dth = np.linalg.norm(log_so3(np.swapaxes(est.R_w_b, 1, 2) @ R_w_b_true), axis=1)
    return dp, dth


def test_weighted_refinement_beats_the_unweighted_one_on_heteroscedastic_noise(
    flight: dict, estimates: dict
) -> None:
    w, u = estimates["weighted"], estimates["unweighted"]
    assert w.pose_ok.all() and u.pose_ok.all()
    dp_w, dth_w = _errors(w, flight["poses"])
    dp_u, dth_u = _errors(u, flight["poses"])
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    # Weighted least squares is the efficient estimator here: clearly lower errors (measured
    # about 0.5x; asserted 0.8x) in position and attitude, over 300 frames.
    assert rms(dp_w) < 0.8 * rms(dp_u), (rms(dp_w), rms(dp_u))
    assert rms(dth_w) < 0.8 * rms(dth_u), (rms(dth_w), rms(dth_u))
    assert np.mean(dp_w < dp_u) > 0.6  # frame by frame too, not a few lucky frames


def test_weighted_covariance_predicts_the_pose_errors(flight: dict, estimates: dict) -> None:
    """``pose_cov`` of a whitened frame is ``(J^T W J)^{-1}``: the error's Mahalanobis norm
    is a χ²(6), mean 6 (first order; asserted within 25% over 300 frames)."""
    est = estimates["weighted"]
    p_true = np.array([p for p, _ in flight["poses"]])
    R_w_b_true = np.array([R for _, R in flight["poses"]]) @ REFERENCE.R_b_c.T
    # error states [δθ_b, δp_w]: R_true = R exp(δθ), p_true = p + δp (docs/conventions.md)
    dth = log_so3(np.swapaxes(est.R_w_b, 1, 2) @ R_w_b_true)
    e = np.concatenate([dth, p_true - est.p_w_b], axis=1)
    m2 = np.einsum("fi,fij,fj->f", e, np.linalg.inv(est.pose_cov), e)
    assert 0.75 * 6 < float(np.mean(m2)) < 1.25 * 6, float(np.mean(m2))


def _mahalanobis2(est: object, poses: list) -> np.ndarray:
    p_true = np.array([p for p, _ in poses])
    R_w_b_true = np.array([R for _, R in poses]) @ REFERENCE.R_b_c.T
    dth = log_so3(np.swapaxes(est.R_w_b, 1, 2) @ R_w_b_true)  # type: ignore[attr-defined]
    e = np.concatenate([dth, p_true - est.p_w_b], axis=1)  # type: ignore[attr-defined]
    return np.einsum("fi,fij,fj->f", e, np.linalg.inv(est.pose_cov), e)  # type: ignore[attr-defined]


@pytest.mark.parametrize("refine", [True, False])
def test_sigmas_ten_times_too_small_still_give_a_calibrated_covariance(
    flight: dict, refine: bool
) -> None:
    """The front ends' sigmas can understate a corner's error (``docs/video.md``: image noise
    only). Claimed 10x smaller than the noise drawn, the weights keep their ratios but the
    variance factor ``χ² / (2N - 6)`` of the residuals brings the covariance back to the errors:
    mean Mahalanobis² within 25 % of 6 (it would be about 600 with ``(J^T W J)^{-1}`` alone).
    The one-frame path gives the same covariance, refined or not (``refine=False``: the
    covariance at the linear pose, optimistic there since that pose ignores the weights)."""
    tracks = flight["tracks"]
    told = dataclasses.replace(tracks, sigma_px=tracks.sigma_px / 10.0)
    est = estimate_tracks(told, CAMERA, REFERENCE, refine=refine)
    if refine:
        m2 = _mahalanobis2(est, flight["poses"])
        assert 0.75 * 6 < float(np.mean(m2)) < 1.25 * 6, float(np.mean(m2))
    sel = told.frame < 20
    for f in range(20):
        k = told.frame[sel] == f
        one = estimate_frame(
            np.column_stack([told.u_px[sel][k], told.v_px[sel][k]]), told.feature_id[sel][k],
            CAMERA, REFERENCE, sigma_px=told.sigma_px[sel][k], refine=refine,
        )  # fmt: skip
        np.testing.assert_allclose(one.pose_cov[0], est.pose_cov[f], rtol=1e-9, atol=1e-15)


def test_a_log_without_sigmas_or_with_unknown_ones_is_estimated_as_before(flight: dict) -> None:
    tracks = flight["tracks"]
    part = dataclasses.replace(tracks, sigma_px=None)
    base = estimate_tracks(part, CAMERA, REFERENCE).columns()
    nan = estimate_tracks(
        dataclasses.replace(tracks, sigma_px=np.full(tracks.n_observations, np.nan)),
        CAMERA, REFERENCE,
    ).columns()  # fmt: skip
    for k in base:
        np.testing.assert_array_equal(np.asarray(base[k]), np.asarray(nan[k]), err_msg=k)


def test_unknown_sigmas_in_a_frame_with_known_ones_take_the_median_or_noise_px() -> None:
    s = np.array([[1.0, np.nan, 3.0, np.nan], [np.nan, np.nan, np.nan, np.nan]])
    m = np.array([[True, True, True, False], [True, True, False, False]])
    out = effective_sigma(s, m)
    assert out is not None
    sig, whitened = out
    np.testing.assert_array_equal(whitened, [True, False])
    np.testing.assert_array_equal(sig, [[1.0, 2.0, 3.0, 1.0], [1.0, 1.0, 1.0, 1.0]])
    np.testing.assert_array_equal(effective_sigma(s, m, noise_px=0.5)[0][0], [1.0, 0.5, 3.0, 1.0])
    assert effective_sigma(None, m) is None
    assert effective_sigma(np.full((2, 4), np.nan), m) is None


@pytest.mark.parametrize("opts", [{}, {"velocity_method": "planar"}, {"noise_px": 0.7}])
def test_one_frame_path_equals_the_batched_path_with_weights(flight: dict, opts: dict) -> None:
    """estimate_frame with sigma_px (some unknown, and a single square) against
    estimate_tracks: every column to 1e-9."""
    tracks = flight["tracks"]
    rng = np.random.default_rng(5)
    sig = tracks.sigma_px.copy()
    sig[rng.random(sig.size) < 0.2] = np.nan  # some unknown: the frame's median stands in
    keep = np.ones(tracks.n_observations, dtype=bool)
    square = tracks.frame == 7  # frame 7 sees one square alone: the batched route
    keep[square] = np.isin(tracks.feature_id[square], [0, 4, 20, 24])
    sub = TrackLog(
        t_ns=tracks.t_ns[keep], frame=tracks.frame[keep], feature_id=tracks.feature_id[keep],
        u_px=tracks.u_px[keep], v_px=tracks.v_px[keep], sigma_px=sig[keep],
    )  # fmt: skip
    frames = np.unique(sub.frame)[:40]
    sel = np.isin(sub.frame, frames)
    # every frame independent (frames two apart: no frame is another's previous one)
    part = TrackLog(
        t_ns=sub.t_ns[sel], frame=2 * sub.frame[sel], feature_id=sub.feature_id[sel],
        u_px=sub.u_px[sel], v_px=sub.v_px[sel], sigma_px=sub.sigma_px[sel],
        du_pxps=np.full(int(sel.sum()), np.nan), dv_pxps=np.full(int(sel.sum()), np.nan),
    )  # fmt: skip
    batched = estimate_tracks(part, CAMERA, REFERENCE, **opts).columns()
    for i, f in enumerate(frames):
        k = sub.frame == f
        uv = np.column_stack([sub.u_px[k], sub.v_px[k]])
        one = estimate_frame(
            uv, sub.feature_id[k], CAMERA, REFERENCE, t_ns=int(sub.t_ns[k][0]), frame=2 * int(f),
            sigma_px=sub.sigma_px[k], **opts,
        ).columns()  # fmt: skip
        for name, col in one.items():
            a, b = np.asarray(col)[0], np.asarray(batched[name])[i]
            if np.issubdtype(np.asarray(col).dtype, np.number):
                np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=f"{name} {f}")
            else:
                assert a == b, (name, f, a, b)
