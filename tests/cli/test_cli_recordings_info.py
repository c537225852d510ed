"""`vislog info`, `vislog export` and `vislog report --truth` on flight recordings.

The recordings are written at test time by independent writers (``rosbags``: rosbag2 MCAP and
sqlite3, ROS 1; the Foxglove SDK; the ``mcap`` library) through ``tests/io/_bag_fixtures.py``.
The truth is a known NED/FRD trajectory, written in ENU/FLU (REP-103) as PoseStamped, Odometry
or ``/tf`` transforms at epoch stamps (~1.7e18 ns); the estimates are that trajectory with
known errors added, written by vislog's own estimate-table writer.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _cli import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from _bag_fixtures import (
    WRITERS,
    flight_messages,
    image_stream,
    write_rosbag1,
    write_rosbag2,
)

from vislog.cli.main import app
from vislog.data import Trajectory
from vislog.geometry.so3 import (
    exp_so3,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
)

runner = CliRunner()
T0_NS = 1_700_000_000_123_456_789  # an epoch stamp: float64 seconds resolve ~0.24 us here
PERIOD_NS = 33_333_333
N = 30


def _truth(rng: np.random.Generator, n: int = N) -> Trajectory:
    """A descent in the pad frame (NED/FRD) with body twists, at epoch stamps."""
    t_ns = T0_NS + PERIOD_NS * np.arange(n, dtype=np.int64) + rng.integers(0, 1000, n)
    s = np.linspace(0.0, 1.0, n)
    p = np.column_stack([2.0 - 1.5 * s, -1.0 + 0.8 * s, -6.0 + 5.0 * s])
    R = [exp_so3(np.array([0.1 * np.sin(3 * x), -0.05 + 0.1 * x, 0.4 + 0.6 * x])) for x in s]
    q = np.array([quat_wxyz_from_matrix(r) for r in R])
    v = np.column_stack([0.3 + 0.1 * s, -0.2 * s, 1.0 - 0.3 * s])
    w = np.column_stack([0.02 * np.cos(s), -0.01 + 0.0 * s, 0.05 * s])
    return Trajectory(t_ns=t_ns, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)


def _estimates_csv(path: Path, truth: Trajectory, rng: np.random.Generator) -> dict[str, Any]:
    """truth + known errors, written by vislog's estimate-table writer; returns the errors."""
    from vislog.estimation.pipeline import DIAGNOSTICS, FrameEstimates
    from vislog.geometry.so3 import euler_zyx_from_matrix
    from vislog.io.tables import write_table

    n = len(truth)
    dp = rng.normal(0.0, 0.05, (n, 3))
    dtheta = rng.normal(0.0, 0.01, (n, 3))  # body-frame rotation error, rad
    dv = rng.normal(0.0, 0.02, (n, 3))
    R_true = matrix_from_quat_wxyz(truth.q_w_b)
    R_est = np.array([r @ exp_so3(d) for r, d in zip(R_true, dtheta, strict=True)])
    assert truth.v_b is not None and truth.omega_b is not None
    est = FrameEstimates(
        frame=np.arange(n, dtype=np.int64),
        t_ns=truth.t_ns.copy(),
        n_features=np.full(n, 12, dtype=np.int64),
        pose_code=np.zeros(n, dtype=np.int8),
        velocity_code=np.zeros(n, dtype=np.int8),
        p_w_b=truth.p_w_b + dp,
        R_w_b=R_est,
        q_w_b=np.array([quat_wxyz_from_matrix(r) for r in R_est]),
        euler_zyx=np.array([euler_zyx_from_matrix(r) for r in R_est]),
        v_b=truth.v_b + dv,
        omega_b=truth.omega_b.copy(),
        d_m=np.full(n, np.nan),
        n_c=np.full((n, 3), np.nan),
        diagnostics={k: np.full(n, np.nan) for k in DIAGNOSTICS[1:]},
    )
    cols = est.columns()
    golden = Path(__file__).resolve().parents[1] / "golden" / "estimate_columns.txt"
    assert list(cols) == golden.read_text().split()
    write_table(path, cols, "csv")
    return {"dp": dp, "dtheta": dtheta, "dv": dv}


def _truth_csv(path: Path, truth: Trajectory) -> None:
    from vislog.cli.export import trajectory_columns
    from vislog.io.tables import write_table

    write_table(path, trajectory_columns(truth), "csv")


def _images(truth: Trajectory) -> list[tuple[int, bytes]]:
    return [(int(t), bytes([k % 256]) * 64) for k, t in enumerate(truth.t_ns)]


def _bag(tmp_path: Path, container: str, truth: Trajectory, kind: str) -> Path:
    topic = "/tf" if kind == "tf" else ("/mocap/odom" if kind == "odometry" else "/mocap/pose")
    msgs = flight_messages(_images(truth), truth=truth, truth_kind=kind, truth_topic=topic)
    return WRITERS[container](tmp_path, msgs)


def _report(est: Path, truth: Path, out: Path, *extra: str) -> tuple[dict[str, Any], Any]:
    from vislog.io.tables import read_table

    res = runner.invoke(
        app,
        [
            "report",
            str(est),
            "--truth",
            str(truth),
            "-f",
            "json",
            "-o",
            str(out),
            "--no-plots",
            *extra,
        ],
    )
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), read_table(out / "errors.csv")


METRIC_KEYS = ("pos_err_m", "x_err_m", "y_err_m", "z_err_m", "att_err_deg", "yaw_err_deg")


@pytest.mark.parametrize(
    ("container", "kind", "flags"),
    [
        ("rosbag2-mcap", "pose", []),
        ("rosbag2-sqlite3", "odometry", []),
        ("ros1", "tf", ["--truth-frame", "base_link"]),
        ("rosbag2-mcap", "tf", ["--truth-topic", "/tf", "--truth-frame", "base_link"]),
        ("foxglove-protobuf", "pose", []),
    ],
)
def test_report_truth_from_a_bag_equals_the_ned_truth_file(
    tmp_path: Path, container: str, kind: str, flags: list[str]
) -> None:
    rng = np.random.default_rng(11)
    truth = _truth(rng)
    est = tmp_path / "est.csv"
    added = _estimates_csv(est, truth, rng)
    _truth_csv(tmp_path / "truth.csv", truth)
    bag = _bag(tmp_path, container, truth, kind)
    from_csv, _ = _report(est, tmp_path / "truth.csv", tmp_path / "r_csv")
    res = runner.invoke(app, ["report", str(est), "--truth", str(bag), "-f", "json", *flags])
    assert res.exit_code == 0, res.output
    assert "ENU" in res.stderr  # the conversion is announced
    from_bag, errs_bag = _report(est, bag, tmp_path / "r_bag", *flags)
    a = from_bag["association"]
    assert a["n_matched"] == N and a["n_truth"] == N
    assert a["dt_max_s"] == 0.0  # exact on the ns stamps
    keys = METRIC_KEYS + (("vel_err_mps", "angvel_err_radps") if kind == "odometry" else ())
    for key in keys:
        for stat in ("n", "rmse", "mean", "max"):
            assert from_bag[key][stat] == pytest.approx(from_csv[key][stat], rel=1e-9, abs=1e-12)
    # The errors are the ones added (ENU -> NED conversion round trip: ~1e-15).
    np.testing.assert_allclose(errs_bag["err_x_m"], added["dp"][:, 0], atol=1e-9)
    np.testing.assert_allclose(errs_bag["err_y_m"], added["dp"][:, 1], atol=1e-9)
    np.testing.assert_allclose(errs_bag["err_z_m"], added["dp"][:, 2], atol=1e-9)
    np.testing.assert_allclose(
        errs_bag["err_att_deg"], np.degrees(np.linalg.norm(added["dtheta"], axis=1)), atol=1e-7
    )
    if kind == "odometry":  # Odometry carries the twist (FLU -> FRD)
        np.testing.assert_allclose(errs_bag["err_vx_mps"], added["dv"][:, 0], atol=1e-9)
        np.testing.assert_allclose(errs_bag["err_vz_mps"], added["dv"][:, 2], atol=1e-9)
        np.testing.assert_allclose(errs_bag["err_wx_radps"], 0.0, atol=1e-12)
    np.testing.assert_array_equal(errs_bag["dt_s"], 0.0)


def test_report_interpolates_exactly_at_epoch_stamps(tmp_path: Path) -> None:
    # Truth sampled between the frames (odd ns offsets), moving linearly at ~1 m/s: interp
    # reproduces the truth at each frame exactly, so the errors are the added ones to ~1e-12 m.
    # On float64 seconds (~0.24 us apart at 1.7e9 s) the interpolation weights would be off by
    # up to ~1e-5 and the errors by up to ~2.4e-7 m; the ns stamps keep them exact.
    rng = np.random.default_rng(12)
    frames = _truth(rng)
    vel = np.array([1.0, -0.5, 0.8])
    t_tr = T0_NS - 7_777_777 + PERIOD_NS * np.arange(N + 1, dtype=np.int64) + 333

    def p_at(t_ns: np.ndarray) -> np.ndarray:
        return np.array([1.0, 2.0, -6.0]) + ((t_ns - T0_NS) * 1e-9)[:, None] * vel

    q = np.tile(frames.q_w_b[:1], (N + 1, 1))
    truth = Trajectory(t_ns=t_tr, p_w_b=p_at(t_tr), q_w_b=q)
    at_frames = Trajectory(t_ns=frames.t_ns, p_w_b=p_at(frames.t_ns), q_w_b=q[:N], v_b=frames.v_b,
                           omega_b=frames.omega_b)  # fmt: skip
    est = tmp_path / "est.csv"
    added = _estimates_csv(est, at_frames, rng)
    msgs = flight_messages(_images(frames), truth=truth, truth_topic="/mocap/pose")
    bag = write_rosbag2(tmp_path / "bag", msgs)
    summary, errs = _report(est, bag, tmp_path / "r", "--sync", "interp")
    assert summary["association"]["n_matched"] == N
    for i, axis in enumerate("xyz"):
        np.testing.assert_allclose(errs[f"err_{axis}_m"], added["dp"][:, i], rtol=0, atol=1e-11)


def test_report_truth_flag_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(13)
    truth = _truth(rng)
    est = tmp_path / "est.csv"
    _estimates_csv(est, truth, rng)
    _truth_csv(tmp_path / "truth.csv", truth)
    res = runner.invoke(
        app, ["report", str(est), "--truth", str(tmp_path / "truth.csv"), "--truth-topic", "/x"]
    )
    assert res.exit_code == 2 and "--truth-topic applies to a recording" in res.stderr
    tf_bag = _bag(tmp_path, "rosbag2-mcap", truth, "tf")
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag)])
    assert res.exit_code == 1
    assert "no truth topic" in res.stderr and "--truth-frame" in res.stderr
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag), "--truth-frame", "nope"])
    assert res.exit_code == 1 and "child frames there: base_link" in res.stderr
    res = runner.invoke(app, ["report", str(est), "--truth", str(tf_bag), "--truth-topic", "/p"])
    assert res.exit_code == 1 and "no truth topic /p" in res.stderr
    assert "Traceback" not in res.stderr


# --------------------------------------------------------------------------------------------
# vislog info


def _flight(tmp_path: Path, container: str, *, kind: str = "pose") -> tuple[Path, Trajectory]:
    from _io_fixtures import make_camera

    rng = np.random.default_rng(21)
    truth = _truth(rng)
    topic = "/tf" if kind == "tf" else "/mocap/pose"
    msgs = flight_messages(
        _images(truth), camera=make_camera(), truth=truth, truth_kind=kind, truth_topic=topic
    )
    return WRITERS[container](tmp_path, msgs), truth


CONTAINERS = ["rosbag2-mcap", "rosbag2-sqlite3", "ros1", "foxglove-protobuf", "foxglove-json"]


@pytest.mark.parametrize("container", CONTAINERS)
def test_info_summarises_a_recording(tmp_path: Path, container: str) -> None:
    bag, _ = _flight(tmp_path, container)
    res = runner.invoke(app, ["info", str(bag)])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    row = next(line for line in lines if line.startswith("/camera/image_raw/compressed"))
    assert row.split()[2] == str(N)
    # N stamps 1/30 s apart (+ < 1 us jitter); recorder time = stamp + fixed delays
    assert float(row.split()[3]) == pytest.approx(30.0, rel=2e-3)
    assert "images: /camera/image_raw/compressed" in lines
    assert "calibration: /camera/camera_info (paired by name)" in lines
    assert "truth: /mocap/pose" in lines
    assert "metadata.yaml" not in res.stdout and "rosbag2_bagfile_information" not in res.stdout
    res = runner.invoke(app, ["info", str(bag), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert set(info) == {
        "file", "kind", "truncated", "message_count", "start_ns", "end_ns", "duration_s",
        "topics", "uses", "notes",
    }  # fmt: skip
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    assert counts == {"/camera/image_raw/compressed": N, "/camera/camera_info": 1, "/mocap/pose": N}
    types = {t["topic"]: t["type"] for t in info["topics"]}
    fox = container.startswith("foxglove")
    assert types["/mocap/pose"] == (
        "foxglove.PoseInFrame" if fox else "geometry_msgs/msg/PoseStamped"
    )
    assert info["message_count"] == 2 * N + 1 and info["truncated"] is False
    assert info["uses"]["images"] == {
        "topic": "/camera/image_raw/compressed",
        "reason": "the only image topic",
    }
    assert info["uses"]["calibration"]["topic"] == "/camera/camera_info"
    assert info["uses"]["truth"]["topic"] == "/mocap/pose"
    # recorder time: first message = first stamp + delay - 1 (the CameraInfo), last = truth
    assert info["start_ns"] == int(_truth(np.random.default_rng(21)).t_ns[0]) + 3_000_000 - 1


def test_info_topic_flags_show_their_choice(tmp_path: Path) -> None:
    from _io_fixtures import make_camera

    truth = _truth(np.random.default_rng(22))
    cam0 = flight_messages(_images(truth), camera=make_camera(), image_topic="/cam0/image_raw")
    cam1 = flight_messages(_images(truth), image_topic="/cam1/image_raw/compressed")
    tf = flight_messages([], truth=truth, truth_kind="tf", truth_topic="/tf")
    bag = write_rosbag2(tmp_path / "bag", sorted([*cam0, *cam1, *tf], key=lambda m: m.log_time_ns))

    def info(*flags: str) -> dict[str, Any]:
        res = runner.invoke(app, ["info", str(bag), "--json", *flags])
        assert res.exit_code == 0, res.output
        return dict(json.loads(res.stdout)["uses"])

    uses = info()
    assert uses["images"]["topic"] is None
    assert "--image-topic" in uses["images"]["reason"]
    assert "/cam0/image_raw" in uses["images"]["reason"]
    assert uses["truth"]["topic"] is None and "--truth-frame" in uses["truth"]["reason"]
    uses = info("--image-topic", "/cam0/image_raw", "--truth-frame", "base_link")
    assert uses["images"] == {"topic": "/cam0/image_raw", "reason": "named (--image-topic)"}
    assert uses["calibration"] == {"topic": "/cam0/camera_info", "reason": "paired by name"}
    assert uses["truth"]["topic"] == "/tf" and uses["truth"]["frame"] == "base_link"
    uses = info("--image-topic", "/cam1/image_raw/compressed")
    # both cameras' images carry frame_id camera_optical, as /cam0/camera_info does
    assert uses["calibration"] == {
        "topic": "/cam0/camera_info",
        "reason": "same frame_id 'camera_optical'",
    }
    uses = info("--image-topic", "/cam1/image_raw/compressed", "--calib-topic", "/cam0/camera_info")
    assert uses["calibration"] == {"topic": "/cam0/camera_info", "reason": "named (--calib-topic)"}
    res = runner.invoke(app, ["info", str(bag), "--image-topic", "/nope"])
    assert res.exit_code == 1
    assert "no image topic /nope" in res.stderr and "/cam1/image_raw/compressed" in res.stderr
    text = runner.invoke(app, ["info", str(bag)]).stdout
    assert "--image-topic" in text and "--truth-frame" in text


def test_info_truncated_recording_exits_3(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 40, size=100_000, seed=3)
    bag = write_rosbag1(tmp_path / "rec.bag", imgs)
    bag.write_bytes(bag.read_bytes()[: int(bag.stat().st_size * 0.6)])
    res = runner.invoke(app, ["info", str(bag), "--json"])
    assert res.exit_code == 3, res.output
    info = json.loads(res.stdout)
    assert info["truncated"] is True
    assert 0 < info["topics"][0]["count"] < 40
    assert "vislog: warning:" in res.stderr and "truncated" in res.stderr
    res = runner.invoke(app, ["info", str(bag)])
    assert res.exit_code == 3 and "truncated" in res.stdout


def test_info_topic_flags_on_an_mcap_log_are_a_usage_error(tmp_path: Path) -> None:
    from _io_fixtures import make_tracks

    from vislog.io.logs.mcap import write_log

    log = tmp_path / "run.mcap"
    write_log(log, tracks=make_tracks(np.random.default_rng(0), 3, 4))
    plain = runner.invoke(app, ["info", str(log)])
    assert plain.exit_code == 0 and plain.stdout.startswith("file:")  # today's output
    res = runner.invoke(app, ["info", str(log), "--truth-topic", "/x"])
    assert res.exit_code == 2 and "--truth-topic apply to a recording" in res.stderr


# --------------------------------------------------------------------------------------------
# vislog export


@pytest.mark.parametrize("container", ["rosbag2-mcap", "ros1", "foxglove-protobuf"])
def test_export_recording_matches_the_export_of_an_mcap_log(tmp_path: Path, container: str) -> None:
    from _io_fixtures import make_camera

    from vislog.io.config.calibration import load_calibration
    from vislog.io.logs.mcap import write_log
    from vislog.io.poses.files import read_tum
    from vislog.io.tables import read_table

    bag, truth = _flight(tmp_path, container)
    out = tmp_path / "files"
    res = runner.invoke(app, ["export", str(bag), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["camera.yaml", "truth.csv", "truth.tum"]
    assert "vislog track" in res.stderr and "--reference" in res.stderr
    assert "ENU" in res.stderr
    # The same files from an MCAP log holding the same camera and NED truth (today's export).
    log = tmp_path / "run.mcap"
    write_log(log, tracks=None, camera=make_camera(), truth=truth)
    ref = tmp_path / "ref_files"
    assert runner.invoke(app, ["export", str(log), "-o", str(ref)]).exit_code == 0
    assert (out / "camera.yaml").read_bytes() == (ref / "camera.yaml").read_bytes()
    cam = load_calibration(out / "camera.yaml")
    np.testing.assert_array_equal(cam.K, make_camera().K)
    np.testing.assert_array_equal(cam.D, make_camera().D)
    got, want = read_table(out / "truth.csv"), read_table(ref / "truth.csv")
    assert list(got) == list(want)
    np.testing.assert_array_equal(got["t_s"], truth.t_ns / 1e9)
    for c in ("x_m", "y_m", "z_m"):
        np.testing.assert_allclose(got[c], want[c], rtol=0, atol=1e-12)
    q_got = np.column_stack([got[c] for c in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(np.abs(np.sum(q_got * truth.q_w_b, axis=1)), 1.0, atol=1e-12)
    assert (out / "truth.tum").read_text().splitlines()[0] == (
        (ref / "truth.tum").read_text().splitlines()[0]
    )
    tum = read_tum(out / "truth.tum")
    np.testing.assert_allclose(tum.p_w_b, truth.p_w_b, rtol=0, atol=1e-12)


def test_export_recording_flags_and_errors(tmp_path: Path) -> None:
    bag, truth = _flight(tmp_path, "rosbag2-mcap", kind="tf")
    out = tmp_path / "o"
    res = runner.invoke(app, ["export", str(bag), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["camera.yaml"]
    assert "no truth.csv" in res.stderr and "--truth-frame" in res.stderr
    res = runner.invoke(app, ["export", str(bag), "-o", str(out), "--truth-frame", "base_link"])
    assert res.exit_code == 0, res.output
    from vislog.io.tables import read_table

    np.testing.assert_allclose(read_table(out / "truth.csv")["z_m"], truth.p_w_b[:, 2], atol=1e-12)
    for args, code, text in [
        (["-o", "-"], 2, "give -o DIR"),
        (["-o", str(out), "--calib", "cam.yaml"], 2, "--calib apply to tracks CSV input"),
        (["-o", str(out), "--image-topic", "/nope"], 1, "no image topic /nope"),
        (["-o", str(out), "--truth-frame", "nope"], 1, "child frames there: base_link"),
    ]:
        res = runner.invoke(app, ["export", str(bag), *args])
        assert res.exit_code == code, (args, res.output)
        assert text in res.stderr and "Traceback" not in res.stderr
    csv = tmp_path / "tracks.csv"
    csv.write_text("t_ns,frame,feature_id,u_px,v_px\n0,0,0,1.0,2.0\n")
    res = runner.invoke(
        app, ["export", str(csv), "-o", str(tmp_path / "x.mcap"), "--truth-topic", "/t"]
    )
    assert res.exit_code == 2 and "--truth-topic apply to a recording" in res.stderr


def test_export_truncated_recording_exits_3(tmp_path: Path) -> None:
    from _io_fixtures import make_camera

    truth = _truth(np.random.default_rng(23), 40)
    imgs = [(int(t), bytes(np.random.default_rng(k).integers(0, 256, 100_000, dtype=np.uint8)))
            for k, t in enumerate(truth.t_ns)]  # fmt: skip
    msgs = flight_messages(imgs, camera=make_camera(), truth=truth)
    bag = write_rosbag1(tmp_path / "rec.bag", msgs)
    bag.write_bytes(bag.read_bytes()[: int(bag.stat().st_size * 0.6)])
    out = tmp_path / "o"
    res = runner.invoke(app, ["export", str(bag), "-o", str(out)])
    assert res.exit_code == 3, res.output
    assert "truncated" in res.stderr
    from vislog.io.tables import read_table

    t = read_table(out / "truth.csv")["t_s"]
    assert 0 < len(t) < 40
    np.testing.assert_array_equal(t, truth.t_ns[: len(t)] / 1e9)
