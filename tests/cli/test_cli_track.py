"""``vislog track`` and ``vislog estimate VIDEO`` end to end on a simulated flight's video."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with

from vislog.cli.estimate import register as register_estimate
from vislog.cli.simulate import register as register_simulate
from vislog.cli.track import register as register_track
from vislog.errors import EXIT_TRUNCATED
from vislog.io.config.reference import load_reference
from vislog.io.logs.tracks_csv import read_tracks_csv
from vislog.io.mcap_log import read_log
from vislog.io.tables import read_table


def _app() -> typer.Typer:
    return app_with(register_simulate, register_track, register_estimate)


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 s of the default flight (7 m up), 15 Hz camera, with its video and a reference YAML
    that has the reference image but no features."""
    d = tmp_path_factory.mktemp("cli_track")
    code, _, err = _run(
        "simulate", "-o", d / "run.mcap", "--csv-dir", d / "run", "--video", d / "run.mp4",
        "--duration", "3", "--camera-hz", "15", "--seed", "2",
    )  # fmt: skip
    assert code == 0, err
    (d / "nofeat.yaml").write_text(
        "distance_m: 2.0\nnormal_c0: [0.0, 0.0, 1.0]\nimage: run_reference.png\n"
    )
    return d


def _truth_position_error(flight: Path, est_csv: Path) -> np.ndarray:
    truth = read_table(flight / "run" / "truth.csv")
    est = read_table(est_csv)
    f = est["frame"].astype(np.int64)
    p = np.column_stack([est[k] for k in ("x_m", "y_m", "z_m")])
    pt = np.column_stack([truth[k][f] for k in ("x_m", "y_m", "z_m")])
    return np.asarray(np.linalg.norm(p - pt, axis=1))


def test_track_to_csv_then_estimate(flight: Path) -> None:
    out = flight / "tracks.csv"
    code, stdout, err = _run(
        "track", flight / "run.mp4", "--calib", flight / "run" / "camera.yaml",
        "--reference", flight / "nofeat.yaml", "-o", out, "--max-features", "40",
    )  # fmt: skip
    assert code == 0, err
    assert stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog track: 46 frames, pad tracked in 46")
    assert "detected in the reference image" in lines[0]
    tracks = read_tracks_csv(out)
    ref_yaml = flight / "tracks_reference.yaml"
    ref = load_reference(ref_yaml)
    assert 4 <= ref.feature_ids.size <= 40
    assert np.isin(tracks.feature_id, ref.feature_ids).all()
    assert np.array_equal(np.unique(tracks.frame), np.arange(46))
    assert (
        ref.image_path is not None
        and Path(ref.image_path).resolve() == (flight / "run_reference.png").resolve()
    )
    est = flight / "est_csv.csv"
    code, _, err = _run(
        "estimate", out, "--calib", flight / "run" / "camera.yaml", "--reference", ref_yaml,
        "-o", est,
    )  # fmt: skip
    assert code == 0, err
    e = _truth_position_error(flight, est)
    assert e.size == 46 and np.sqrt(np.mean(e**2)) < 0.05


def test_track_to_mcap_is_a_complete_log(flight: Path) -> None:
    out = flight / "tracks.mcap"
    ann = flight / "annotated.mcap"
    code, _, err = _run(
        "track", flight / "run.mp4", "--calib", flight / "run" / "camera.yaml",
        "--reference", flight / "nofeat.yaml", "-o", out, "--annotate", ann,
    )  # fmt: skip
    assert code == 0, err
    assert ann.stat().st_size > 46 * 5000  # 46 JPEG frames
    log = read_log(out)
    assert log.camera is not None and log.camera.width == 640
    assert log.reference is not None and log.reference.feature_ids.size >= 4
    assert log.reference_image_png is not None
    assert log.reference_image_png == (flight / "run_reference.png").read_bytes()
    assert log.tracks is not None and log.tracks.has_velocities
    # The log needs no flags to be estimated.
    est = flight / "est_mcap.csv"
    code, _, err = _run("estimate", out, "-o", est)
    assert code == 0, err
    e = _truth_position_error(flight, est)
    assert np.sqrt(np.mean(e**2)) < 0.05


def test_estimate_reads_the_video_directly(flight: Path) -> None:
    est_v = flight / "est_video.csv"
    code, _, err = _run(
        "estimate", flight / "run.mp4", "--calib", flight / "run" / "camera.yaml",
        "--reference", flight / "nofeat.yaml", "-o", est_v,
    )  # fmt: skip
    assert code == 0, err
    # Same tracker, same tracks: the same numbers as estimating `vislog track`'s output.
    out = flight / "tracks_same.mcap"
    assert _run("track", flight / "run.mp4", "--calib", flight / "run" / "camera.yaml",
                "--reference", flight / "nofeat.yaml", "-o", out)[0] == 0  # fmt: skip
    est_t = flight / "est_track.csv"
    assert _run("estimate", out, "-o", est_t)[0] == 0
    a, b = read_table(est_v), read_table(est_t)
    for k in ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_mps", "wz_radps"):
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-9)
    e = _truth_position_error(flight, est_v)
    assert np.sqrt(np.mean(e**2)) < 0.05


def test_truncated_video_exit_3(flight: Path, tmp_path: Path) -> None:
    # MJPG AVI (readable without its index) of the flight, cut in the middle.
    cap = cv2.VideoCapture(str(flight / "run.mp4"))
    avi = tmp_path / "run.avi"
    w = cv2.VideoWriter(str(avi), cv2.VideoWriter.fourcc(*"MJPG"), 15.0, (640, 480), True)
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        w.write(frame)
        n += 1
    w.release()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(avi.read_bytes()[: avi.stat().st_size // 2])
    out = tmp_path / "cut.csv"
    code, _, err = _run(
        "track", cut, "--calib", flight / "run" / "camera.yaml",
        "--reference", flight / "nofeat.yaml", "-o", out,
    )  # fmt: skip
    assert code == EXIT_TRUNCATED
    warning = [ln for ln in err.splitlines() if ln.startswith("vislog: warning:")]
    assert len(warning) == 1 and "truncated" in warning[0] and f"of the {n} frames" in warning[0]
    tracks = read_tracks_csv(out)
    frames = np.unique(tracks.frame)
    assert 10 <= frames.size < n and np.array_equal(frames, np.arange(frames.size))
    # vislog estimate on the cut video: every frame read is estimated, exit 3.
    est = tmp_path / "cut_est.csv"
    code, _, err = _run(
        "estimate", cut, "--calib", flight / "run" / "camera.yaml",
        "--reference", flight / "nofeat.yaml", "-o", est,
    )  # fmt: skip
    assert code == EXIT_TRUNCATED, err
    assert any("truncated" in ln for ln in err.splitlines() if ln.startswith("vislog: warning:"))
    assert np.array_equal(read_table(est)["frame"].astype(np.int64), frames)


def _one_line_error(code: int, err: str, expected_code: int, *words: str) -> None:
    assert code == expected_code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0]


def test_errors(flight: Path, tmp_path: Path) -> None:
    cam = flight / "run" / "camera.yaml"
    ref = flight / "nofeat.yaml"
    video = flight / "run.mp4"
    code, _, err = _run("track", tmp_path / "nope.mp4", "--calib", cam, "--reference", ref,
                        "-o", tmp_path / "t.csv")  # fmt: skip
    _one_line_error(code, err, 1, "nope.mp4", "no such video file")
    code, _, err = _run("track", video, "--reference", ref, "-o", tmp_path / "t.csv")
    _one_line_error(code, err, 2, "--calib")
    code, _, err = _run("track", video, "--calib", cam, "-o", tmp_path / "t.csv")
    _one_line_error(code, err, 2, "--reference")
    code, _, err = _run("estimate", video, "--calib", cam)
    _one_line_error(code, err, 2, "--reference")
    no_image = tmp_path / "noimage.yaml"
    no_image.write_text("distance_m: 2.0\n")
    code, _, err = _run("track", video, "--calib", cam, "--reference", no_image,
                        "-o", tmp_path / "t.csv")  # fmt: skip
    _one_line_error(code, err, 1, "no image key")
    missing = tmp_path / "missing_image.yaml"
    missing.write_text("distance_m: 2.0\nimage: gone.png\n")
    code, _, err = _run("track", video, "--calib", cam, "--reference", missing,
                        "-o", tmp_path / "t.csv")  # fmt: skip
    _one_line_error(code, err, 1, "gone.png", "does not exist")
    not_video = tmp_path / "notes.mp4"
    not_video.write_text("hello\n" * 50)
    code, _, err = _run("track", not_video, "--calib", cam, "--reference", ref,
                        "-o", tmp_path / "t.csv")  # fmt: skip
    _one_line_error(code, err, 1, "cannot open it as a video")
    code, _, err = _run("track", video, "--calib", cam, "--reference", ref,
                        "-o", tmp_path / "t.csv", "--max-features", "2")  # fmt: skip
    _one_line_error(code, err, 2, "--max-features")
    code, _, err = _run("track", video, "--calib", cam, "--reference", ref,
                        "-o", tmp_path / "no_dir" / "t.json")  # fmt: skip
    _one_line_error(code, err, 2, "t.json", "unknown extension")
    assert not (tmp_path / "no_dir").exists()
    assert not (tmp_path / "t.csv").exists()


def test_help_has_examples() -> None:
    code, out, _ = _run("track", "--help")
    assert code == 0
    assert "Examples:" in out and "vislog track flight.mp4" in out and "--annotate" in out
