"""Truth/estimate readers and the TUM writer of ``vislog report``."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vislog.data import Trajectory
from vislog.errors import InputError
from vislog.io.trajectory import (
    read_estimates,
    read_truth,
    read_tum,
    write_columns_csv,
    write_tum,
)

SIM_TRUTH_COLUMNS = [
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
]  # fmt: skip


def _rand_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_tum_round_trip_and_format(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 100, 20))
    p = rng.normal(size=(20, 3))
    q = _rand_quats(rng, 20)
    p[3] = np.nan  # a failed frame: skipped
    path = tmp_path / "x.tum"
    assert write_tum(path, t, p, q) == 19
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    assert len(lines) == 19
    first = np.array(lines[0].split(), dtype=float)
    assert first.size == 8
    # TUM order: t x y z qx qy qz qw (scalar last), qw >= 0.
    q0 = q[0] * np.sign(q[0, 0])
    np.testing.assert_allclose(first, [t[0], *p[0], q0[1], q0[2], q0[3], q0[0]], rtol=1e-15)
    back = read_tum(path)
    keep = np.arange(20) != 3
    np.testing.assert_array_equal(back.t_s, t[keep])  # repr floats round-trip exactly
    np.testing.assert_array_equal(back.p_w_b, p[keep])
    q_keep = q[keep] * np.sign(q[keep, :1])
    np.testing.assert_allclose(back.q_w_b, q_keep, rtol=1e-15, atol=1e-15)


def test_read_truth_simulator_csv_and_sniffed_tum(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    n = 10
    data = rng.normal(size=(n, len(SIM_TRUTH_COLUMNS)))
    data[:, 0] = np.arange(n) * 0.01
    pd.DataFrame(data, columns=SIM_TRUTH_COLUMNS).to_csv(tmp_path / "truth.csv", index=False)
    tr = read_truth(tmp_path / "truth.csv")
    np.testing.assert_allclose(tr.p_w_b, data[:, 1:4])
    np.testing.assert_allclose(tr.q_w_b, data[:, 4:8])
    np.testing.assert_allclose(tr.v_b, data[:, 8:11])
    np.testing.assert_allclose(tr.omega_b, data[:, 11:14])
    assert tr.n_c is None and tr.d_m is None
    # A TUM file without a telling extension is recognised by its 8-number rows.
    path = tmp_path / "groundtruth"
    path.write_text("# t x y z qx qy qz qw\n1.0 1 2 3 0 0 0 1\n2.0 4 5 6 0 0 1 0\n")
    tum = read_truth(path)
    np.testing.assert_allclose(tum.p_w_b, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_allclose(tum.q_w_b, [[1, 0, 0, 0], [0, 0, 0, 1]])


def test_read_estimates_table_with_statuses_and_parquet(tmp_path: Path) -> None:
    df = pd.DataFrame(
        {
            "t_s": [0.0, 0.1, 0.2],
            "frame": [0, 1, 2],
            "n_features": [10, 3, 10],
            "pose_status": ["ok", "too_few_points", "ok"],
            "velocity_status": ["no_velocities", "too_few_points", "ok"],
            "x_m": [1.0, np.nan, 3.0],
            "y_m": [0.0, np.nan, 0.0],
            "z_m": [-2.0, np.nan, -2.0],
            "qw": [1.0, np.nan, 1.0],
            "qx": [0.0, np.nan, 0.0],
            "qy": [0.0, np.nan, 0.0],
            "qz": [0.0, np.nan, 0.0],
            "d_m": [2.0, np.nan, 2.1],
            "nx": [0.0, np.nan, 0.0],
            "ny": [0.0, np.nan, 0.0],
            "nz": [1.0, np.nan, 1.0],
        }
    )
    for name in ("e.csv", "e.parquet"):
        path = tmp_path / name
        df.to_csv(path, index=False) if name.endswith("csv") else df.to_parquet(path)
        est = read_estimates(path)
        assert list(est.pose_status) == ["ok", "too_few_points", "ok"]
        assert list(est.frame) == [0, 1, 2]
        np.testing.assert_array_equal(est.pose_valid, [True, False, True])
        np.testing.assert_allclose(est.d_m, [2.0, np.nan, 2.1])
        assert est.v_b is None  # no velocity columns


def test_missing_columns_are_named(tmp_path: Path) -> None:
    path = tmp_path / "e.csv"
    pd.DataFrame({"t_s": [0.0], "x_m": [1.0], "y_m": [0.0], "qw": [1.0]}).to_csv(path, index=False)
    with pytest.raises(InputError, match=r"lacks the column\(s\) z_m, qx, qy, qz"):
        read_estimates(path)
    with pytest.raises(InputError, match="does not exist"):
        read_truth(tmp_path / "nope.csv")


def test_bad_tum_and_non_numeric_values(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tum"
    bad.write_text("1 2 3 4 5 6 7\n")
    with pytest.raises(InputError, match="line 1: a TUM row needs 8 values"):
        read_tum(bad)
    csv = tmp_path / "e.csv"
    csv.write_text("t_s,x_m,y_m,z_m,qw,qx,qy,qz\n0,abc,0,0,1,0,0,0\n")
    with pytest.raises(InputError, match="column x_m"):
        read_estimates(csv)


def test_write_columns_csv_nan_empty_and_exact(tmp_path: Path) -> None:
    path = tmp_path / "out.csv"
    x = np.array([0.1, np.nan, 1 / 3])
    write_columns_csv(path, {"t_s": x, "status": np.array(["ok", "a, b", "ok"]), "k": [1, 2, 3]})
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,status,k"
    assert lines[2] == ',"a, b",2'
    back = pd.read_csv(path)
    np.testing.assert_array_equal(back["t_s"].to_numpy(), x)
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed


def test_mcap_truth_goes_through_read_log(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The MCAP adapter: read_log(path).truth (a Trajectory) becomes a PoseSeries in seconds."""
    traj = Trajectory(
        t_ns=np.array([1_000_000_000, 1_010_000_000]),
        p_w_b=np.array([[0.0, 0, -3], [0.1, 0, -3]]),
        q_w_b=np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]]),
        v_b=np.array([[10.0, 0, 0], [10.0, 0, 0]]),
    )
    calls: list[Path] = []

    def read_log(path: Path, *, require_tracks: bool = True) -> types.SimpleNamespace:
        assert not require_tracks  # a truth-only log has no tracks
        calls.append(Path(path))
        return types.SimpleNamespace(truth=traj)

    fake = types.ModuleType("vislog.io.mcap_log")
    fake.read_log = read_log  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "vislog.io.mcap_log", fake)
    path = tmp_path / "run.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    tr = read_truth(path)
    assert calls == [path]
    np.testing.assert_allclose(tr.t_s, [1.0, 1.01])
    np.testing.assert_allclose(tr.v_b, traj.v_b)
    fake.read_log = lambda p, **kw: types.SimpleNamespace(truth=None)  # type: ignore[attr-defined]
    with pytest.raises(InputError, match="no ground-truth trajectory"):
        read_truth(path)


def test_real_mcap_truth_and_estimates_round_trip(tmp_path: Path) -> None:
    mcap_log = pytest.importorskip("vislog.io.mcap_log")
    rng = np.random.default_rng(5)
    n = 6
    t_ns = (np.arange(n) * 20_000_000 + 3_000_000_000).astype(np.int64)
    truth = Trajectory(
        t_ns=t_ns, p_w_b=rng.normal(size=(n, 3)), q_w_b=_rand_quats(rng, n),
        v_b=rng.normal(size=(n, 3)), omega_b=rng.normal(size=(n, 3)),
    )  # fmt: skip
    p_est = truth.p_w_b + 0.1
    p_est[2] = np.nan
    est = Trajectory(t_ns=t_ns, p_w_b=p_est, q_w_b=truth.q_w_b)
    status = (np.arange(n), np.array(["ok", "ok", "no_solution", "ok", "ok", "ok"]),
              np.array(["ok"] * n))  # fmt: skip
    path = tmp_path / "run.mcap"
    mcap_log.write_log(path, tracks=None, truth=truth, estimates=est, estimate_status=status)
    tr = read_truth(path)
    np.testing.assert_allclose(tr.t_s, t_ns * 1e-9)
    np.testing.assert_allclose(tr.p_w_b, truth.p_w_b)
    np.testing.assert_allclose(tr.omega_b, truth.omega_b)
    # q and -q are the same rotation; compare up to sign.
    dots = np.abs(np.sum(tr.q_w_b * truth.q_w_b, axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    es = read_estimates(path)
    assert list(es.pose_status) == list(status[1])
    np.testing.assert_array_equal(es.pose_valid, [True, True, False, True, True, True])
