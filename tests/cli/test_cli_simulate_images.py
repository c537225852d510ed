"""``vislog simulate --vision images``: rendered frames, the front end's features, in the loop."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with

from vislog.cli.simulate import register


def _app() -> typer.Typer:
    return app_with(register)


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), ["simulate", *[str(a) for a in args]])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 3 s of the Fig. 4 landing with images in the loop (90 frames from 7 m)."""
    d = tmp_path_factory.mktemp("img")
    code, _, err = _run(
        "-o", d / "run.mcap", "--csv-dir", d / "run", "--vision", "images", "--duration", 3
    )
    assert code == 0, err
    assert err.count("\n") == 1 and "no touchdown (timeout)" in err
    return d / "run"


def _csv(path: Path) -> dict[str, np.ndarray]:
    from vislog.io.tables import read_table

    return read_table(path)


def test_summary_records_the_vision_and_the_front_end(short: Path) -> None:
    s = json.loads((short / "summary.json").read_text())
    assert s["simulation"]["vision"] == "images"
    it = s["image_tracking"]
    assert it["frames"] == s["n_frames"] - 1 or it["frames"] == s["n_frames"]
    assert it["frames_tracked"] >= it["frames"] - 2  # the pad is in view all the time
    # the detector's own error, against the true projections: sub-pixel at 7 m
    assert 0 < it["detector_error_rms_px"] < 0.5
    # the estimator got the front end's features plus 2 px: the errors of a 2 px flight
    assert s["estimate_error"]["position_rms_m"] < 0.6


def test_logged_tracks_are_what_the_loop_estimated(short: Path) -> None:
    """tracks.csv holds the found features (plus the noise) the loop used: re-estimated
    offline they give the in-loop estimates."""
    from vislog.estimation.planar import estimate_tracks
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.tracks_csv import read_tracks_csv

    tracks = read_tracks_csv(short / "tracks.csv")
    est = estimate_tracks(
        tracks, load_calibration(short / "camera.yaml"), load_reference(short / "reference.yaml"),
        velocity_method="planar",
    )  # fmt: skip
    cols = est.columns()
    inloop = _csv(short / "vision_estimates.csv")
    np.testing.assert_array_equal(cols["frame"], inloop["frame"])
    for k in ("x_m", "y_m", "z_m", "qw", "vx_mps", "wz_radps"):
        np.testing.assert_allclose(cols[k], inloop[k], rtol=0, atol=1e-9, err_msg=k)
    # the ids are the pad's, and the first frame of a track has no velocity (the past only)
    assert set(np.unique(tracks.feature_id)) <= set(range(36))
    first = tracks.frame == tracks.frame.min()
    assert tracks.du_pxps is not None and np.all(np.isnan(tracks.du_pxps[first]))


def test_points_and_images_fly_the_same_scenario(short: Path, tmp_path: Path) -> None:
    """The same seed in points mode: the same truth at the start (the same plant, before the
    estimates differ), and points mode's tracks are the true projections plus the noise."""
    code, _, err = _run("-o", tmp_path / "p.mcap", "--csv-dir", tmp_path / "p", "--duration", 3)
    assert code == 0, err
    a, b = _csv(short / "truth.csv"), _csv(tmp_path / "p" / "truth.csv")
    assert a["t_s"].size == b["t_s"].size
    np.testing.assert_array_equal(a["x_m"][:1], b["x_m"][:1])
    s = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert s["simulation"]["vision"] == "points" and "image_tracking" not in s


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["--vision", "pixels"], 2, "--vision must be one of points, images"),
    ],
)
def test_bad_vision_option_is_a_usage_error(
    tmp_path: Path, args: list[str], code: int, needle: str
) -> None:
    rc, _, err = _run("-o", tmp_path / "x.mcap", *args)
    assert rc == code and err.count("\n") == 1 and needle in err
    assert not (tmp_path / "x.mcap").exists()


def test_bad_vision_key_names_the_key_and_exits_1(tmp_path: Path) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text('vision = "lidar"\n')
    rc, _, err = _run(toml, "-o", tmp_path / "x.mcap")
    assert rc == 1 and err.count("\n") == 1
    assert "key 'vision'" in err and "points, images" in err and "'lidar'" in err
    out = tmp_path / "c"
    res = subprocess.run(
        [sys.executable, "-m", "vislog", "campaign", "-o", str(out), "--seeds", "0",
         "--set", "vision=lidar"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert res.returncode == 1 and res.stderr.count("\n") == 1, res.stderr
    assert "key 'vision'" in res.stderr and "Traceback" not in res.stderr


def test_vision_key_in_a_scenario_file(tmp_path: Path) -> None:
    toml = tmp_path / "img.toml"
    toml.write_text('vision = "images"\nduration_s = 0.2\n')
    rc, _, err = _run(toml, "-o", tmp_path / "x.mcap", "--csv-dir", tmp_path / "x")
    assert rc == 0, err
    assert json.loads((tmp_path / "x" / "summary.json").read_text())["image_tracking"]["frames"]
    # the option overrides the file
    rc, _, err = _run(toml, "-o", tmp_path / "y.mcap", "--csv-dir", tmp_path / "y",
                      "--vision", "points")  # fmt: skip
    s = json.loads((tmp_path / "y" / "summary.json").read_text())
    assert rc == 0 and s["simulation"]["vision"] == "points"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 4])
def test_fig4_landing_with_images_in_the_loop(tmp_path: Path, seed: int) -> None:
    """The Fig. 4 landing at 2 px, default pad, 30 Hz, calm air, images in the loop: it lands
    within the touchdown limits (docs/simulation-vision.md section 7 has all 10 seeds; seed 4
    is the one a first detection without a heading prior lost to the pad's mirror image, seed 1
    the one that KLT on tiles lost at 3 s while tile results beyond their trusted motion were
    kept)."""
    rc, _, err = _run("-o", tmp_path / "f.mcap", "--csv-dir", tmp_path / "f", "--seed", seed,
                      "--vision", "images")  # fmt: skip
    assert rc == 0, err
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    td = s["touchdown"]
    assert s["outcome"] == "touchdown" and td["success"], td
    assert td["horizontal_error_m"] <= 0.2 and td["vertical_speed_mps"] <= 0.5
    # the truth's last row (within a frame of contact) agrees with the verdict's position
    truth = _csv(tmp_path / "f" / "truth.csv")
    last = np.array([truth[k][-1] for k in ("x_m", "y_m")])
    assert np.linalg.norm(last - np.array(td["position_m"][:2])) < 0.05
    assert s["image_tracking"]["frames_tracked"] >= s["image_tracking"]["frames"] - 10


@pytest.mark.slow
def test_campaign_rows_with_images_equal_simulate_runs(tmp_path: Path) -> None:
    """Two seeds in one lockstep chunk with images in the loop: each row is `vislog simulate
    --vision images --seed K`'s summary, bit for bit, and the runs table records the vision."""
    import csv

    from vislog.cli.simulate import run_simulate

    toml = tmp_path / "s.toml"
    toml.write_text("duration_s = 2.0\n")
    out = tmp_path / "c"
    res = subprocess.run(
        [sys.executable, "-m", "vislog", "campaign", "-o", str(out), "--seeds", "0-1",
         "--scenario", str(toml), "--set", "vision=images", "--workers", "1"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["vision"] for r in rows] == ["images", "images"]
    for r in rows:
        run = tmp_path / f"r{r['seed']}"
        run_simulate(toml, f"{run}.mcap", seed=int(r["seed"]), csv_dir=run, vision="images")
        s = json.loads((run / "summary.json").read_text())
        assert s["simulation"]["vision"] == "images"
        for key in ("position_rms_m", "velocity_rms_mps", "attitude_rms_deg"):
            assert float(r[key]) == s["estimate_error"][key]  # exactly
        assert int(r["n_frames"]) == s["n_frames"]


def test_board_pad_with_images_in_the_loop(tmp_path: Path) -> None:
    """Over a printed board (`vislog pad`), the loop renders its markers and the marker
    detector finds their corners: ids ``4 * marker + corner``, where the camera projects them."""
    import yaml

    from vislog.cli.main import app

    runner = CliRunner()
    res = runner.invoke(
        app, ["pad", str(tmp_path / "pad.png"), "--dictionary", "DICT_APRILTAG_36h11",
              "--size-m", "3", "--dpi", "100"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    res = runner.invoke(
        app, ["simulate", "-o", str(tmp_path / "b.mcap"), "--pad", str(tmp_path / "pad.yaml"),
              "--vision", "images", "--duration", "2", "--csv-dir", str(tmp_path / "b")],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    it = s["image_tracking"]
    # The board front end keeps every marker that decodes, down to cells of about 2 px at the
    # start of the descent, whose refined corners are good to a few tenths of a pixel only; so
    # the bound is the sub-pixel one (half a pixel was for the large markers alone). How its
    # corners compare with OpenCV's detector at altitude: tests/video/test_board_altitude.py.
    assert it["frames_tracked"] >= it["frames"] - 2
    assert it["detector_error_median_px"] < 1.0 and it["detector_error_p95_px"] < 2.0
    markers = yaml.safe_load((tmp_path / "pad.yaml").read_text())["board"]["markers"]
    ids = {4 * m["id"] + k for m in markers for k in range(4)}
    from vislog.io.logs.tracks_csv import read_tracks_csv

    tracks = read_tracks_csv(tmp_path / "b" / "tracks.csv")
    assert set(np.unique(tracks.feature_id)) <= ids


@pytest.mark.parametrize("observer", ["imu", "kalman"])
def test_other_observers_with_images_in_the_loop(tmp_path: Path, observer: str) -> None:
    """The IMU-aided observer removes the rotational flow with the gyro rate of the interval the
    backward differences measure (with the rate at the frame's instant its velocity error grew
    to 6.6 m/s RMS within 4 s); the Kalman filter takes the vision estimates."""
    rc, _, err = _run("-o", tmp_path / "o.mcap", "--csv-dir", tmp_path / "o", "--observer",
                      observer, "--vision", "images", "--duration", 4)  # fmt: skip
    assert rc == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["simulation"]["vision"] == "images" and s["observer"] == observer
    assert s["estimate_error"]["velocity_rms_mps"] < 0.4
    truth = _csv(tmp_path / "o" / "truth.csv")
    rates = np.column_stack([truth[k] for k in ("wx_radps", "wy_radps", "wz_radps")])
    assert np.abs(rates).max() < 1.0  # a calm approach, no oscillation
