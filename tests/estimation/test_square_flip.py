"""The mirror pose of one square against OpenCV's second IPPE solution."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from vislog.estimation.discrete import estimate_pose_linear, refine_pose
from vislog.estimation.reprojection import reference_points_3d
from vislog.estimation.square_flip import mirrored_pose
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
