"""Recording reader: truth of every type, ENU/FLU -> NED/FRD checked against a closed form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _bag_fixtures import WRITERS, Msg, image_stream

from vislog.io.recording import open_recording

T0 = 1_700_000_000_000_000_000
N = 12


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _quat_wxyz(R: np.ndarray) -> list[float]:
    w = np.sqrt(max(1.0 + np.trace(R), 1e-12)) / 2  # the test angles keep the trace > -1
    return [
        w,
        (R[2, 1] - R[1, 2]) / (4 * w),
        (R[0, 2] - R[2, 0]) / (4 * w),
        (R[1, 0] - R[0, 1]) / (4 * w),
    ]


def _matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _flight(seed: int = 0) -> dict[str, np.ndarray]:
    """ENU positions, FLU roll/pitch/yaw (ZYX), FLU body twist; stamps shuffled in the file."""
    rng = np.random.default_rng(seed)
    return {
        "stamp": T0 + 10_000_000 * np.arange(N, dtype=np.int64),
        "order": rng.permutation(N),
        "p": rng.uniform(-5, 5, (N, 3)),
        "rpy": np.column_stack(
            [rng.uniform(-0.3, 0.3, N), rng.uniform(-0.3, 0.3, N), rng.uniform(-3, 3, N)]
        ),
        "v": rng.uniform(-2, 2, (N, 3)),
        "w": rng.uniform(-1, 1, (N, 3)),
    }


def _q_enu(rpy: np.ndarray) -> list[float]:
    return _quat_wxyz(_rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0]))


def _messages(kind: str, topic: str, fl: dict[str, np.ndarray], frame: str) -> list[Msg]:
    out = []
    for pos, k in enumerate(fl["order"]):
        st, p, q = int(fl["stamp"][k]), list(fl["p"][k]), _q_enu(fl["rpy"][k])
        log = T0 + 5_000 * pos  # recorder clock: unrelated to the stamps
        if kind in ("pose", "pose_cov"):
            f = {"stamp_ns": st, "frame_id": frame, "p": p, "q_wxyz": q}
        elif kind == "odometry":
            f = {
                "stamp_ns": st,
                "frame_id": frame,
                "p": p,
                "q_wxyz": q,
                "child_frame_id": "base_link",
                "v": list(fl["v"][k]),
                "w": list(fl["w"][k]),
            }
        else:  # transforms: the truth child among others
            f = {
                "transforms": [
                    (st, frame, "base_link", [9.0, 9.0, 9.0], [1.0, 0, 0, 0]),
                    (st, frame, "drone", p, q),
                ][:: 1 if kind == "tf" else -1]
            }
            if kind == "frame_transform":
                f["transforms"] = f["transforms"][:1]
        out.append(Msg(topic, kind, log, f))
    return out


def _check_ned(traj: object, fl: dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(traj.t_ns, fl["stamp"])  # stamp order, stamp values
    p = fl["p"]
    np.testing.assert_allclose(
        traj.p_w_b, np.column_stack([p[:, 1], p[:, 0], -p[:, 2]]), atol=1e-12
    )
    for k in range(N):
        roll, pitch, yaw = fl["rpy"][k]
        # NED/FRD: the same roll, the pitch negated (y right), heading from north pi/2 - yaw.
        R_expected = _rz(np.pi / 2 - yaw) @ _ry(-pitch) @ _rx(roll)
        np.testing.assert_allclose(_matrix(traj.q_w_b[k]), R_expected, atol=1e-9)


CASES = [
    ("rosbag2-mcap", "pose", "/mocap/pose"),
    ("rosbag2-sqlite3", "pose", "/mocap/pose"),
    ("ros1", "pose", "/mocap/pose"),
    ("foxglove-json", "pose", "/mocap/pose"),
    ("foxglove-protobuf", "pose", "/mocap/pose"),
    ("rosbag2-mcap", "pose_cov", "/mocap/pose"),
    ("ros1", "pose_cov", "/mocap/pose"),
    ("rosbag2-mcap", "odometry", "/odom"),
    ("ros1", "odometry", "/odom"),
    ("rosbag2-mcap", "tf", "/tf"),
    ("ros1", "tf", "/tf"),
    ("foxglove-json", "tf", "/tf"),
    ("foxglove-protobuf", "tf", "/tf"),
    ("foxglove-json", "frame_transform", "/tf/drone"),
    ("foxglove-protobuf", "frame_transform", "/tf/drone"),
]


@pytest.mark.parametrize(("writer", "kind", "topic"), CASES)
def test_truth_enu_flu_to_ned_frd(tmp_path: Path, writer: str, kind: str, topic: str) -> None:
    fl = _flight(seed=len(writer) + len(kind))
    msgs = [*image_stream("/cam/image_raw/compressed", 2), *_messages(kind, topic, fl, "map")]
    frame = "drone" if kind in ("tf", "frame_transform") else None
    with open_recording(WRITERS[writer](tmp_path, msgs), truth_frame=frame) as rec:
        assert rec.truth_topic == topic
        traj = rec.truth()
    assert traj is not None
    _check_ned(traj, fl)
    assert any("'map' taken as ENU" in n and "converted to NED/FRD" in n for n in rec.notes)
    if kind == "odometry":
        v, w = fl["v"], fl["w"]
        np.testing.assert_allclose(traj.v_b, v * [1, -1, -1], atol=1e-12)  # FLU -> FRD
        np.testing.assert_allclose(traj.omega_b, w * [1, -1, -1], atol=1e-12)
    else:
        assert traj.v_b is None
        assert traj.omega_b is None


@pytest.mark.parametrize(("frame", "note"), [("pad_ned", None), ("mocap", "neither ENU nor NED")])
def test_truth_in_other_frames_is_not_converted(
    tmp_path: Path, frame: str, note: str | None
) -> None:
    fl = _flight(seed=9)
    msgs = [*image_stream("/cam/image_raw/compressed", 2), *_messages("pose", "/pose", fl, frame)]
    with open_recording(WRITERS["rosbag2-mcap"](tmp_path, msgs)) as rec:
        traj = rec.truth()
    assert traj is not None
    np.testing.assert_allclose(traj.p_w_b, fl["p"], atol=1e-12)
    assert not any("converted to NED" in n for n in rec.notes)
    assert any(note in n for n in rec.notes) if note else True
