"""``vislog report``'s interactive page (``index.html``) as files: one self-contained file, its
numbers equal to the JSON summary's, decimation that keeps spikes, the flags, bad input.

The browser checks (drawn plots, hover, screenshots) are in ``test_html_browser.py``.
"""

from __future__ import annotations

import errno
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with
from _report_pages import FAILED, page_figures, write_case

from vislog.cli.report import register
from vislog.viz.decimate import DEFAULT_POINTS


def _run(*args: object) -> tuple[int, str, str]:
    app: typer.Typer = app_with(register)
    res = CliRunner().invoke(app, ["report", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def test_page_is_one_self_contained_file_beside_the_pngs(tmp_path: Path) -> None:
    from plotly.offline import get_plotlyjs

    truth, est = write_case(tmp_path)
    code, _, err = _run(est, "-t", truth, "-o", tmp_path / "rep")
    assert code == 0, err
    page = tmp_path / "rep" / "index.html"
    text = page.read_text(encoding="utf-8")
    assert get_plotlyjs() in text  # plotly's own bundle, inlined
    assert not re.search(r"<script[^>]+src=", text) and "<link" not in text
    assert (tmp_path / "rep" / "states.png").is_file()  # today's figures are still there
    assert {"fig-trajectory", "fig-time", "fig-height"} <= set(page_figures(page))


def test_metrics_and_gates_on_the_page_are_the_summary_s(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path)
    out = tmp_path / "rep"
    code, _, _ = _run(est, "-t", truth, "-o", out, "--html-only",
                      "--fail-above", "pos_rmse_m=10", "--fail-above", "vel_max_mps=1e-9")  # fmt: skip
    assert code == 4
    summary = json.loads((out / "summary.json").read_text())
    text = (out / "index.html").read_text()
    rmse = summary["pos_err_m"]["rmse"]
    row = re.search(
        r'<td class="text">pos_err_m</td><td class="text">m</td><td data-v="(\d+)">\d+</td><td data-v="([^"]+)">',
        text,
    )
    assert row is not None
    assert int(row.group(1)) == summary["pos_err_m"]["n"] == 200 - len(FAILED)
    assert float(row.group(2)) == pytest.approx(rmse, rel=1e-12)
    assert re.search(r">pos_rmse_m</td>.*?<td class=\"pass text\">passed</td>", text)
    assert re.search(r">vel_max_mps</td>.*?<td class=\"fail text\">BREACHED</td>", text)
    assert not any(p.suffix == ".png" for p in out.iterdir())  # --html-only


def test_no_html_writes_no_page(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path)
    code, _, _ = _run(est, "-t", truth, "-o", tmp_path / "rep", "--no-html", "--no-plots")
    assert code == 0
    assert _files(tmp_path / "rep") == {"errors.csv", "summary.json"}
    code, _, err = _run(est, "-t", truth, "-o", tmp_path / "r2", "--no-html", "--html-only")
    assert code == 2 and "--html-only" in err


def test_long_table_is_decimated_and_keeps_its_spike(tmp_path: Path) -> None:
    n = 20_000
    truth, est = write_case(tmp_path, n_est=n, spike=(12_345, 7.0))
    out = tmp_path / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only")
    assert code == 0, err
    figs = page_figures(out / "index.html")
    north = [
        tr for tr in figs["fig-time"] if tr.get("name") == "est" and tr.get("yaxis", "y") == "y"
    ]
    assert len(north) == 1
    y = np.asarray(north[0]["y"], dtype=float)
    x_true = np.asarray(north[0]["x"], dtype=float)
    assert y.size <= DEFAULT_POINTS
    import pandas as pd

    table = pd.read_csv(est)
    assert np.nanmax(y) == np.float32(table["x_m"].max())  # the spike frame is on the page
    assert 12_345 in set(np.asarray(north[0]["customdata"]).astype(int).tolist())
    assert np.all(np.diff(x_true) >= 0)
    text = (out / "index.html").read_text()
    assert f'<td data-v="{y.size}">{y.size}</td><td data-v="{n - len(FAILED)}">' in text
    assert len(pd.read_csv(out / "errors.csv")) == n  # the CSV keeps every frame


def test_bands_are_the_table_s_one_sigma(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path)
    out = tmp_path / "rep"
    assert _run(est, "-t", truth, "-o", out, "--html-only")[0] == 0
    figs = page_figures(out / "index.html")["fig-time"]
    north = next(tr for tr in figs if tr.get("name") == "est" and tr.get("yaxis", "y") == "y")
    upper = next(tr for tr in figs if tr.get("name") == "est ±1σ" and tr.get("yaxis", "y") == "y")
    i = figs.index(upper)
    lower = figs[i - 1]
    import pandas as pd

    table = pd.read_csv(est).set_index("t_s")
    xs = np.asarray(upper["x"], dtype=float)
    up, lo = np.asarray(upper["y"], dtype=float), np.asarray(lower["y"], dtype=float)
    np.testing.assert_allclose(up - lo, 0.1, atol=1e-6)  # the page holds float32 values
    np.testing.assert_allclose(up - 0.05, table.loc[xs, "x_m"], atol=1e-6)
    assert north["mode"] == "lines+markers"


def test_smoothed_table_draws_raw_beside_smoothed(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path, raw_offset_m=0.5)
    out = tmp_path / "rep"
    assert _run(est, "-t", truth, "-o", out, "--html-only")[0] == 0
    figs = page_figures(out / "index.html")["fig-time"]
    north = {tr.get("name"): tr for tr in figs if tr.get("yaxis", "y") == "y"}
    smooth, raw = north["est (smoothed)"], north["est (per-frame raw)"]
    np.testing.assert_allclose(
        np.asarray(raw["y"], float) - np.asarray(smooth["y"], float), 0.5, atol=1e-6
    )


def test_a_late_clock_is_named_on_the_page(tmp_path: Path) -> None:
    """Estimate stamps 0.4 s late: the page gives the offset found (within a frame period of
    -0.4 s, at 25 Hz) as a warning, the same value as stderr."""
    truth, est = write_case(tmp_path, t_shift_s=0.4)
    out = tmp_path / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only", "--t-max-diff", "0.05")
    assert code == 0
    text = (out / "index.html").read_text()
    m = re.search(
        r'<p class="warning">The estimates match the truth best at t_offset = (-?[\d.]+) s', text
    )
    assert m is not None and abs(float(m.group(1)) + 0.4) < 0.04
    said = re.search(r"try --t-offset (-?[\d.]+)", err)
    assert said is not None and f"try --t-offset {said.group(1)}." in text


def test_comparison_page_overlays_every_table(tmp_path: Path) -> None:
    truth, a = write_case(tmp_path, name="a", seed=1)
    _, b = write_case(tmp_path, name="b", seed=2)
    out = tmp_path / "cmp"
    code, _, err = _run(a, b, "-t", truth, "-o", out)
    assert code == 0, err
    figs = page_figures(out / "index.html")
    groups = {tr.get("legendgroup") for tr in figs["fig-time"]}
    assert {"a", "b", "truth"} <= groups
    for fig in ("fig-trajectory", "fig-height"):
        assert {"a", "b"} <= {tr.get("legendgroup") for tr in figs[fig]}
    assert not (out / "a" / "index.html").exists()


def test_a_table_without_a_valid_frame_says_so(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path, all_failed=True)
    out = tmp_path / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only")
    assert code == 0, err
    text = (out / "index.html").read_text()
    assert "No valid frame: none of the 200 frames of est has a valid pose or velocity" in text
    assert "too_few_points 200" in text
    assert "plotly-graph-div" not in text  # words, not an empty plot


def test_a_page_that_cannot_be_written_leaves_nothing_half_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The disk fills while the page (MBs) is written: one line, exit 1, no page, no temp file."""
    truth, est = write_case(tmp_path)
    real = os.fsync

    def fsync(fd: int) -> None:
        if os.fstat(fd).st_size > 1_000_000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only")
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error:") and "index.html" in lines[0]
    assert "Traceback" not in err
    assert not (out / "index.html").exists()
    assert _files(out) <= {"errors.csv", "summary.json"}
