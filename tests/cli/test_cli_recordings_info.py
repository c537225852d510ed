"""`vislog info`, `vislog export` and `vislog report --truth` on flight recordings.

The recordings are written at test time by independent writers (``rosbags``: rosbag2 MCAP and
sqlite3, ROS 1; the Foxglove SDK; the ``mcap`` library) through ``tests/io/_bag_fixtures.py``.
The truth is a known NED/FRD trajectory, written in ENU/FLU (REP-103) as PoseStamped, Odometry
or ``/tf`` transforms at epoch stamps (~1.7e18 ns); the estimates are that trajectory with
known errors added, written by vislog's own estimate-table writer.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _cli import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from _bag_fixtures import (
    WRITERS,
    flight_messages,
    write_rosbag2,
)

from vislog.cli.main import app
from vislog.data import Trajectory
from vislog.geometry.so3 import (
    exp_so3,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
)

runner = CliRunner()
T0_NS = 1_700_000_000_123_456_789  # an epoch stamp: float64 seconds resolve ~0.24 us here
PERIOD_NS = 33_333_333
N = 30


def _truth(rng: np.random.Generator, n: int = N) -> Trajectory:
    """A descent in the pad frame (NED/FRD) with body twists, at epoch stamps."""
    t_ns = T0_NS + PERIOD_NS * np.arange(n, dtype=np.int64) + rng.integers(0, 1000, n)
    s = np.linspace(0.0, 1.0, n)
    p = np.column_stack([2.0 - 1.5 * s, -1.0 + 0.8 * s, -6.0 + 5.0 * s])
    R = [exp_so3(np.array([0.1 * np.sin(3 * x), -0.05 + 0.1 * x, 0.4 + 0.6 * x])) for x in s]
    q = np.array([quat_wxyz_from_matrix(r) for r in R])
    v = np.column_stack([0.3 + 0.1 * s, -0.2 * s, 1.0 - 0.3 * s])
    w = np.column_stack([0.02 * np.cos(s), -0.01 + 0.0 * s, 0.05 * s])
    return Trajectory(t_ns=t_ns, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)


def _estimates_csv(path: Path, truth: Trajectory, rng: np.random.Generator) -> dict[str, Any]:
    """truth + known errors, written by vislog's estimate-table writer; returns the errors."""
    from vislog.estimation.pipeline import DIAGNOSTICS, FrameEstimates
    from vislog.geometry.so3 import euler_zyx_from_matrix
    from vislog.io.tables import write_table

    n = len(truth)
    dp = rng.normal(0.0, 0.05, (n, 3))
    dtheta = rng.normal(0.0, 0.01, (n, 3))  # body-frame rotation error, rad
    dv = rng.normal(0.0, 0.02, (n, 3))
    R_true = matrix_from_quat_wxyz(truth.q_w_b)
    R_est = np.array([r @ exp_so3(d) for r, d in zip(R_true, dtheta, strict=True)])
    assert truth.v_b is not None and truth.omega_b is not None
    est = FrameEstimates(
        frame=np.arange(n, dtype=np.int64),
        t_ns=truth.t_ns.copy(),
        n_features=np.full(n, 12, dtype=np.int64),
        pose_code=np.zeros(n, dtype=np.int8),
        velocity_code=np.zeros(n, dtype=np.int8),
        p_w_b=truth.p_w_b + dp,
        R_w_b=R_est,
        q_w_b=np.array([quat_wxyz_from_matrix(r) for r in R_est]),
        euler_zyx=np.array([euler_zyx_from_matrix(r) for r in R_est]),
        v_b=truth.v_b + dv,
        omega_b=truth.omega_b.copy(),
        d_m=np.full(n, np.nan),
        n_c=np.full((n, 3), np.nan),
        diagnostics={k: np.full(n, np.nan) for k in DIAGNOSTICS[1:]},
    )
    cols = est.columns()
    golden = Path(__file__).resolve().parents[1] / "golden" / "estimate_columns.txt"
    assert list(cols) == golden.read_text().split()
    write_table(path, cols, "csv")
    return {"dp": dp, "dtheta": dtheta, "dv": dv}


def _truth_csv(path: Path, truth: Trajectory) -> None:
    from vislog.cli.export import trajectory_columns
    from vislog.io.tables import write_table

    write_table(path, trajectory_columns(truth), "csv")


def _images(truth: Trajectory) -> list[tuple[int, bytes]]:
    return [(int(t), bytes([k % 256]) * 64) for k, t in enumerate(truth.t_ns)]


def _bag(tmp_path: Path, container: str, truth: Trajectory, kind: str) -> Path:
    topic = "/tf" if kind == "tf" else ("/mocap/odom" if kind == "odometry" else "/mocap/pose")
    msgs = flight_messages(_images(truth), truth=truth, truth_kind=kind, truth_topic=topic)
    return WRITERS[container](tmp_path, msgs)


def _report(est: Path, truth: Path, out: Path, *extra: str) -> tuple[dict[str, Any], Any]:
    from vislog.io.tables import read_table

    res = runner.invoke(
        app,
        [
            "report",
            str(est),
            "--truth",
            str(truth),
            "-f",
            "json",
            "-o",
            str(out),
            "--no-plots",
            *extra,
        ],
    )
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), read_table(out / "errors.csv")


METRIC_KEYS = ("pos_err_m", "x_err_m", "y_err_m", "z_err_m", "att_err_deg", "yaw_err_deg")


@pytest.mark.parametrize(
    ("container", "kind", "flags"),
    [
        ("rosbag2-mcap", "pose", []),
        ("rosbag2-sqlite3", "odometry", []),
        ("ros1", "tf", ["--truth-frame", "base_link"]),
        ("rosbag2-mcap", "tf", ["--truth-topic", "/tf", "--truth-frame", "base_link"]),
        ("foxglove-protobuf", "pose", []),
    ],
)
def test_report_truth_from_a_bag_equals_the_ned_truth_file(
    tmp_path: Path, container: str, kind: str, flags: list[str]
) -> None:
    rng = np.random.default_rng(11)
    truth = _truth(rng)
    est = tmp_path / "est.csv"
    added = _estimates_csv(est, truth, rng)
    _truth_csv(tmp_path / "truth.csv", truth)
    bag = _bag(tmp_path, container, truth, kind)
    from_csv, _ = _report(est, tmp_path / "truth.csv", tmp_path / "r_csv")
    res = runner.invoke(app, ["report", str(est), "--truth", str(bag), "-f", "json", *flags])
    assert res.exit_code == 0, res.output
    assert "ENU" in res.stderr  # the conversion is announced
    from_bag, errs_bag = _report(est, bag, tmp_path / "r_bag", *flags)
    a = from_bag["association"]
    assert a["n_matched"] == N and a["n_truth"] == N
    assert a["dt_max_s"] == 0.0  # exact on the ns stamps
    keys = METRIC_KEYS + (("vel_err_mps", "angvel_err_radps") if kind == "odometry" else ())
    for key in keys:
        for stat in ("n", "rmse", "mean", "max"):
            assert from_bag[key][stat] == pytest.approx(from_csv[key][stat], rel=1e-9, abs=1e-12)
    # The errors are the ones added (ENU -> NED conversion round trip: ~1e-15).
    np.testing.assert_allclose(errs_bag["err_x_m"], added["dp"][:, 0], atol=1e-9)
    np.testing.assert_allclose(errs_bag["err_y_m"], added["dp"][:, 1], atol=1e-9)
    np.testing.assert_allclose(errs_bag["err_z_m"], added["dp"][:, 2], atol=1e-9)
    np.testing.assert_allclose(
        errs_bag["err_att_deg"], np.degrees(np.linalg.norm(added["dtheta"], axis=1)), atol=1e-7
    )
    if kind == "odometry":  # Odometry carries the twist (FLU -> FRD)
        np.testing.assert_allclose(errs_bag["err_vx_mps"], added["dv"][:, 0], atol=1e-9)
        np.testing.assert_allclose(errs_bag["err_vz_mps"], added["dv"][:, 2], atol=1e-9)
        np.testing.assert_allclose(errs_bag["err_wx_radps"], 0.0, atol=1e-12)
    np.testing.assert_array_equal(errs_bag["dt_s"], 0.0)


def test_report_interpolates_exactly_at_epoch_stamps(tmp_path: Path) -> None:
    # Truth sampled between the frames (odd ns offsets), moving linearly at ~1 m/s: interp
    # reproduces the truth at each frame exactly, so the errors are the added ones to ~1e-12 m.
    # On float64 seconds (~0.24 us apart at 1.7e9 s) the interpolation weights would be off by
    # up to ~1e-5 and the errors by up to ~2.4e-7 m; the ns stamps keep them exact.
    rng = np.random.default_rng(12)
    frames = _truth(rng)
    vel = np.array([1.0, -0.5, 0.8])
    t_tr = T0_NS - 7_777_777 + PERIOD_NS * np.arange(N + 1, dtype=np.int64) + 333

    def p_at(t_ns: np.ndarray) -> np.ndarray:
        return np.array([1.0, 2.0, -6.0]) + ((t_ns - T0_NS) * 1e-9)[:, None] * vel

    q = np.tile(frames.q_w_b[:1], (N + 1, 1))
    truth = Trajectory(t_ns=t_tr, p_w_b=p_at(t_tr), q_w_b=q)
    at_frames = Trajectory(t_ns=frames.t_ns, p_w_b=p_at(frames.t_ns), q_w_b=q[:N], v_b=frames.v_b,
                           omega_b=frames.omega_b)  # fmt: skip
    est = tmp_path / "est.csv"
    added = _estimates_csv(est, at_frames, rng)
    msgs = flight_messages(_images(frames), truth=truth, truth_topic="/mocap/pose")
    bag = write_rosbag2(tmp_path / "bag", msgs)
    summary, errs = _report(est, bag, tmp_path / "r", "--sync", "interp")
    assert summary["association"]["n_matched"] == N
    for i, axis in enumerate("xyz"):
        np.testing.assert_allclose(errs[f"err_{axis}_m"], added["dp"][:, i], rtol=0, atol=1e-11)


def test_report_truth_flag_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(13)
    truth = _truth(rng)
    est = tmp_path / "est.csv"
    _estimates_csv(est, truth, rng)
    _truth_csv(tmp_path / "truth.csv", truth)
    res = runner.invoke(
        app, ["report", str(est), "--truth", str(tmp_path / "truth.csv"), "--truth-topic", "/x"]
    )
    assert res.exit_code == 2 and "--truth-topic applies to a recording" in res.stderr
    tf_bag = _bag(tmp_path, "rosbag2-mcap", truth, "tf")
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag)])
    assert res.exit_code == 1
    assert "no truth topic" in res.stderr and "--truth-frame" in res.stderr
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag), "--truth-frame", "nope"])
    assert res.exit_code == 1 and "child frames there: base_link" in res.stderr
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag), "--truth-topic", "/p"])
    assert res.exit_code == 1 and "no truth topic /p" in res.stderr
    assert "Traceback" not in res.stderr
