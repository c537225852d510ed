"""Time association of estimates with truth: nearest within a tolerance, interpolation, offset."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.evaluation import PoseSeries, associate, evaluate, truth_at
from vislog.geometry.so3 import exp_so3, log_so3, matrix_from_quat_wxyz, quat_wxyz_from_matrix


def test_nearest_within_tolerance() -> None:
    t_truth = np.arange(11) * 0.1
    t_est = np.array([0.004, 0.05, 0.209, 0.3111, 0.6, 1.5])
    a = associate(t_est, t_truth, method="nearest", t_max_diff_s=0.01)
    # 0.05 is 0.05 from its neighbours, 0.3111 is 0.0111 away, 1.5 is outside: unmatched.
    np.testing.assert_array_equal(a.idx_est, [0, 2, 4])
    np.testing.assert_array_equal(a.idx_lo, [0, 2, 6])
    np.testing.assert_array_equal(a.idx_hi, a.idx_lo)
    np.testing.assert_allclose(a.dt_s, [0.004, 0.009, 0.0], atol=1e-12)
    np.testing.assert_allclose(a.t_match_s, t_truth[[0, 2, 6]])
    assert (a.n_est, a.n_truth, a.n_matched) == (6, 11, 3)


def test_nearest_tie_goes_to_the_earlier_sample_and_indices_refer_to_unsorted_truth() -> None:
    t_truth = np.array([0.2, 0.0, 0.1])  # unsorted on purpose
    a = associate([0.05, 0.15], t_truth, method="nearest", t_max_diff_s=0.05)
    np.testing.assert_array_equal(a.idx_lo, [1, 2])  # t=0.0 is index 1, t=0.1 is index 2


def test_nearest_matches_brute_force() -> None:
    rng = np.random.default_rng(7)
    t_truth = np.sort(rng.uniform(0, 10, 300))
    t_est = rng.uniform(-1, 11, 500)
    tol = 0.02
    a = associate(t_est, t_truth, method="nearest", t_max_diff_s=tol)
    d = np.abs(t_est[:, None] - t_truth[None, :])
    best = np.argmin(d, axis=1)
    ok = d[np.arange(500), best] <= tol
    np.testing.assert_array_equal(a.idx_est, np.flatnonzero(ok))
    np.testing.assert_array_equal(a.idx_lo, best[ok])


def test_time_offset_is_added_to_the_estimates() -> None:
    t_truth = np.arange(0.0, 5.0, 0.01)
    t_est = t_truth[::3] - 100.0
    assert associate(t_est, t_truth).n_matched == 0
    a = associate(t_est, t_truth, t_offset_s=100.0)
    assert a.n_matched == t_est.size
    np.testing.assert_array_equal(a.idx_lo, np.arange(0, t_truth.size, 3))
    np.testing.assert_allclose(a.dt_s, 0.0, atol=1e-9)


def test_interpolation_positions_linear_and_slerp_closed_form() -> None:
    rng = np.random.default_rng(11)
    t_truth = np.array([0.0, 1.0, 3.0])
    R = exp_so3(rng.normal(scale=0.8, size=(3, 3)))
    p = rng.normal(size=(3, 3))
    v = rng.normal(size=(3, 3))
    truth = PoseSeries(t_s=t_truth, p_w_b=p, q_w_b=quat_wxyz_from_matrix(R), v_b=v)
    t_est = np.array([0.25, 1.0, 2.5, 3.5, -0.1])
    a = associate(t_est, t_truth, method="interp")
    np.testing.assert_array_equal(a.idx_est, [0, 1, 2])  # 3.5 and -0.1 are outside the span
    tr = truth_at(truth, a)
    # Linear: p(t) = p_k + (t - t_k) / (t_{k+1} - t_k) (p_{k+1} - p_k).
    np.testing.assert_allclose(tr.p_w_b[0], p[0] + 0.25 * (p[1] - p[0]))
    np.testing.assert_allclose(tr.p_w_b[2], p[1] + 0.75 * (p[2] - p[1]))
    np.testing.assert_allclose(tr.v_b[2], v[1] + 0.75 * (v[2] - v[1]))
    # SLERP closed form: R(s) = R_k exp(s log(R_k^T R_{k+1})).
    R0 = R[0] @ exp_so3(0.25 * log_so3(R[0].T @ R[1]))
    R2 = R[1] @ exp_so3(0.75 * log_so3(R[1].T @ R[2]))
    got = matrix_from_quat_wxyz(tr.q_w_b)
    np.testing.assert_allclose(got[0], R0, atol=1e-10)
    np.testing.assert_allclose(got[1], R[1], atol=1e-10)
    np.testing.assert_allclose(got[2], R2, atol=1e-10)
    np.testing.assert_allclose(tr.t_s, [0.25, 1.0, 2.5])


def test_interp_versus_nearest_on_a_linear_motion() -> None:
    # Truth at 10 Hz moving at 1 m/s; estimates exactly on the line at 33 Hz.
    t_truth = np.arange(0.0, 2.01, 0.1)
    truth = PoseSeries(
        t_s=t_truth,
        p_w_b=np.column_stack([t_truth, 0 * t_truth, -2 + 0 * t_truth]),
        q_w_b=np.tile([1.0, 0, 0, 0], (t_truth.size, 1)),
    )
    t_est = np.arange(0.0, 2.0, 1 / 33)
    est = PoseSeries(
        t_s=t_est,
        p_w_b=np.column_stack([t_est, 0 * t_est, -2 + 0 * t_est]),
        q_w_b=np.tile([1.0, 0, 0, 0], (t_est.size, 1)),
    )
    interp = evaluate(est, truth, method="interp").summary
    assert interp["pos_err_m"]["max"] == pytest.approx(0.0, abs=1e-12)
    assert interp["association"]["n_matched"] == t_est.size
    near = evaluate(est, truth, method="nearest", t_max_diff_s=0.05).summary
    # Nearest sample: the error is the time difference times 1 m/s (at most 0.05 s).
    assert 0.0 < near["pos_err_m"]["max"] <= 0.05 + 1e-12
