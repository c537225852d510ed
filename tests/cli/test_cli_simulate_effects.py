"""``vislog simulate --video --camera-effects``: the camera effects reach the rendered video.

Truth: the closed form of the effects set (half the exposure, the cos^4 falloff) against the
same flight's video without them; the effects themselves are tested in
``tests/io/test_degradations.py``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from _cli import CliRunner

from vislog.cli.main import app


def _frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float64))
    cap.release()
    return out


def test_video_with_exposure_and_vignetting(tmp_path: Path) -> None:
    base = ["simulate", "--duration", "0.2", "--camera-hz", "10", "--seed", "2"]
    plain, dim = tmp_path / "plain.mp4", tmp_path / "dim.mp4"
    res = CliRunner().invoke(app, [*base, "-o", str(tmp_path / "a.mcap"), "--video", str(plain)])
    assert res.exit_code == 0, res.stderr
    res = CliRunner().invoke(
        app,
        [*base, "-o", str(tmp_path / "b.mcap"), "--video", str(dim),
         "--camera-effects", "exposure_ev=-1, vignetting=1, exposure_s=0.005"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    a, b = _frames(plain), _frames(dim)
    assert len(a) == len(b) == 3
    f = 400.0  # the simulator's default camera_f_px (docs/simulation.md)
    for (v0, u0), r in (((220, 300), 0.0), ((0, 0), np.hypot(299.5, 219.5))):
        patch = (slice(v0, v0 + 40), slice(u0, u0 + 40))
        ratio = np.mean([fb[patch].mean() / fa[patch].mean() for fa, fb in zip(a, b, strict=True)])
        expected = 0.5 * np.cos(np.arctan(r / f)) ** 4  # -1 EV, then cos^4 at the patch
        assert abs(ratio - expected) < 0.03, (ratio, expected)


def test_camera_effects_errors_are_usage_errors(tmp_path: Path) -> None:
    for args, needle in (
        (["--camera-effects", "gamma=2"], "--video"),
        (["--video", str(tmp_path / "v.mp4"), "--camera-effects", "blur=2"], "blur"),
        (["--video", str(tmp_path / "v.mp4"), "--camera-effects", "vignetting=2"], "vignetting"),
    ):
        res = CliRunner().invoke(app, ["simulate", "-o", str(tmp_path / "x.mcap"), *args])
        assert res.exit_code == 2, res.stderr
        assert needle in res.stderr and res.stderr.count("\n") == 1
        assert not (tmp_path / "x.mcap").exists()
