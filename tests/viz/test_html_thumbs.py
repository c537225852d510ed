"""``vislog report --source``: thumbnails of the worst and the failed frames on the page.

The source is a video written by OpenCV's VideoWriter whose frame ``k`` is uniformly gray at a
level known per frame, and a tracks CSV written by pandas with four features at known pixels: a
thumbnail must be the frame its caption names (its gray level), carry the features drawn at
their pixels, and the chosen frames must be the failed ones and the largest errors of
``errors.csv``. The browser checks (images decoded) are in ``test_html_browser.py``.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from _cli import CliRunner, app_with
from _report_pages import FAILED, TRACK_PX, frame_gray, write_case, write_video_and_tracks

from vislog.cli.report import register
from vislog.cli.report_thumbs import N_FAILED, N_WORST, pick_frames
from vislog.evaluation.series import PoseSeries

SPIKE = (120, 3.0)
_THUMB = re.compile(
    r'<figure class="thumb" data-frame="(\d+)"><img src="data:image/jpeg;base64,([^"]+)"'
    r"[^>]*><figcaption>([^<]*)</figcaption>"
)


def _run(*args: object) -> tuple[int, str, str]:
    app: typer.Typer = app_with(register)
    res = CliRunner().invoke(app, ["report", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("thumbs")
    truth, est = write_case(d, spike=SPIKE)
    video, tracks = write_video_and_tracks(d)
    out = d / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only", "--source", video,
                        "--tracks", tracks)  # fmt: skip
    assert code == 0, err
    return {"out": out, "video": video, "tracks": tracks, "est": est, "truth": truth}


def _thumbs(page: Path) -> dict[int, tuple[np.ndarray, str]]:
    import cv2

    out = {}
    for m in _THUMB.finditer(page.read_text(encoding="utf-8")):
        img = cv2.imdecode(np.frombuffer(base64.b64decode(m.group(2)), np.uint8), cv2.IMREAD_COLOR)
        out[int(m.group(1))] = (img, m.group(3))
    return out


def test_thumbnails_are_the_failed_and_the_worst_frames(case: dict[str, Path]) -> None:
    thumbs = _thumbs(case["out"] / "index.html")
    err = pd.read_csv(case["out"] / "errors.csv")
    worst = set(err.dropna(subset=["err_3d_m"]).nlargest(N_WORST, "err_3d_m")["frame"])
    assert SPIKE[0] in worst
    assert set(thumbs) == set(FAILED) | worst
    for f in FAILED:
        assert "failed" in thumbs[f][1] and "too_few_points" in thumbs[f][1]
    for f in worst:
        e = float(err.loc[err["frame"] == f, "err_3d_m"].iloc[0])
        assert "largest error" in thumbs[f][1] and f"error {e:.3g} m" in thumbs[f][1]


def test_each_thumbnail_is_its_frame_with_the_tracks_drawn(case: dict[str, Path]) -> None:
    for f, (img, caption) in _thumbs(case["out"] / "index.html").items():
        assert img.shape == (120, 160, 3)  # under 320 px wide: full size
        assert f"frame {f};" in caption and "4 features drawn" in caption
        assert "n_features 16" in caption  # the table's own count
        # away from the drawings the image is the frame's gray level (two JPEG codings)
        assert abs(float(np.median(img[50:70, 60:100])) - frame_gray(f)) <= 4, f
        green = img[..., 1].astype(int) - img[..., [0, 2]].max(axis=2).astype(int)
        assert green[50:70, 60:100].max() < 20, f  # between the features: no mark
        for u, v in TRACK_PX.values():  # a green circle (radius 4 px) around each pixel
            u0, v0 = int(u), int(v)
            assert green[v0 - 6 : v0 + 7, u0 - 6 : u0 + 7].max() > 60, (f, u, v)


def test_without_tracks_the_page_says_nothing_is_drawn(
    case: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "rep"
    code, _, err = _run(case["est"], "-t", case["truth"], "-o", out, "--html-only",
                        "--source", case["video"])  # fmt: skip
    assert code == 0, err
    text = (out / "index.html").read_text()
    assert "no --tracks log given: the detected features are not drawn" in text
    for f, (img, caption) in _thumbs(out / "index.html").items():
        assert "features drawn" not in caption
        spread = img.astype(int).max(axis=2) - img.astype(int).min(axis=2)
        assert spread.max() <= 8, f  # gray everywhere: nothing drawn


def test_a_page_without_a_valid_frame_still_shows_the_failed_frames(tmp_path: Path) -> None:
    truth, est = write_case(tmp_path, all_failed=True)
    video, tracks = write_video_and_tracks(tmp_path)
    out = tmp_path / "rep"
    code, _, err = _run(est, "-t", truth, "-o", out, "--html-only", "--source", video,
                        "--tracks", tracks)  # fmt: skip
    assert code == 0, err
    text = (out / "index.html").read_text()
    assert "No valid frame" in text and "plotly-graph-div" not in text
    assert len(_thumbs(out / "index.html")) == N_FAILED


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--tracks", "t.csv"], "--tracks and --image-topic go with --source"),
        (["--source", "v.avi", "--no-html"], "needs -o DIR and the page"),
    ],
)
def test_source_flags_misused_are_usage_errors(
    case: dict[str, Path], args: list[str], needle: str
) -> None:
    code, _, err = _run(case["est"], "-t", case["truth"], "-o", case["out"].parent / "x", *args)
    assert code == 2 and needle in err and "Traceback" not in err


def test_a_missing_source_is_one_line_and_no_output(case: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "rep"
    code, _, err = _run(case["est"], "-t", case["truth"], "-o", out, "--source",
                        tmp_path / "nope.mp4")  # fmt: skip
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("vislog: error:"), err
    assert "nope.mp4" in lines[0]
    assert not out.exists() or not any(out.iterdir())  # read before anything is written


def test_a_missing_track_log_is_one_line_naming_the_option(
    case: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "rep"
    code, _, err = _run(case["est"], "-t", case["truth"], "-o", out, "--source", case["video"],
                        "--tracks", tmp_path / "none.mcap")  # fmt: skip
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1, err
    assert lines[0].startswith("vislog: error: --tracks ") and "none.mcap: no such file" in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_pick_frames_one_of_each_failure_first_then_spread() -> None:
    n = 100
    status = np.array(["ok"] * n, dtype=object)
    status[10:60] = "too_few_points"
    status[[70, 71]] = "degenerate"
    nan = np.full(n, np.nan)
    p = np.zeros((n, 3))
    p[status != "ok"] = np.nan
    est = PoseSeries(t_s=np.arange(n) * 0.1, p_w_b=p, q_w_b=np.tile([1.0, 0, 0, 0], (n, 1)),
                     pose_status=status, velocity_status=status, frame=np.arange(n) + 1000)  # fmt: skip
    errors = {"frame": np.arange(n) + 1000, "err_3d_m": np.where(status == "ok", np.arange(n), nan)}
    rows = pick_frames(est, errors, n_worst=3, n_failed=4)
    failed = [r for r, why in rows if why == "failed"]
    worst = [r for r, why in rows if why == "largest error"]
    assert len(failed) == 4 and {10, 70} <= set(failed)
    assert worst == [97, 98, 99]
    assert [r for r, _ in rows] == sorted(r for r, _ in rows)
