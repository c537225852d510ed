"""The bundled sample log is reproducible from its documented command and estimates as documented."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _crlb import pose_velocity_crlb

from vislog.io.mcap_log import read_log

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"


def _avx2_kernels_env() -> dict[str, str]:
    """The environment that runs numpy and OpenBLAS on their AVX2 kernels, as the sample was made.

    The landing is a closed loop, so the last bits of a floating-point result can move a feature
    across the image border and change the flight. numpy's AVX-512 loops (e.g. ``sin``, ``exp``)
    and OpenBLAS's SkylakeX kernels round differently from the AVX2 ones: on an AVX-512 machine the
    regenerated log diverged from the sample after 348 of 681 truth samples (1.6 cm at most).
    ``sample_data/README.md`` gives the same variables for regenerating the file bit for bit.
    """
    import numpy as np

    env = dict(os.environ, OPENBLAS_CORETYPE="Haswell")
    env.pop("OPENBLAS_L2_SIZE", None)
    features = np._core._multiarray_umath.__cpu_features__
    if features.get("X86_V4"):
        env["NPY_DISABLE_CPU_FEATURES"] = "X86_V4"
    return env


@pytest.mark.slow
def test_sample_log_regenerates_from_its_command(tmp_path: Path) -> None:
    out = tmp_path / "landing.mcap"
    subprocess.run(
        [sys.executable, "-m", "vislog", "simulate", "-o", str(out), "--seed", "0"],
        check=True,
        capture_output=True,
        env=_avx2_kernels_env(),
    )
    a, b = read_log(SAMPLE), read_log(out)
    # The landing is a closed loop: any change of the estimators' floating-point results moves the
    # flight. When this fails after such a change, regenerate the sample with the command above.
    assert a.tracks is not None and b.tracks is not None
    assert a.tracks.n_observations == b.tracks.n_observations, (
        "sample_data/landing.mcap no longer matches `vislog simulate -o sample_data/landing.mcap "
        "--seed 0`: regenerate it (and docs/figures/fig4_*.png) with that command"
    )
    np.testing.assert_array_equal(a.tracks.frame, b.tracks.frame)
    np.testing.assert_array_equal(a.tracks.feature_id, b.tracks.feature_id)
    np.testing.assert_allclose(a.tracks.u_px, b.tracks.u_px, rtol=0, atol=1e-9)
    assert a.truth is not None and b.truth is not None
    np.testing.assert_allclose(a.truth.p_w_b, b.truth.p_w_b, rtol=0, atol=1e-9)
    assert a.metadata.get("touchdown") == b.metadata.get("touchdown")


def test_quick_start_command_estimates_the_sample_against_its_truth(tmp_path: Path) -> None:
    out = tmp_path / "estimates.csv"
    res = subprocess.run(
        [sys.executable, "-m", "vislog", "estimate", str(SAMPLE), "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    import pandas as pd

    est = pd.read_csv(out)
    log = read_log(SAMPLE)
    truth, tracks = log.truth, log.tracks
    assert truth is not None and tracks is not None
    assert log.camera is not None and log.reference is not None
    # Every frame with at least 4 tracked features (a homography's minimum) is estimated.
    t_ns, n_obs = np.unique(tracks.t_ns[np.isfinite(tracks.u_px)], return_counts=True)
    est_t_ns = np.rint(est["t_s"].to_numpy() * 1e9).astype(np.int64)
    ok = est["pose_status"].to_numpy() == "ok"
    assert np.array_equal(np.sort(est_t_ns[ok]), t_ns[n_obs >= 4])
    t_truth = truth.t_ns * 1e-9
    idx = np.searchsorted(t_truth, est["t_s"].to_numpy())
    idx = np.clip(idx, 0, len(t_truth) - 1)
    assert np.abs(t_truth[idx] - est["t_s"].to_numpy()).max() < 1e-6
    err = est[["x_m", "y_m", "z_m"]].to_numpy() - truth.p_w_b[idx]
    e2 = np.sum(err**2, axis=1)[ok]
    # The bound from the problem: the per-frame Cramér-Rao bound of the position given the
    # log's own noise model (its metadata: 2 px Gaussian pixel noise) and the true poses and
    # pad points (tests/_crlb.py). The default (refined, maximum-likelihood) estimator attains
    # it: RMS error in [0.8, 1.25] x the bound's RMS and normalized squared error of mean ~1,
    # as in test_cli_estimate.py; 681 frames make the sample RMS stable to a few per cent.
    sim = log.metadata["simulation"]
    crlb = pose_velocity_crlb(
        tracks, log.camera, log.reference,
        {
            "t_s": truth.t_ns * 1e-9,
            **{k: truth.p_w_b[:, j] for j, k in enumerate(("x_m", "y_m", "z_m"))},
            **{k: truth.q_w_b[:, j] for j, k in enumerate(("qw", "qx", "qy", "qz"))},
        },
        noise_px=float(sim["noise_px"]), flow_noise_pxps=float(sim["flow_noise_pxps"]),
    )["pose_lin"][idx[ok]]  # fmt: skip
    bound = float(np.sqrt(crlb.mean()))
    rmse = float(np.sqrt(e2.mean()))
    assert 0.8 * bound < rmse < 1.25 * bound  # measured: 0.132 m against 0.135 m
    assert 0.7 < float(np.mean(e2 / crlb)) < 1.4
    # The worst frame: P(chi²(1) > 4.5²) ~ 7e-6 per frame, ~0.5 % over 681 frames.
    assert np.all(np.sqrt(e2 / crlb) < 4.5)
