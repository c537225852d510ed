"""A rendered flight with exact truth, written as flight recordings by ``rosbags`` (helpers).

The flight: a 2.4 s descent (72 frames at 30 Hz) from 4.0 m to 2.6 m above the pad, drifting
sideways and yawing 5 -> 25 deg, in closed form (positions, velocities and yaw rate are exact
derivatives). The camera looks straight down from the body origin (``R_B_C_DOWN``, as the
reference YAML's default extrinsics) through a plumb_bob lens with real distortion: the
simulator's renderer (:class:`vislog.io.outputs.simulation.CameraRenderer`) back-projects every pixel
through the :class:`~vislog.geometry.camera.CameraModel`, so the frames are distorted as that
lens would make them, and the coefficients travel in the bags' CameraInfo.

Recordings (each written once per test session, see :func:`flight_data`):

- JPEG ``sensor_msgs/CompressedImage`` + ``CameraInfo`` + ``geometry_msgs/PoseStamped`` truth in
  ENU/FLU (converted from the render's NED/FRD truth by the closed form in ``_bag_fixtures``)
  as rosbag2 MCAP (zstd chunks), rosbag2 sqlite3 and ROS 1;
- the frames of an mp4v video of the same flight, as decoded by
  :class:`~vislog.video.reader.VideoReader`, as raw ``sensor_msgs/Image`` mono8 (the video
  path and the recording path then see exactly the same pixels).

Stamps are epoch-like (``T0`` = 1.7e18 ns, + the frame's time); the recorder's ``log_time`` is
``LOG_DELAY_NS`` later (another clock), so a reader that used it would be 1.23 s off.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, Trajectory
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_quat_wxyz, quat_wxyz_from_matrix, rot_z
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.outputs.simulation import CameraRenderer, reference_png
from vislog.sim.pad import default_pad
from vislog.video.reader import VideoReader

_IO_TESTS = str(Path(__file__).parent / "io")  # the bag writers of the reader's tests
if _IO_TESTS not in sys.path:
    sys.path.insert(0, _IO_TESTS)

from _bag_fixtures import Msg, flight_messages, write_rosbag1, write_rosbag2  # noqa: E402

T0 = 1_700_000_000_000_000_000
FPS = 30
PERIOD_NS = 33_333_333
N_FRAMES = 72
LOG_DELAY_NS = 1_234_567_891
IMAGE_TOPIC = "/camera/image_raw/compressed"
RAW_TOPIC = "/camera/image_raw"
TRUTH_TOPIC = "/mocap/pose"
#: A real lens: K of a 640x480 camera and plumb_bob (k1, k2, p1, p2, k3) coefficients.
CAMERA = CameraModel(
    K=[[402.5, 0.0, 318.7], [0.0, 401.8, 242.1], [0.0, 0.0, 1.0]],
    D=[-0.12, 0.035, 0.0008, -0.0005, -0.004],
    model="plumb_bob",
    width=640,
    height=480,
)


def flight_truth(n: int = N_FRAMES) -> Trajectory:
    """Body poses (NED/FRD) and exact velocities at ``t_k = k / FPS`` (module docstring)."""
    t = np.arange(n) * PERIOD_NS * 1e-9
    T = (n - 1) * PERIOD_NS * 1e-9
    a = np.pi / T
    x, vx = 0.4 - 0.25 * t / T + 0.1 * np.sin(a * t), -0.25 / T + 0.1 * a * np.cos(a * t)
    y, vy = -0.3 + 0.5 * t / T, np.full(n, 0.5 / T)
    h, vh = 4.0 - 1.4 * t / T, np.full(n, -1.4 / T)
    yaw, yaw_rate = np.radians(5.0 + 20.0 * t / T), np.full(n, np.radians(20.0) / T)
    R = rot_z(yaw)
    v_w = np.column_stack([vx, vy, -vh])
    return Trajectory(
        t_ns=T0 + PERIOD_NS * np.arange(n, dtype=np.int64),
        p_w_b=np.column_stack([x, y, -h]),
        q_w_b=quat_wxyz_from_matrix(R),
        v_b=np.einsum("fji,fj->fi", R, v_w),
        omega_b=np.column_stack([np.zeros(n), np.zeros(n), yaw_rate]),
    )


def render_frames(truth: Trajectory, seed: int = 3) -> list[NDArray[np.uint8]]:
    """The camera's 8-bit frames (blur 0.7 px, Gaussian sensor noise of 2 grey levels)."""
    renderer = CameraRenderer(CAMERA, default_pad(), texture_px=2048)
    rng = np.random.default_rng(seed)
    out = []
    for p, R_w_b in zip(truth.p_w_b, matrix_from_quat_wxyz(truth.q_w_b), strict=True):
        img = renderer.render(p, R_w_b @ R_B_C_DOWN).astype(np.float32)
        img = np.asarray(cv2.GaussianBlur(img, (0, 0), 0.7), dtype=np.float32)
        img += rng.standard_normal(img.shape).astype(np.float32) * 2.0
        out.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return out


def jpeg(img: NDArray[np.uint8], quality: int = 92) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return bytes(buf.tobytes())


@dataclass
class FlightData:
    """The flight's files: recordings by container, the video, calibration and reference."""

    directory: Path
    truth: Trajectory
    reference_yaml: Path
    calib_yaml: Path
    video: Path
    bags: dict[str, Path] = field(default_factory=dict)
    jpegs: list[tuple[int, bytes]] = field(default_factory=list)


def raw_messages(frames: list[tuple[int, NDArray[np.uint8]]], topic: str = RAW_TOPIC) -> list[Msg]:
    """``sensor_msgs/Image`` mono8 messages of ``(stamp_ns, gray)`` frames."""
    out = []
    for st, img in frames:
        h, w = img.shape
        f = {"stamp_ns": int(st), "frame_id": "camera_optical", "encoding": "mono8",
             "width": w, "height": h, "step": w, "data": img.tobytes()}  # fmt: skip
        out.append(Msg(topic, "raw", int(st) + LOG_DELAY_NS, f))
    return out


def write_flight(directory: Path) -> FlightData:
    """Render the flight once and write every recording of the module docstring."""
    truth = flight_truth()
    frames = render_frames(truth)
    renderer = CameraRenderer(CAMERA, default_pad(), texture_px=2048)
    (directory / "pad_reference.png").write_bytes(
        reference_png(renderer, Reference(distance_m=2.0))
    )
    ref_yaml = directory / "pad.yaml"
    ref_yaml.write_text("distance_m: 2.0\nnormal_c0: [0.0, 0.0, 1.0]\nimage: pad_reference.png\n")
    calib = directory / "camera.yaml"
    write_camera_yaml(calib, CAMERA)
    video = directory / "flight.mp4"
    writer = cv2.VideoWriter(
        str(video), cv2.VideoWriter.fourcc(*"mp4v"), float(FPS), (640, 480), False
    )
    assert writer.isOpened()
    for img in frames:
        writer.write(img)
    writer.release()
    data = FlightData(directory, truth, ref_yaml, calib, video)
    data.jpegs = [(int(t), jpeg(img)) for t, img in zip(truth.t_ns, frames, strict=True)]
    msgs = flight_messages(
        data.jpegs, camera=CAMERA, truth=truth, image_topic=IMAGE_TOPIC, truth_topic=TRUTH_TOPIC,
        log_delay_ns=LOG_DELAY_NS,
    )  # fmt: skip
    data.bags["rosbag2-mcap"] = write_rosbag2(directory / "flight_mcap", msgs, storage="mcap")
    data.bags["rosbag2-sqlite3"] = write_rosbag2(
        directory / "flight_sqlite3", msgs, storage="sqlite3"
    )
    data.bags["ros1"] = write_rosbag1(directory / "flight.bag", msgs)
    decoded: list[tuple[int, Any]] = [
        (T0 + t, img.copy())
        for _i, t, img in VideoReader(video).frames()  # reused buffer
    ]
    assert len(decoded) == N_FRAMES
    raw = raw_messages(decoded)
    raw += [m for m in flight_messages(decoded[:1], camera=CAMERA, image_topic=RAW_TOPIC)
            if m.kind == "camera_info"]  # fmt: skip
    data.bags["raw-mono8"] = write_rosbag2(
        directory / "flight_raw", sorted(raw, key=lambda m: m.log_time_ns), storage="mcap"
    )
    return data
