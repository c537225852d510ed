"""Per-frame errors and summaries of ``vislog report`` against hand computations."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from vislog.errors import InputError, UsageError
from vislog.evaluation import PoseSeries, evaluate, frame_errors, summarize
from vislog.evaluation.metrics import (
    ALL_METRICS,
    METRICS,
    check_gates,
    errors_by_height,
    gate_names,
    gate_value,
    parse_gates,
    wrap_angle_rad,
)
from vislog.geometry.frames import R_B_C_DOWN, R_B_C_PAPER
from vislog.geometry.so3 import exp_so3, matrix_from_euler_zyx, quat_wxyz_from_matrix, rot_x

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _series(t, p, q=None, **kw) -> PoseSeries:
    p = np.asarray(p, dtype=float)
    q = np.tile(IDENTITY, (len(p), 1)) if q is None else np.asarray(q, dtype=float)
    return PoseSeries(t_s=np.asarray(t, dtype=float), p_w_b=p, q_w_b=q, **kw)


def _four_pose_case():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    p_true = np.array([[0.0, 0, -5], [1.0, 0, -5], [2.0, 0, -4], [3.0, 0, -3]])
    offsets = np.array([[0.1, 0, 0], [0, 0.2, 0], [0, 0, -0.3], [0.3, 0.4, 0]])
    return t, p_true, offsets


def test_position_statistics_equal_hand_computation() -> None:
    t, p_true, offsets = _four_pose_case()
    rep = evaluate(_series(t, p_true + offsets), _series(t, p_true))
    s = rep.summary
    # ||offset|| = 0.1, 0.2, 0.3, 0.5 by construction.
    err = np.array([0.1, 0.2, 0.3, 0.5])
    assert s["pos_err_m"]["n"] == 4
    assert s["pos_err_m"]["rmse"] == pytest.approx(np.sqrt((0.01 + 0.04 + 0.09 + 0.25) / 4))
    assert s["pos_err_m"]["mean"] == pytest.approx(0.275)
    assert s["pos_err_m"]["median"] == pytest.approx(0.25)
    # Linear-interpolation percentile: rank 0.95 * 3 = 2.85 -> 0.3 + 0.85 * 0.2.
    assert s["pos_err_m"]["p95"] == pytest.approx(0.47)
    assert s["pos_err_m"]["std"] == pytest.approx(np.sqrt(np.mean((err - 0.275) ** 2)))
    assert s["pos_err_m"]["min"] == pytest.approx(0.1)
    assert s["pos_err_m"]["max"] == pytest.approx(0.5)
    assert s["horiz_err_m"]["max"] == pytest.approx(0.5)
    assert s["horiz_err_m"]["min"] == pytest.approx(0.0)
    assert s["vert_err_m"]["rmse"] == pytest.approx(0.3 / 2.0)
    assert s["z_err_m"]["mean"] == pytest.approx(-0.3 / 4.0)  # signed
    assert s["x_err_m"]["mean"] == pytest.approx(0.1)
    np.testing.assert_allclose(rep.errors["err_x_m"], offsets[:, 0], atol=1e-12)
    np.testing.assert_allclose(rep.errors["err_horiz_m"], [0.1, 0.2, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(rep.errors["height_m"], [5, 5, 4, 3])
    np.testing.assert_allclose(rep.errors["err_pct_height"], 100 * err / [5, 5, 4, 3])
    assert s["att_err_deg"]["max"] == pytest.approx(0.0, abs=1e-9)


def test_known_rotation_errors_are_the_geodesic_angle() -> None:
    rng = np.random.default_rng(3)
    angles_deg = np.array([0.5, 5.0, 30.0, 90.0, 170.0])
    axes = rng.normal(size=(5, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R_true = exp_so3(rng.normal(scale=0.5, size=(5, 3)))
    # Right-perturbation in the body frame: R_est = R_true exp(theta a); angle(R_true^T R_est) = theta.
    R_est = R_true @ exp_so3(axes * np.radians(angles_deg)[:, None])
    p = np.zeros((5, 3)) - [0, 0, 3]
    est = _series(np.arange(5.0), p, quat_wxyz_from_matrix(R_est))
    tru = _series(np.arange(5.0), p, quat_wxyz_from_matrix(R_true))
    errs = frame_errors(est, tru)
    np.testing.assert_allclose(errs["err_att_deg"], angles_deg, atol=1e-7)


def test_yaw_difference_wraps_to_plus_minus_180() -> None:
    yaw_true = np.radians([179.0, -170.0, 10.0, 90.0])
    yaw_est = np.radians([-179.0, 170.0, -10.0, -90.0])
    expected = np.array([2.0, -20.0, -20.0, 180.0])  # +180 is the wrapped image of -180
    q_t = quat_wxyz_from_matrix(matrix_from_euler_zyx(0.0, 0.0, yaw_true))
    q_e = quat_wxyz_from_matrix(matrix_from_euler_zyx(0.0, 0.0, yaw_est))
    p = np.tile([0.0, 0.0, -2.0], (4, 1))
    errs = frame_errors(_series(np.arange(4.0), p, q_e), _series(np.arange(4.0), p, q_t))
    np.testing.assert_allclose(errs["err_yaw_deg"], expected, atol=1e-9)
    np.testing.assert_allclose(errs["err_att_deg"], np.abs(expected), atol=1e-7)
    np.testing.assert_allclose(errs["err_roll_deg"], 0.0, atol=1e-9)
    np.testing.assert_allclose(
        wrap_angle_rad(np.radians([190.0, -190.0, 540.0])), np.radians([-170.0, 170.0, 180.0])
    )


def test_velocity_errors() -> None:
    v_t = np.array([[1.0, 0, 0], [1.0, 0, 0], [0.0, 3, 4], [0.05, 0, 0]])
    v_e = np.array([[0.0, 1, 0], [2.0, 0, 0], [0.0, 3, 4], [0.0, 0.05, 0]])
    w_t = np.array([[0.1, 0, 0], [0.0, 0, 0], [0.0, 0, 0.5], [0.0, 0, 0]])
    w_e = np.array([[0.1, 0, 0], [0.0, 0.3, 0.4], [0.0, 0, 0.2], [0.0, 0, 0]])
    p = np.tile([0.0, 0.0, -2.0], (4, 1))
    errs = frame_errors(
        _series(np.arange(4.0), p, v_b=v_e, omega_b=w_e),
        _series(np.arange(4.0), p, v_b=v_t, omega_b=w_t),
    )
    np.testing.assert_allclose(errs["err_v_mps"], [np.sqrt(2.0), 1.0, 0.0, 0.05 * np.sqrt(2)])
    np.testing.assert_allclose(errs["err_speed_mps"], [0.0, 1.0, 0.0, 0.0], atol=1e-12)
    # The direction of a (nearly) hovering vehicle's velocity is not scored: NaN below 0.1 m/s.
    np.testing.assert_allclose(errs["err_vdir_deg"], [90.0, 0.0, 0.0, np.nan], atol=1e-9)
    np.testing.assert_allclose(errs["err_w_radps"], [0.0, 0.5, 0.3, 0.0])
    np.testing.assert_allclose(errs["err_wz_radps"], [0.0, 0.4, -0.3, 0.0])


def test_normal_and_distance_against_the_camera_frame_truth() -> None:
    phi = np.radians(12.0)
    q = quat_wxyz_from_matrix(rot_x(phi))[None, :]  # roll phi, level otherwise
    p = np.array([[0.5, -0.2, -4.0]])
    tru = _series([0.0], p, q)
    # Down mount: n_c = R_b_c^T Rx(phi)^T e3 = (sin phi, 0, cos phi); paper mount: (0, sin, cos).
    n_down = np.array([[np.sin(phi), 0.0, np.cos(phi)]])
    est = _series([0.0], p, q, n_c=n_down * 3.0, d_m=np.array([4.5]))  # n need not be unit
    e_down = frame_errors(est, tru, R_b_c=R_B_C_DOWN)
    e_paper = frame_errors(est, tru, R_b_c=R_B_C_PAPER)
    assert e_down["err_normal_deg"][0] == pytest.approx(0.0, abs=1e-6)
    # The paper-mount truth normal is (0, s, c): the angle between them is acos(c^2).
    assert e_paper["err_normal_deg"][0] == pytest.approx(np.degrees(np.arccos(np.cos(phi) ** 2)))
    assert e_down["err_d_m"][0] == pytest.approx(0.5)  # d_true = -z = 4
    # A camera 0.3 m below the body origin (body z down; level roll changes it by cos phi).
    e_off = frame_errors(est, tru, p_b_c=(0.0, 0.0, 0.3))
    assert e_off["err_d_m"][0] == pytest.approx(4.5 - (4.0 - 0.3 * np.cos(phi)))


def test_failed_frames_are_excluded_and_counted() -> None:
    t = np.arange(6) * 0.1
    p = np.column_stack([t, 0 * t, -3 + t])
    pe = p + np.array([0.1, 0.0, 0.0])
    pe[[1, 4]] = np.nan
    qe = np.tile(IDENTITY, (6, 1))
    qe[[1, 4]] = np.nan
    status = np.array(["ok", "too_few_points", "ok", "ok", "degenerate", "ok"])
    rep = evaluate(_series(t, pe, qe, pose_status=status), _series(t, p))
    s = rep.summary
    assert s["pos_err_m"]["n"] == 4
    assert s["pos_err_m"]["rmse"] == pytest.approx(0.1)
    assert s["frames"]["pose_valid"] == 4
    assert s["valid_ratio"] == pytest.approx(4 / 6)
    assert s["statuses"]["pose_status"] == {"ok": 4, "degenerate": 1, "too_few_points": 1}
    assert np.isnan(rep.errors["err_att_deg"][1])
    assert gate_value(s, "pose_fail_ratio") == pytest.approx(2 / 6)


def test_summarize_ignores_nan_and_handles_empty() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=101)
    s = summarize(np.concatenate([x, [np.nan, np.inf]]))
    assert s["n"] == 101
    assert s["rmse"] == pytest.approx(np.sqrt(np.mean(x**2)))
    assert s["p95"] == pytest.approx(np.percentile(x, 95))
    assert s["median"] == pytest.approx(np.median(x))
    assert s["std"] == pytest.approx(np.std(x))
    empty = summarize([np.nan])
    assert empty["n"] == 0
    assert all(np.isnan(empty[k]) for k in ("rmse", "mean", "p95"))


def test_touchdown_first_contact_and_last_sample() -> None:
    t = np.arange(0.0, 3.01, 0.1)
    z = np.minimum(-2.0 + t, 0.0)  # reaches the pad plane at t = 2
    p = np.column_stack([np.ones_like(t), 0 * t, z])
    rep = evaluate(_series(t, p + np.array([0.0, 0.2, 0.0])), _series(t, p))
    td = rep.summary["touchdown"]
    assert td["kind"] == "first_contact"
    assert td["t_truth_s"] == pytest.approx(2.0)
    assert td["err_horiz_m"] == pytest.approx(0.2)
    assert td["err_y_m"] == pytest.approx(0.2)
    p2 = p.copy()
    p2[:, 2] = -5.0
    rep2 = evaluate(_series(t, p2 + np.array([0.3, 0.0, 0.0])), _series(t, p2))
    assert rep2.summary["touchdown"]["kind"] == "last_sample"
    assert rep2.summary["touchdown"]["t_truth_s"] == pytest.approx(3.0)
    assert gate_value(rep2.summary, "touchdown_horiz_m") == pytest.approx(0.3)


def test_errors_by_height_bins() -> None:
    h = np.array([1.0, 1.5, 4.0, 5.0])
    e = np.array([0.1, 0.3, 1.0, 2.0])
    cols = {"err_3d_m": e, "err_horiz_m": e, "err_vert_m": 0 * e}
    bins = errors_by_height(h, cols, n_bins=2)  # edges 1, 3, 5
    assert [b["n"] for b in bins] == [2, 2]
    assert bins[0]["pos_rmse_m"] == pytest.approx(np.sqrt((0.01 + 0.09) / 2))
    assert bins[1]["horiz_rmse_m"] == pytest.approx(np.sqrt((1.0 + 4.0) / 2))


def test_no_overlap_names_both_ranges() -> None:
    t = np.arange(5.0)
    p = np.tile([0.0, 0.0, -1.0], (5, 1))
    with pytest.raises(
        InputError, match=r"estimates span 100\.\.104 s.*truth spans 0\.\.4 s.*--t-offset"
    ):
        evaluate(_series(t + 100, p), _series(t, p))


def test_gate_names_parse_and_check() -> None:
    names = gate_names()
    for n in (
        "pos_rmse_m",
        "att_rmse_deg",
        "vel_rmse_mps",
        "angvel_rmse_radps",
        "pos_p95_m",
        "horiz_rmse_m",
        "yaw_max_deg",
        "touchdown_horiz_m",
        "pose_fail_ratio",
    ):
        assert n in names
    assert len(names) == len(set(names)) == 7 * len(ALL_METRICS) + 4
    with pytest.raises(UsageError, match=r"unknown metric 'pos_rms_m'.*pos_rmse_m"):
        parse_gates(["pos_rms_m=1"])
    with pytest.raises(UsageError, match="METRIC=VALUE"):
        parse_gates(["pos_rmse_m"])
    with pytest.raises(UsageError, match="not a number"):
        parse_gates(["pos_rmse_m=abc"])
    t, p_true, offsets = _four_pose_case()
    s = evaluate(_series(t, p_true + offsets), _series(t, p_true)).summary
    rmse = np.sqrt(0.0975)
    breaches = check_gates(s, parse_gates([f"pos_rmse_m={rmse - 1e-3}", "pos_max_m=0.6"]))
    assert len(breaches) == 1 and breaches[0].startswith("pos_rmse_m = ")
    assert check_gates(s, parse_gates([f"pos_rmse_m={rmse + 1e-3}"])) == []
    # A metric without data cannot pass its gate.
    assert check_gates(s, parse_gates(["vel_rmse_mps=10"]))[0].startswith("vel_rmse_mps: no data")


def test_evaluation_core_imports_no_heavy_packages() -> None:
    code = (
        "import sys, vislog.evaluation, vislog.evaluation.metrics;"
        "bad = [m for m in ('cv2','mcap','pandas','matplotlib','typer','pyarrow') if m in sys.modules];"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_docs_list_every_summary_key_and_extra_gate() -> None:
    from pathlib import Path

    from vislog.evaluation.metrics import EXTRA_GATES

    text = (Path(__file__).resolve().parents[2] / "docs" / "report.md").read_text()
    for m in METRICS:
        assert f"`{m.key}`" in text, m.key
    for name in EXTRA_GATES:
        assert f"`{name}`" in text, name


def test_printed_names_of_aligned_and_rpe_metrics_are_gate_aliases() -> None:
    # The report prints <metric key>.<stat> for the aligned and RPE blocks too; --fail-above
    # takes those names (the gate name is <metric>_<stat>_<unit>, docs/report.md).
    from vislog.evaluation.metrics import canonical_gate

    assert canonical_gate("pos_se3_err_m.rmse") == "pos_se3_rmse_m"
    assert canonical_gate("rpe_trans_err_m.max") == "rpe_trans_max_m"
    assert canonical_gate("rpe_rot_err_deg.rmse") == "rpe_rot_rmse_deg"
