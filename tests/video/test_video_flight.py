"""A simulated flight's video (``vislog simulate --video``) through the video front end.

Noise-free simulated tracks (``--noise-px 0 --flow-noise 0``) are the exact projections of the
pad features along the true flight, so they are an independent truth for the video tracks, and
the estimates from them are the truth of the estimates. The flight starts 7 m above and (2, 1)
m off the pad (paper Fig. 4): the pad is about 250 px across in the 640x480 frames.

Tolerances: the flight, its rendering (seeded noise) and OpenCV's mp4v encoding are
deterministic, so each bound is 1.5 x the value measured now (OpenCV 5.1, numpy 2.4, written
beside it): wide enough for another OpenCV build's rounding, narrow enough that a 50 % loss of
tracking or estimation accuracy fails. docs/video.md lists the same numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner

from vislog.cli.simulate import register as register_simulate
from vislog.cli.track import track_result
from vislog.estimation.planar import FrameEstimates, estimate_tracks
from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz
from vislog.io.config.calibration import load_calibration
from vislog.io.config.reference import load_reference
from vislog.io.logs.tracks_csv import read_tracks_csv
from vislog.io.tables import read_table
from vislog.video.pipeline import VideoTrackResult


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("flight")
    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """test app"""

    register_simulate(app)
    args = ["simulate", "-o", str(d / "run.mcap"), "--csv-dir", str(d / "run"), "--video",
            str(d / "run.mp4"), "--duration", "4", "--seed", "1", "--noise-px", "0",
            "--flow-noise", "0"]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return d


@pytest.fixture(scope="module")
def tracked(flight: Path) -> VideoTrackResult:
    # The YAML's features (the simulator's 36 pad corners): the same ids as the sim tracks.
    result, _ = track_result(
        str(flight / "run.mp4"),
        calib=str(flight / "run" / "camera.yaml"),
        reference=str(flight / "run" / "reference.yaml"),
    )
    return result


def _truth(flight: Path) -> dict[str, np.ndarray]:
    return read_table(flight / "run" / "truth.csv")


def _errors(est: FrameEstimates, truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    f = est.frame
    p = np.column_stack([truth[k][f] for k in ("x_m", "y_m", "z_m")])
    q = np.column_stack([truth[k][f] for k in ("qw", "qx", "qy", "qz")])
    v = np.column_stack([truth[k][f] for k in ("vx_mps", "vy_mps", "vz_mps")])
    w = np.column_stack([truth[k][f] for k in ("wx_radps", "wy_radps", "wz_radps")])
    return {
        "p": np.linalg.norm(est.p_w_b - p, axis=1),
        "att_deg": np.degrees(angle_between_rotations(est.R_w_b, matrix_from_quat_wxyz(q))),
        "v": np.linalg.norm(est.v_b - v, axis=1),
        "w": np.linalg.norm(est.omega_b - w, axis=1),
    }


def test_every_frame_tracked_with_the_simulator_ids(
    flight: Path, tracked: VideoTrackResult
) -> None:
    truth = _truth(flight)
    n = truth["t_s"].size
    assert np.array_equal(tracked.frame, np.arange(n))
    assert (tracked.status == "ok").all()
    assert not tracked.features_detected
    # Container times vs the simulator's camera times (ms-rounded in truth.csv).
    np.testing.assert_allclose(tracked.t_ns * 1e-9, truth["t_s"], atol=1.5e-3)
    assert tracked.n_tracks.min() >= 12


def test_video_pixels_match_the_exact_simulated_tracks(
    flight: Path, tracked: VideoTrackResult
) -> None:
    sim = read_tracks_csv(flight / "run" / "tracks.csv")
    v = tracked.tracks
    ks = sim.frame * 1000 + sim.feature_id
    kv = v.frame * 1000 + v.feature_id
    _, ia, ib = np.intersect1d(ks, kv, return_indices=True)
    assert ib.size == v.n_observations  # every video track is a simulated feature in view
    d = np.hypot(sim.u_px[ia] - v.u_px[ib], sim.v_px[ia] - v.v_px[ib])
    # Tracking error at 7 m: mostly the renderer's ~0.45 px texture-pyramid bias (docs/video.md).
    assert np.median(d) < 0.65  # measured 0.448 px
    assert np.percentile(d, 99) < 0.84  # measured 0.563 px


def test_estimates_from_video_match_truth(flight: Path, tracked: VideoTrackResult) -> None:
    cam = load_calibration(flight / "run" / "camera.yaml")
    est = estimate_tracks(tracked.tracks, cam, tracked.reference)
    assert est.pose_ok.all() and est.velocity_ok.all()
    e = _errors(est, _truth(flight))
    # 1.5 x the values measured at 7 m (module docstring; docs/video.md).
    assert np.sqrt(np.mean(e["p"] ** 2)) < 0.020  # measured 0.0132 m RMS
    assert e["p"].max() < 0.034  # measured 0.0227 m
    assert np.sqrt(np.mean(e["att_deg"] ** 2)) < 0.082  # measured 0.0548 deg RMS
    assert e["att_deg"].max() < 0.17  # measured 0.114 deg
    assert np.median(e["v"]) < 0.086  # measured 0.0573 m/s (RMS 0.104 m/s)
    assert np.median(e["w"]) < 0.0106  # measured 0.00707 rad/s (RMS 0.0143 rad/s)


def test_estimates_match_those_of_the_simulated_tracks(
    flight: Path, tracked: VideoTrackResult
) -> None:
    """Same flight, exact simulated tracks: the estimates differ by the tracking error only."""
    cam = load_calibration(flight / "run" / "camera.yaml")
    ref = load_reference(flight / "run" / "reference.yaml")
    sim = estimate_tracks(read_tracks_csv(flight / "run" / "tracks.csv"), cam, ref)
    vid = estimate_tracks(tracked.tracks, cam, tracked.reference)
    assert np.array_equal(sim.frame, vid.frame)
    dp = np.linalg.norm(sim.p_w_b - vid.p_w_b, axis=1)
    da = np.degrees(angle_between_rotations(sim.R_w_b, vid.R_w_b))
    # 0.5 px at 7 m with f = 400 px is about 1 cm sideways; depth from a 250 px pad about 3x that.
    assert np.sqrt(np.mean(dp**2)) < 0.020  # measured 0.0132 m RMS (1.5 x, module docstring)
    assert np.sqrt(np.mean(da**2)) < 0.082  # measured 0.0548 deg RMS
    # The heading (the yaw the pad's symmetry would make ambiguous) is the same throughout.
    np.testing.assert_allclose(vid.euler_zyx[:, 2], sim.euler_zyx[:, 2], atol=np.radians(1.0))
