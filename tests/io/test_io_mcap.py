"""MCAP logs: layout read by the plain mcap reader, round trips, truncation, pipes, ROS 2, errors."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from _io_fixtures import make_camera, make_reference, make_tracks, make_trajectory
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import Writer as McapWriter

from vislog.data import TrackLog, Trajectory
from vislog.errors import InputError
from vislog.geometry.so3 import matrix_from_quat_wxyz, rot_z
from vislog.io.logs.tracks_csv import read_tracks_csv, write_tracks_csv
from vislog.io.mcap_log import LogData, is_mcap, log_info, read_log, write_log


def _same_tracks(a: TrackLog | None, b: TrackLog | None) -> None:
    assert a is not None and b is not None
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        x, y = getattr(a, k), getattr(b, k)
        if x is None or y is None:
            assert x is None and y is None, k
        else:
            np.testing.assert_array_equal(x, y, err_msg=k)


def _same_traj(a: Trajectory | None, b: Trajectory | None) -> None:
    assert a is not None and b is not None
    for k in ("t_ns", "p_w_b", "q_w_b", "v_b", "omega_b"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


@pytest.fixture
def content() -> dict:
    rng = np.random.default_rng(11)
    tracks = make_tracks(rng, 60, 10)
    t_frames = np.unique(tracks.t_ns)
    est = make_trajectory(rng, t_frames)
    p = est.p_w_b.copy()
    p[5] = np.nan  # a failed frame
    est = Trajectory(t_ns=est.t_ns, p_w_b=p, q_w_b=est.q_w_b, v_b=est.v_b, omega_b=est.omega_b)
    frames = np.unique(tracks.frame)
    return {
        "tracks": tracks,
        "camera": make_camera(),
        "reference": make_reference(rng, 10),
        "truth": make_trajectory(rng, t_frames + 1000),
        "estimates": est,
        "estimate_status": (
            frames,
            np.array(["ok"] * frames.size),
            np.array(["no_pose"] * frames.size),
        ),
        "controls": {
            "t_ns": t_frames,
            "T_M_N": rng.normal(50, 1, t_frames.size),
            "T_T_N": rng.normal(2, 0.1, t_frames.size),
            "a1s_rad": rng.normal(0, 0.01, t_frames.size),
            "b1s_rad": rng.normal(0, 0.01, t_frames.size),
        },
        "metadata": {"vislog": {"command": "test"}, "run": {"seed": "11"}},
        "reference_image_png": b"\x89PNG\r\n\x1a\nfake-image",
    }


def test_plain_mcap_reader_sees_the_layout(tmp_path: Path, content: dict) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, **content)
    with path.open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == ""
        assert header.library.startswith("vislog ")
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {
            "/vislog/tracks": "vislog.FeatureTracks",
            "/camera/calibration": "foxglove.CameraCalibration",
            "/vislog/reference": "vislog.Reference",
            "/vislog/truth/pose": "foxglove.PoseInFrame",
            "/vislog/truth/twist": "vislog.TwistInFrame",
            "/vislog/estimate/pose": "foxglove.PoseInFrame",
            "/vislog/estimate/twist": "vislog.TwistInFrame",
            "/vislog/estimate/status": "vislog.EstimateStatus",
            "/vislog/controls": "vislog.HelicopterControls",
        }
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        for s in summary.schemas.values():
            assert json.loads(s.data)["title"] == s.name
        assert summary.chunk_indexes and all(
            ci.compression == "zstd" for ci in summary.chunk_indexes
        )
        msgs = list(reader.iter_messages(log_time_order=False))
        assert summary.statistics is not None
        assert summary.statistics.message_count == len(msgs)
        atts = list(reader.iter_attachments())
        md = {m.name: m.metadata for m in reader.iter_metadata()}
    times = [m.log_time for _, _, m in msgs]
    assert times == sorted(times)  # written in time order
    assert all(m.log_time == m.publish_time for _, _, m in msgs)
    assert [(a.name, a.media_type, a.data) for a in atts] == [
        ("pad_reference.png", "image/png", content["reference_image_png"])
    ]
    assert md["vislog"]["command"] == "test" and md["vislog"]["version"]
    assert md["run"] == {"seed": "11"}

    # Decoded content, checked against the inputs (independent of vislog's reader).
    by_topic: dict[str, list] = {}
    for _, ch, m in msgs:
        by_topic.setdefault(ch.topic, []).append((m.log_time, json.loads(m.data)))
    tracks: TrackLog = content["tracks"]
    tr = by_topic["/vislog/tracks"]
    assert len(tr) == np.unique(tracks.frame).size
    f0 = tracks.frame == tracks.frame[0]
    t0, m0 = tr[0]
    assert t0 == tracks.t_ns[0] == m0["timestamp"]["sec"] * 10**9 + m0["timestamp"]["nsec"]
    assert m0["frame"] == tracks.frame[0]
    assert m0["ids"] == tracks.feature_id[f0].tolist()
    u = tracks.u_px[f0]
    assert m0["u_px"] == [None if np.isnan(x) else x for x in u.tolist()]  # NaN -> null
    assert m0["dv_pxps"] == tracks.dv_pxps[f0].tolist()
    cal = by_topic["/camera/calibration"][0][1]
    assert cal["K"] == content["camera"].K.ravel().tolist()
    assert cal["D"] == content["camera"].D.tolist()
    assert cal["distortion_model"] == "plumb_bob" and len(cal["P"]) == 12 and len(cal["R"]) == 9
    pose_t, pose = by_topic["/vislog/truth/pose"][3]
    truth: Trajectory = content["truth"]
    assert pose_t == truth.t_ns[3] and pose["frame_id"] == "pad_ned"
    q = truth.q_w_b[3]
    o = pose["pose"]["orientation"]
    assert [o["x"], o["y"], o["z"], o["w"]] == q[[1, 2, 3, 0]].tolist()  # Foxglove xyzw
    assert list(pose["pose"]["position"].values()) == truth.p_w_b[3].tolist()
    tw = by_topic["/vislog/truth/twist"][3][1]
    assert tw["frame_id"] == "body_frd"
    assert [tw["linear"][k] for k in "xyz"] == truth.v_b[3].tolist()
    assert [tw["angular"][k] for k in "xyz"] == truth.omega_b[3].tolist()
    est_pose = by_topic["/vislog/estimate/pose"][5][1]
    assert est_pose["pose"]["position"] == {"x": None, "y": None, "z": None}
    ref = by_topic["/vislog/reference"][0][1]
    assert ref["image_name"] == "pad_reference.png"
    np.testing.assert_allclose(
        matrix_from_quat_wxyz(ref["q_w_c0"]), content["reference"].R_w_c0, atol=1e-15
    )
    st = by_topic["/vislog/estimate/status"][0][1]
    assert (st["pose_status"], st["velocity_status"]) == ("ok", "no_pose")
    ctl = by_topic["/vislog/controls"][2][1]
    assert ctl["T_M_N"] == content["controls"]["T_M_N"][2]


def test_read_log_round_trip(tmp_path: Path, content: dict) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, **content)
    log = read_log(path)
    assert not log.truncated and log.warnings == []
    _same_tracks(log.tracks, content["tracks"])
    _same_traj(log.truth, content["truth"])
    _same_traj(log.estimates, content["estimates"])
    cam = log.camera
    assert cam is not None
    np.testing.assert_array_equal(cam.K, content["camera"].K)
    np.testing.assert_array_equal(cam.D, content["camera"].D)
    assert (cam.model, cam.width, cam.height) == ("plumb_bob", 640, 480)
    ref, ref_in = log.reference, content["reference"]
    assert ref is not None
    for k in ("feature_ids", "uv_px", "R_w_c0", "p_w_c0", "R_b_c", "p_b_c", "normal_c0"):
        np.testing.assert_array_equal(getattr(ref, k), getattr(ref_in, k), err_msg=k)
    assert log.reference_image_png == content["reference_image_png"]
    assert log.estimate_status is not None
    np.testing.assert_array_equal(log.estimate_status[0], content["estimate_status"][0])
    assert set(log.estimate_status[2].tolist()) == {"no_pose"}
    assert log.controls is not None
    for k, v in content["controls"].items():
        np.testing.assert_array_equal(log.controls[k], v, err_msg=k)
    assert log.metadata["run"] == {"seed": "11"}
    assert {t.topic: t.message_count for t in log.topics}["/vislog/tracks"] == 60


def test_csv_to_mcap_to_csv_is_lossless(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(5), 200, 15)
    write_tracks_csv(tmp_path / "in.csv", tracks)
    write_log(tmp_path / "run.mcap", tracks=read_tracks_csv(tmp_path / "in.csv"))
    write_tracks_csv(tmp_path / "out.csv", read_log(tmp_path / "run.mcap").tracks)  # type: ignore[arg-type]
    assert (tmp_path / "out.csv").read_bytes() == (tmp_path / "in.csv").read_bytes()
    _same_tracks(read_tracks_csv(tmp_path / "out.csv"), tracks)


def test_tracks_without_velocities_and_inf_values(tmp_path: Path) -> None:
    t = make_tracks(np.random.default_rng(2), 5, 4, velocities=False)
    u = t.u_px.copy()
    u[0] = np.inf
    t2 = TrackLog(t_ns=t.t_ns, frame=t.frame, feature_id=t.feature_id, u_px=u, v_px=t.v_px)
    write_log(tmp_path / "a.mcap", tracks=t2)
    back = read_log(tmp_path / "a.mcap").tracks
    assert back is not None and back.du_pxps is None and np.isnan(back.u_px[0])


def _big_log(tmp_path: Path, n_frames: int = 3000) -> tuple[Path, TrackLog]:
    tracks = make_tracks(np.random.default_rng(9), n_frames, 25)
    path = tmp_path / "big.mcap"
    write_log(path, tracks=tracks, camera=make_camera())
    return path, tracks


def _first_frames(tracks: TrackLog, n: int) -> TrackLog:
    frames = np.unique(tracks.frame)[:n]
    m = np.isin(tracks.frame, frames)
    return TrackLog(
        t_ns=tracks.t_ns[m],
        frame=tracks.frame[m],
        feature_id=tracks.feature_id[m],
        u_px=tracks.u_px[m],
        v_px=tracks.v_px[m],
        du_pxps=tracks.du_pxps[m],  # type: ignore[index]
        dv_pxps=tracks.dv_pxps[m],
    )  # type: ignore[index]


def test_truncated_mid_chunk_returns_every_complete_message(tmp_path: Path) -> None:
    path, tracks = _big_log(tmp_path)
    data = path.read_bytes()
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 3
    # Cut in the middle of the third chunk: exactly the first two chunks are complete.
    third = chunks[2]
    cut = third.chunk_start_offset + third.chunk_length // 2
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    expected = 0
    with path.open("rb") as fh:
        for _, _ch, m in make_reader(fh).iter_messages(topics=["/vislog/tracks"]):
            if m.log_time <= chunks[1].message_end_time:
                expected += 1
    log = read_log(tmp_path / "cut.mcap")
    assert log.truncated
    assert any("truncated" in w for w in log.warnings)
    assert log.camera is not None
    n = np.unique(log.tracks.frame).size  # type: ignore[union-attr]
    assert n == expected
    _same_tracks(log.tracks, _first_frames(tracks, n))
    info = log_info(tmp_path / "cut.mcap")
    assert info["truncated"] and info["frames_with_tracks"] == expected


def test_unfinished_writer_returns_every_flushed_message(tmp_path: Path) -> None:
    """A writer that crashed before finish(): the oracle is mcap's own linear reader."""
    path = tmp_path / "crash.mcap"
    with path.open("wb") as fh:
        w = McapWriter(fh, chunk_size=2048)
        w.start(profile="", library="crash-test")
        sid = w.register_schema("vislog.FeatureTracks", "jsonschema", b"{}")
        cid = w.register_channel("/vislog/tracks", "json", sid)
        for f in range(500):
            msg = {
                "timestamp": {"sec": f, "nsec": 0},
                "frame": f,
                "ids": [0, 1],
                "u_px": [f + 0.5, 2.0],
                "v_px": [3.0, f * 0.25],
            }
            w.add_message(cid, f * 10**9, json.dumps(msg).encode(), f * 10**9)
        # no finish(): the open chunk is lost, the file has no summary and no footer
    recovered = []
    with path.open("rb") as fh:
        try:
            for _, _, m in NonSeekingReader(fh).iter_messages(log_time_order=False):
                recovered.append(m.log_time)
        except Exception:  # mcap raises at the cut
            pass
    assert 0 < len(recovered) < 500
    log = read_log(path)
    assert log.truncated and log.library == "crash-test"
    assert log.tracks is not None
    assert np.unique(log.tracks.frame).tolist() == list(range(len(recovered)))
    np.testing.assert_array_equal(log.tracks.u_px[0::2], np.arange(len(recovered)) + 0.5)


def test_writing_to_an_os_pipe(content: dict) -> None:
    r, w = os.pipe()
    received: list[bytes] = []
    with os.fdopen(r, "rb") as rd:
        reader = threading.Thread(target=lambda: received.append(rd.read()))
        reader.start()
        with os.fdopen(w, "wb") as wr:
            write_log(wr, tracks=content["tracks"], camera=content["camera"])
        reader.join(timeout=30)
    data = received[0]
    assert is_mcap(data[:8])
    log = read_log(data)
    assert not log.truncated
    _same_tracks(log.tracks, content["tracks"])
    with io.BytesIO(data) as fh:  # and the plain reader agrees on the count
        assert sum(1 for _ in make_reader(fh).iter_messages()) == 61


def test_writing_to_stdout_of_a_subprocess(tmp_path: Path, content: dict) -> None:
    write_tracks_csv(tmp_path / "t.csv", content["tracks"])
    code = (
        "import sys; from vislog.io.logs.tracks_csv import read_tracks_csv;"
        "from vislog.io.mcap_log import write_log;"
        f"write_log('-', tracks=read_tracks_csv({str(tmp_path / 't.csv')!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    log = read_log(out)
    _same_tracks(log.tracks, content["tracks"])
    back = subprocess.run(
        [
            sys.executable,
            "-c",
            "from vislog.io.mcap_log import read_log; print(read_log('-').tracks.n_observations)",
        ],
        input=out,
        capture_output=True,
        check=True,
    )
    assert int(back.stdout) == content["tracks"].n_observations


def test_passthrough_keeps_input_channels_and_replaces_typed_ones(
    tmp_path: Path, content: dict
) -> None:
    src = tmp_path / "in.mcap"
    write_log(
        src,
        tracks=content["tracks"],
        camera=content["camera"],
        truth=content["truth"],
        reference=content["reference"],
        reference_image_png=content["reference_image_png"],
        metadata={"run": {"seed": "1"}},
    )
    log_in = read_log(src)
    out = tmp_path / "out.mcap"
    write_log(
        out,
        tracks=None,
        estimates=content["estimates"],
        estimate_status=content["estimate_status"],
        passthrough=log_in,
        metadata={"vislog": {"command": "estimate"}},
    )
    log = read_log(out)
    # Status rows are stamped with the times of the (copied) input tracks' frames.
    tracks: TrackLog = content["tracks"]
    frames, first = np.unique(tracks.frame, return_index=True)
    with out.open("rb") as fh:
        got = {
            json.loads(m.data)["frame"]: m.log_time
            for _, _, m in make_reader(fh).iter_messages(topics=["/vislog/estimate/status"])
        }
    assert got == dict(zip(frames.tolist(), tracks.t_ns[first].tolist(), strict=True))
    _same_tracks(log.tracks, content["tracks"])
    _same_traj(log.truth, content["truth"])
    _same_traj(log.estimates, content["estimates"])
    assert log.reference_image_png == content["reference_image_png"]
    assert log.metadata["run"] == {"seed": "1"} and log.metadata["vislog"]["command"] == "estimate"
    assert sorted(t.topic for t in log.topics) == sorted(
        [t.topic for t in log_in.topics]
        + ["/vislog/estimate/pose", "/vislog/estimate/twist", "/vislog/estimate/status"]
    )
    # A typed argument replaces the input's channel of the same topic (no duplicate topic).
    tracks2 = make_tracks(np.random.default_rng(99), 7, 3)
    write_log(out, tracks=tracks2, passthrough=log_in)
    log2 = read_log(out)
    assert [t.topic for t in log2.topics].count("/vislog/tracks") == 1
    _same_tracks(log2.tracks, tracks2)


def test_empty_tracks_and_no_messages(tmp_path: Path) -> None:
    empty = TrackLog(t_ns=[], frame=[], feature_id=[], u_px=[], v_px=[])
    write_log(tmp_path / "e.mcap", tracks=empty)
    log = read_log(tmp_path / "e.mcap")
    assert log.tracks is not None and log.tracks.n_observations == 0 and not log.truncated


def test_bad_inputs(tmp_path: Path, content: dict) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_log(tmp_path / "missing.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(InputError, match="is empty"):
        read_log(tmp_path / "empty.mcap")
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n")
    with pytest.raises(InputError, match=r"not an MCAP file \(bad magic\); it looks like a CSV"):
        read_log(tmp_path / "t.csv")
    write_log(
        tmp_path / "truth.mcap", tracks=None, truth=content["truth"], camera=content["camera"]
    )
    with pytest.raises(
        InputError,
        match=r"no /vislog/tracks topic .*topics found: .*/vislog/truth/pose \(foxglove.PoseInFrame\)",
    ):
        read_log(tmp_path / "truth.mcap")
    assert read_log(tmp_path / "truth.mcap", require_tracks=False).truth is not None
    neg = TrackLog(t_ns=[-5], frame=[0], feature_id=[0], u_px=[1.0], v_px=[2.0])
    with pytest.raises(InputError, match="negative time stamp"):
        write_log(tmp_path / "neg.mcap", tracks=neg)
    assert not (tmp_path / "neg.mcap").exists()


def test_ros2_bag_camera_info_and_pose_stamped(tmp_path: Path) -> None:
    from mcap_ros2.writer import Writer as Ros2Writer

    camera_info = (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        "================================================================================\n"
        "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n"
        "uint32 width\nbool do_rectify\n"
    )
    pose_stamped = (
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    )
    K = [500.0, 0, 320, 0, 501.0, 240, 0, 0, 1]
    # Two poses in ENU/FLU (frame "map"): east-north-up position, yaw measured from east.
    yaw_enu = [np.pi / 2, 0.0]  # facing north, then facing east
    path = tmp_path / "ros.mcap"
    with path.open("wb") as fh:
        w = Ros2Writer(fh)
        s_ci = w.register_msgdef("sensor_msgs/msg/CameraInfo", camera_info)
        s_ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", pose_stamped)
        stamp = {"sec": 3, "nanosec": 500}
        w.write_message(
            "/camera/camera_info",
            s_ci,
            {
                "header": {"stamp": stamp, "frame_id": "camera_optical"},
                "height": 480,
                "width": 640,
                "distortion_model": "plumb_bob",
                "d": [0.1, -0.05, 0.001, 0.002, 0.0],
                "k": K,
                "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                "p": [*K[:3], 0.0, *K[3:6], 0.0, *K[6:], 0.0],
                "binning_x": 0,
                "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
            },
            log_time=3 * 10**9,
            publish_time=3 * 10**9,
        )
        for i, yaw in enumerate(yaw_enu):
            q = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]  # xyzw
            w.write_message(
                "/ground_truth/pose",
                s_ps,
                {
                    "header": {"stamp": {"sec": 4 + i, "nanosec": 0}, "frame_id": "map"},
                    "pose": {
                        "position": {"x": 1.0 + i, "y": 2.0, "z": 3.0},
                        "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                    },
                },
                log_time=(4 + i) * 10**9,
                publish_time=(4 + i) * 10**9,
            )
        w.finish()
    with pytest.raises(InputError, match="no /vislog/tracks topic"):
        read_log(path)
    log = read_log(path, require_tracks=False)
    assert log.profile == "ros2"
    cam = log.camera
    assert cam is not None
    np.testing.assert_array_equal(cam.K.ravel(), K)
    np.testing.assert_array_equal(cam.D, [0.1, -0.05, 0.001, 0.002, 0.0])
    assert (cam.width, cam.height, cam.model) == (640, 480, "plumb_bob")
    truth = log.truth
    assert truth is not None
    assert truth.t_ns.tolist() == [4 * 10**9, 5 * 10**9]
    # ENU (x east, y north, z up) -> NED (x north, y east, z down).
    np.testing.assert_allclose(truth.p_w_b, [[2.0, 1.0, -3.0], [2.0, 2.0, -3.0]], atol=1e-15)
    # Facing north in ENU/FLU is yaw 0 (identity) in NED/FRD; facing east is yaw +90 deg.
    R = matrix_from_quat_wxyz(truth.q_w_b)
    np.testing.assert_allclose(R[0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[1], rot_z(np.pi / 2), atol=1e-12)
    assert any("ENU" in w for w in log.warnings)
    info = log_info(path)
    assert info["has_calibration"] and info["has_truth"] and info["profile"] == "ros2"


def test_is_mcap() -> None:
    assert is_mcap(b"\x89MCAP0\r\nrest")
    assert not is_mcap(b"t_s,frame")
    assert not is_mcap(b"")


@pytest.mark.slow
def test_a_100k_frame_log_reads_back_exactly(tmp_path: Path) -> None:
    """100,000 frames of 25 features (many pyarrow JSON blocks, many MCAP chunks) round-trip
    bit for bit, whole and in batches. (Its speed is measured in benchmarks/, not here.)"""
    n_frames, n_feat = 100_000, 25
    rng = np.random.default_rng(0)
    frame = np.repeat(np.arange(n_frames), n_feat)
    tracks = TrackLog(
        t_ns=frame * 33_333_333,
        frame=frame,
        feature_id=np.tile(np.arange(n_feat), n_frames),
        u_px=rng.uniform(0, 640, frame.size),
        v_px=rng.uniform(0, 480, frame.size),
        du_pxps=rng.normal(0, 50, frame.size),
        dv_pxps=rng.normal(0, 50, frame.size),
    )
    path = tmp_path / "big.mcap"
    write_log(path, tracks=tracks, camera=make_camera(), reference=make_reference(rng, n_feat))
    log = read_log(path)
    streamed = read_log(path, stream_tracks=True)
    assert log.tracks is not None and streamed.track_batches is not None
    parts = list(streamed.track_batches)
    assert len(parts) == 25
    for name in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        want = getattr(tracks, name)
        np.testing.assert_array_equal(getattr(log.tracks, name), want)
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), want)


def test_logdata_is_frozen() -> None:
    log = LogData()
    with pytest.raises(AttributeError):
        log.truncated = True  # type: ignore[misc]


def test_status_rows_of_frames_without_tracks_get_interpolated_times(tmp_path: Path) -> None:
    # Frames 0, 1, 3, 4 have observations at 10 ms spacing; frames 2 and 5 have none.
    tracks = TrackLog(
        t_ns=[100, 110, 130, 140],
        frame=[0, 1, 3, 4],
        feature_id=[0, 0, 0, 0],
        u_px=[1.0, 2, 3, 4],
        v_px=[1.0, 2, 3, 4],
    )
    frames = np.arange(6)
    write_log(
        tmp_path / "s.mcap",
        tracks=tracks,
        estimate_status=(frames, np.array(["ok"] * 6), np.array(["no_velocities"] * 6)),
    )
    with (tmp_path / "s.mcap").open("rb") as fh:
        got = {
            json.loads(m.data)["frame"]: m.log_time
            for _, _, m in make_reader(fh).iter_messages(topics=["/vislog/estimate/status"])
        }
    assert got == {0: 100, 1: 110, 2: 120, 3: 130, 4: 140, 5: 150}


def test_any_cut_point_gives_a_prefix_or_a_clear_error(tmp_path: Path) -> None:
    """Cut the file anywhere: never a crash; the frames read are exactly the first ones."""
    tracks = make_tracks(np.random.default_rng(21), 2500, 25)
    src = tmp_path / "a.mcap"
    write_log(src, tracks=tracks)
    data = src.read_bytes()
    cuts = [*np.random.default_rng(0).integers(1, len(data), 25).tolist(), 8, 9, len(data) - 1]
    with src.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    first_chunk = min(c.chunk_start_offset for c in summary.chunk_indexes)
    prefixes = 0
    for cut in cuts:
        if cut < first_chunk:  # before the channel records end: a clear error, not a crash
            with pytest.raises(InputError, match=r"no /vislog/tracks topic|bad magic"):
                read_log(data[:cut])
            continue
        log = read_log(data[:cut])
        assert log.truncated or cut >= len(data) - 8
        got = log.tracks
        assert got is not None
        n = np.unique(got.frame).size
        if n == 0:  # cut before the first complete chunk
            assert got.n_observations == 0
            continue
        _same_tracks(got, _first_frames(tracks, n))
        prefixes += 1
    assert prefixes >= 10  # most cuts fall after the first chunk


def test_corrupted_chunk_is_skipped_with_a_warning(tmp_path: Path) -> None:
    path, tracks = _big_log(tmp_path)
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = bytearray(path.read_bytes())
    bad = chunks[1]
    mid = bad.chunk_start_offset + bad.chunk_length // 2
    data[mid : mid + 64] = bytes(64)  # zero 64 bytes of compressed data
    log = read_log(bytes(data))
    assert log.truncated and any("damaged chunk" in w for w in log.warnings)
    # Messages of the other chunks are all there.
    with path.open("rb") as fh:
        n_bad = sum(
            1
            for _, _, m in make_reader(fh).iter_messages(topics=["/vislog/tracks"])
            if bad.message_start_time <= m.log_time <= bad.message_end_time
        )
    assert log.tracks is not None
    assert np.unique(log.tracks.frame).size >= np.unique(tracks.frame).size - n_bad


@pytest.mark.parametrize(
    ("compression", "chunking"), [("none", True), ("lz4", True), ("zstd", True), ("none", False)]
)
def test_reads_files_of_other_writers(tmp_path: Path, compression: str, chunking: bool) -> None:
    """Files from mcap's own Writer: any compression, chunked or not."""
    from mcap.writer import CompressionType

    ct = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}
    path = tmp_path / "other.mcap"
    with path.open("wb") as fh:
        w = McapWriter(fh, chunk_size=4096, compression=ct[compression], use_chunking=chunking)
        w.start(profile="", library="other")
        sid = w.register_schema("vislog.FeatureTracks", "jsonschema", b"{}")
        cid = w.register_channel("/vislog/tracks", "json", sid)
        for f in range(300):
            msg = {
                "timestamp": {"sec": 0, "nsec": f * 1000},
                "frame": f,
                "ids": [2, 1],
                "u_px": [f * 1.5, None],
                "v_px": [1.0, 2.0],
            }
            w.add_message(cid, f * 1000, json.dumps(msg).encode(), f * 1000)
        w.finish()
    log = read_log(path)
    assert not log.truncated and log.library == "other"
    t = log.tracks
    assert t is not None and t.n_observations == 600
    assert t.feature_id[:2].tolist() == [1, 2]  # sorted by (frame, feature_id)
    np.testing.assert_array_equal(t.u_px[1::2], np.arange(300) * 1.5)
    assert np.isnan(t.u_px[0::2]).all()
    np.testing.assert_array_equal(t.t_ns[::2], np.arange(300) * 1000)


def test_foxglove_pose_in_an_enu_frame_is_converted(tmp_path: Path) -> None:
    path = tmp_path / "enu.mcap"
    with path.open("wb") as fh:
        w = McapWriter(fh)
        w.start(profile="", library="other")
        sid = w.register_schema("foxglove.PoseInFrame", "jsonschema", b"{}")
        cid = w.register_channel("/vislog/truth/pose", "json", sid)
        s = np.sqrt(0.5)
        msg = {
            "timestamp": {"sec": 1, "nsec": 0},
            "frame_id": "map",
            "pose": {
                "position": {"x": 1.0, "y": 2.0, "z": 3.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": s, "w": s},
            },
        }  # facing north
        w.add_message(cid, 10**9, json.dumps(msg).encode(), 10**9)
        w.finish()
    log = read_log(path, require_tracks=False)
    assert log.truth is not None
    np.testing.assert_allclose(log.truth.p_w_b, [[2.0, 1.0, -3.0]], atol=1e-15)
    np.testing.assert_allclose(matrix_from_quat_wxyz(log.truth.q_w_b[0]), np.eye(3), atol=1e-12)
    assert any("ENU" in w for w in log.warnings)
