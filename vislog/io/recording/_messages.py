"""Fields of decoded recording messages, whatever their origin, and their conversion.

A decoded message is a ``rosbags`` dataclass (ROS 1 and ROS 2), a ``google.protobuf`` message
(Foxglove protobuf) or a dict (Foxglove JSON); :func:`get` reads a field from any of them.
Times: ROS ``builtin_interfaces/Time`` has ``sec``/``nanosec``, Foxglove JSON ``sec``/``nsec``,
``google.protobuf.Timestamp`` ``seconds``/``nanos``; :func:`time_ns` takes all three.

The message types vislog uses, by role:

=========== ====================================================================================
role        types
=========== ====================================================================================
image       ``sensor_msgs/msg/CompressedImage``, ``sensor_msgs/msg/Image``,
            ``foxglove.CompressedImage``, ``foxglove.RawImage`` (and ``foxglove_msgs/msg/...``)
calibration ``sensor_msgs/msg/CameraInfo``, ``foxglove.CameraCalibration``
truth       ``geometry_msgs/msg/PoseStamped``, ``geometry_msgs/msg/PoseWithCovarianceStamped``,
            ``nav_msgs/msg/Odometry`` (pose and twist), ``tf2_msgs/msg/TFMessage`` and
            ``geometry_msgs/msg/TransformStamped`` (child ``truth_frame``),
            ``foxglove.PoseInFrame``, ``foxglove.FrameTransform(s)``
=========== ====================================================================================
"""

from __future__ import annotations

import base64
from collections.abc import Iterator
from typing import Any

import numpy as np

from vislog.errors import InputError
from vislog.geometry.camera import CameraModel

# Private helpers of the MCAP reader, imported (not copied) so that ROS truth and camera
# calibration are read exactly as `vislog.io.logs.mcap` reads them from a ROS 2 MCAP log.
from vislog.io.logs.mcap.decode import decode_camera

__all__ = [
    "CALIB_TYPES",
    "IMAGE_TYPES",
    "TF_TYPES",
    "TRUTH_TYPES",
    "camera_from_message",
    "get",
    "image_fields",
    "time_ns",
    "truth_samples",
]


def _both(*names: str) -> frozenset[str]:
    """``foxglove.X`` and its ROS 2 twin ``foxglove_msgs/msg/X`` for every name."""
    return frozenset(k for n in names for k in (n, _ros_twin(n)))


def _ros_twin(name: str) -> str:
    return name.replace("foxglove.", "foxglove_msgs/msg/") if name.startswith("foxglove.") else name


#: image type -> "compressed" or "raw"
IMAGE_TYPES: dict[str, str] = {
    "sensor_msgs/msg/CompressedImage": "compressed",
    "sensor_msgs/msg/Image": "raw",
    "foxglove.CompressedImage": "compressed",
    "foxglove_msgs/msg/CompressedImage": "compressed",
    "foxglove.RawImage": "raw",
    "foxglove_msgs/msg/RawImage": "raw",
}
CALIB_TYPES = _both("sensor_msgs/msg/CameraInfo", "foxglove.CameraCalibration")
TF_TYPES = _both(
    "tf2_msgs/msg/TFMessage",
    "geometry_msgs/msg/TransformStamped",
    "foxglove.FrameTransform",
    "foxglove.FrameTransforms",
)
TRUTH_TYPES = TF_TYPES | _both(
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
    "foxglove.PoseInFrame",
)


def get(msg: Any, name: str, default: Any = None) -> Any:
    """Field ``name`` of a decoded message (dict or object), or ``default``."""
    if isinstance(msg, dict):
        return msg.get(name, default)
    return getattr(msg, name, default)


def time_ns(t: Any) -> int:
    """A ROS ``Time``, Foxglove JSON time or protobuf ``Timestamp`` in integer ns."""
    if t is None:
        raise ValueError("message has no time stamp")
    sec = get(t, "sec")
    if sec is None:
        sec = get(t, "seconds", 0)
    nsec = get(t, "nanosec")
    if nsec is None:
        nsec = get(t, "nsec")
    if nsec is None:
        nsec = get(t, "nanos", 0)
    return int(sec) * 1_000_000_000 + int(nsec)


def stamp_ns(msg: Any) -> int:
    """Acquisition time: ``header.stamp`` (ROS) or ``timestamp`` (Foxglove), ns."""
    header = get(msg, "header")
    if header is not None:
        return time_ns(get(header, "stamp"))
    return time_ns(get(msg, "timestamp"))


def frame_id(msg: Any) -> str:
    header = get(msg, "header")
    return str(get(header, "frame_id", "") if header is not None else get(msg, "frame_id", ""))


def _bytes(data: Any) -> bytes | memoryview:
    if isinstance(data, str):  # Foxglove JSON: base64
        return base64.b64decode(data)
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data, dtype=np.uint8).data  # no copy
    if isinstance(data, list):
        return bytes(data)
    return data if isinstance(data, bytes | memoryview) else bytes(data)


def image_fields(msg: Any) -> dict[str, Any]:
    """What decoding an image needs, from any image type of :data:`IMAGE_TYPES`.

    Returns
    -------
    dict
        ``format`` (CompressedImage, e.g. ``"jpeg"`` or ``"bgr8; jpeg compressed bgr8"``; ``""``
        for raw images), ``encoding`` (raw images, e.g. ``"bayer_rggb8"``), ``width``,
        ``height``, ``step`` (bytes per row; 0 for compressed), ``is_bigendian`` (bool),
        ``frame_id`` and ``data`` (bytes or a memoryview on the message's buffer).
    """
    return {
        "format": str(get(msg, "format", "") or ""),
        "encoding": str(get(msg, "encoding", "") or ""),
        "width": int(get(msg, "width", 0) or 0),
        "height": int(get(msg, "height", 0) or 0),
        "step": int(get(msg, "step", 0) or 0),
        "is_bigendian": bool(get(msg, "is_bigendian", False)),
        "frame_id": frame_id(msg),
        "data": _bytes(get(msg, "data", b"")),
    }


def camera_from_message(msg: Any, topic: str, notes: list[str]) -> CameraModel | None:
    """A :class:`CameraModel` from ``sensor_msgs/CameraInfo`` (ROS 1 ``K``/``D`` or ROS 2
    ``k``/``d``) or ``foxglove.CameraCalibration``; ``None`` (with a note) when uncalibrated.

    Distortion models: ``plumb_bob``, ``rational_polynomial``, ``equidistant`` (ROS) and
    ``kannala_brandt`` (Foxglove), mapped by :func:`vislog.geometry.camera.canonical_model`.
    """
    K = get(msg, "K")
    if K is None or np.size(K) == 0:  # ROS 2 spells it k
        K = get(msg, "k")
    D = get(msg, "D")
    if D is None or np.size(D) == 0:
        D = get(msg, "d")
    fields = {
        "K": list(np.asarray(K, dtype=np.float64).ravel()) if K is not None else None,
        "D": list(np.asarray(D if D is not None else [], dtype=np.float64).ravel()),
        "distortion_model": str(get(msg, "distortion_model", "") or ""),
        "width": int(get(msg, "width", 0) or 0),
        "height": int(get(msg, "height", 0) or 0),
    }
    if fields["K"] is None:
        notes.append(f"{topic}: calibration message without a camera matrix K; ignored")
        return None
    return decode_camera(fields, topic, notes)


def _xyz(v: Any) -> list[float]:
    return [float(get(v, k, 0.0) or 0.0) for k in "xyz"]


def _wxyz(q: Any) -> list[float]:
    return [float(get(q, k, 0.0) or 0.0) for k in "wxyz"]


def _strip(name: str) -> str:
    return str(name).strip().lstrip("/")


def truth_samples(
    msgtype: str, msg: Any, truth_frame: str | None
) -> Iterator[tuple[int, str, list[float], list[float], list[float] | None, list[float] | None]]:
    """Poses (and twists) in one truth message.

    Yields
    ------
    tuple
        ``(t_ns, world_frame_id, p (3,), q_wxyz (4,), v (3,) or None, omega (3,) or None)``:
        the body's pose in the world frame ``world_frame_id`` (ROS: ENU/FLU by REP-103) and,
        for ``nav_msgs/Odometry``, the twist in the body frame (``child_frame_id``), m/s and
        rad/s. Transforms yield only those whose child frame is ``truth_frame``.
    """
    base = msgtype.replace("foxglove_msgs/msg/", "foxglove.")
    if base in (
        "geometry_msgs/msg/PoseStamped",
        "foxglove.PoseInFrame",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
    ):
        pose = get(msg, "pose")
        if base == "geometry_msgs/msg/PoseWithCovarianceStamped":
            pose = get(pose, "pose")
        yield (
            stamp_ns(msg),
            frame_id(msg),
            _xyz(get(pose, "position")),
            _wxyz(get(pose, "orientation")),
            None,
            None,
        )
    elif base == "nav_msgs/msg/Odometry":
        pose = get(get(msg, "pose"), "pose")
        twist = get(get(msg, "twist"), "twist")
        yield (
            stamp_ns(msg),
            frame_id(msg),
            _xyz(get(pose, "position")),
            _wxyz(get(pose, "orientation")),
            _xyz(get(twist, "linear")),
            _xyz(get(twist, "angular")),
        )
    elif base in ("tf2_msgs/msg/TFMessage", "geometry_msgs/msg/TransformStamped"):
        transforms = get(msg, "transforms") if base.endswith("TFMessage") else [msg]
        for tr in transforms or []:
            if truth_frame is not None and _strip(get(tr, "child_frame_id", "")) == _strip(
                truth_frame
            ):
                x = get(tr, "transform")
                yield (
                    stamp_ns(tr),
                    frame_id(tr),
                    _xyz(get(x, "translation")),
                    _wxyz(get(x, "rotation")),
                    None,
                    None,
                )
    elif base in ("foxglove.FrameTransform", "foxglove.FrameTransforms"):
        transforms = get(msg, "transforms") if base.endswith("s") else [msg]
        for tr in transforms or []:
            if truth_frame is not None and _strip(get(tr, "child_frame_id", "")) == _strip(
                truth_frame
            ):
                yield (
                    time_ns(get(tr, "timestamp")),
                    str(get(tr, "parent_frame_id", "")),
                    _xyz(get(tr, "translation")),
                    _wxyz(get(tr, "rotation")),
                    None,
                    None,
                )
    else:
        raise InputError(f"message type {msgtype} carries no truth vislog reads")


def child_frames(msgtype: str, msg: Any) -> list[str]:
    """Child frame ids of a transform message (for the list of ``truth_frame`` candidates)."""
    if msgtype.endswith(("TFMessage", "FrameTransforms")):
        return [str(get(tr, "child_frame_id", "")) for tr in get(msg, "transforms") or []]
    return [str(get(msg, "child_frame_id", ""))]
