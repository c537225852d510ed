"""``vislog simulate`` end to end: files, content, re-estimation, determinism, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with

from vislog.cli.simulate import register

TRUTH_COLUMNS = [
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
]  # fmt: skip


def _app() -> typer.Typer:
    return app_with(register)


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), ["simulate", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def landing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One full landing at 2 px, 15 Hz camera (about 4 s)."""
    d = tmp_path_factory.mktemp("sim")
    code, out, err = _run(
        "-o", d / "run.mcap", "--csv-dir", d / "run", "--seed", 3, "--camera-hz", 15
    )
    assert code == 0, err
    assert out == ""  # data goes to files, messages to stderr
    assert err.count("\n") == 1 and "landed at t =" in err
    return d


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    from vislog.io.tables import read_table

    return read_table(path)


def test_writes_every_file(landing: Path) -> None:
    d = landing / "run"
    for name in (
        "truth.csv",
        "tracks.csv",
        "camera.yaml",
        "reference.yaml",
        "reference.png",
        "estimates.csv",
        "vision_estimates.csv",
        "summary.json",
    ):
        assert (d / name).stat().st_size > 0, name
    assert (landing / "run.mcap").stat().st_size > 0
    # No temporary files left behind.
    assert not [p for p in d.iterdir() if p.name.startswith(".")]


def test_tracks_csv_prints_the_tracker_precision(landing: Path) -> None:
    lines = (landing / "run" / "tracks.csv").read_text().splitlines()
    assert lines[0] == "t_s,frame,feature_id,u_px,v_px,du_pxps,dv_pxps"
    for line in lines[1:200]:
        for field in line.split(",")[3:]:
            assert len(field.split(".")[-1]) <= 4 or "." not in field, line


def test_summary_and_truth_agree(landing: Path) -> None:
    s = json.loads((landing / "run" / "summary.json").read_text())
    td = s["touchdown"]
    assert set(td) >= {"time_s", "position_m", "vertical_speed_mps", "tilt_deg", "success"}
    assert td["success"] is True and s["outcome"] == "touchdown"
    assert np.hypot(*td["position_m"][:2]) <= 0.2
    assert abs(td["vertical_speed_mps"]) <= 0.5 and td["tilt_deg"] <= 5.0
    truth = _read_csv(landing / "run" / "truth.csv")
    assert list(truth) == TRUTH_COLUMNS
    # The last truth sample precedes the touchdown, a camera period or less before it.
    assert 0 <= td["time_s"] - truth["t_s"][-1] <= 1 / 15 + 1e-9
    # Quaternions are unit; the start is the paper's (2, 1, 5) m offset from (0, 0, -2).
    q = np.column_stack([truth[k] for k in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose([truth["x_m"][0], truth["y_m"][0], truth["z_m"][0]], [2, 1, -7])
    # The error statistics in the summary are those of estimates.csv against truth.csv.
    est = _read_csv(landing / "run" / "estimates.csv")
    np.testing.assert_array_equal(est["t_s"], truth["t_s"][: len(est["t_s"])])
    ep = np.hypot(
        np.hypot(est["x_m"] - truth["x_m"], est["y_m"] - truth["y_m"]), est["z_m"] - truth["z_m"]
    )
    assert s["estimate_error"]["position_rms_m"] == pytest.approx(np.sqrt(np.mean(ep**2)))
    assert s["simulation"]["seed"] == 3 and s["simulation"]["camera_hz"] == 15.0


def test_offline_re_estimation_reproduces_the_flight(landing: Path) -> None:
    from vislog.estimation.planar import estimate_tracks
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.tracks_csv import read_tracks_csv

    d = landing / "run"
    tracks = read_tracks_csv(d / "tracks.csv")
    assert tracks.has_velocities
    # The simulator's vision observer runs the paper's velocity algorithm (planar).
    est = estimate_tracks(
        tracks, load_calibration(d / "camera.yaml"), load_reference(d / "reference.yaml"),
        velocity_method="planar",
    )  # fmt: skip
    cols = est.columns()
    # The logged tracks are exactly what the loop saw: the same estimates, frame by frame.
    inloop = _read_csv(d / "vision_estimates.csv")
    np.testing.assert_array_equal(cols["frame"], inloop["frame"])
    for k in ("x_m", "y_m", "z_m", "qw", "vx_mps", "wz_radps"):
        np.testing.assert_allclose(cols[k], inloop[k], rtol=0, atol=1e-9, err_msg=k)
    # And they match the ground truth within the vision noise (2 px): centimetres near the pad.
    truth = _read_csv(d / "truth.csv")
    t_idx = np.searchsorted(np.round(truth["t_s"], 9), np.round(cols["t_s"], 9))
    ok = est.pose_ok
    err = np.linalg.norm(
        est.p_w_b[ok] - np.column_stack([truth[k][t_idx[ok]] for k in ("x_m", "y_m", "z_m")]),
        axis=1,
    )
    height = -est.p_w_b[ok, 2]
    assert np.sqrt(np.mean(err**2)) < 0.25
    assert np.median(err[height < 2.5]) < 0.03
    assert np.median(err[height > 6.0]) > np.median(err[height < 2.5])  # worse far away


def test_vislog_estimate_re_estimates_the_csv_folder_and_the_mcap(landing: Path) -> None:
    from vislog.cli.main import app

    d = landing / "run"
    inloop = _read_csv(d / "vision_estimates.csv")
    for args in (
        [d / "tracks.csv", "--calib", d / "camera.yaml", "--reference", d / "reference.yaml"],
        [landing / "run.mcap"],  # the log carries its calibration and reference
    ):
        out = landing / "re.csv"
        # --velocity-method planar: the simulator's vision observer runs the paper's algorithm.
        res = CliRunner().invoke(
            app,
            ["estimate", *[str(a) for a in args], "--velocity-method", "planar", "-o", str(out)],
        )
        assert res.exit_code == 0, res.stderr
        cols = _read_csv(out)
        np.testing.assert_array_equal(cols["frame"], inloop["frame"])
        for k in ("x_m", "y_m", "z_m", "vx_mps"):
            np.testing.assert_allclose(cols[k], inloop[k], rtol=0, atol=1e-9, err_msg=k)


def test_mcap_holds_the_same_flight(landing: Path) -> None:
    from vislog.io.logs.tracks_csv import read_tracks_csv
    from vislog.io.mcap_log import read_log

    log = read_log(landing / "run.mcap")
    assert not log.truncated
    csv_tracks = read_tracks_csv(landing / "run" / "tracks.csv")
    assert log.tracks is not None and log.tracks.n_observations == csv_tracks.n_observations
    np.testing.assert_array_equal(log.tracks.u_px, csv_tracks.u_px)
    assert log.tracks.du_pxps is not None
    np.testing.assert_array_equal(log.tracks.du_pxps, csv_tracks.du_pxps)
    assert log.camera is not None and log.camera.fx == 400.0
    assert log.reference is not None and log.reference.distance_m == 2.0
    assert log.truth is not None and log.estimates is not None
    truth = _read_csv(landing / "run" / "truth.csv")
    np.testing.assert_allclose(log.truth.p_w_b[:, 0], truth["x_m"])
    assert log.controls is not None and len(log.controls["t_ns"]) > 1000  # 100 Hz
    assert log.metadata["touchdown"]["success"] == "true"
    assert float(log.metadata["touchdown"]["tilt_deg"]) <= 5.0
    assert log.reference_image_png is not None and log.reference_image_png[:4] == b"\x89PNG"


def test_same_seed_same_run_other_seed_other_run(tmp_path: Path) -> None:
    files = []
    for i, seed in enumerate((5, 5, 6)):
        code, _, err = _run("-o", tmp_path / f"r{i}.mcap", "--csv-dir", tmp_path / f"r{i}",
                            "--seed", seed, "--duration", 1.0)  # fmt: skip
        assert code == 0, err
        assert "no touchdown (timeout)" in err
        files.append((tmp_path / f"r{i}" / "tracks.csv").read_bytes())
    assert files[0] == files[1]
    assert files[0] != files[2]


def test_scenario_file_and_option_overrides(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text("noise_px = 0.0\nflow_noise_pxps = 0.0\nduration_s = 0.5\nseed = 2\n")
    code, _, err = _run(toml, "-o", tmp_path / "a.mcap", "--csv-dir", tmp_path / "a")
    assert code == 0, err
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["simulation"]["noise_px"] == 0.0 and s["simulation"]["seed"] == 2
    assert s["estimate_error"]["position_rms_m"] < 1e-4  # noise-free: exact up to quantization
    code, _, err = _run(toml, "-o", tmp_path / "b.mcap", "--csv-dir", tmp_path / "b",
                        "--noise-px", 1.5, "--seed", 4)  # fmt: skip
    assert code == 0, err
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["simulation"]["noise_px"] == 1.5 and s["simulation"]["seed"] == 4
    # flow_noise_pxps was set in the file: the file's value stays.
    assert s["simulation"]["flow_noise_pxps"] == 0.0


@pytest.mark.parametrize("observer", ["truth", "imu", "kalman"])
def test_other_observers_write_logs(tmp_path: Path, observer: str) -> None:
    code, _, err = _run("-o", tmp_path / "o.mcap", "--csv-dir", tmp_path / "o",
                        "--observer", observer, "--duration", 0.5)  # fmt: skip
    assert code == 0, err
    tracks = _read_csv(tmp_path / "o" / "tracks.csv")
    assert len(tracks["u_px"]) > 0  # the camera is simulated for every observer
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["observer"] == observer
    if observer == "truth":
        assert s["estimate_error"]["position_rms_m"] < 1e-2  # truth, predicted between ticks


def test_video_and_reference_image(tmp_path: Path) -> None:
    import cv2

    video = tmp_path / "cam.mp4"
    code, _, err = _run("-o", tmp_path / "v.mcap", "--video", video, "--duration", 0.4,
                        "--camera-hz", 10)  # fmt: skip
    assert code == 0, err
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    assert len(frames) == 5  # t = 0, 0.1, ..., 0.4 s
    assert frames[0].shape[:2] == (480, 640)
    ref = cv2.imread(str(tmp_path / "cam_reference.png"), cv2.IMREAD_GRAYSCALE)
    assert ref is not None and ref.shape == (480, 640)


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["--noise-px", "-1"], 2, "--noise-px"),
        (["--observer", "sonar"], 2, "--observer"),
        (["--duration", "0"], 2, "--duration"),
        (["--video", "x.avi"], 2, ".mp4"),
        (["--pad", "square"], 2, "--pad"),
        (["missing.toml"], 1, "scenario file not found"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, args: list[str], code: int, needle: str) -> None:
    rc, _, err = _run("-o", tmp_path / "x.mcap", *args)
    assert rc == code
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert not (tmp_path / "x.mcap").exists()


def test_bad_scenario_key_and_missing_output(tmp_path: Path) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text("noise_pixels = 2\n")
    rc, _, err = _run(toml, "-o", tmp_path / "x.mcap")
    assert rc == 1 and "unknown key 'noise_pixels'" in err and err.count("\n") == 1
    rc, _, err = _run()
    assert rc == 2 and "-o/--out" in err
    rc, _, err = _run("-o", tmp_path / "no" / "such" / "dir.mcap", "--duration", 0.1)
    assert rc == 0 and (tmp_path / "no" / "such" / "dir.mcap").stat().st_size > 0  # created
    rc, _, err = _run("-o", tmp_path / "run.csv", "--duration", 0.1)
    assert rc == 2 and "unknown extension '.csv'" in err and err.count("\n") == 1


def test_help_has_examples() -> None:
    res = CliRunner().invoke(_app(), ["simulate", "--help"])
    assert res.exit_code == 0
    assert (
        "Examples" in res.stdout and "--csv-dir" in res.stdout and "vislog estimate" in res.stdout
    )


SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.name for p in SCENARIOS])
def test_shipped_scenarios_load(path: Path) -> None:
    from vislog.cli.simulate import _scenario

    scenario, keys = _scenario(path)
    assert keys  # every shipped file sets something
    assert "flow_noise_pxps" in keys  # and states its image-velocity noise explicitly
    assert scenario.noise_px >= 0.0


def test_there_are_shipped_scenarios() -> None:
    assert len(SCENARIOS) >= 3
