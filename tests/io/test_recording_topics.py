"""Recording reader: choosing the image, calibration and truth topics; calibration contents."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _bag_fixtures import WRITERS, Msg, camera_info, image_stream, write_rosbag1, write_rosbag2

from vislog.errors import InputError
from vislog.io.recording import open_recording, require_camera

T0 = 1_700_000_000_000_000_000


def _two_cameras(tmp_path: Path, *, info1: bool = True) -> Path:
    msgs = [
        *image_stream("/cam0/image_raw/compressed", 3, frame_id="cam0_optical"),
        *image_stream("/cam1/image_raw", 3, frame_id="cam1_optical", seed=1),
        camera_info("/cam0/camera_info", T0, frame_id="cam0_optical", model="plumb_bob"),
    ]
    if info1:
        msgs.append(
            camera_info("/cam1/camera_info", T0, frame_id="cam1_optical", model="equidistant")
        )
    return write_rosbag2(tmp_path / "bag", sorted(msgs, key=lambda m: m.log_time_ns))


def test_several_image_topics_need_a_choice_and_the_error_lists_them(tmp_path: Path) -> None:
    path = _two_cameras(tmp_path)
    with open_recording(path) as rec:
        with pytest.raises(InputError) as err:
            _ = rec.image_topic
        assert "/cam0/image_raw/compressed" in str(err.value)
        assert "/cam1/image_raw" in str(err.value)
        assert "--image-topic" in str(err.value)
        assert "--image-topic" in rec.summary()  # info still works, and says why
    with pytest.raises(InputError, match=r"no image topic /cam2/image.*/cam0/image_raw/compressed"):
        open_recording(path, image_topic="/cam2/image")


@pytest.mark.parametrize(
    ("topic", "calib", "model"),
    [
        ("/cam0/image_raw/compressed", "/cam0/camera_info", "plumb_bob"),
        ("/cam1/image_raw", "/cam1/camera_info", "equidistant"),
    ],
)
def test_calibration_pairs_by_ros_naming(
    tmp_path: Path, topic: str, calib: str, model: str
) -> None:
    with open_recording(_two_cameras(tmp_path), image_topic=topic) as rec:
        assert rec.calib_topic == calib
        cam = require_camera(rec)
        assert cam.model == model


def test_camera_without_camera_info_is_an_error_naming_calib(tmp_path: Path) -> None:
    path = _two_cameras(tmp_path, info1=False)
    with open_recording(path, image_topic="/cam1/image_raw") as rec:
        assert rec.calib_topic is None  # never cam0's calibration
        assert rec.camera() is None
        with pytest.raises(InputError, match=r"--calib"):
            require_camera(rec)
    with open_recording(
        path, image_topic="/cam1/image_raw", calib_topic="/cam0/camera_info"
    ) as rec:
        assert require_camera(rec).model == "plumb_bob"  # an explicit choice is honoured
    with pytest.raises(InputError, match=r"no calibration topic /nope.*/cam0/camera_info"):
        open_recording(path, calib_topic="/nope")


def test_foxglove_calibration_pairs_by_namespace_and_by_frame_id(tmp_path: Path) -> None:
    msgs = [
        *image_stream("/left/image", 2, frame_id="left"),
        *image_stream("/right/image", 2, frame_id="right", seed=2),
        camera_info("/left/calibration", T0, frame_id="left", model="plumb_bob"),
        camera_info("/calib/r", T0, frame_id="right", model="kannala_brandt"),
    ]
    path = WRITERS["foxglove-protobuf"](tmp_path, msgs)
    with open_recording(path, image_topic="/left/image") as rec:
        assert rec.calib_topic == "/left/calibration"
    with open_recording(path, image_topic="/right/image") as rec:
        assert rec.calib_topic == "/calib/r"
        assert require_camera(rec).model == "equidistant"


LENSES = {
    "plumb_bob": [-0.21, 0.045, 0.0012, -0.0008, 0.003],
    "rational_polynomial": [-0.2, 0.04, 0.001, -0.0007, 0.002, 0.01, -0.003, 0.0004],
    "equidistant": [0.05, -0.01, 0.002, -0.0003],
}


@pytest.mark.parametrize(
    "writer", ["ros1", "rosbag2-mcap", "rosbag2-sqlite3", "foxglove-json", "foxglove-protobuf"]
)
@pytest.mark.parametrize("model", sorted(LENSES))
def test_camera_info_fields_and_distortion_models(tmp_path: Path, writer: str, model: str) -> None:
    # ROS 1 writes K/D, ROS 2 k/d, Foxglove K/D (kannala_brandt for the fisheye model).
    written = (
        "kannala_brandt" if writer.startswith("foxglove") and model == "equidistant" else model
    )
    msgs = [
        *image_stream("/cam/image_raw/compressed", 2),
        camera_info("/cam/camera_info", T0, model=written),
    ]
    with open_recording(WRITERS[writer](tmp_path, msgs)) as rec:
        cam = require_camera(rec)
    assert cam.model == model
    np.testing.assert_array_equal(cam.D, LENSES[model])
    np.testing.assert_array_equal(
        cam.K, [[410.5, 0.0, 319.2], [0.0, 408.7, 241.3], [0.0, 0.0, 1.0]]
    )
    assert (cam.width, cam.height) == (640, 480)


def test_ros1_and_ros2_camera_info_spell_the_fields_differently(tmp_path: Path) -> None:
    # The independent writers really do use K/D (ROS 1) and k/d (ROS 2).
    from rosbags.highlevel import AnyReader

    msgs = [camera_info("/cam/camera_info", T0)]
    seen = {}
    for name, path in (
        ("ros1", write_rosbag1(tmp_path / "a.bag", msgs)),
        ("ros2", write_rosbag2(tmp_path / "b", msgs)),
    ):
        with AnyReader([path]) as r:
            (con,) = r.connections
            m = r.deserialize(next(iter(r.messages()))[2], con.msgtype)
            seen[name] = {k for k in ("K", "D", "k", "d") if hasattr(m, k)}
    assert seen == {"ros1": {"K", "D"}, "ros2": {"k", "d"}}


def test_uncalibrated_camera_info_is_skipped(tmp_path: Path) -> None:
    bad = camera_info("/cam/camera_info", T0, log_time_ns=T0 - 10)
    bad.fields["K"] = [0.0] * 9
    good = camera_info("/cam/camera_info", T0 + 1, model="rational_polynomial")
    msgs = [bad, *image_stream("/cam/image_raw/compressed", 2), good]
    with open_recording(
        WRITERS["rosbag2-mcap"](tmp_path, sorted(msgs, key=lambda m: m.log_time_ns))
    ) as rec:
        assert require_camera(rec).model == "rational_polynomial"
        assert any("uncalibrated" in n for n in rec.notes)


def _pose(topic: str, frame: str = "map") -> Msg:
    return Msg(
        topic,
        "pose",
        T0,
        {"stamp_ns": T0, "frame_id": frame, "p": [1, 2, 3], "q_wxyz": [1, 0, 0, 0]},
    )


def test_truth_topic_choice(tmp_path: Path) -> None:
    tf = Msg("/tf", "tf", T0, {"transforms": [(T0, "map", "drone", [0, 0, 1], [1, 0, 0, 0])]})
    msgs = [*image_stream("/cam/image_raw/compressed", 2), _pose("/a/pose"), _pose("/b/pose"), tf]
    path = write_rosbag2(tmp_path / "bag", msgs)
    with open_recording(path) as rec:
        with pytest.raises(InputError, match=r"/a/pose, /b/pose.*--truth-topic"):
            _ = rec.truth_topic
        assert "--truth-topic" in rec.summary()
    with open_recording(path, truth_topic="/b/pose") as rec:
        assert rec.truth_topic == "/b/pose"
    with open_recording(path, truth_frame="drone") as rec:
        assert rec.truth_topic == "/tf"
    with pytest.raises(InputError, match=r"--truth-frame"):
        open_recording(path, truth_topic="/tf")
    with (
        open_recording(path, truth_topic="/tf", truth_frame="other") as rec,
        pytest.raises(InputError, match=r"child frames there: drone"),
    ):
        rec.truth()
    path2 = write_rosbag2(tmp_path / "bag2", [*image_stream("/cam/image_raw/compressed", 2), tf])
    with open_recording(path2) as rec:
        assert rec.truth_topic is None
        assert rec.truth() is None
        assert "--truth-frame" in rec.summary()
