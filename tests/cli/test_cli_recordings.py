"""``vislog estimate REC`` and ``vislog track REC`` on flight recordings written by ``rosbags``.

The flight (``tests/_flight_bags.py``) is rendered with exact truth through a plumb_bob lens
whose coefficients travel only in the bags' CameraInfo. Tolerances are derived as in
``tests/video/test_video_flight.py``: the flight, its seeded rendering and OpenCV's JPEG
encoding are deterministic, so each bound is 1.5 x the value measured now (OpenCV 5.1, numpy
2.4, written beside it). The flight is lower (4.0 -> 2.6 m) than the video test's 7 m, so
the bounds are tighter than those; they are also asserted to lie within the video test's.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with
from _flight_bags import (
    CAMERA,
    IMAGE_TOPIC,
    LOG_DELAY_NS,
    N_FRAMES,
    T0,
    FlightData,
    flight_messages,
    write_flight,
    write_rosbag2,
)

from vislog.cli.estimate import register as register_estimate
from vislog.cli.report import register as register_report
from vislog.cli.track import register as register_track
from vislog.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_TRUNCATED, EXIT_USAGE
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.logs.tracks_csv import read_tracks_csv
from vislog.io.tables import read_table

#: 1.5 x the errors measured now (module docstring) | the video test's bounds at 7 m.
BOUNDS = {
    "p_rms": 0.0057,  # measured 0.0038 m | 0.020
    "p_max": 0.0072,  # measured 0.0048 m | 0.034
    "att_rms_deg": 0.055,  # measured 0.0365 deg | 0.082
    "att_max_deg": 0.095,  # measured 0.0636 deg | 0.17
    "v_median": 0.016,  # measured 0.0104 m/s | 0.086
    "w_median": 0.0045,  # measured 0.00298 rad/s | 0.0106
}
VIDEO_TEST_BOUNDS = {"p_rms": 0.020, "p_max": 0.034, "att_rms_deg": 0.082, "att_max_deg": 0.17,
                     "v_median": 0.086, "w_median": 0.0106}  # fmt: skip
CONTAINERS = ["rosbag2-mcap", "rosbag2-sqlite3", "ros1"]
Table = dict[str, np.ndarray]


def _app() -> typer.Typer:
    return app_with(register_estimate, register_track, register_report)


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(_app(), [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


def _one_error(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("vislog: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="session")
def flight(tmp_path_factory: pytest.TempPathFactory) -> FlightData:
    return write_flight(tmp_path_factory.mktemp("flight_bags"))


@pytest.fixture(scope="session")
def estimated(flight: FlightData) -> Callable[[str], tuple[Table, str]]:
    """``vislog estimate BAG --reference pad.yaml -o CSV`` per container, run once each."""
    done: dict[str, tuple[Table, str]] = {}

    def get(container: str) -> tuple[Table, str]:
        if container not in done:
            out = flight.directory / f"est_{container}.csv"
            code, stdout, err = _run(
                "estimate", flight.bags[container], "--reference", flight.reference_yaml,
                "-o", out,
            )  # fmt: skip
            assert code == EXIT_OK, err
            assert stdout == ""
            done[container] = read_table(out), err
        return done[container]

    return get


def _errors(est: Table, flight: FlightData) -> dict[str, float]:
    truth = flight.truth
    f = est["frame"].astype(np.int64)
    p = np.column_stack([est[k] for k in ("x_m", "y_m", "z_m")])
    q = np.column_stack([est[k] for k in ("qw", "qx", "qy", "qz")])
    v = np.column_stack([est[k] for k in ("vx_mps", "vy_mps", "vz_mps")])
    w = np.column_stack([est[k] for k in ("wx_radps", "wy_radps", "wz_radps")])
    dp = np.linalg.norm(p - truth.p_w_b[f], axis=1)
    da = np.degrees(
        angle_between_rotations(matrix_from_quat_wxyz(q), matrix_from_quat_wxyz(truth.q_w_b[f]))
    )
    assert truth.v_b is not None and truth.omega_b is not None
    return {
        "p_rms": float(np.sqrt(np.mean(dp**2))),
        "p_max": float(dp.max()),
        "att_rms_deg": float(np.sqrt(np.mean(da**2))),
        "att_max_deg": float(da.max()),
        "v_median": float(np.median(np.linalg.norm(v - truth.v_b[f], axis=1))),
        "w_median": float(np.median(np.linalg.norm(w - truth.omega_b[f], axis=1))),
    }


def test_bounds_are_within_the_video_tests() -> None:
    assert all(BOUNDS[k] <= VIDEO_TEST_BOUNDS[k] for k in BOUNDS)


@pytest.mark.parametrize("container", CONTAINERS)
def test_estimates_from_each_container_match_truth(
    flight: FlightData, estimated: Callable[[str], tuple[Table, str]], container: str
) -> None:
    est, err = estimated(container)
    assert err.strip().splitlines()[-1].startswith(f"vislog estimate: {N_FRAMES} frames, pose ok")
    # Frame = index on the topic in stamp order; time = header.stamp, not the recorder's clock.
    np.testing.assert_array_equal(est["frame"], np.arange(N_FRAMES))
    np.testing.assert_array_equal(est["t_ns"], flight.truth.t_ns)
    np.testing.assert_allclose(est["t_s"], flight.truth.t_ns / 1e9, rtol=0, atol=1e-6)
    assert abs(est["t_s"][0] - (T0 + LOG_DELAY_NS) / 1e9) > 1.0
    assert (est["pose_status"] == "ok").all() and (est["velocity_status"] == "ok").all()
    e = _errors(est, flight)
    for k, bound in BOUNDS.items():
        assert e[k] < bound, (k, e[k])


def test_the_lens_distortion_comes_from_the_camera_info(
    flight: FlightData, estimated: Callable[[str], tuple[Table, str]]
) -> None:
    """--calib overrides the log's: the same K without the distortion is far off."""
    pinhole = flight.directory / "pinhole.yaml"
    write_camera_yaml(pinhole, CameraModel(K=CAMERA.K, width=640, height=480))
    out = flight.directory / "est_pinhole.csv"
    code, _, err = _run(
        "estimate", flight.bags["rosbag2-mcap"], "--reference", flight.reference_yaml,
        "--calib", pinhole, "-o", out,
    )  # fmt: skip
    assert code == EXIT_OK, err
    bad = read_table(out)
    ok = bad["pose_status"] == "ok"
    e = _errors({k: v[ok] for k, v in bad.items()}, flight)
    assert e["p_rms"] > 10 * BOUNDS["p_rms"]  # measured 0.19 m


def test_recording_and_video_paths_give_identical_numbers(flight: FlightData) -> None:
    """The video's decoded frames, as raw mono8 messages stamped T0 + the video's time."""
    vid_csv, bag_csv = flight.directory / "est_video.csv", flight.directory / "est_raw.csv"
    code, _, err = _run(
        "estimate", flight.video, "--calib", flight.calib_yaml, "--reference",
        flight.reference_yaml, "-o", vid_csv,
    )  # fmt: skip
    assert code == EXIT_OK, err
    code, _, err = _run(
        "estimate", flight.bags["raw-mono8"], "--reference", flight.reference_yaml, "-o", bag_csv
    )
    assert code == EXIT_OK, err
    vid, bag = read_table(vid_csv), read_table(bag_csv)
    assert list(vid) == list(bag)
    np.testing.assert_array_equal(bag["t_ns"], vid["t_ns"] + T0)
    assert (bag["pose_status"] == "ok").sum() >= N_FRAMES - 2
    for k in vid:
        if k not in ("t_s", "t_ns"):
            np.testing.assert_array_equal(bag[k], vid[k], err_msg=k)


def _fault_bag(flight: FlightData, name: str, msgs: list) -> Path:
    return write_rosbag2(flight.directory / name, sorted(msgs, key=lambda m: m.log_time_ns))


def _est(flight: FlightData, bag: Path, name: str, *extra: object) -> tuple[int, Table, str]:
    out = flight.directory / f"{name}.csv"
    code, _, err = _run("estimate", bag, "--reference", flight.reference_yaml, "-o", out, *extra)
    return code, (read_table(out) if code in (EXIT_OK, EXIT_TRUNCATED) else {}), err


def test_two_cameras_need_image_topic(flight: FlightData) -> None:
    down = "/cam_down/image_raw/compressed"
    fwd = "/cam_fwd/image_raw/compressed"
    msgs = flight_messages(flight.jpegs[:24], camera=CAMERA, image_topic=down)
    msgs += flight_messages(flight.jpegs[:5], camera=CAMERA, image_topic=fwd)
    bag = _fault_bag(flight, "two_cams", msgs)
    code, _, err = _est(flight, bag, "two_cams")
    assert code == EXIT_BAD_INPUT
    line = _one_error(err)
    assert down in line and fwd in line and "--image-topic" in line
    code, est, err = _est(flight, bag, "two_cams_down", "--image-topic", down)
    assert code == EXIT_OK, err
    np.testing.assert_array_equal(est["t_ns"], flight.truth.t_ns[:24])
    assert (est["pose_status"] == "ok").all()


def test_recording_without_camera_info_needs_calib(flight: FlightData) -> None:
    bag = _fault_bag(flight, "no_info", flight_messages(flight.jpegs[:20], camera=None))
    code, _, err = _est(flight, bag, "no_info")
    assert code == EXIT_BAD_INPUT
    assert "--calib" in _one_error(err)
    code, est, err = _est(flight, bag, "no_info_calib", "--calib", flight.calib_yaml)
    assert code == EXIT_OK, err
    assert est["frame"].size == 20 and (est["pose_status"] == "ok").all()


def test_missing_split_file_is_one_error_line(flight: FlightData) -> None:
    msgs = flight_messages(flight.jpegs[:10], camera=CAMERA)
    bag = write_rosbag2(flight.directory / "split", msgs, split_at=[5])
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 2
    files[1].unlink()
    code, _, err = _est(flight, bag, "split")
    assert code == EXIT_BAD_INPUT
    assert files[1].name in _one_error(err)


def test_truncated_last_chunk_estimates_every_complete_frame(flight: FlightData) -> None:
    from mcap.reader import make_reader

    bag = flight.directory / "truncated"
    shutil.copytree(flight.bags["rosbag2-mcap"], bag)
    (f,) = bag.glob("*.mcap")
    with f.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    big = [c for c in chunks if c.chunk_length > 100_000]  # of images (the last: a few bytes)
    assert len(big) >= 3
    last = big[-1]  # cut in its middle: it and every chunk after it are lost
    complete_until = max(
        c.message_end_time for c in chunks if c.chunk_start_offset < last.chunk_start_offset
    )
    f.write_bytes(f.read_bytes()[: last.chunk_start_offset + last.chunk_length // 2])
    want = flight.truth.t_ns[flight.truth.t_ns + LOG_DELAY_NS <= complete_until]
    assert 10 < want.size < N_FRAMES
    code, est, err = _est(flight, bag, "truncated")
    assert code == EXIT_TRUNCATED, err
    assert "Traceback" not in err and "truncated" in err
    np.testing.assert_array_equal(est["t_ns"], want)
    np.testing.assert_array_equal(est["frame"], np.arange(want.size))
    assert (est["pose_status"] == "ok").all()


def test_undecodable_image_is_a_row_with_its_status(flight: FlightData) -> None:
    jpegs = list(flight.jpegs[:20])
    jpegs[9] = (jpegs[9][0], b"\xff\xd8\xff\xe0 not the rest of a JPEG")
    bag = _fault_bag(flight, "bad_image", flight_messages(jpegs, camera=CAMERA))
    code, est, err = _est(flight, bag, "bad_image")
    assert code == EXIT_OK, err
    assert "vislog: warning:" in err and "could not be decoded" in err and "frame 9" in err
    assert "image_decode_failed: 1" in err.strip().splitlines()[-1]
    np.testing.assert_array_equal(est["frame"], np.arange(20))
    assert est["pose_status"][9] == est["velocity_status"][9] == "image_decode_failed"
    assert np.isnan(est["x_m"][9]) and np.isnan(est["vx_mps"][9])
    others = np.arange(20) != 9
    assert (est["pose_status"][others] == "ok").all()
    assert (est["velocity_status"][others] == "ok").all()


def _quat_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def test_ros2_output_is_the_csv_in_enu_flu(
    flight: FlightData, estimated: Callable[[str], tuple[Table, str]]
) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    est, _ = estimated("rosbag2-mcap")
    out = flight.directory / "est_ros2"
    code, stdout, err = _run(
        "estimate", flight.bags["rosbag2-mcap"], "--reference", flight.reference_yaml,
        "--ros2", "-o", out,
    )  # fmt: skip
    assert code == EXIT_OK, err
    assert stdout == "" and (out / "metadata.yaml").is_file()
    poses, twists = {}, {}
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if conn.msgtype == "geometry_msgs/msg/PoseStamped":
                assert msg.header.frame_id == "pad_enu"
                poses[t] = msg.pose
            else:
                assert conn.msgtype == "geometry_msgs/msg/TwistStamped"
                twists[t] = msg.twist
    assert sorted(poses) == sorted(twists) == est["t_ns"].tolist()
    M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # NED <-> ENU
    F = np.diag([1.0, -1.0, -1.0])  # FRD <-> FLU
    for i, t in enumerate(est["t_ns"].tolist()):
        x, y, z = est["x_m"][i], est["y_m"][i], est["z_m"][i]
        pos, o = poses[t].position, poses[t].orientation
        np.testing.assert_allclose([pos.x, pos.y, pos.z], [y, x, -z], atol=1e-12)
        R_ned = _quat_matrix(*(est[k][i] for k in ("qw", "qx", "qy", "qz")))
        np.testing.assert_allclose(_quat_matrix(o.w, o.x, o.y, o.z), M @ R_ned @ F, atol=1e-9)
        lin, ang = twists[t].linear, twists[t].angular
        v = np.array([est[k][i] for k in ("vx_mps", "vy_mps", "vz_mps")])
        w = np.array([est[k][i] for k in ("wx_radps", "wy_radps", "wz_radps")])
        np.testing.assert_allclose([lin.x, lin.y, lin.z], F @ v, atol=1e-12)
        np.testing.assert_allclose([ang.x, ang.y, ang.z], F @ w, atol=1e-12)


def test_ros2_needs_an_output_directory(flight: FlightData) -> None:
    code, _, err = _run("estimate", flight.bags["ros1"], "--reference", flight.reference_yaml,
                        "--ros2")  # fmt: skip
    assert code == EXIT_USAGE
    assert "-o DIR" in _one_error(err)


@pytest.mark.parametrize("command", ["estimate", "track"])
def test_topic_flags_are_for_recordings(flight: FlightData, command: str) -> None:
    code, _, err = _run(
        command, flight.video, "--calib", flight.calib_yaml, "--reference", flight.reference_yaml,
        "-o", flight.directory / f"x_{command}.csv", "--image-topic", IMAGE_TOPIC,
    )  # fmt: skip
    assert code == EXIT_USAGE
    assert "--image-topic apply to recordings" in _one_error(err)


def test_track_recording_to_csv(flight: FlightData) -> None:
    out = flight.directory / "tracks.csv"
    code, _, err = _run(
        "track", flight.bags["ros1"], "--reference", flight.reference_yaml, "-o", out
    )
    assert code == EXIT_OK, err
    assert (
        err.strip()
        .splitlines()[-1]
        .startswith(f"vislog track: {N_FRAMES} frames, pad tracked in {N_FRAMES}")
    )
    tracks = read_tracks_csv(out)
    np.testing.assert_array_equal(np.unique(tracks.frame), np.arange(N_FRAMES))
    first = np.searchsorted(tracks.frame, np.arange(N_FRAMES))
    np.testing.assert_allclose(tracks.t_ns[first], flight.truth.t_ns, rtol=0, atol=1000)
    assert (out.parent / "tracks_reference.yaml").is_file()


def test_help_mentions_recordings() -> None:
    for command, want in (("estimate", ("--ros2", "flight_bag/", "--image-topic")),
                          ("track", ("flight_bag/", "--image-topic", "--calib-topic"))):  # fmt: skip
        code, out, _ = _run(command, "--help")
        assert code == 0
        assert "recording" in out and all(w in out for w in want), out


def test_report_against_the_bags_own_truth_reproduces_the_errors(
    flight: FlightData, estimated: Callable[[str], tuple[Table, str]]
) -> None:
    """``vislog report EST --truth BAG``: the truth and stamps come from the bag (ENU PoseStamped
    at the images' header.stamps), and the errors equal those against the rendered NED truth."""
    est, _ = estimated("rosbag2-mcap")
    expected = _errors(est, flight)
    code, stdout, err = _run(
        "report", flight.directory / "est_rosbag2-mcap.csv", "--truth",
        flight.bags["rosbag2-mcap"], "--format", "json",
    )  # fmt: skip
    assert code == EXIT_OK, err
    summary = json.loads(stdout)
    assert summary["association"]["n_matched"] == N_FRAMES
    assert summary["pos_err_m"]["n"] == N_FRAMES
    np.testing.assert_allclose(summary["pos_err_m"]["rmse"], expected["p_rms"], rtol=1e-9)
    np.testing.assert_allclose(summary["pos_err_m"]["max"], expected["p_max"], rtol=1e-9)
    np.testing.assert_allclose(
        summary["att_err_deg"]["rmse"], expected["att_rms_deg"], rtol=1e-6, atol=1e-9
    )


def test_report_source_thumbnails_are_the_recording_s_frames(
    flight: FlightData, tmp_path: Path
) -> None:
    """``vislog report --source BAG``: each thumbnail is the image message its ``frame`` names
    (the index on the topic in stamp order): of the JPEGs written into the bag, its own frame's
    is the closest, not a neighbour's."""
    import base64
    import re

    import cv2
    import pandas as pd

    tr = flight.truth
    k = np.arange(len(tr.t_ns))
    t_s = tr.t_ns * 1e-9
    cols = {"t_s": t_s, "x_m": tr.p_w_b[:, 0], "y_m": tr.p_w_b[:, 1], "z_m": tr.p_w_b[:, 2],
            "qw": tr.q_w_b[:, 0], "qx": tr.q_w_b[:, 1], "qy": tr.q_w_b[:, 2], "qz": tr.q_w_b[:, 3]}  # fmt: skip
    pd.DataFrame(cols).to_csv(tmp_path / "truth.csv", index=False)
    est = dict(cols, frame=k, pose_status=np.where(k == 10, "too_few_points", "ok"))
    est["x_m"] = tr.p_w_b[:, 0] + 0.001 * k + np.where(k == 30, 1.0, 0.0)  # worst: 30, 65..71
    est["x_m"] = np.where(k == 10, np.nan, est["x_m"])
    est["velocity_status"] = est["pose_status"]
    pd.DataFrame(est).to_csv(tmp_path / "est.csv", index=False)
    out = tmp_path / "rep"
    code, _, err = _run("report", tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-o", out,
                        "--html-only", "--source", flight.bags["rosbag2-mcap"])  # fmt: skip
    assert code == EXIT_OK, err
    found = re.findall(r'data-frame="(\d+)"><img src="data:image/jpeg;base64,([^"]+)"',
                       (out / "index.html").read_text(encoding="utf-8"))  # fmt: skip
    assert {int(f) for f, _ in found} == {10, 30, *range(65, 72)}

    def frame(f: int) -> np.ndarray:
        img = cv2.imdecode(np.frombuffer(flight.jpegs[f][1], np.uint8), cv2.IMREAD_GRAYSCALE)
        return cv2.resize(img, (320, 240), interpolation=cv2.INTER_AREA).astype(float)

    for f, b64 in found:
        thumb = cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_GRAYSCALE)
        assert thumb.shape == (240, 320)  # 640 px wide, halved
        near = range(max(0, int(f) - 3), min(N_FRAMES, int(f) + 4))
        diff = {g: float(np.abs(thumb - frame(g)).mean()) for g in near}
        assert min(diff, key=diff.__getitem__) == int(f) and diff[int(f)] < 3.0, (f, diff)


def test_batch_report_page_of_a_recording_shows_its_frames(
    flight: FlightData, tmp_path: Path
) -> None:
    """``vislog batch``'s job on a recording with truth: its report page carries the
    recording's frames (``--source``): the 8 with the largest error of its ``errors.csv``."""
    import re

    from vislog.cli.batch import batch_one

    out = tmp_path / "flight"
    row = batch_one({"log": str(flight.bags["rosbag2-mcap"]), "output": str(out),
                     "reference": str(flight.reference_yaml)})  # fmt: skip
    assert row["status"] == "ok", row
    page = (out / "report" / "index.html").read_text(encoding="utf-8")
    frames = {int(f) for f in re.findall(r'<img src="data:image/jpeg;base64,[^"]+"[^>]* '
                                         r'data-frame="(\d+)"', page)}  # fmt: skip
    err = read_table(out / "report" / "errors.csv")
    order = np.argsort(-err["err_3d_m"], kind="stable")[:8]  # every frame of this flight is ok
    assert frames == set(err["frame"][order].tolist())
