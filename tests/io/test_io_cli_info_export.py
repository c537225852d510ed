"""`vislog info` and `vislog export` through typer's CliRunner and a subprocess pipe."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner
from _io_fixtures import make_camera, make_reference, make_tracks, make_trajectory

from vislog.cli.main import app
from vislog.io.config.calibration import load_calibration, write_camera_yaml
from vislog.io.config.reference import load_reference, write_reference_yaml
from vislog.io.logs.tracks_csv import read_tracks_csv, write_tracks_csv
from vislog.io.mcap_log import read_log, write_log
from vislog.io.tables import read_table

runner = CliRunner()


@pytest.fixture
def log_path(tmp_path: Path) -> Path:
    rng = np.random.default_rng(4)
    tracks = make_tracks(rng, 120, 8)
    t = np.unique(tracks.t_ns)
    path = tmp_path / "run.mcap"
    write_log(
        path,
        tracks=tracks,
        camera=make_camera(),
        reference=make_reference(rng, 8),
        truth=make_trajectory(rng, t),
        estimates=make_trajectory(rng, t, vel=False),
        reference_image_png=b"\x89PNG\r\n\x1a\nimg",
    )
    return path


def test_info_text_and_json(log_path: Path) -> None:
    res = runner.invoke(app, ["info", str(log_path)])
    assert res.exit_code == 0, res.output
    assert "/vislog/tracks" in res.stdout and "vislog.FeatureTracks" in res.stdout
    assert "120 frames with tracks" in res.stdout
    assert "truth: yes" in res.stdout
    res = runner.invoke(app, ["info", str(log_path), "--json"])
    assert res.exit_code == 0
    info = json.loads(res.stdout)
    assert info["frames_with_tracks"] == 120 and info["truncated"] is False
    assert info["has_calibration"] and info["has_reference"] and info["has_truth"]
    assert info["has_estimates"]
    counts = {t["topic"]: t["messages"] for t in info["topics"]}
    assert counts["/vislog/tracks"] == 120 and counts["/camera/calibration"] == 1
    t = read_log(log_path).tracks
    assert t is not None
    assert info["duration_s"] == pytest.approx((t.t_ns.max() - t.t_ns.min()) / 1e9)
    assert info["attachments"][0]["media_type"] == "image/png"


def test_info_truncated_exits_3_with_a_warning(log_path: Path, tmp_path: Path) -> None:
    data = log_path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    res = runner.invoke(app, ["info", str(cut), "--json"])
    assert res.exit_code == 3
    assert json.loads(res.stdout)["truncated"] is True
    assert "vislog: warning:" in res.stderr and "truncated" in res.stderr


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        (None, "does not exist"),
        (b"", "is empty"),
        (b"t_s,frame\n1,2\n", "not an MCAP file"),
    ],
)
def test_info_bad_input_one_line_exit_1(
    tmp_path: Path, content: bytes | None, pattern: str
) -> None:
    p = tmp_path / "x.mcap"
    if content is not None:
        p.write_bytes(content)
    res = runner.invoke(app, ["info", str(p)])
    assert res.exit_code == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error:") and pattern in lines[0]
    assert "Traceback" not in res.output


def test_export_mcap_to_directory(log_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "files"
    res = runner.invoke(app, ["export", str(log_path), "-o", str(out)])
    assert res.exit_code == 0, res.output
    log = read_log(log_path)
    assert log.tracks is not None and log.truth is not None and log.estimates is not None
    # tracks.csv: lossless
    back = read_tracks_csv(out / "tracks.csv")
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        np.testing.assert_array_equal(getattr(back, k), getattr(log.tracks, k), err_msg=k)
    # truth.csv columns and values
    truth = read_table(out / "truth.csv")
    assert list(truth) == [
        "t_s",
        "x_m",
        "y_m",
        "z_m",
        "qw",
        "qx",
        "qy",
        "qz",
        "vx_mps",
        "vy_mps",
        "vz_mps",
        "wx_radps",
        "wy_radps",
        "wz_radps",
    ]
    np.testing.assert_array_equal(truth["t_s"], log.truth.t_ns / 1e9)
    np.testing.assert_array_equal(
        np.column_stack([truth["qw"], truth["qx"], truth["qy"], truth["qz"]]), log.truth.q_w_b
    )
    np.testing.assert_array_equal(truth["wz_radps"], log.truth.omega_b[:, 2])  # type: ignore[index]
    est = read_table(out / "estimates.csv")
    assert np.isnan(est["vx_mps"]).all()  # the estimates had no velocities
    # TUM: t x y z qx qy qz qw
    rows = np.loadtxt(out / "truth.tum", comments="#")
    assert rows.shape == (len(log.truth), 8)
    np.testing.assert_allclose(rows[:, 0], log.truth.t_ns / 1e9, rtol=0, atol=0)
    np.testing.assert_array_equal(rows[:, 1:4], log.truth.p_w_b)
    q = log.truth.q_w_b * np.sign(log.truth.q_w_b[:, :1])
    np.testing.assert_allclose(rows[:, 4:], q[:, [1, 2, 3, 0]], atol=1e-15)
    assert (out / "estimate.tum").is_file()
    # camera.yaml and reference.yaml load back to the log's content
    cam = load_calibration(out / "camera.yaml")
    assert log.camera is not None
    np.testing.assert_array_equal(cam.K, log.camera.K)
    ref = load_reference(out / "reference.yaml")
    assert log.reference is not None
    np.testing.assert_array_equal(ref.uv_px, log.reference.uv_px)
    assert (
        ref.image_path is not None and Path(ref.image_path).read_bytes() == b"\x89PNG\r\n\x1a\nimg"
    )


def test_export_csv_to_mcap_and_back(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    tracks = make_tracks(rng, 50, 6)
    write_tracks_csv(tmp_path / "tracks.csv", tracks)
    write_camera_yaml(tmp_path / "cam.yaml", make_camera())
    (tmp_path / "pad.png").write_bytes(b"\x89PNG\r\n\x1a\npad")
    ref = dataclasses.replace(make_reference(rng, 6), image_path=str(tmp_path / "pad.png"))
    write_reference_yaml(tmp_path / "ref.yaml", ref)
    truth = make_trajectory(rng, np.unique(tracks.t_ns))
    res = runner.invoke(
        app,
        [
            "export",
            str(tmp_path / "tracks.csv"),
            "--calib",
            str(tmp_path / "cam.yaml"),
            "-o",
            str(tmp_path / "x.mcap"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert read_log(tmp_path / "x.mcap").reference is None
    # truth.csv written by an MCAP export is accepted back by --truth
    write_log(tmp_path / "t.mcap", tracks=None, truth=truth)
    assert (
        runner.invoke(
            app, ["export", str(tmp_path / "t.mcap"), "-o", str(tmp_path / "t")]
        ).exit_code
        == 0
    )
    res = runner.invoke(
        app,
        [
            "export",
            str(tmp_path / "tracks.csv"),
            "--calib",
            str(tmp_path / "cam.yaml"),
            "--reference",
            str(tmp_path / "ref.yaml"),
            "--truth",
            str(tmp_path / "t" / "truth.csv"),
            "-o",
            str(tmp_path / "run.mcap"),
        ],
    )
    assert res.exit_code == 0, res.output
    log = read_log(tmp_path / "run.mcap")
    assert log.tracks is not None and log.camera is not None and log.reference is not None
    np.testing.assert_array_equal(log.tracks.u_px, tracks.u_px)
    assert log.reference_image_png == b"\x89PNG\r\n\x1a\npad"
    assert log.truth is not None
    np.testing.assert_array_equal(log.truth.t_ns, truth.t_ns)
    np.testing.assert_array_equal(log.truth.p_w_b, truth.p_w_b)
    assert log.metadata["vislog"]["command"] == "export"


def test_export_csv_to_stdout_pipes_into_info(tmp_path: Path) -> None:
    write_tracks_csv(tmp_path / "tracks.csv", make_tracks(np.random.default_rng(1), 10, 4))
    exe = [sys.executable, "-m", "vislog"]
    p1 = subprocess.run(
        [*exe, "export", str(tmp_path / "tracks.csv"), "-o", "-"], capture_output=True, check=True
    )
    p2 = subprocess.run([*exe, "info", "-", "--json"], input=p1.stdout, capture_output=True)
    assert p2.returncode == 0, p2.stderr
    assert json.loads(p2.stdout)["frames_with_tracks"] == 10


def test_export_errors(tmp_path: Path, log_path: Path) -> None:
    res = runner.invoke(app, ["export", str(tmp_path / "none.csv"), "-o", str(tmp_path / "o.mcap")])
    assert res.exit_code == 1 and "does not exist" in res.stderr
    (tmp_path / "bad.csv").write_text("t_s,frame,u_px,v_px\n0,0,1,2\n")
    res = runner.invoke(app, ["export", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "o.mcap")])
    assert res.exit_code == 1
    assert res.stderr.strip().count("\n") == 0 and "feature_id" in res.stderr
    assert not (tmp_path / "o.mcap").exists()
    (tmp_path / "ok.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0,0,1,2,3\n")
    res = runner.invoke(
        app,
        [
            "export",
            str(tmp_path / "ok.csv"),
            "--calib",
            str(tmp_path / "c.yaml"),
            "-o",
            str(tmp_path / "o.mcap"),
        ],
    )
    assert res.exit_code == 1 and "calibration file" in res.stderr
    res = runner.invoke(
        app, ["export", str(log_path), "--calib", "x.yaml", "-o", str(tmp_path / "d")]
    )
    assert res.exit_code == 2 and "--calib" in res.stderr
    data = log_path.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    res = runner.invoke(app, ["export", str(tmp_path / "cut.mcap"), "-o", str(tmp_path / "cutdir")])
    assert res.exit_code == 3 and "truncated" in res.stderr
    assert (tmp_path / "cutdir" / "tracks.csv").is_file()


@pytest.mark.parametrize("cmd", ["info", "export"])
def test_help_has_examples(cmd: str) -> None:
    res = runner.invoke(app, [cmd, "--help"])
    assert res.exit_code == 0
    assert "Examples:" in res.stdout and f"vislog {cmd} " in res.stdout
