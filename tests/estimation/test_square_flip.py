"""One square: its mirror pose against OpenCV's second IPPE solution, and the choice between the
two over random views with synthetic ground truth (every ``ok`` pose within the lateral bound)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from vislog.data import Reference, TrackLog
from vislog.estimation import estimate_frame
from vislog.estimation.discrete import estimate_pose_linear, refine_pose
from vislog.estimation.pipeline import estimate_tracks
from vislog.estimation.reprojection import reference_points_3d
from vislog.estimation.square_flip import (
    LATERAL_STD_FRACTION,
    RULE_DATA,
    RULE_IMPRECISE,
    RULE_NORMAL,
    RULE_UNRESOLVED,
    mirrored_pose,
)
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import angle_between_rotations, exp_so3

F_PX = 500.0
N_C0, D0 = np.array([0.0, 0.0, 1.0]), 2.0


def _square(depth: float, noise_px: float) -> tuple[np.ndarray, ...]:
    """A 0.3 m square on the pad (c0 2 m above it), seen from ``depth`` m, off the axis."""
    sq = 0.15 * np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])
    X0 = np.column_stack([sq + np.array([0.4, -0.2]), np.full(4, D0)])  # in c0
    R_c_c0 = exp_so3(np.array([0.04, -0.03, 0.5]))
    X = X0 @ R_c_c0.T + np.array([0.35, 0.6, depth])
    x = X[:, :2] / X[:, 2:]
    x = x + np.random.default_rng(11).normal(0.0, noise_px / F_PX, (4, 2))
    return X0, X0[:, :2] / X0[:, 2:], x, R_c_c0.T


def _opencv_pair(X0: np.ndarray, x: np.ndarray, lm: bool) -> np.ndarray:
    """OpenCV's two IPPE solutions ``R_c0_c`` (2, 3, 3), optionally refined by LM."""
    K = np.diag([F_PX, F_PX, 1.0])
    obj = X0 - [0.0, 0.0, D0]  # pad coordinates (z = 0): the same rotations
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, x * F_PX, K, None, flags=cv2.SOLVEPNP_IPPE)
    out = []
    for r, tv in zip(rvecs, tvecs, strict=True):
        if lm:
            r, tv = cv2.solvePnPRefineLM(obj, x * F_PX, K, None, r.copy(), tv.copy())
        out.append(cv2.Rodrigues(r)[0].T)
    return np.stack(out)


@pytest.mark.parametrize("depth", [4.0, 10.0])
def test_the_mirror_of_the_true_pose_is_opencvs_other_ippe_solution(depth: float) -> None:
    X0, x0, x, R_true = _square(depth, 0.0)
    lin = estimate_pose_linear(x[None], x0[None], n_c0=N_C0, d0=D0)
    assert np.degrees(angle_between_rotations(lin.R[0], R_true)) < 1e-6
    Rm, _ = mirrored_pose(lin.R, lin.p, reference_points_3d(x0, N_C0, D0)[None],
                          np.ones((1, 4)), N_C0, D0)  # fmt: skip
    cv = _opencv_pair(X0, x, lm=False)
    other = cv[np.argmax(angle_between_rotations(cv, R_true[None]))]
    assert np.degrees(angle_between_rotations(other, R_true)) > 10.0  # two distinct poses
    assert np.degrees(angle_between_rotations(Rm[0], other)) < 1e-3


def test_the_refined_mirror_is_the_other_minimum_of_the_reprojection_error() -> None:
    X0, x0, x, R_true = _square(4.0, 0.3)
    lin = estimate_pose_linear(x[None], x0[None], n_c0=N_C0, d0=D0)
    est = refine_pose(lin, x[None], x0[None], n_c0=N_C0, d0=D0, focal_px=(F_PX, F_PX))
    Rm, pm = mirrored_pose(est.R, est.p, reference_points_3d(x0, N_C0, D0)[None],
                           np.ones((1, 4)), N_C0, D0)  # fmt: skip
    mir = refine_pose(
        dataclasses.replace(est, R=Rm, p=pm), x[None], x0[None], n_c0=N_C0, d0=D0,
        focal_px=(F_PX, F_PX),
    )  # fmt: skip
    cv = _opencv_pair(X0, x, lm=True)
    ours = np.stack([est.R[0], mir.R[0]])
    order = np.argsort(angle_between_rotations(cv, R_true[None]))
    ours = ours[np.argsort(angle_between_rotations(ours, R_true[None]))]
    assert np.degrees(angle_between_rotations(ours[0], ours[1])) > 10.0
    assert np.degrees(angle_between_rotations(ours, cv[order]).max()) < 0.01


CAM = CameraModel.pinhole(554.0, 640, 480)
SIDE_M = 0.3
SQUARE_W = 0.5 * SIDE_M * np.array([[1, -1, 0], [1, 1, 0], [-1, 1, 0], [-1, -1, 0.0]])
SQUARE_REF = Reference(
    distance_m=2.0, feature_ids=np.arange(4),
    uv_px=CAM.project(np.column_stack([SQUARE_W[:, 1], -SQUARE_W[:, 0], np.full(4, 2.0)])),
)  # fmt: skip


def _views(n: int, noise_px: float, seed: int) -> tuple[TrackLog, np.ndarray, np.ndarray]:
    """``n`` single-square views: the 0.3 m square 15-60 px wide, anywhere in the image, the
    camera tilted 0-30° from looking straight down (any direction, any yaw), ``noise_px``
    Gaussian corner noise. Frames two apart (none is another's previous frame). Returns the
    tracks, the true camera positions in ``w`` (n, 3) and the tilts (n,), degrees."""
    rng = np.random.default_rng(seed)
    uv, P, tilt = [], [], []
    for _ in range(n):
        rng_m = CAM.fx * SIDE_M / rng.uniform(15.0, 60.0)
        tau, az = rng.uniform(0.0, np.radians(30.0)), rng.uniform(0.0, 2 * np.pi)
        R_w_c = (
            exp_so3(tau * np.array([np.cos(az), np.sin(az), 0.0]))
            @ exp_so3(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
            @ SQUARE_REF.R_b_c
        )
        ray = np.append((rng.uniform([40, 40], [600, 440]) - [319.5, 239.5]) / CAM.fx, 1.0)
        p = -R_w_c @ (ray / np.linalg.norm(ray) * rng_m)  # the square's centre on that ray
        X = (SQUARE_W - p) @ R_w_c
        uv.append(CAM.pixel_from_normalized(X[:, :2] / X[:, 2:]) + rng.normal(0, noise_px, (4, 2)))
        P.append(p)
        tilt.append(np.degrees(tau))
    uvs = np.concatenate(uv)
    frame = np.repeat(2 * np.arange(n), 4)
    z = np.zeros(4 * n)
    tracks = TrackLog(
        t_ns=frame * 33_000_000, frame=frame, feature_id=np.tile(np.arange(4), n),
        u_px=uvs[:, 0], v_px=uvs[:, 1], du_pxps=z, dv_pxps=z,
    )  # fmt: skip
    return tracks, np.array(P), np.array(tilt)


@pytest.mark.parametrize(("noise_px", "known"), [(0.05, True), (0.2, True), (0.1, False)])
def test_every_ok_single_square_is_within_the_lateral_bound(noise_px: float, known: bool) -> None:
    """Over 1500 random single-square views, every ``ok`` pose is within ``4 ·
    LATERAL_STD_FRACTION`` (3 %) of the range laterally: with the corner noise given
    (``noise_px``), and without it where the noise is at most the floor the estimate is taken
    no lower than. The precision grows with the tilt (the foreshortening that fixes it): more
    frames are decided at 20-30° than at 0-10°; the data and the reference normal both decide
    some."""
    tracks, P, tilt = _views(1500, noise_px, seed=int(noise_px * 100))
    est = estimate_tracks(tracks, CAM, SQUARE_REF, noise_px=noise_px if known else None)
    assert set(est.pose_status.tolist()) <= {"ok", "ambiguous_pose"}
    ok = est.pose_ok
    err = est.p_w_b - P
    lateral = np.hypot(err[:, 0], err[:, 1]) / np.linalg.norm(P, axis=1)
    assert np.all(lateral[ok] <= 4 * LATERAL_STD_FRACTION), np.sort(lateral[ok])[-5:]
    assert np.isnan(est.p_w_b[~ok]).all()
    low, high = ok[tilt < 10].mean(), ok[tilt >= 20].mean()
    assert high > low, (low, high)
    rules = est.diagnostics["pose_flip_rule"]
    assert {RULE_DATA, RULE_NORMAL} <= set(rules[ok].tolist())
    assert set(rules[~ok].tolist()) <= {RULE_IMPRECISE, RULE_UNRESOLVED}


def test_the_one_frame_path_gives_the_batched_choice() -> None:
    """estimate_frame on single-square views: the status and pose of each frame alone."""
    tracks, _, _ = _views(60, 0.05, seed=3)
    est = estimate_tracks(tracks, CAM, SQUARE_REF)
    assert est.pose_ok.any() and not est.pose_ok.all()
    for k in range(60):
        sel = tracks.frame == 2 * k
        one = estimate_frame(
            np.column_stack([tracks.u_px[sel], tracks.v_px[sel]]), tracks.feature_id[sel], CAM,
            SQUARE_REF, frame=2 * k,
        )  # fmt: skip
        assert one.pose_status[0] == est.pose_status[k], k
        np.testing.assert_allclose(one.p_w_b[0], est.p_w_b[k], atol=1e-9)
