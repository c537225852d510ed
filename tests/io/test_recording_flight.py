"""Recording reader on a whole flight (images, CameraInfo, truth) in every container."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _bag_fixtures import WRITERS, flight_messages

from vislog.data import Trajectory
from vislog.geometry.camera import CameraModel
from vislog.io.recording import open_recording, require_camera

T0 = 1_700_000_000_000_000_000
N = 20


def _flight() -> tuple[list[tuple[int, bytes]], CameraModel, Trajectory]:
    rng = np.random.default_rng(11)
    stamps = T0 + 33_333_333 * np.arange(N, dtype=np.int64)
    images = [(int(t), rng.integers(0, 256, 500, dtype=np.uint8).tobytes()) for t in stamps]
    q = rng.normal(size=(N, 4))  # any orientation, far from level
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    truth = Trajectory(
        t_ns=stamps,
        p_w_b=rng.uniform(-3, 3, (N, 3)),
        q_w_b=q,
        v_b=rng.uniform(-1, 1, (N, 3)),
        omega_b=rng.uniform(-1, 1, (N, 3)),
    )
    cam = CameraModel(
        K=[[400.0, 0.0, 321.0], [0.0, 401.0, 239.0], [0.0, 0.0, 1.0]],
        D=[-0.2, 0.04, 0.001, -0.0007, 0.002, 0.01, -0.003, 0.0004],
        model="rational_polynomial",
        width=640,
        height=480,
    )
    return images, cam, truth


@pytest.fixture(scope="session")
def flight_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    """The same flight written by every writer, truth as pose / odometry / tf where it exists."""
    images, cam, truth = _flight()
    out = {}
    for writer, kinds in {
        "rosbag2-mcap": ("pose", "odometry", "tf"),
        "rosbag2-sqlite3": ("pose",),
        "ros1": ("pose", "odometry", "tf"),
        "foxglove-protobuf": ("pose", "tf"),
        "foxglove-json": ("pose",),
    }.items():
        for kind in kinds:
            d = tmp_path_factory.mktemp(f"{writer}-{kind}")
            msgs = flight_messages(
                images, camera=cam, truth=truth, truth_kind=kind, truth_topic="/truth"
            )
            out[writer, kind] = WRITERS[writer](d, msgs)
    return out


CASES = [
    ("rosbag2-mcap", "pose"),
    ("rosbag2-mcap", "odometry"),
    ("rosbag2-mcap", "tf"),
    ("rosbag2-sqlite3", "pose"),
    ("ros1", "pose"),
    ("ros1", "odometry"),
    ("ros1", "tf"),
    ("foxglove-protobuf", "pose"),
    ("foxglove-protobuf", "tf"),
    ("foxglove-json", "pose"),
]


@pytest.mark.parametrize(("writer", "kind"), CASES)
def test_flight_round_trip(
    flight_bags: dict[tuple[str, str], Path], writer: str, kind: str
) -> None:
    images, cam, truth = _flight()
    frame = "base_link" if kind == "tf" else None
    with open_recording(flight_bags[writer, kind], truth_frame=frame) as rec:
        got = list(rec.iter_images())
        got_cam = require_camera(rec)
        got_truth = rec.truth()
        assert rec.calib_topic == "/camera/camera_info"
        assert not rec.truncated
    assert [(g.t_ns, bytes(g.data)) for g in got] == images
    np.testing.assert_array_equal(got_cam.K, cam.K)
    np.testing.assert_array_equal(got_cam.D, cam.D)
    assert (got_cam.model, got_cam.width, got_cam.height) == (cam.model, 640, 480)
    assert got_truth is not None
    np.testing.assert_array_equal(got_truth.t_ns, truth.t_ns)
    np.testing.assert_allclose(got_truth.p_w_b, truth.p_w_b, atol=1e-12)
    sign = np.sign(np.sum(got_truth.q_w_b * truth.q_w_b, axis=1, keepdims=True))
    np.testing.assert_allclose(got_truth.q_w_b * sign, truth.q_w_b, atol=1e-9)
    if kind == "odometry":
        np.testing.assert_allclose(got_truth.v_b, truth.v_b, atol=1e-12)
        np.testing.assert_allclose(got_truth.omega_b, truth.omega_b, atol=1e-12)
