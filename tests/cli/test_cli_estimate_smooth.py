"""``vislog estimate --smooth`` on the sample landing: columns, summary, report, usage errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner

from vislog.io.tables import read_table

LANDING = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"
SMOOTHED = ["x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "roll_rad", "pitch_rad", "yaw_rad",
            "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps"]  # fmt: skip


def _vislog(*args: str | Path) -> tuple[int, str, str]:
    from vislog.cli.main import app

    res = CliRunner().invoke(app, list(map(str, args)))
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    d = tmp_path_factory.mktemp("smooth")
    raw, sm = d / "raw.csv", d / "smooth.csv"
    assert _vislog("estimate", LANDING, "-o", raw)[0] == 0
    code, _, err = _vislog("estimate", LANDING, "--smooth", "-o", sm)
    assert code == 0, err
    return {"dir": d, "raw": raw, "smooth": sm, "stderr": err}


def test_columns_raw_values_and_status(runs: dict[str, object]) -> None:
    raw = read_table(runs["raw"])  # type: ignore[arg-type]
    sm = read_table(runs["smooth"])  # type: ignore[arg-type]
    names = list(sm)
    # The standard columns first, in their order; then raw_* of the smoothed ones, then status.
    assert names[: len(raw)] == list(raw)
    extra = [n for n in SMOOTHED + [c for c in raw if c.endswith(("_std_m", "_std_rad",
             "_std_mps", "_std_radps"))] if n in raw]  # fmt: skip
    assert names[len(raw) :] == ["raw_" + n for n in extra] + ["smooth_status"]
    for n in extra:
        assert np.array_equal(np.asarray(sm["raw_" + n]), np.asarray(raw[n]), equal_nan=True), n
    assert set(np.asarray(sm["smooth_status"]).tolist()) <= {
        "measured", "bridged", "gated", "unbridged"
    }  # fmt: skip
    for n in ("t_s", "frame", "pose_status", "d_m"):
        assert np.array_equal(np.asarray(sm[n]), np.asarray(raw[n])), n
    assert not np.allclose(np.asarray(sm["x_m"]), np.asarray(raw["x_m"]))
    q = np.column_stack([np.asarray(sm[c], float) for c in ("qw", "qx", "qy", "qz")])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_summary_names_the_process_noise(runs: dict[str, object]) -> None:
    err = str(runs["stderr"])
    assert "vislog estimate: smoothed: measured" in err
    assert "accel_std" in err and "m/s^2 (fitted)" in err and "gyro_std" in err
    assert "Traceback" not in err


def test_report_on_smoothed_table_beats_raw(runs: dict[str, object]) -> None:
    """`vislog report` works unchanged (plots included); the smoothed position and attitude are
    closer to truth. The raw table's report is only its summary (its plots are any report's)."""
    d = Path(str(runs["dir"]))
    summaries = {}
    for name, plots in (("raw", ["--no-plots"]), ("smooth", [])):
        out = d / f"rep_{name}"
        code, _, err = _vislog("report", runs[name], "-t", LANDING, "-o", out, *plots)  # type: ignore[arg-type]
        assert code == 0, err
        summaries[name] = json.loads((out / "summary.json").read_text())
    out = d / "rep_smooth"
    assert (out / "states.png").stat().st_size > 0
    assert (out / "velocities.png").stat().st_size > 0
    txt = json.dumps(summaries["smooth"])
    assert "pos_err_m" in txt

    def rmse(s: dict, metric: str) -> float:  # type: ignore[type-arg]
        return float(s[metric]["rmse"])

    assert rmse(summaries["smooth"], "pos_err_m") < 0.7 * rmse(summaries["raw"], "pos_err_m")
    assert rmse(summaries["smooth"], "att_err_deg") < 0.8 * rmse(summaries["raw"], "att_err_deg")
    assert rmse(summaries["smooth"], "vel_err_mps") < 0.5 * rmse(summaries["raw"], "vel_err_mps")


@pytest.mark.parametrize(
    "flag", [["--smooth-accel-std", "-1"], ["--smooth-gyro-std", "nan"],
             ["--smooth-max-bridge-s", "0"]],
)  # fmt: skip
def test_bad_smooth_values_are_usage_errors(flag: list[str], tmp_path: Path) -> None:
    code, _, err = _vislog("estimate", LANDING, "--smooth", *flag, "-o", tmp_path / "x.csv")
    assert code == 2
    assert err.strip().startswith("vislog: error:") and flag[0] in err
    assert not (tmp_path / "x.csv").exists()
