"""Estimates as a ROS 2 bag (vislog.io.outputs.ros2_bag), read back with rosbags' AnyReader.

Values are checked against the NED -> ENU closed form written out here (x_enu = y_ned,
y_enu = x_ned, z_enu = -z_ned; FRD -> FLU flips y and z), against vislog's own ENU -> NED reader
conversion as a round trip, and end to end against a synthetic flight's truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from vislog.errors import InputError
from vislog.estimation.pipeline import estimate_tracks
from vislog.estimation.status import USABLE, Status
from vislog.geometry.so3 import exp_so3, matrix_from_quat_wxyz, quat_wxyz_from_matrix
from vislog.io.logs.mcap.decode import to_ned
from vislog.io.outputs import ros2_bag as ros2_estimates
from vislog.io.outputs.ros2_bag import POSE_USABLE, VELOCITY_USABLE, write_ros2_estimates
from vislog.testing import synthetic_flight

# REP-103: ENU <- NED and FRD <- FLU, written out (each its own inverse).
M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
F = np.diag([1.0, -1.0, -1.0])

POSE_STATUSES = ["ok", "at_reference", "too_few_points", "degenerate", "no_solution"]
VEL_STATUSES = ["ok", "no_translation", "no_pose", "no_velocities", "nonfinite"]


def _table(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """A random estimates table; frames whose status is not usable carry NaN, as vislog's do."""
    pose_status = rng.choice(POSE_STATUSES, n, p=[0.6, 0.1, 0.1, 0.1, 0.1])
    vel_status = rng.choice(VEL_STATUSES, n, p=[0.6, 0.1, 0.1, 0.1, 0.1])
    p = rng.normal(0, 3, (n, 3))
    q = quat_wxyz_from_matrix(exp_so3(rng.normal(0, 1.2, (n, 3))))
    v, w = rng.normal(0, 2, (n, 3)), rng.normal(0, 1, (n, 3))
    bad_pose = ~np.isin(pose_status, ["ok", "at_reference"])
    bad_vel = ~np.isin(vel_status, ["ok", "no_translation"])
    p[bad_pose] = q[bad_pose] = np.nan
    v[bad_vel] = w[bad_vel] = np.nan
    t_ns = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(30_000_000, 36_000_000, n))
    t = {"t_ns": t_ns, "pose_status": pose_status, "velocity_status": vel_status}
    for i, k in enumerate(("x_m", "y_m", "z_m")):
        t[k] = p[:, i]
    for i, k in enumerate(("qw", "qx", "qy", "qz")):
        t[k] = q[:, i]
    for i, k in enumerate(("vx_mps", "vy_mps", "vz_mps")):
        t[k] = v[:, i]
    for i, k in enumerate(("wx_radps", "wy_radps", "wz_radps")):
        t[k] = w[:, i]
    return t


def _read(path: Path) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/vislog/estimate/pose": "geometry_msgs/msg/PoseStamped",
            "/vislog/estimate/twist": "geometry_msgs/msg/TwistStamped",
        }
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def _stamp(msg: object) -> int:
    s = msg.header.stamp  # type: ignore[attr-defined]
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def test_values_against_the_closed_form_and_the_reader(tmp_path: Path) -> None:
    tab = _table(np.random.default_rng(21), 400)
    summary = write_ros2_estimates(tmp_path / "est", tab)
    got = _read(tmp_path / "est")
    pose_rows = np.flatnonzero(np.isin(tab["pose_status"], ["ok", "at_reference"]))
    vel_rows = np.flatnonzero(np.isin(tab["velocity_status"], ["ok", "no_translation"]))
    assert (summary.n_pose, summary.n_twist, summary.n_frames) == (
        pose_rows.size,
        vel_rows.size,
        400,
    )
    poses, twists = got["/vislog/estimate/pose"], got["/vislog/estimate/twist"]
    assert len(poses) == pose_rows.size
    assert len(twists) == vel_rows.size

    # Stamps: header.stamp and the bag's record time are the frame's t_ns, in frame order.
    assert [t for t, _ in poses] == tab["t_ns"][pose_rows].tolist()
    assert [_stamp(m) for _, m in poses] == tab["t_ns"][pose_rows].tolist()
    assert [_stamp(m) for _, m in twists] == tab["t_ns"][vel_rows].tolist()
    assert {m.header.frame_id for _, m in poses} == {"pad_enu"}  # type: ignore[attr-defined]
    assert {m.header.frame_id for _, m in twists} == {"base_link"}  # type: ignore[attr-defined]

    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in poses])  # type: ignore[attr-defined]
    ori = np.array(
        [
            [m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z]
            for _, m in poses
        ]  # type: ignore[attr-defined]
    )
    x, y, z = (tab[k][pose_rows] for k in ("x_m", "y_m", "z_m"))
    np.testing.assert_allclose(pos, np.column_stack([y, x, -z]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ori, axis=1), 1.0, atol=1e-12)
    q_ned = np.column_stack([tab[k][pose_rows] for k in ("qw", "qx", "qy", "qz")])
    R_ned = matrix_from_quat_wxyz(q_ned)
    np.testing.assert_allclose(matrix_from_quat_wxyz(ori), M @ R_ned @ F, atol=1e-12)

    # vislog's own reader conversion (ENU/FLU -> NED/FRD) gives the table's pose back.
    p_back, q_back = to_ned(pos, ori)
    np.testing.assert_allclose(p_back, np.column_stack([x, y, z]), atol=1e-12)
    sign = np.sign(np.sum(q_back * q_ned, axis=1))[:, None]
    np.testing.assert_allclose(q_back * sign, q_ned, atol=1e-12)

    lin = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for _, m in twists])  # type: ignore[attr-defined]
    ang = np.array([[m.twist.angular.x, m.twist.angular.y, m.twist.angular.z] for _, m in twists])  # type: ignore[attr-defined]
    v = np.column_stack([tab[k][vel_rows] for k in ("vx_mps", "vy_mps", "vz_mps")])
    w = np.column_stack([tab[k][vel_rows] for k in ("wx_radps", "wy_radps", "wz_radps")])
    np.testing.assert_array_equal(lin, v * [1, -1, -1])
    np.testing.assert_array_equal(ang, w * [1, -1, -1])
    assert np.isfinite(pos).all() and np.isfinite(lin).all() and np.isfinite(ang).all()


def test_heading_east_is_enu_identity(tmp_path: Path) -> None:
    # Level, nose east: NED yaw +90 deg; in ENU/FLU that is the identity (x forward = east).
    c = np.sqrt(0.5)
    tab = _table(np.random.default_rng(1), 1)
    tab.update(
        pose_status=np.array(["ok"]), qw=np.array([c]), qx=np.zeros(1), qy=np.zeros(1),
        qz=np.array([c]), x_m=np.array([1.0]), y_m=np.array([2.0]), z_m=np.array([-3.0]),
    )  # fmt: skip
    write_ros2_estimates(tmp_path / "b", tab)
    ((_, msg),) = _read(tmp_path / "b")["/vislog/estimate/pose"]
    o = msg.pose.orientation  # type: ignore[attr-defined]
    np.testing.assert_allclose(abs(o.w), 1.0, atol=1e-12)
    p = msg.pose.position  # type: ignore[attr-defined]
    assert (p.x, p.y, p.z) == (2.0, 1.0, 3.0)  # 2 m east, 1 m north, 3 m up


def test_end_to_end_from_estimate_tracks(tmp_path: Path) -> None:
    fl = synthetic_flight(60)
    est = estimate_tracks(fl.tracks, fl.camera, fl.reference)
    assert est.pose_ok.all()
    write_ros2_estimates(tmp_path / "flight", est.columns(), distro="jazzy")
    got = _read(tmp_path / "flight")
    poses = got["/vislog/estimate/pose"]
    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in poses])  # type: ignore[attr-defined]
    ori = np.array(
        [
            [m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z]
            for _, m in poses
        ]  # type: ignore[attr-defined]
    )
    p_ned, q_ned = to_ned(pos, ori)
    np.testing.assert_allclose(p_ned, fl.truth.p_w_b, atol=1e-9)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q_ned), fl.R_w_b, atol=1e-9)
    twists = got["/vislog/estimate/twist"]
    ok = est.velocity_ok
    lin = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for _, m in twists])  # type: ignore[attr-defined]
    np.testing.assert_allclose(lin * [1, -1, -1], fl.truth.v_b[ok], atol=1e-6)
    assert [_stamp(m) for _, m in poses] == fl.truth.t_ns.tolist()


def test_statuses_mirror_the_estimators_usable_set() -> None:
    assert POSE_USABLE == VELOCITY_USABLE == {"ok", "at_reference", "no_translation"}
    assert {Status(s).name.lower() for s in USABLE} == POSE_USABLE


def test_unsorted_rows_are_written_in_time_order(tmp_path: Path) -> None:
    tab = _table(np.random.default_rng(4), 50)
    perm = np.random.default_rng(5).permutation(50)
    shuffled = {k: np.asarray(v)[perm] for k, v in tab.items()}
    write_ros2_estimates(tmp_path / "s", shuffled)
    times = [t for t, _ in _read(tmp_path / "s")["/vislog/estimate/pose"]]
    assert times == sorted(times)


def test_target_rules(tmp_path: Path) -> None:
    tab = _table(np.random.default_rng(2), 10)
    existing = tmp_path / "old"
    existing.mkdir()
    (existing / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="exists already"):
        write_ros2_estimates(existing, tab)
    assert (existing / "keep.txt").read_text() == "x"
    with pytest.raises(InputError, match="stdout"):
        write_ros2_estimates("-", tab)
    with pytest.raises(InputError, match="does not exist"):
        write_ros2_estimates(tmp_path / "no" / "bag", tab)
    with pytest.raises(InputError, match="lacks the columns qw"):
        write_ros2_estimates(tmp_path / "x", {k: v for k, v in tab.items() if k != "qw"})
    neg = dict(tab, t_ns=tab["t_ns"] - tab["t_ns"][5])
    with pytest.raises(InputError, match="negative t_ns"):
        write_ros2_estimates(tmp_path / "neg", neg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]


def test_interrupted_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tab = _table(np.random.default_rng(3), 20)
    real = ros2_estimates._write_bag

    def crash(staged: Path, *args: object) -> None:
        real(staged, *args)  # type: ignore[arg-type]
        assert (staged / "metadata.yaml").is_file()  # a complete bag, staged
        raise KeyboardInterrupt

    monkeypatch.setattr(ros2_estimates, "_write_bag", crash)
    with pytest.raises(KeyboardInterrupt):
        write_ros2_estimates(tmp_path / "bag", tab)
    assert list(tmp_path.iterdir()) == []
