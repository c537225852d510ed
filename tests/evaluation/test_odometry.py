"""Alignment (origin/SE(3)/Sim(3) Umeyama) and relative pose error against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.evaluation import PoseSeries, compare_to_truth
from vislog.evaluation.alignment import align, umeyama
from vislog.evaluation.odometry import odometry_metrics
from vislog.evaluation.rpe import relative_pose_errors, rpe_pairs
from vislog.geometry.so3 import (
    exp_so3,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    rot_z,
)


def _truth(n: int = 60, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random, non-planar trajectory: times, positions (N, 3), rotations (N, 3, 3)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.05
    p = np.column_stack([np.cumsum(rng.normal(0, 0.3, n)), np.sin(t), -5 + 0.1 * t**2])
    R = exp_so3(rng.normal(0, 0.4, (n, 3)))
    return t, p, R


@pytest.mark.parametrize("method", ["se3", "sim3"])
def test_known_transform_is_recovered_exactly(method: str) -> None:
    _t, p, R = _truth()
    G = exp_so3(np.array([0.3, -0.5, 1.2]))
    s = 2.5 if method == "sim3" else 1.0
    g = np.array([4.0, -1.0, 7.0])
    # The estimate lives in a frame where the truth is x = s G x_est + g.
    p_est = ((p - g) @ G) / s
    R_est = np.einsum("ji,njk->nik", G, R)
    al = align(method, p_est, R_est, p, R)
    np.testing.assert_allclose(al.R, G, atol=1e-10)
    np.testing.assert_allclose(al.t, g, atol=1e-9)
    assert al.s == pytest.approx(s, rel=1e-12)
    pa, Ra = al.apply(p_est, R_est)
    np.testing.assert_allclose(pa, p, atol=1e-9)
    np.testing.assert_allclose(Ra, R, atol=1e-10)


def test_umeyama_least_squares_and_no_reflection() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 3))
    y = -x + rng.normal(0, 0.01, x.shape)  # a point reflection is det -1: not a rotation
    R, tr, _ = umeyama(x, y, with_scale=False)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    # Optimality: a small perturbation of (R, t) never lowers the cost.
    cost = np.sum((x @ R.T + tr - y) ** 2)
    for k in range(20):
        dR = exp_so3(rng.normal(0, 1e-3, 3))
        assert np.sum((x @ (dR @ R).T + tr + rng.normal(0, 1e-3, 3) - y) ** 2) >= cost, k


def test_origin_alignment_puts_first_pose_on_truth() -> None:
    _t, p, R = _truth()
    G, g = rot_z(0.7), np.array([1.0, 2.0, 0.0])
    p_est = p @ G.T + g
    R_est = np.einsum("ij,njk->nik", G, R)
    p_est[1:] += 0.01  # the later poses do not matter
    al = align("origin", p_est, R_est, p, R)
    pa, Ra = al.apply(p_est, R_est)
    np.testing.assert_allclose(pa[0], p[0], atol=1e-12)
    np.testing.assert_allclose(Ra[0], R[0], atol=1e-12)
    np.testing.assert_allclose(al.R, G.T, atol=1e-12)


def test_rpe_pairs_like_evo() -> None:
    t = np.arange(10) * 0.1
    np.testing.assert_array_equal(rpe_pairs(t, 3, "frames"), [[0, 3], [3, 6], [6, 9]])
    np.testing.assert_array_equal(rpe_pairs(t, 4, "frames", all_pairs=True)[:, 1], range(4, 10))
    np.testing.assert_array_equal(rpe_pairs(t, 0.25, "s"), [[0, 3], [3, 6], [6, 9]])
    t2 = np.array([0.0, 0.1, 0.35, 0.4, 0.9])
    np.testing.assert_array_equal(rpe_pairs(t2, 0.3, "s"), [[0, 2], [2, 4]])


def test_rpe_of_constant_drift_matches_closed_form() -> None:
    """Closed forms of constant drifts, the truth yawing at a rate ``a`` per frame.

    Position drift ``d`` per frame in ``w`` (attitude exact): ``t(E_ij) = R_jᵀ Δ d`` so the
    translation RPE is ``Δ‖d‖`` and the rotation RPE 0, with ``Δ = j − i`` frames. Yaw drift
    ``w`` per frame, body at rest: ``R(E_ij) = Rz(Δ w)``, rotation RPE ``Δ w``, translation 0.
    """
    n, a, w = 50, 0.05, np.radians(0.4)
    d = np.array([0.02, -0.01, 0.005])
    k = np.arange(n)
    p = np.column_stack([np.cos(0.1 * k), np.sin(0.1 * k), -3 + 0.02 * k])
    R = rot_z(a * k)
    for delta in (1, 4, 7):
        pairs = rpe_pairs(k * 0.02, delta, "frames")
        assert pairs.shape[0] == (n - 1) // delta
        rel = relative_pose_errors(p + k[:, None] * d, R, p, R, pairs)
        np.testing.assert_allclose(rel.trans_m, delta * np.linalg.norm(d), rtol=1e-12)
        np.testing.assert_allclose(rel.rot_deg, 0.0, atol=1e-6)
        p0 = np.broadcast_to(p[0], p.shape)
        rel = relative_pose_errors(p0, R @ rot_z(w * k), p0, R, pairs)
        np.testing.assert_allclose(rel.rot_deg, np.degrees(delta * w), rtol=1e-9)
        np.testing.assert_allclose(rel.trans_m, 0.0, atol=1e-12)
    rel = relative_pose_errors(p + k[:, None] * d, R, p, R, rpe_pairs(k * 0.02, 0.1, "s"))
    assert rel.trans_m.size == (n - 1) // 5
    np.testing.assert_allclose(rel.trans_m, 5 * np.linalg.norm(d), rtol=1e-12)


def test_rpe_is_evo_definition() -> None:
    """E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j) with 4x4 matrices, written out independently."""
    t, p, R = _truth(20)
    rng = np.random.default_rng(1)
    p_est = p + rng.normal(0, 0.1, p.shape)
    R_est = R @ exp_so3(rng.normal(0, 0.05, (len(t), 3)))

    def se3(Rk: np.ndarray, pk: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = Rk, pk
        return T

    pairs = rpe_pairs(t, 2, "frames")
    rel = relative_pose_errors(p_est, R_est, p, R, pairs)
    for (i, j), tr, rot in zip(pairs, rel.trans_m, rel.rot_deg, strict=True):
        Q = np.linalg.inv(se3(R[i], p[i])) @ se3(R[j], p[j])
        P = np.linalg.inv(se3(R_est[i], p_est[i])) @ se3(R_est[j], p_est[j])
        E = np.linalg.inv(Q) @ P
        assert tr == pytest.approx(np.linalg.norm(E[:3, 3]), rel=1e-10)
        c = np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)
        assert rot == pytest.approx(np.degrees(np.arccos(c)), abs=1e-6)


def test_report_summary_side_by_side() -> None:
    t, p, R = _truth()
    G, g = rot_z(0.2), np.array([0.5, -0.3, 0.1])
    p_est, R_est = p @ G.T + g, np.einsum("ij,njk->nik", G, R)
    q_est = quat_wxyz_from_matrix(R_est)
    tru = PoseSeries(t_s=t, p_w_b=p, q_w_b=quat_wxyz_from_matrix(R))
    est = PoseSeries(t_s=t, p_w_b=p_est, q_w_b=q_est)
    rep = compare_to_truth(est, tru)
    assert rep.summary["pos_err_m"]["rmse"] > 0.1
    odo = odometry_metrics(rep, align_method="se3", rpe_delta=1)
    assert odo.summary["pos_se3_err_m"]["rmse"] < 1e-9
    assert odo.summary["att_se3_err_deg"]["max"] < 1e-5
    # A rigid transform leaves relative motions unchanged: RPE zero.
    assert odo.summary["rpe_trans_err_m"]["max"] < 1e-9
    assert odo.summary["rpe"]["n_pairs"] == len(t) - 1
    assert np.allclose(matrix_from_quat_wxyz(q_est), R_est)
    assert np.all(odo.columns["err_3d_se3_m"] < 1e-9)


def test_collinear_positions_are_flagged() -> None:
    """On a straight line the rotation about it is free: the alignment says it is ill-posed."""
    k = np.arange(30.0)
    p = np.column_stack([0.1 * k, 0.05 * k, -5 + 0.2 * k])
    R = np.broadcast_to(np.eye(3), (30, 3, 3))
    assert not align("se3", p + 1.0, R, p, R).well_posed
    _t, p2, R2 = _truth()
    assert align("se3", p2, R2, p2, R2).well_posed
