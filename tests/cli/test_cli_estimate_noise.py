"""``vislog estimate --noise-px/--flow-noise-pxps``: the known noise reaches the covariances.

Truth: with a known noise the Gauss-Newton covariance is ``σ² (J^T J)^{-1}``, so the pose std
columns scale exactly with ``σ`` (doubling it doubles them), and they equal what the Python API
(:func:`~vislog.estimation.pipeline.estimate_tracks` with ``noise_px``) gives on the same log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner

from vislog.io.tables import read_table

LANDING = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"
POSE_STD = ["x_std_m", "y_std_m", "z_std_m", "rx_std_rad", "ry_std_rad", "rz_std_rad"]
VEL_STD = ["vx_std_mps", "vy_std_mps", "vz_std_mps", "wx_std_radps", "wy_std_radps", "wz_std_radps"]


def _vislog(*args: str | Path) -> tuple[int, str, str]:
    from vislog.cli.main import app

    res = CliRunner().invoke(app, list(map(str, args)))
    return res.exit_code, res.stdout, res.stderr


def test_the_known_noise_scales_the_pose_std_and_equals_the_api(tmp_path: Path) -> None:
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.io.logs.mcap.reader import read_log

    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _vislog("estimate", LANDING, "--noise-px", "1.5", "-o", a)[0] == 0
    code, _, err = _vislog(
        "estimate", LANDING, "--noise-px", "3", "--flow-noise-pxps", "4", "-o", b
    )
    assert code == 0, err
    ta, tb = read_table(a), read_table(b)
    ok = np.asarray(ta["pose_status"]) == "ok"
    assert ok.sum() > 600
    for c in POSE_STD:
        sa, sb = np.asarray(ta[c], float)[ok], np.asarray(tb[c], float)[ok]
        np.testing.assert_allclose(sb, 2.0 * sa, rtol=1e-9)
    log = read_log(LANDING)
    api = estimate_tracks(
        log.tracks, log.camera, log.reference, noise_px=3.0, flow_noise_pxps=4.0
    ).columns()
    for c in POSE_STD + VEL_STD:
        np.testing.assert_allclose(
            np.asarray(tb[c], float), np.asarray(api[c], float), rtol=1e-12, equal_nan=True
        )


@pytest.mark.parametrize("flag", ["--noise-px", "--flow-noise-pxps"])
@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_a_noise_that_is_not_positive_is_one_line_exit_2(flag: str, value: str) -> None:
    code, out, err = _vislog("estimate", LANDING, flag, value)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error:") and flag in lines[0], err
