"""Report plots: written, valid images of the expected size, deterministic, headless."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from vislog.evaluation import PoseSeries, evaluate
from vislog.geometry.so3 import matrix_from_euler_zyx, quat_wxyz_from_matrix
from vislog.viz.plots import DPI, figure_states, save_figure, write_report_plots

EXPECTED_INCHES = {
    "states": (10.0, 9.0),
    "velocities": (12.0, 8.0),
    "trajectory": (12.0, 5.5),
    "errors_time": (10.0, 2.4 * 4 + 1.0),  # position, attitude, velocity, angular velocity
    "error_vs_height": (12.0, 5.0),
    "error_cdf": (11.0, 8.0),
}


def _descent(seed: int = 0) -> tuple[PoseSeries, PoseSeries]:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 10.0, 0.02)
    p = np.column_stack([2 * np.exp(-t / 4), np.exp(-t / 4), -(6 - 0.55 * t)])
    yaw = 0.4 * np.exp(-t / 3)
    q = quat_wxyz_from_matrix(matrix_from_euler_zyx(0 * t, 0 * t, yaw))
    v = rng.normal(size=(t.size, 3)) * 0.1
    w = rng.normal(size=(t.size, 3)) * 0.01
    truth = PoseSeries(t_s=t, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)
    k = np.arange(0, t.size, 3)
    pe = p[k] + rng.normal(size=(k.size, 3)) * 0.02 * (-p[k, 2:3])
    pe[::17] = np.nan
    est = PoseSeries(
        t_s=t[k],
        p_w_b=pe,
        q_w_b=q[k],
        v_b=v[k] + 0.05,
        omega_b=w[k] - 0.002,
        frame=np.arange(k.size),
    )
    return est, truth


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    assert head[12:16] == b"IHDR"
    w, h = struct.unpack(">II", head[16:24])
    return w, h


def test_report_plots_are_valid_pngs_of_the_expected_size(tmp_path: Path) -> None:
    est, truth = _descent()
    rep = evaluate(est, truth)
    paths = write_report_plots(tmp_path, rep, est, truth)
    assert sorted(p.stem for p in paths) == sorted(EXPECTED_INCHES)
    for path in paths:
        w_in, h_in = EXPECTED_INCHES[path.stem]
        assert _png_size(path) == (round(w_in * DPI), round(h_in * DPI)), path.name
        img = imread(path)
        assert img.shape[:2] == (round(h_in * DPI), round(w_in * DPI))
        assert float(np.std(img[..., :3])) > 0.05  # not blank
    assert not list(tmp_path.glob(".*tmp"))


def test_plots_are_deterministic_and_svg_has_no_date(tmp_path: Path) -> None:
    est, truth = _descent()
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    save_figure(figure_states(truth, est), a)
    save_figure(figure_states(truth, est), b)
    assert a.read_bytes() == b.read_bytes()
    assert b"Software" not in a.read_bytes()
    s1, s2 = tmp_path / "a.svg", tmp_path / "b.svg"
    save_figure(figure_states(truth, est), s1, "svg")
    save_figure(figure_states(truth, est), s2, "svg")
    assert s1.read_bytes() == s2.read_bytes()
    text = s1.read_text()
    assert text.lstrip().startswith("<?xml") and "<dc:date>" not in text
    with pytest.raises(ValueError, match="plot format"):
        save_figure(figure_states(truth, est), tmp_path / "x.gif", "gif")


def test_plots_without_velocities_or_with_few_frames(tmp_path: Path) -> None:
    est, truth = _descent()
    est = PoseSeries(t_s=est.t_s[:3], p_w_b=est.p_w_b[1:4], q_w_b=est.q_w_b[:3])
    truth = PoseSeries(t_s=truth.t_s, p_w_b=truth.p_w_b, q_w_b=truth.q_w_b)
    rep = evaluate(est, truth)
    names = {p.stem for p in write_report_plots(tmp_path, rep, est, truth, fmt="svg")}
    assert "velocities" not in names
    assert (tmp_path / "errors_time.svg").exists()


def test_plotting_uses_no_pyplot() -> None:
    code = (
        "import sys, numpy as np;"
        "from vislog.viz.plots import figure_states, save_figure;"
        "from vislog.evaluation import PoseSeries;"
        "s = PoseSeries(t_s=np.arange(3.0), p_w_b=np.zeros((3, 3)), q_w_b=np.tile([1.0,0,0,0],(3,1)));"
        "import io; figure_states(s, s).savefig(io.BytesIO(), format='png');"
        "print('matplotlib.pyplot' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_estimator_label_appears_in_the_legends() -> None:
    from vislog.viz.plots import figure_trajectory

    est, truth = _descent()
    for fig in (figure_states(truth, est, label="vision 2px"),
                figure_trajectory(truth, est, label="vision 2px")):  # fmt: skip
        texts = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
        assert "vision 2px" in texts and "truth" in texts
