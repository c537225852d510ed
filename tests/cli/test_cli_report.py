"""``vislog report`` end to end on synthetic estimate/truth files written in the test."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from _cli import CliRunner, app_with

from vislog.cli.report import register
from vislog.geometry.so3 import matrix_from_euler_zyx, quat_wxyz_from_matrix

EST_COLUMNS = [
    "t_s", "frame", "n_features", "pose_status", "velocity_status",
    "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "roll_rad", "pitch_rad", "yaw_rad",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps", "d_m", "nx", "ny", "nz",
]  # fmt: skip
TRUTH_COLUMNS = [
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
]  # fmt: skip


def _app() -> typer.Typer:
    return app_with(register)


def _run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), ["report", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


def _write_case(tmp: Path, *, t_shift: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Truth at 100 Hz along a descent; estimates at 25 Hz on truth samples plus seeded noise."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, 8.0, 0.01), 10)
    p = np.column_stack([2 * np.exp(-t / 3), np.exp(-t / 3), -(5.0 - 0.6 * t)])
    yaw = 0.4 * np.exp(-t / 2)
    q = quat_wxyz_from_matrix(matrix_from_euler_zyx(0.02 * np.sin(t), 0 * t, yaw))
    v = np.column_stack([0.3 * np.cos(t), 0 * t, 0.6 + 0 * t])
    w = np.column_stack([0 * t, 0 * t, 0.1 * np.sin(t)])
    pd.DataFrame(np.column_stack([t, p, q, v, w]), columns=TRUTH_COLUMNS).to_csv(
        tmp / "truth.csv", index=False
    )
    k = np.arange(0, t.size, 4)
    n = k.size
    dp = rng.normal(scale=0.05, size=(n, 3))
    dv = rng.normal(scale=0.1, size=(n, 3))
    fail = np.zeros(n, dtype=bool)
    fail[[5, 40, 41]] = True
    pe = p[k] + dp
    qe = q[k].copy()
    pe[fail] = np.nan
    qe[fail] = np.nan
    est = {
        "t_s": t[k] + t_shift,
        "frame": np.arange(n),
        "n_features": np.full(n, 25),
        "pose_status": np.where(fail, "too_few_points", "ok"),
        "velocity_status": np.full(n, "ok"),
        "x_m": pe[:, 0], "y_m": pe[:, 1], "z_m": pe[:, 2],
        "qw": qe[:, 0], "qx": qe[:, 1], "qy": qe[:, 2], "qz": qe[:, 3],
        "roll_rad": np.zeros(n), "pitch_rad": np.zeros(n), "yaw_rad": np.zeros(n),
        "vx_mps": v[k, 0] + dv[:, 0], "vy_mps": v[k, 1] + dv[:, 1], "vz_mps": v[k, 2] + dv[:, 2],
        "wx_radps": w[k, 0], "wy_radps": w[k, 1], "wz_radps": w[k, 2],
        "d_m": -p[k, 2] + 0.1, "nx": np.zeros(n), "ny": np.zeros(n), "nz": np.ones(n),
        "reproj_rmse_px": rng.uniform(size=n),
    }  # fmt: skip
    pd.DataFrame(est).to_csv(tmp / "est.csv", index=False)
    return {"dp": dp, "dv": dv, "fail": fail}


def test_json_summary_equals_an_independent_computation(tmp_path: Path) -> None:
    case = _write_case(tmp_path)
    rc, out, err = _run(tmp_path / "est.csv", "--truth", tmp_path / "truth.csv", "-f", "json")
    assert rc == 0, err
    s = json.loads(out)  # stdout is exactly one JSON object
    for key in ("pos_err_m", "att_err_deg", "vel_err_mps", "angvel_err_radps"):
        assert set(s[key]) == {"n", "rmse", "mean", "median", "std", "min", "max", "p95"}
    ok = ~case["fail"]
    e3 = np.linalg.norm(case["dp"][ok], axis=1)
    assert s["pos_err_m"]["n"] == ok.sum()
    assert s["pos_err_m"]["rmse"] == pytest.approx(np.sqrt(np.mean(e3**2)), rel=1e-9)
    assert s["pos_err_m"]["median"] == pytest.approx(np.median(e3), rel=1e-9)
    assert s["pos_err_m"]["p95"] == pytest.approx(np.percentile(e3, 95), rel=1e-9)
    assert s["horiz_err_m"]["mean"] == pytest.approx(
        np.mean(np.hypot(case["dp"][ok, 0], case["dp"][ok, 1])), rel=1e-9
    )
    assert s["x_err_m"]["mean"] == pytest.approx(np.mean(case["dp"][ok, 0]), rel=1e-9)
    ev = np.linalg.norm(case["dv"], axis=1)
    assert s["vel_err_mps"]["rmse"] == pytest.approx(np.sqrt(np.mean(ev**2)), rel=1e-9)
    assert s["angvel_err_radps"]["max"] == pytest.approx(0.0, abs=1e-12)
    assert s["att_err_deg"]["max"] == pytest.approx(0.0, abs=1e-6)
    assert s["dist_err_m"]["mean"] == pytest.approx(0.1, abs=1e-9)
    assert s["association"]["method"] == "nearest"
    assert s["association"]["n_matched"] == 200
    assert s["valid_ratio"] == pytest.approx(197 / 200)
    assert s["statuses"]["pose_status"] == {"ok": 197, "too_few_points": 3}
    assert s["touchdown"]["kind"] == "last_sample"


def test_outputs_errors_csv_summary_plots_and_tum_match_evo_ape(tmp_path: Path) -> None:
    _write_case(tmp_path)
    out_dir, tum_dir = tmp_path / "rep", tmp_path / "evo"
    rc, out, err = _run(
        tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-o", out_dir, "--tum", tum_dir,
        "--format", "json",
    )  # fmt: skip
    assert rc == 0, err
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary == json.loads(out)
    errors = pd.read_csv(out_dir / "errors.csv")
    for col in ("t_s", "frame", "pose_status", "err_x_m", "err_horiz_m", "err_3d_m",
                "err_att_deg", "err_yaw_deg", "err_v_mps", "err_w_radps", "err_normal_deg",
                "err_d_m", "height_m"):  # fmt: skip
        assert col in errors.columns, col
    assert len(errors) == 200
    assert errors["err_3d_m"].isna().sum() == 3
    e = errors["err_3d_m"].dropna().to_numpy()
    assert summary["pos_err_m"]["rmse"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    for name in ("states", "trajectory", "errors_time", "error_vs_height", "error_cdf"):
        assert (out_dir / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # evo's APE, translation part, no alignment: sqrt(mean ||p_est - p_ref||^2) over pairs
    # associated by time (evo: nearest stamp within 0.01 s). Independent TUM parse with numpy.
    est = np.loadtxt(tum_dir / "estimate.tum", comments="#")
    ref = np.loadtxt(tum_dir / "truth.tum", comments="#")
    assert est.shape == (197, 8) and ref.shape == (197, 8)
    j = np.argmin(np.abs(est[:, :1] - ref[None, :, 0]), axis=1)
    assert np.all(np.abs(est[:, 0] - ref[j, 0]) <= 0.01)
    ape = np.sqrt(np.mean(np.sum((est[:, 1:4] - ref[j, 1:4]) ** 2, axis=1)))
    assert summary["pos_err_m"]["rmse"] == pytest.approx(ape, rel=1e-12)
    assert np.allclose(np.linalg.norm(est[:, 4:8], axis=1), 1.0)


def test_text_and_csv_formats(tmp_path: Path) -> None:
    _write_case(tmp_path)
    rc, out, _ = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.csv")
    assert rc == 0
    assert "200 of 200 estimate frames matched" in out
    assert "nearest truth sample within 0.01 s" in out
    assert "too_few_points 3" in out
    assert any(line.startswith("pos_err_m") for line in out.splitlines())
    rc, out, _ = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "csv")
    assert rc == 0
    rows = out.strip().splitlines()
    assert rows[0].startswith("metric,unit,n,rmse,mean,median,std,min,max,p95")
    metrics = [r.split(",")[0] for r in rows[1:]]
    assert {"pos_err_m", "att_err_deg", "vel_err_mps", "angvel_err_radps"} <= set(metrics)


def test_t_offset_and_interp(tmp_path: Path) -> None:
    _write_case(tmp_path)
    rc, base, _ = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "json")
    shifted = tmp_path / "shifted"
    shifted.mkdir()
    _write_case(shifted, t_shift=-1000.0)
    rc2, out, err = _run(shifted / "est.csv", "-t", shifted / "truth.csv", "-f", "json")
    assert rc2 == 1 and "--t-offset" in err and "no estimate frame matches" in err
    # Half the frames outside the truth (t = 4..8 s match, 8.00 within 0.01 s of 7.99): a warning.
    half = tmp_path / "half"
    half.mkdir()
    _write_case(half, t_shift=4.0)
    rc5, _, err = _run(half / "est.csv", "-t", half / "truth.csv")
    assert rc5 == 0 and "vislog: warning: only 101 of 200 estimate frames" in err
    rc3, out, _ = _run(
        shifted / "est.csv", "-t", shifted / "truth.csv", "-f", "json", "--t-offset", "1000"
    )
    assert rc == rc3 == 0
    assert json.loads(out)["pos_err_m"] == pytest.approx(json.loads(base)["pos_err_m"])
    rc4, out, _ = _run(
        tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "json", "--sync", "interp"
    )
    s = json.loads(out)
    assert rc4 == 0 and s["association"]["method"] == "interp"
    # Estimates sit on truth samples, so interpolation gives the same errors.
    assert s["pos_err_m"]["rmse"] == pytest.approx(json.loads(base)["pos_err_m"]["rmse"])


def test_fail_above_gates(tmp_path: Path) -> None:
    _write_case(tmp_path)
    args = (tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "json")
    rc, out, _ = _run(*args)
    rmse = json.loads(out)["pos_err_m"]["rmse"]
    rc, out, err = _run(
        *args, "--fail-above", f"pos_rmse_m={rmse * 0.9}", "--fail-above", "att_rmse_deg=1"
    )
    assert rc == 4
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "pos_rmse_m" in lines[0]
    assert json.loads(out)["gates"]["breached"] == [lines[0].split("breached: ")[1]]
    rc, _, err = _run(*args, "--fail-above", f"pos_rmse_m={rmse * 1.1}")
    assert rc == 0 and err == ""
    rc, _, err = _run(*args, "--fail-above", "pos_rmse=0.1")
    assert rc == 2
    assert "unknown metric 'pos_rmse'" in err and "did you mean pos_rmse_m" in err
    assert "angvel_rmse_radps" not in err and len(err) < 400  # the closest few, not all names
    assert "Traceback" not in err


def test_bad_inputs_one_line_exit_1(tmp_path: Path) -> None:
    _write_case(tmp_path)
    rc, _, err = _run(tmp_path / "missing.csv", "-t", tmp_path / "truth.csv")
    assert rc == 1 and len(err.strip().splitlines()) == 1 and "does not exist" in err
    pd.read_csv(tmp_path / "truth.csv").drop(columns=["qw", "z_m"]).to_csv(
        tmp_path / "bad.csv", index=False
    )
    rc, _, err = _run(tmp_path / "est.csv", "-t", tmp_path / "bad.csv")
    assert rc == 1 and "z_m, qw" in err and len(err.strip().splitlines()) == 1
    rc, _, err = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "--sync", "spline")
    assert rc == 2 and "--sync" in err
    assert "Traceback" not in err


def test_help_has_examples() -> None:
    res = CliRunner().invoke(_app(), ["report", "--help"])
    assert res.exit_code == 0
    assert "Examples:" in res.stdout
    assert "vislog report est.csv -t truth.csv --fail-above pos_rmse_m=0.1" in res.stdout


def test_registered_in_the_vislog_app() -> None:
    from vislog.cli.main import app

    res = CliRunner().invoke(app, ["report", "--help"])
    assert res.exit_code == 0 and "--fail-above" in res.stdout


def test_mcap_truth_gives_the_same_report_as_csv(tmp_path: Path) -> None:
    mcap_log = pytest.importorskip("vislog.io.mcap_log")
    from vislog.data import Trajectory

    _write_case(tmp_path)
    tr = pd.read_csv(tmp_path / "truth.csv")
    traj = Trajectory(
        t_ns=np.round(tr["t_s"].to_numpy() * 1e9).astype(np.int64),
        p_w_b=tr[["x_m", "y_m", "z_m"]].to_numpy(),
        q_w_b=tr[["qw", "qx", "qy", "qz"]].to_numpy(),
        v_b=tr[["vx_mps", "vy_mps", "vz_mps"]].to_numpy(),
        omega_b=tr[["wx_radps", "wy_radps", "wz_radps"]].to_numpy(),
    )
    mcap_log.write_log(tmp_path / "truth.mcap", tracks=None, truth=traj)
    rc, out_mcap, err = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.mcap", "-f", "json")
    assert rc == 0, err
    rc, out_csv, _ = _run(tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "json")
    a, b = json.loads(out_mcap), json.loads(out_csv)
    for key in ("pos_err_m", "att_err_deg", "vel_err_mps", "angvel_err_radps"):
        assert a[key] == pytest.approx(b[key], abs=1e-9)
