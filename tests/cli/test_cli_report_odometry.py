"""``vislog report --align / --rpe``, several estimate files, and ``--frame enu`` plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from _cli import CliRunner, app_with

from vislog.cli.report import register
from vislog.evaluation import PoseSeries, compare_to_truth
from vislog.geometry.so3 import (
    euler_zyx_from_matrix,
    matrix_from_euler_zyx,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    rot_z,
)
from vislog.viz.enu import enu_errors, to_enu
from vislog.viz.plots import figure_errors_time, figure_states, figure_trajectory


def _app() -> typer.Typer:
    return app_with(register)


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), ["report", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


def _tum(path: Path, t: np.ndarray, p: np.ndarray, q_wxyz: np.ndarray) -> None:
    """TUM rows ``t x y z qx qy qz qw``, written with numpy (independent of vislog)."""
    rows = np.column_stack([t, p, q_wxyz[:, 1:], q_wxyz[:, :1]])
    np.savetxt(path, rows, fmt="%.12f")


N = 80
T = np.arange(N) * 0.05
P = np.column_stack([3 * np.cos(0.3 * T), 2 * np.sin(0.5 * T), -6 + 0.4 * T])
R = matrix_from_euler_zyx(0.05 * np.sin(T), 0.03 * np.cos(T), 0.2 * T)
G, g = rot_z(0.3), np.array([0.4, -0.2, 0.1])  # a rigid offset of the estimate's frame
D = np.array([0.01, 0.004, -0.002])  # position drift per frame, in w


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("odo")
    _tum(d / "truth.tum", T, P, quat_wxyz_from_matrix(R))
    _tum(d / "rigid.tum", T, P @ G.T + g, quat_wxyz_from_matrix(np.einsum("ij,njk->nik", G, R)))
    _tum(d / "drift.tum", T, P + np.arange(N)[:, None] * D, quat_wxyz_from_matrix(R))
    return d


def test_align_se3_side_by_side_and_gates(case: Path) -> None:
    rc, out, err = _run(
        case / "rigid.tum", "-t", case / "truth.tum", "--align", "se3", "-f", "json"
    )
    assert rc == 0, err
    s = json.loads(out)
    assert s["pos_err_m"]["rmse"] > 0.3  # unaligned: the rigid offset
    assert s["pos_se3_err_m"]["rmse"] < 1e-6 and s["att_se3_err_deg"]["max"] < 1e-4
    np.testing.assert_allclose(s["alignment"]["R"], G.T, atol=1e-6)
    assert s["alignment"]["rotation_deg"] == pytest.approx(np.degrees(0.3), abs=1e-5)
    rc, out, _ = _run(case / "rigid.tum", "-t", case / "truth.tum", "--align", "se3")
    assert "se3 rmse" in out and "pos_se3_err_m" in out and "alignment se3" in out
    rc, out, _ = _run(case / "rigid.tum", "-t", case / "truth.tum", "--align", "sim3", "-f", "csv")
    assert rc == 0 and "\npos_sim3_err_m,m,80," in out
    gate = ("--fail-above", "pos_se3_rmse_m=0.001")
    assert _run(case / "rigid.tum", "-t", case / "truth.tum", "--align", "se3", *gate)[0] == 0
    rc, _, err = _run(
        case / "rigid.tum", "-t", case / "truth.tum", "--fail-above", "pos_rmse_m=0.1"
    )
    assert rc == 4 and "pos_rmse_m" in err
    rc, _, err = _run(case / "rigid.tum", "-t", case / "truth.tum", *gate)
    assert rc == 2 and "needs --align se3" in err
    rc, _, err = _run(case / "rigid.tum", "-t", case / "truth.tum", "--align", "affine")
    assert rc == 2 and "--align" in err and "Traceback" not in err


def test_align_origin_zeroes_the_first_error(case: Path, tmp_path: Path) -> None:
    rc, _, err = _run(
        case / "rigid.tum",
        "-t",
        case / "truth.tum",
        "--align",
        "origin",
        "-o",
        tmp_path,
        "--no-plots",
    )
    assert rc == 0, err
    e = pd.read_csv(tmp_path / "errors.csv")
    assert e["err_3d_origin_m"].iloc[0] < 1e-9  # the first pose is put on the truth
    assert np.all(e["err_3d_origin_m"] < 1e-6)  # and a rigid offset is removed entirely


def test_rpe_closed_form_frames_and_seconds(case: Path, tmp_path: Path) -> None:
    rc, out, err = _run(case / "drift.tum", "-t", case / "truth.tum", "--rpe", "-f", "json")
    assert rc == 0, err
    s = json.loads(out)
    assert s["rpe"]["n_pairs"] == N - 1
    assert s["rpe_trans_err_m"]["min"] == pytest.approx(np.linalg.norm(D), rel=1e-6)
    assert s["rpe_trans_err_m"]["max"] == pytest.approx(np.linalg.norm(D), rel=1e-6)
    assert s["rpe_rot_err_deg"]["max"] < 1e-4
    args = ("--rpe-delta", "0.5", "--rpe-unit", "s", "-o", tmp_path, "--no-plots", "-f", "json")
    rc, out, err = _run(case / "drift.tum", "-t", case / "truth.tum", *args)
    assert rc == 0, err
    s = json.loads(out)
    assert s["rpe"]["n_pairs"] == (N - 1) // 10
    assert s["rpe_trans_err_m"]["rmse"] == pytest.approx(10 * np.linalg.norm(D), rel=1e-6)
    rpe = pd.read_csv(tmp_path / "rpe.csv")
    np.testing.assert_allclose(rpe["t_end_s"] - rpe["t_s"], 0.5, atol=1e-6)
    rc, _, err = _run(case / "drift.tum", "-t", case / "truth.tum", "--rpe-delta", "1.5")
    assert rc == 2 and "whole number" in err


def test_several_estimates_one_table(case: Path, tmp_path: Path) -> None:
    files = (case / "rigid.tum", case / "drift.tum")
    args = ("--align", "se3", "--rpe", "-o", tmp_path, "--tum", tmp_path / "evo")
    rc, out, err = _run(*files, "-t", case / "truth.tum", *args)
    assert rc == 0, err
    for lab in ("rigid", "drift"):
        assert len(np.loadtxt(tmp_path / "evo" / lab / "estimate.tum")) == N
    lines = out.splitlines()
    assert sum(line.startswith(("rigid ", "drift ")) for line in lines) == 2
    table = pd.read_csv(tmp_path / "comparison.csv")
    assert list(table["label"]) == ["rigid", "drift"]
    for lab, f in zip(("rigid", "drift"), files, strict=True):
        single = json.loads(_run(f, "-t", case / "truth.tum", "--align", "se3", "-f", "json")[1])
        row = table[table["label"] == lab].iloc[0]
        assert row["pos_rmse_m"] == pytest.approx(single["pos_err_m"]["rmse"], rel=1e-12)
        assert row["pos_se3_rmse_m"] == pytest.approx(single["pos_se3_err_m"]["rmse"], abs=1e-12)
        assert (tmp_path / lab / "errors.csv").is_file()
        assert (tmp_path / lab / "rpe.csv").is_file()
    assert (tmp_path / "comparison.png").stat().st_size > 1000
    multi = json.loads((tmp_path / "summary.json").read_text())
    assert multi["labels"] == ["rigid", "drift"] and len(multi["estimates"]) == 2
    # Unaligned RMSEs in closed form: drift sqrt(mean k^2) |D|; rigid from the transform.
    drift_rmse = np.sqrt(np.mean(np.arange(N) ** 2.0)) * np.linalg.norm(D)
    rigid_rmse = np.sqrt(np.mean(np.sum((P @ G.T + g - P) ** 2, axis=1)))
    thr = 1.01 * drift_rmse
    assert rigid_rmse > thr
    rc, _, err = _run(*files, "-t", case / "truth.tum", "--fail-above", f"pos_rmse_m={thr}")
    assert rc == 4 and "rigid: pos_rmse_m" in err and "drift:" not in err


def test_enu_plots_show_converted_data(case: Path, tmp_path: Path) -> None:
    q = quat_wxyz_from_matrix(R)
    tru = PoseSeries(t_s=T, p_w_b=P, q_w_b=q)
    est = PoseSeries(t_s=T, p_w_b=P + 0.1, q_w_b=q)
    enu_t = to_enu(tru)
    # Independent closed forms: east = y, north = x, up = -z; yaw_enu = 90 deg - yaw_ned.
    np.testing.assert_allclose(enu_t.p_w_b, np.column_stack([P[:, 1], P[:, 0], -P[:, 2]]))
    eul = euler_zyx_from_matrix(R)
    eul_enu = euler_zyx_from_matrix(matrix_from_quat_wxyz(enu_t.q_w_b))
    np.testing.assert_allclose(eul_enu[:, 0], eul[:, 0], atol=1e-9)
    np.testing.assert_allclose(eul_enu[:, 1], -eul[:, 1], atol=1e-9)
    d_yaw = np.angle(np.exp(1j * (eul_enu[:, 2] - (np.pi / 2 - eul[:, 2]))))
    np.testing.assert_allclose(d_yaw, 0.0, atol=1e-9)

    axes = figure_states(enu_t, to_enu(est), frame="enu").axes
    assert [a.get_ylabel() for a in axes[:3]] == ["x (east) [m]", "y (north) [m]", "z (up) [m]"]
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), P[:, 1])
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), -P[:, 2])
    np.testing.assert_allclose(axes[2].lines[1].get_ydata(), -(P[:, 2] + 0.1))
    top = figure_trajectory(tru, est, frame="enu").axes[0]
    assert top.get_xlabel() == "x (east) [m]"
    np.testing.assert_allclose(top.lines[0].get_xdata(), P[:, 1])

    errors = compare_to_truth(est, tru).errors
    ax = figure_errors_time(enu_errors(errors), frame="enu").axes[0]
    assert [ln.get_label() for ln in ax.lines[:3]] == ["x (east)", "y (north)", "z (up)"]
    np.testing.assert_allclose(ax.lines[2].get_ydata(), -0.1)  # up error = -(down error)
    rc, _, err = _run(
        case / "drift.tum", "-t", case / "truth.tum", "-o", tmp_path, "--frame", "enu"
    )
    assert rc == 0 and (tmp_path / "states.png").is_file(), err
    rc, _, err = _run(case / "drift.tum", "-t", case / "truth.tum", "--frame", "ecef")
    assert rc == 2 and "--frame" in err
