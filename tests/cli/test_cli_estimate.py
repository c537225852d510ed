"""End-to-end tests of ``vislog estimate`` against the simulator's ground truth.

One flight is simulated per module (``vislog simulate --seed 3 --duration 12``: 361 frames at
30 Hz, 36 pad features, f = 400 px, 2 px pixel noise and 2 px/s flow noise, the body descending
from 7 m to 2 m). ``vislog estimate`` runs on its MCAP and on its CSV files; every result
is compared, frame by frame (matched on the frame time), with ``truth.csv``.

Tolerances are derived from the noise level, not from past outputs: for every frame the
Cramér-Rao bound of the pose given 2 px Gaussian pixel noise is computed from the true pose and
the true pad points (:func:`_crlb`): ``C_f = σ² (Jᵀ J)⁻¹`` with ``J`` the Jacobian of the
pinhole projections of the observed features w.r.t. (position, rotation). For this flight the
bound is about 0.19 m RMS in position and 1.6° in attitude. Back of the envelope: at 7 m the pad
spans only about ±0.2 normalized units (±80 px), so with σ/f = 2/400 = 0.005 and N = 36 the
depth is fixed to about Z (σ/f) / (0.2 √N) ≈ 3 cm, but in so narrow a view a tilt δθ mimics a
lateral shift Z δθ, and that near-ambiguity multiplies the lateral error several-fold (the
CRLB accounts for it exactly; the errors shrink as the body descends). An efficient (maximum-
likelihood) estimator, which the refined default is, attains the bound: its RMSE must be in
[0.8, 1.25] × the bound RMS (with 361 independent frames the sample RMS has a relative spread
of a few per cent, so the band is wide enough to be stable and narrow enough to catch a 25 %
loss of accuracy, or an estimator that beats the bound because it saw the truth). The linear
algorithm (``--no-refine``) is unbiased but not efficient: worse than the default, within
1.6 × the bound. The velocity bound is computed the same way from the 2 px/s flow noise
(known pose); velocities also inherit the pose's depth error, so they get a looser band.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner
from _crlb import pose_velocity_crlb
from numpy.typing import NDArray

from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz

FloatArray = NDArray[np.float64]

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden" / "estimate_columns.txt"
SAMPLE = REPO / "sample_data" / "landing.mcap"
NOISE_PX = 2.0
FLOW_NOISE_PXPS = 2.0
# fmt: off
LEADING = [
    "t_s", "frame", "n_features", "pose_status", "velocity_status", "x_m", "y_m", "z_m",
    "qw", "qx", "qy", "qz", "roll_rad", "pitch_rad", "yaw_rad", "vx_mps", "vy_mps", "vz_mps",
    "wx_radps", "wy_radps", "wz_radps", "d_m", "nx", "ny", "nz",
]
# fmt: on
POSE_STATUSES = {
    "ok",
    "too_few_points",
    "nonfinite",
    "duplicate_ids",
    "degenerate",
    "at_reference",
    "no_translation",
    "no_pose",
    "no_velocities",
    "not_converged",
    "no_solution",
    "planar_fallback",
}  # fmt: skip
USABLE = {"ok", "at_reference", "no_translation"}


def _vislog(*args: str | Path, stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-m", "vislog", *map(str, args)],
        input=stdin,
        capture_output=True,
        timeout=120,
        check=False,
    )


def _cli(*args: str | Path) -> tuple[int, str, str]:
    from vislog.cli.main import app

    res = CliRunner().invoke(app, ["estimate", *map(str, args)])
    return res.exit_code, res.stdout, res.stderr


def _read(path: Path) -> dict[str, NDArray[np.generic]]:
    from vislog.io.tables import read_table

    return read_table(path)


@dataclass(frozen=True)
class Flight:
    dir: Path
    mcap: Path
    tracks: Path
    calib: Path
    reference: Path
    truth: dict[str, NDArray[np.generic]]
    crlb: dict[str, FloatArray]


def _xyz(t: Mapping[str, NDArray[np.generic]], keys: tuple[str, str, str]) -> FloatArray:
    return np.stack([np.asarray(t[k], dtype=np.float64) for k in keys], axis=1)


def _crlb(
    tracks_csv: Path, calib: Path, reference: Path, truth: Mapping[str, NDArray[np.generic]]
) -> dict[str, FloatArray]:
    """Per-frame Cramér-Rao bounds of pose and velocity (:func:`_crlb.pose_velocity_crlb`)."""
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.tracks_csv import read_tracks_csv

    return pose_velocity_crlb(
        read_tracks_csv(str(tracks_csv)), load_calibration(calib), load_reference(reference),
        truth, noise_px=NOISE_PX, flow_noise_pxps=FLOW_NOISE_PXPS,
    )  # fmt: skip


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    d = tmp_path_factory.mktemp("flight")
    res = _vislog(
        "simulate", "-o", d / "run.mcap", "--seed", "3", "--csv-dir", d / "run", "--duration", "12"
    )
    assert res.returncode == 0, res.stderr.decode()
    run = d / "run"
    truth = _read(run / "truth.csv")
    crlb = _crlb(run / "tracks.csv", run / "camera.yaml", run / "reference.yaml", truth)
    return Flight(
        dir=d, mcap=d / "run.mcap", tracks=run / "tracks.csv", calib=run / "camera.yaml",
        reference=run / "reference.yaml", truth=truth, crlb=crlb,
    )  # fmt: skip


@dataclass(frozen=True)
class Errors:
    pos: FloatArray  # (F,) m, NaN where the pose is not usable
    att: FloatArray  # (F,) rad
    vel: FloatArray  # (F,) m/s, NaN where the velocity is not usable
    omega: FloatArray  # (F,) rad/s
    pose_ok: NDArray[np.bool_]
    vel_ok: NDArray[np.bool_]
    index: NDArray[np.int64]  # truth row of each estimate row


def _errors(
    est: Mapping[str, NDArray[np.generic]], truth: Mapping[str, NDArray[np.generic]]
) -> Errors:
    """Errors per estimate row, matched to truth by frame time (to the nanosecond)."""
    te = np.rint(np.asarray(est["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    tt = np.rint(np.asarray(truth["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    i = np.clip(np.searchsorted(tt, te), 0, tt.size - 1)
    assert np.array_equal(tt[i], te), "every estimate row has a truth row at its time"
    pose_ok = np.isin(est["pose_status"].astype(str), list(USABLE))
    vel_ok = np.isin(est["velocity_status"].astype(str), list(USABLE))
    q = ("qw", "qx", "qy", "qz")
    Re = matrix_from_quat_wxyz(
        np.where(pose_ok[:, None], np.stack([est[k] for k in q], 1).astype(float), [1, 0, 0, 0])
    )
    Rt = matrix_from_quat_wxyz(np.stack([truth[k] for k in q], 1).astype(float)[i])
    pos = np.linalg.norm(
        _xyz(est, ("x_m", "y_m", "z_m")) - _xyz(truth, ("x_m", "y_m", "z_m"))[i], axis=1
    )
    att = np.where(pose_ok, angle_between_rotations(Re, Rt), np.nan)
    vk, wk = ("vx_mps", "vy_mps", "vz_mps"), ("wx_radps", "wy_radps", "wz_radps")
    vel = np.linalg.norm(_xyz(est, vk) - _xyz(truth, vk)[i], axis=1)
    om = np.linalg.norm(_xyz(est, wk) - _xyz(truth, wk)[i], axis=1)
    return Errors(pos, att, vel, om, pose_ok, vel_ok, i)


def _rms(a: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def _status_consistent(est: dict[str, NDArray[np.generic]]) -> None:
    """Statuses are known names; usable rows have finite values, the others NaN."""
    ps = est["pose_status"].astype(str)
    vs = est["velocity_status"].astype(str)
    assert set(ps) <= POSE_STATUSES and set(vs) <= POSE_STATUSES
    pose = np.stack([est[k] for k in ("x_m", "y_m", "z_m", "qw", "d_m")], 1).astype(float)
    vel = np.stack([est[k] for k in ("vx_mps", "wx_radps")], 1).astype(float)
    assert np.isfinite(pose[np.isin(ps, list(USABLE))]).all()
    assert np.isnan(pose[~np.isin(ps, list(USABLE))]).all()
    assert np.isnan(vel[~np.isin(vs, list(USABLE))]).all()
    # A velocity needs a pose (metric scale d): never a usable velocity without one.
    assert not np.any(np.isin(vs, list(USABLE)) & ~np.isin(ps, list(USABLE)))


def _run_table(args: list[str | Path], out: Path) -> dict[str, NDArray[np.generic]]:
    code, stdout, stderr = _cli(*args, "-o", out)
    assert code == 0, stderr
    assert stdout == ""  # the table goes to the file, the summary to stderr
    assert "Traceback" not in stderr
    return _read(out)


@pytest.fixture(scope="module")
def default_mcap(flight: Flight) -> dict[str, NDArray[np.generic]]:
    return _run_table([flight.mcap], flight.dir / "est_mcap.csv")


# --------------------------------------------------------------------------------------------
# Accuracy against truth


def test_mcap_input_attains_the_pose_bound(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    est = default_mcap
    e = _errors(est, flight.truth)
    assert e.index.size == np.asarray(flight.truth["t_s"]).size == 361
    assert np.array_equal(np.asarray(est["frame"], dtype=np.int64), np.arange(361))
    assert e.pose_ok.all() and e.vel_ok.all()  # clean flight: every frame is estimable
    _status_consistent(est)
    bound_p = math.sqrt(float(flight.crlb["pose_lin"].mean()))
    bound_r = math.sqrt(float(flight.crlb["pose_rot"].mean()))
    assert 0.15 < bound_p < 0.25 and 1.2 < math.degrees(bound_r) < 2.0  # the flight it claims
    assert 0.8 * bound_p < _rms(e.pos) < 1.25 * bound_p
    assert 0.8 * bound_r < _rms(e.att) < 1.25 * bound_r
    # Per frame: normalized squared error has mean ~1 for an efficient estimator.
    assert 0.7 < float(np.mean(e.pos**2 / flight.crlb["pose_lin"])) < 1.4
    # The worst frame: e² / tr(C) is at worst chi²(1)-like (one dominant direction), and
    # P(chi²(1) > 4.5²) ~ 7e-6, so over 361 frames a 4.5 x sqrt(tr C) bound fails by chance
    # with probability ~0.3 %; a wrong decomposition branch (metres off) fails it surely.
    assert np.all(e.pos < 4.5 * np.sqrt(flight.crlb["pose_lin"][e.index]))
    # Velocities: the bound is for known pose and the ML estimate; the default (pose-aided)
    # estimator is that least squares at the estimated pose, so it inherits the pose's error
    # (and the paper's planar route is not efficient): a band of [0.8, 2.5] x the bound.
    bound_v = math.sqrt(float(flight.crlb["vel_lin"].mean()))
    bound_w = math.sqrt(float(flight.crlb["vel_rot"].mean()))
    assert 0.8 * bound_v < _rms(e.vel) < 2.5 * bound_v
    assert 0.8 * bound_w < _rms(e.omega) < 2.5 * bound_w
    # Derived columns agree with the pose: d = -z for a level pad at z = 0 and n ~ R_c_w e3.
    z = np.asarray(est["z_m"], dtype=float)
    assert np.allclose(np.asarray(est["d_m"], dtype=float), -z, rtol=0.02)
    n = _xyz(est, ("nx", "ny", "nz"))
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)


def test_csv_input_gives_the_same_estimates_as_mcap(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    est = _run_table(
        [flight.tracks, "--calib", flight.calib, "--reference", flight.reference],
        flight.dir / "est_csv.parquet",
    )
    assert list(est) == list(default_mcap)
    for k in ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_mps", "wz_radps", "d_m"):
        np.testing.assert_allclose(
            np.asarray(est[k], dtype=float), np.asarray(default_mcap[k], dtype=float),
            rtol=1e-9, atol=1e-9, err_msg=k,
        )  # fmt: skip
    e = _errors(est, flight.truth)
    assert _rms(e.pos) < 1.25 * math.sqrt(float(flight.crlb["pose_lin"].mean()))


def test_no_refine_is_the_less_accurate_linear_algorithm(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    est = _run_table([flight.mcap, "--no-refine"], flight.dir / "est_nr.jsonl")
    _status_consistent(est)
    e = _errors(est, flight.truth)
    ref = _errors(default_mcap, flight.truth)
    assert e.pose_ok.all()
    assert np.all(np.asarray(est["refine_iterations"], dtype=float) == 0)
    assert np.all(np.asarray(default_mcap["refine_iterations"], dtype=float) >= 1)
    bound_p = math.sqrt(float(flight.crlb["pose_lin"].mean()))
    bound_r = math.sqrt(float(flight.crlb["pose_rot"].mean()))
    # Less accurate than the refined (maximum-likelihood) default, in position and attitude,
    assert _rms(e.pos) > _rms(ref.pos) and _rms(e.att) > _rms(ref.att)
    # and its reprojection residual is larger (Gauss-Newton minimises exactly that),
    assert np.nanmean(est["reproj_rms_px"].astype(float)) > np.nanmean(
        default_mcap["reproj_rms_px"].astype(float)
    )
    # but still a consistent estimator near the bound.
    assert _rms(e.pos) < 1.6 * bound_p and _rms(e.att) < 1.6 * bound_r


def test_eight_point_velocity_is_worse_than_planar_on_a_planar_scene(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    """The paper's point (§4): the general-scene 8-point method is ill-conditioned on a plane."""
    est = _run_table([flight.mcap, "--velocity-method", "eight-point"], flight.dir / "est_8.csv")
    _status_consistent(est)
    e = _errors(est, flight.truth)
    planar_est = _run_table(
        [flight.mcap, "--velocity-method", "planar"], flight.dir / "est_planar.csv"
    )
    planar = _errors(planar_est, flight.truth)
    # The pose does not depend on the velocity method.
    np.testing.assert_array_equal(est["x_m"], default_mcap["x_m"])
    ok = e.vel_ok & planar.vel_ok
    assert ok.sum() > 300
    assert _rms(e.vel[ok]) > 1.5 * _rms(planar.vel[ok])
    assert _rms(e.omega[ok]) > 1.5 * _rms(planar.omega[ok])
    # Velocities reported usable are finite and not absurd (honest status): < 10 x the bound.
    bound_v = math.sqrt(float(flight.crlb["vel_lin"].mean()))
    assert _rms(e.vel[e.vel_ok]) < 10 * bound_v


STD = {
    "pos": ("x_std_m", "y_std_m", "z_std_m"),
    "rot": ("rx_std_rad", "ry_std_rad", "rz_std_rad"),
    "vel": ("vx_std_mps", "vy_std_mps", "vz_std_mps"),
    "omega": ("wx_std_radps", "wy_std_radps", "wz_std_radps"),
}


def test_default_velocity_method_is_pose_aided_with_std_columns(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    """The default is ``--velocity-method pose-aided``; the table ends with the 1-sigma columns.

    On this flight (2 px, 2 px/s, independent per frame) each error coordinate divided by its
    reported 1-sigma has unit RMS if the covariances are right: with 361 frames the RMS of a
    unit normal sample has a relative spread of about 4 %, so [0.75, 1.33] is a wide band that
    still catches a covariance off by a third.
    """
    explicit = _run_table([flight.mcap, "--velocity-method", "pose-aided"], flight.dir / "pa.csv")
    planar = _run_table([flight.mcap, "--velocity-method", "planar"], flight.dir / "pl.csv")
    for k in ("vx_mps", "wz_radps", "vx_std_mps", "x_std_m"):
        np.testing.assert_array_equal(default_mcap[k], explicit[k])
    assert not np.array_equal(default_mcap["vx_mps"], planar["vx_mps"])
    np.testing.assert_array_equal(default_mcap["x_m"], planar["x_m"])  # same pose
    assert list(default_mcap)[-12:] == [k for ks in STD.values() for k in ks]
    e, ep = _errors(default_mcap, flight.truth), _errors(planar, flight.truth)
    assert e.vel_ok.all() and ep.vel_ok.all()
    assert _rms(e.vel) < _rms(ep.vel) and _rms(e.omega) < _rms(ep.omega)
    i = e.index
    t = flight.truth
    err = {
        "pos": _xyz(default_mcap, ("x_m", "y_m", "z_m")) - _xyz(t, ("x_m", "y_m", "z_m"))[i],
        "vel": _xyz(default_mcap, ("vx_mps", "vy_mps", "vz_mps"))
        - _xyz(t, ("vx_mps", "vy_mps", "vz_mps"))[i],
        "omega": _xyz(default_mcap, ("wx_radps", "wy_radps", "wz_radps"))
        - _xyz(t, ("wx_radps", "wy_radps", "wz_radps"))[i],
    }
    for name, ev in err.items():
        sd = _xyz(default_mcap, STD[name])  # type: ignore[arg-type]
        assert np.isfinite(sd).all() and (sd > 0).all()
        z = np.sqrt(np.mean((ev / sd) ** 2, axis=0))
        assert np.all((z > 0.75) & (z < 1.33)), (name, z)
    sd_rot = _xyz(default_mcap, STD["rot"])  # type: ignore[arg-type]
    assert np.isfinite(sd_rot).all() and (sd_rot > 0).all()


def test_velocities_from_tracks_without_image_velocities(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    """No du/dv columns: image velocities come from central differences of the pixels.

    Their noise is then ``σ_px √2 / (2 Δt)`` = 2·√2/(2/30) ≈ 42 px/s instead of the tracker's
    2 px/s, and the velocity error of the same (linear) estimator scales by that ratio: the
    expected RMS is the measured RMS with the tracker's flow times 42.4/2 ≈ 21. The first and
    last frames (one-sided differences, twice the noise) are left out.
    """
    lines = flight.tracks.read_text().splitlines()
    header = lines[0].split(",")
    keep = [header.index(c) for c in ("t_s", "frame", "feature_id", "u_px", "v_px")]
    stripped = flight.dir / "no_flow.csv"
    stripped.write_text("\n".join(",".join(x.split(",")[j] for j in keep) for x in lines) + "\n")
    est = _run_table(
        [stripped, "--calib", flight.calib, "--reference", flight.reference],
        flight.dir / "no_flow_est.csv",
    )
    _status_consistent(est)
    e = _errors(est, flight.truth)
    with_flow = _errors(default_mcap, flight.truth)
    # The pose does not use the image velocities.
    np.testing.assert_array_equal(est["x_m"], default_mcap["x_m"])
    inner = np.arange(1, e.vel.size - 1)
    assert e.vel_ok[inner].all()
    t = np.asarray(default_mcap["t_s"], dtype=float)
    dt = float(np.median(np.diff(t)))
    gain = NOISE_PX * math.sqrt(2) / (2 * dt) / FLOW_NOISE_PXPS
    assert 19 < gain < 23
    for got, ref in ((e.vel, with_flow.vel), (e.omega, with_flow.omega)):
        predicted = gain * _rms(ref[inner])
        assert 0.8 * predicted < _rms(got[inner]) < 1.25 * predicted


def _with_outliers(flight: Flight, rng: np.random.Generator) -> Path:
    """The flight's tracks with 4 of 36 features per frame displaced by 60-120 px."""
    from vislog.data import TrackLog
    from vislog.io.logs.tracks_csv import read_tracks_csv, write_tracks_csv

    tk = read_tracks_csv(str(flight.tracks))
    bad = np.zeros(tk.n_observations, dtype=bool)
    starts = np.flatnonzero(np.r_[True, tk.frame[1:] != tk.frame[:-1]])
    ends = np.r_[starts[1:], tk.n_observations]
    for s, e in zip(starts, ends, strict=True):
        bad[s + rng.choice(e - s, 4, replace=False)] = True
    ang = rng.uniform(0, 2 * np.pi, bad.sum())
    r = rng.uniform(60, 120, bad.sum())
    u, v = tk.u_px.copy(), tk.v_px.copy()
    u[bad] += r * np.cos(ang)
    v[bad] += r * np.sin(ang)
    out = flight.dir / "outliers.csv"
    moved = TrackLog(
        t_ns=tk.t_ns, frame=tk.frame, feature_id=tk.feature_id, u_px=u, v_px=v,
        du_pxps=tk.du_pxps, dv_pxps=tk.dv_pxps,
    )  # fmt: skip
    write_tracks_csv(out, moved)
    return out


def test_robust_rejects_gross_outliers(flight: Flight) -> None:
    csv = _with_outliers(flight, np.random.default_rng(11))
    common: list[str | Path] = [csv, "--calib", flight.calib, "--reference", flight.reference]
    plain = _run_table(common, flight.dir / "out_plain.csv")
    robust = _run_table(
        [*common, "--robust", "--robust-threshold-px", "25"], flight.dir / "out_r.csv"
    )
    _status_consistent(robust)
    ep, er = _errors(plain, flight.truth), _errors(robust, flight.truth)
    # 4 outliers of ~90 px per frame ruin least squares; RANSAC removes them.
    assert er.pose_ok.mean() > 0.95
    assert _rms(er.pos[er.pose_ok]) < 0.5 * _rms(ep.pos[ep.pose_ok])
    n_in = np.asarray(robust["n_inliers"], dtype=float)[er.pose_ok]
    assert np.median(n_in) <= 32  # the 4 displaced features are out


def _poisson_quantile(lam: float, p: float) -> int:
    """Smallest k with P(Poisson(lam) > k) < p."""
    k, pmf, cdf = 0, math.exp(-lam), math.exp(-lam)
    while 1.0 - cdf >= p:
        k += 1
        pmf *= lam / k
        cdf += pmf
    return k


def test_robust_on_clean_data_reports_honest_statuses(flight: Flight) -> None:
    est = _run_table([flight.mcap, "--robust"], flight.dir / "est_r.csv")
    _status_consistent(est)
    e = _errors(est, flight.truth)
    # How many frames must be usable, from the data: the flight has no outliers, so every
    # frame with at least 4 tracked features (the minimum for a homography, 8 DOF from 2
    # equations per point) must be estimated; RANSAC may reject none of them.
    from vislog.io.logs.tracks_csv import read_tracks_csv

    tk = read_tracks_csv(str(flight.tracks))
    t_ns, n_obs = np.unique(tk.t_ns, return_counts=True)
    t_truth = np.rint(np.asarray(flight.truth["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    enough = np.zeros(t_truth.size, dtype=bool)
    enough[np.searchsorted(t_truth, t_ns[n_obs >= 4])] = True
    assert enough.sum() > 0.9 * t_truth.size  # the flight is what it claims (36 features)
    assert np.array_equal(e.index, np.arange(t_truth.size))  # one row per frame
    assert int(e.pose_ok.sum()) == int(enough.sum())
    assert np.array_equal(e.pose_ok, enough) and np.array_equal(e.vel_ok, enough)
    bound = np.sqrt(flight.crlb["pose_lin"])
    # Every frame reported usable is within 5 sigma of its bound.
    assert np.all(e.pos[e.pose_ok] < 5 * bound[e.index][e.pose_ok])
    # Inliers: with 2 px Gaussian noise per coordinate the transfer error of a clean point is
    # Rayleigh(σ = 2 px) at most (the fitted homography absorbs part of the noise), so it
    # exceeds the 8 px default threshold with probability exp(-8²/(2·2²)) = exp(-8). The
    # number of clean points RANSAC drops is then at most Poisson(λ = n_obs · e⁻⁸): above its
    # 1e-6 quantile the test fails (about 4 points expected of ~13,000).
    n_in = np.asarray(est["n_inliers"], dtype=np.int64)[e.pose_ok]
    n_feat = np.asarray(est["n_features"], dtype=np.int64)[e.pose_ok]
    assert np.all(n_in <= n_feat)
    lam = float(n_feat.sum()) * math.exp(-(8.0**2) / (2 * NOISE_PX**2))
    assert int((n_feat - n_in).sum()) <= _poisson_quantile(lam, 1e-6)


def test_sample_data_needs_no_flags_and_matches_its_truth(tmp_path: Path) -> None:
    if not SAMPLE.exists():
        pytest.skip("sample_data/landing.mcap is not committed yet")
    from vislog.io.mcap_log import read_log

    log = read_log(str(SAMPLE))
    assert log.truth is not None
    res = _vislog("estimate", SAMPLE)
    assert res.returncode == 0, res.stderr.decode()
    from vislog.io.tables import read_table

    path = tmp_path / "sample.csv"
    path.write_bytes(res.stdout)
    est = read_table(path)
    truth = {
        "t_s": log.truth.t_ns / 1e9,
        **{k: log.truth.p_w_b[:, j] for j, k in enumerate(("x_m", "y_m", "z_m"))},
        **{k: log.truth.q_w_b[:, j] for j, k in enumerate(("qw", "qx", "qy", "qz"))},
    }
    assert log.truth.v_b is not None and log.truth.omega_b is not None
    for j, k in enumerate(("vx_mps", "vy_mps", "vz_mps")):
        truth[k] = log.truth.v_b[:, j]
    for j, k in enumerate(("wx_radps", "wy_radps", "wz_radps")):
        truth[k] = log.truth.omega_b[:, j]
    e = _errors(est, truth)
    _status_consistent(est)
    # Every frame of the sample sees at least 4 features (test_sample_data.py checks that
    # each such frame is estimated and holds the errors to their Cramér-Rao bound).
    assert e.pose_ok.all()
    # A landing log from the simulator at <= 2 px noise, descending below 7 m: position error
    # scales with height (see the module docstring). The sample is a fixed file: bounds at
    # 1.5 x the values measured now, 3.07 % of the height and 1.70 deg RMS.
    z = -np.asarray(truth["z_m"], dtype=float)[e.index][e.pose_ok]
    assert _rms(e.pos[e.pose_ok] / z) < 0.046
    assert math.degrees(_rms(e.att[e.pose_ok])) < 2.55


# --------------------------------------------------------------------------------------------
# Pipes


def _shell(cmd: str, cwd: Path) -> subprocess.CompletedProcess[bytes]:
    py = sys.executable
    return subprocess.run(
        ["bash", "-o", "pipefail", "-c", cmd.replace("VISLOG", f"'{py}' -m vislog")],
        cwd=cwd, capture_output=True, timeout=120, check=False,
    )  # fmt: skip


def test_mcap_on_stdin_jsonl_to_head(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    if shutil.which("bash") is None or shutil.which("head") is None:
        pytest.skip("needs bash and head")
    res = _shell("cat run.mcap | VISLOG estimate - --format jsonl | head -n 5", flight.dir)
    # head closes the pipe early: vislog must not die with a traceback (exit 0 or SIGPIPE 141)
    assert res.returncode in (0, 141), res.stderr.decode()
    assert b"Traceback" not in res.stderr
    lines = res.stdout.decode().splitlines()
    assert len(lines) == 5
    rows = [json.loads(line) for line in lines]
    golden = GOLDEN.read_text().split()
    for i, row in enumerate(rows):
        assert list(row) == golden
        assert row["frame"] == i and row["pose_status"] == "ok"
        for k in ("x_m", "qz", "vx_mps", "d_m"):
            assert row[k] == pytest.approx(float(default_mcap[k][i]), rel=1e-12, abs=1e-12)


def test_csv_on_stdin(flight: Flight, default_mcap: dict[str, NDArray[np.generic]]) -> None:
    res = _vislog(
        "estimate", "-", "--calib", flight.calib, "--reference", flight.reference,
        stdin=flight.tracks.read_bytes(),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr.decode()
    assert b"Traceback" not in res.stderr
    path = flight.dir / "stdin_csv.csv"
    path.write_bytes(res.stdout)
    est = _read(path)
    assert list(est) == GOLDEN.read_text().split()
    np.testing.assert_allclose(est["x_m"].astype(float), default_mcap["x_m"].astype(float))
    np.testing.assert_array_equal(est["pose_status"], default_mcap["pose_status"])


@pytest.mark.parametrize("source", ["csv", "mcap"])
def test_a_log_given_as_a_pipe_path(
    source: str, flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    """`vislog estimate <(cat run.csv)`: a pipe is read once, whole (a file is memory-mapped)."""
    if shutil.which("bash") is None:
        pytest.skip("needs bash")
    log = "run/tracks.csv" if source == "csv" else "run.mcap"
    flags = "--calib run/camera.yaml --reference run/reference.yaml" if source == "csv" else ""
    res = _shell(f"VISLOG estimate <(cat {log}) {flags} -o piped_{source}.csv", flight.dir)
    assert res.returncode == 0, res.stderr.decode()
    est = _read(flight.dir / f"piped_{source}.csv")
    np.testing.assert_array_equal(est["pose_status"], default_mcap["pose_status"])
    np.testing.assert_allclose(
        est["x_m"].astype(float), default_mcap["x_m"].astype(float), rtol=1e-9, atol=1e-9
    )


def test_mcap_to_a_pipe_is_readable_by_the_mcap_library(flight: Flight) -> None:
    from mcap.reader import make_reader

    out = flight.dir / "piped.mcap"
    out.unlink(missing_ok=True)
    res = _shell("VISLOG estimate run.mcap --format mcap | cat > piped.mcap", flight.dir)
    assert res.returncode == 0, res.stderr.decode()
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic for c in summary.channels.values()}
        poses = [json.loads(m.data) for _, _, m in reader.iter_messages(["/vislog/estimate/pose"])]
    assert {"/vislog/estimate/pose", "/vislog/estimate/twist", "/vislog/tracks"} <= topics
    assert len(poses) == 361


# --------------------------------------------------------------------------------------------
# Golden columns


@pytest.mark.parametrize("fmt", ["csv", "parquet", "jsonl"])
def test_output_columns_match_the_golden_list(flight: Flight, fmt: str) -> None:
    golden = GOLDEN.read_text().split()
    assert golden[: len(LEADING)] == LEADING
    assert len(set(golden)) == len(golden)
    out = flight.dir / f"cols.{fmt}"
    code, _, stderr = _cli(flight.mcap, "-o", out, "--format", fmt, "--no-refine")
    assert code == 0, stderr
    if fmt == "csv":
        header = out.read_text().splitlines()[0].split(",")
    elif fmt == "parquet":
        import pyarrow.parquet as pq

        header = pq.read_schema(out).names
    else:
        header = list(json.loads(out.read_text().splitlines()[0]))
    assert header == golden


# --------------------------------------------------------------------------------------------
# Round trips


def test_estimate_mcap_passes_input_channels_through(
    flight: Flight, default_mcap: dict[str, NDArray[np.generic]]
) -> None:
    from mcap.reader import make_reader

    out = flight.dir / "est.mcap"
    code, _, stderr = _cli(flight.mcap, "-o", out)
    assert code == 0, stderr

    def counts(path: Path) -> tuple[dict[str, int], dict[str, list[bytes]]]:
        with path.open("rb") as f:
            r = make_reader(f)
            n: dict[str, int] = {}
            data: dict[str, list[bytes]] = {}
            for _, ch, msg in r.iter_messages():
                n[ch.topic] = n.get(ch.topic, 0) + 1
                data.setdefault(ch.topic, []).append(bytes(msg.data))
            return n, data

    n_in, d_in = counts(flight.mcap)
    n_out, d_out = counts(out)
    for topic in n_in:
        if topic.startswith("/vislog/estimate/"):
            continue  # the command's own estimates replace any in the input
        assert n_out.get(topic) == n_in[topic], topic
        assert d_out[topic] == d_in[topic], topic  # payloads passed through byte for byte
    for topic in ("pose", "twist", "status"):
        assert n_out[f"/vislog/estimate/{topic}"] == 361, topic
    pos = np.array(
        [
            [json.loads(b)["pose"]["position"][k] for k in "xyz"]
            for b in d_out["/vislog/estimate/pose"]
        ]
    )
    np.testing.assert_allclose(pos, _xyz(default_mcap, ("x_m", "y_m", "z_m")), rtol=1e-12)


def test_csv_to_mcap_to_csv_via_export_is_lossless(flight: Flight, tmp_path: Path) -> None:
    from vislog.io.logs.tracks_csv import read_tracks_csv

    log = tmp_path / "from_csv.mcap"
    res = _vislog(
        "export", flight.tracks, "--calib", flight.calib, "--reference", flight.reference,
        "--truth", flight.dir / "run" / "truth.csv", "-o", log,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr.decode()
    back = tmp_path / "back"
    res = _vislog("export", log, "-o", back)
    assert res.returncode == 0, res.stderr.decode()
    a, b = read_tracks_csv(str(flight.tracks)), read_tracks_csv(str(back / "tracks.csv"))
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    ta, tb = _read(flight.dir / "run" / "truth.csv"), _read(back / "truth.csv")
    # Times are int64 ns in the log: exact in ns (the float t_s text may differ by an ulp).
    np.testing.assert_array_equal(
        np.rint(ta["t_s"].astype(float) * 1e9).astype(np.int64),
        np.rint(tb["t_s"].astype(float) * 1e9).astype(np.int64),
    )
    for k in ("x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wz_radps"):
        np.testing.assert_array_equal(ta[k].astype(float), tb[k].astype(float), err_msg=k)
    qa = np.stack([ta[k] for k in ("qw", "qx", "qy", "qz")], 1).astype(float)
    qb = np.stack([tb[k] for k in ("qw", "qx", "qy", "qz")], 1).astype(float)
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-15)
    # The rebuilt MCAP estimates exactly like the CSV it came from.
    e1, e2 = flight.dir / "rt1.csv", flight.dir / "rt2.csv"
    c1 = _cli(log, "-o", e1)
    c2 = _cli(flight.tracks, "--calib", flight.calib, "--reference", flight.reference, "-o", e2)
    assert c1[0] == 0 and c2[0] == 0, (c1[2], c2[2])
    assert e1.read_bytes() == e2.read_bytes()


def test_summary_line_on_stderr(flight: Flight) -> None:
    code, stdout, stderr = _cli(flight.mcap, "--no-refine", "--format", "jsonl")
    assert code == 0
    rows = [json.loads(x) for x in io.StringIO(stdout).read().splitlines()]
    assert len(rows) == 361
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog estimate: 361 frames, pose ok 361")
