"""Write ``vislog estimate``'s per-frame table as a ROS 2 bag (rosbag2 directory, MCAP storage).

For ROS users: ``ros2 bag play`` and Foxglove show the estimates beside the original recording.
Two topics, in REP-103 conventions (vislog's own NED/FRD converted at this boundary only):

=========================== ================================ ===================================
topic                       type                             content
=========================== ================================ ===================================
``/vislog/estimate/pose``   ``geometry_msgs/msg/PoseStamped``  body pose in the pad frame, ENU
                                                             world / FLU body;
                                                             ``header.frame_id = "pad_enu"``
``/vislog/estimate/twist``  ``geometry_msgs/msg/TwistStamped`` body linear (m/s) and angular
                                                             (rad/s) velocity, FLU body axes;
                                                             ``header.frame_id = "base_link"``
=========================== ================================ ===================================

Frames:

- ``pad_enu``: origin at the pad centre, x east, y north, z up. vislog's pad frame ``w`` is NED
  (x north, y east, z down), so ``p_enu = (y_ned, x_ned, -z_ned)``. The name says it is the pad
  and ENU (vislog's readers take a ``frame_id`` ending in ``_enu`` as ENU, so reading these
  messages back gives vislog's NED again); it is not REP-105's ``map``, whose origin is elsewhere.
- ``base_link``: the body, FLU (x forward, y left, z up), REP-105's name; from vislog's FRD
  ``v_flu = (vx, -vy, -vz)``, likewise for the angular velocity.
- Attitude: ``R_enu_flu = M R_ned_frd F`` with ``M = R_NED_ENU`` and ``F = R_FRD_FLU``
  (``vislog.geometry.frames``; both are their own inverse).

``header.stamp`` and the bag's record time are the frame's ``t_ns`` (the image's acquisition
stamp, the same time base as the table's ``t_s``). A frame gets a pose message only when its
``pose_status`` has usable numbers (``ok`` or ``at_reference``) and a twist message only when its
``velocity_status`` does (``ok`` or ``no_translation``, where ``v = 0`` is an estimate); other
frames are skipped, not written as NaN (ROS tools do not expect NaN poses).

The bag is written to a hidden temporary directory beside the target and renamed into place when
complete (:func:`vislog.io.atomic.atomic_directory`), so an interrupted run leaves no half-written
bag. The target must not exist (like
``ros2 bag record``, an existing directory is never replaced). Metadata version 8 (the oldest
``rosbags`` writes); a ROS 2 install that is older than the bag's format can rebuild the metadata
with ``ros2 bag reindex``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.errors import InputError
from vislog.estimation.status import USABLE, status_names
from vislog.geometry.frames import R_FRD_FLU, R_NED_ENU
from vislog.geometry.so3 import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from vislog.io.atomic import atomic_directory, creates_parents

__all__ = [
    "BODY_FRAME",
    "POSE_TOPIC",
    "TWIST_TOPIC",
    "WORLD_FRAME",
    "Ros2BagSummary",
    "check_target",
    "ned_frd_to_enu_flu",
    "write_ros2_estimates",
]

POSE_TOPIC = "/vislog/estimate/pose"
TWIST_TOPIC = "/vislog/estimate/twist"
WORLD_FRAME = "pad_enu"
BODY_FRAME = "base_link"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
TWIST_TYPE = "geometry_msgs/msg/TwistStamped"

#: Statuses whose numbers are written (``vislog.estimation.status.USABLE``).
POSE_USABLE = frozenset(str(n) for n in status_names(sorted(USABLE)))
VELOCITY_USABLE = POSE_USABLE

REQUIRED = (
    "t_ns", "pose_status", "velocity_status", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
)  # fmt: skip


@dataclass(frozen=True)
class Ros2BagSummary:
    """What :func:`write_ros2_estimates` wrote: the bag directory and the message counts."""

    path: Path
    n_pose: int
    n_twist: int
    n_frames: int


def ned_frd_to_enu_flu(
    p_ned: ArrayLike, q_ned_frd_wxyz: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pose of an FRD body in an NED frame -> pose of the FLU body in the ENU frame (REP-103).

    Parameters
    ----------
    p_ned : (N, 3)
        Body position in the NED pad frame, m.
    q_ned_frd_wxyz : (N, 4)
        Attitude ``R_w_b`` (NED <- FRD), Hamilton ``(qw, qx, qy, qz)``.

    Returns
    -------
    p_enu : (N, 3)
        ``(y_ned, x_ned, -z_ned)``, m.
    q_enu_flu_wxyz : (N, 4)
        ``R_enu_flu = R_NED_ENU @ R_ned_frd @ R_FRD_FLU``, ``qw >= 0``.
    """
    p = np.asarray(p_ned, dtype=np.float64)
    R = matrix_from_quat_wxyz(np.asarray(q_ned_frd_wxyz, dtype=np.float64))
    R_enu = R_NED_ENU @ R @ R_FRD_FLU
    return p @ R_NED_ENU.T, quat_wxyz_from_matrix(R_enu)


def _column(table: Mapping[str, Any], name: str, dtype: Any) -> NDArray[Any]:
    return np.asarray(table[name]).astype(dtype, copy=False)


def _status_mask(values: Any, usable: frozenset[str]) -> NDArray[np.bool_]:
    arr = np.asarray(values).astype(str)
    return np.isin(arr, sorted(usable))


def _finite_rows(*arrays: NDArray[np.float64]) -> NDArray[np.bool_]:
    return np.all(np.isfinite(np.column_stack(arrays)), axis=1)


def _typestore(distro: str) -> Any:
    from rosbags.typesys import Stores, get_typestore

    stores = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}
    if distro not in stores:
        raise ValueError(f"distro must be one of {sorted(stores)}, got {distro!r}")
    return get_typestore(stores[distro])


def check_target(target: str | os.PathLike[str]) -> None:
    """Raise the error :func:`write_ros2_estimates` would give for ``target`` (``-``, an
    existing path, a missing parent directory), so a caller can check before the work.

    Raises
    ------
    InputError
    """
    target = Path(target)
    if str(target) == "-":
        raise InputError("a ROS 2 bag is a directory and cannot go to stdout; give -o DIR")
    if target.exists() or target.is_symlink():
        raise InputError(
            f"cannot write the ROS 2 bag {target}: it exists already; remove it or choose "
            "another name (an existing bag is never replaced)"
        )
    from vislog.io.atomic import ensure_directory

    ensure_directory(target, option="-o", create=False)  # a file in the path, read-only
    parent = target.parent
    if not parent.is_dir() and not creates_parents():  # the CLI creates missing parents
        raise InputError(
            f"cannot write {target}: directory {parent} does not exist; create it first"
        )


def write_ros2_estimates(
    path: str | os.PathLike[str],
    table: Mapping[str, ArrayLike],
    *,
    distro: Literal["humble", "jazzy"] = "humble",
    pose_topic: str = POSE_TOPIC,
    twist_topic: str = TWIST_TOPIC,
    world_frame: str = WORLD_FRAME,
    body_frame: str = BODY_FRAME,
) -> Ros2BagSummary:
    """Write the estimates as a rosbag2 directory with MCAP storage (module docstring).

    Parameters
    ----------
    path : str or PathLike
        The bag directory to create (must not exist; its parent must).
    table : mapping of column name -> (F,) array
        ``vislog estimate``'s table (``FrameEstimates.columns()``, or the columns read back from
        its CSV/Parquet output): at least ``t_ns``, the statuses, ``x_m..z_m``, ``qw..qz``,
        ``vx_mps..vz_mps`` and ``wx_radps..wz_radps`` (pad frame NED, body FRD).
    distro : {"humble", "jazzy"}
        Type store of the message definitions written into the bag.
    pose_topic, twist_topic, world_frame, body_frame : str
        Topic names and ``header.frame_id`` values.

    Returns
    -------
    Ros2BagSummary

    Raises
    ------
    InputError
        The target exists or its directory does not, a column is missing, or ``t_ns`` is
        negative (ROS time stamps are unsigned).
    """
    target = Path(path)
    check_target(target)
    missing = [c for c in REQUIRED if c not in table]
    if missing:
        raise InputError(f"estimates table lacks the columns {', '.join(missing)}")
    t_ns = _column(table, "t_ns", np.int64)
    p = np.column_stack([_column(table, k, np.float64) for k in ("x_m", "y_m", "z_m")])
    q = np.column_stack([_column(table, k, np.float64) for k in ("qw", "qx", "qy", "qz")])
    v = np.column_stack([_column(table, k, np.float64) for k in ("vx_mps", "vy_mps", "vz_mps")])
    w = np.column_stack(
        [_column(table, k, np.float64) for k in ("wx_radps", "wy_radps", "wz_radps")]
    )
    pose_ok = _status_mask(table["pose_status"], POSE_USABLE) & _finite_rows(p, q)
    vel_ok = _status_mask(table["velocity_status"], VELOCITY_USABLE) & _finite_rows(v, w)
    if np.any(t_ns[pose_ok | vel_ok] < 0):
        raise InputError(
            "estimates have negative t_ns; ROS time stamps are unsigned: shift the log's times "
            "to start at or after 0"
        )
    p_enu = np.full_like(p, np.nan)
    q_enu = np.full_like(q, np.nan)
    if np.any(pose_ok):
        p_enu[pose_ok], q_enu[pose_ok] = ned_frd_to_enu_flu(p[pose_ok], q[pose_ok])
    flip = np.diag(R_FRD_FLU)
    v_flu, w_flu = v * flip, w * flip

    try:
        with atomic_directory(target) as staged:  # rosbags names the .mcap after this directory
            _write_bag(
                staged, t_ns, pose_ok, vel_ok, p_enu, q_enu, v_flu, w_flu, _typestore(distro),
                (pose_topic, twist_topic, world_frame, body_frame),
            )  # fmt: skip
    except OSError as err:  # a full disk, a read-only file system: nothing is left behind
        from vislog.io.atomic import output_error

        raise output_error(target, err) from None
    return Ros2BagSummary(target, int(pose_ok.sum()), int(vel_ok.sum()), int(t_ns.size))


def _write_bag(
    staged: Path,
    t_ns: NDArray[np.int64],
    pose_ok: NDArray[np.bool_],
    vel_ok: NDArray[np.bool_],
    p: NDArray[np.float64],
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    w: NDArray[np.float64],
    store: Any,
    names: tuple[str, str, str, str],
) -> None:
    """Write the messages in time order (rows sorted by ``t_ns``, pose before twist)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    pose_topic, twist_topic, world_frame, body_frame = names
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Vec, Pose, Twist = (
        T["geometry_msgs/msg/Vector3"],
        T["geometry_msgs/msg/Pose"],
        T["geometry_msgs/msg/Twist"],
    )
    PoseStamped, TwistStamped = T[POSE_TYPE], T[TWIST_TYPE]
    order = np.argsort(t_ns, kind="stable")
    with Writer(staged, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        pose_conn = writer.add_connection(pose_topic, POSE_TYPE, typestore=store)
        twist_conn = writer.add_connection(twist_topic, TWIST_TYPE, typestore=store)
        for i in order.tolist():
            if not (pose_ok[i] or vel_ok[i]):
                continue
            t = int(t_ns[i])
            stamp = Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
            if pose_ok[i]:
                x, y, z = (float(c) for c in p[i])
                qw, qx, qy, qz = (float(c) for c in q[i])
                msg = PoseStamped(
                    header=Header(stamp=stamp, frame_id=world_frame),
                    pose=Pose(
                        position=Point(x=x, y=y, z=z), orientation=Quat(x=qx, y=qy, z=qz, w=qw)
                    ),
                )
                writer.write(pose_conn, t, store.serialize_cdr(msg, POSE_TYPE))
            if vel_ok[i]:
                lin = Vec(x=float(v[i, 0]), y=float(v[i, 1]), z=float(v[i, 2]))
                ang = Vec(x=float(w[i, 0]), y=float(w[i, 1]), z=float(w[i, 2]))
                tw = TwistStamped(
                    header=Header(stamp=stamp, frame_id=body_frame),
                    twist=Twist(linear=lin, angular=ang),
                )
                writer.write(twist_conn, t, store.serialize_cdr(tw, TWIST_TYPE))
