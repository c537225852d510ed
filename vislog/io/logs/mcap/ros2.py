"""ROS 2 content of an MCAP file (profile ``ros2``, ``cdr`` messages).

Read for ``sensor_msgs/msg/CameraInfo`` (the camera) and ``geometry_msgs/msg/PoseStamped``
(truth poses; ENU frames by name, REP-103/105, converted to NED/FRD), decoded with
``mcap_ros2``'s CDR decoder from the schemas in the file.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vislog.data import Trajectory
from vislog.geometry.camera import CameraModel
from vislog.io.logs.mcap.decode import build_trajectory, decode_camera, enu_frame, ned_frame, to_ned
from vislog.io.logs.mcap.scanner import Scan

ROS_CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ROS_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"


def _ros_decoder(schema: tuple[str, str, bytes]) -> Any:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    name, enc, data = schema
    return DecoderFactory().decoder_for("cdr", Schema(id=1, name=name, encoding=enc, data=data))


def _ros_time(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_ros2(
    scan: Scan, ros: dict[str, list[int]], warnings: list[str]
) -> tuple[CameraModel | None, Trajectory | None]:
    camera = None
    truth = None
    for cid in ros.get(ROS_CAMERA_INFO, []):
        sid, topic = scan.channels[cid][0], scan.channels[cid][1]
        st = scan.stores[cid]
        if not st.data:
            continue
        dec = _ros_decoder(scan.schemas[sid])
        m = dec(st.data[0])
        camera = decode_camera(
            {
                "K": list(m.k),
                "D": list(m.d),
                "distortion_model": m.distortion_model,
                "width": m.width,
                "height": m.height,
            },
            topic,
            warnings,
        )
        if camera is not None:
            break
    pose_channels = [c for c in ros.get(ROS_POSE_STAMPED, []) if scan.stores[c].data]
    if pose_channels:

        def rank(c: int) -> tuple[int, str]:
            t = scan.channels[c][1].lower()
            return (0 if any(k in t for k in ("truth", "ground", "gt")) else 1, t)

        pose_channels.sort(key=rank)
        cid = pose_channels[0]
        sid, topic = scan.channels[cid][0], scan.channels[cid][1]
        if len(pose_channels) > 1:
            warnings.append(
                f"several PoseStamped topics; {topic} taken as the truth "
                f"(others: {', '.join(scan.channels[c][1] for c in pose_channels[1:])})"
            )
        dec = _ros_decoder(scan.schemas[sid])
        decoded = [dec(d) for d in scan.stores[cid].data]
        t = np.array([_ros_time(m.header.stamp) for m in decoded], dtype=np.int64)
        p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in decoded])
        q = np.array(
            [
                [
                    m.pose.orientation.w,
                    m.pose.orientation.x,
                    m.pose.orientation.y,
                    m.pose.orientation.z,
                ]
                for m in decoded
            ]
        )
        frames = [str(m.header.frame_id) for m in decoded]
        enu = np.array([enu_frame(f) for f in frames])
        if np.any(enu):
            p[enu], q[enu] = to_ned(p[enu], q[enu])
            warnings.append(
                f"{topic}: frame_id {frames[int(np.argmax(enu))]!r} taken as ENU with an FLU body "
                "(REP-103/105); converted to NED/FRD"
            )
        other = sorted({f for f, e in zip(frames, enu, strict=True) if not e and not ned_frame(f)})
        if other:
            warnings.append(
                f"{topic}: frame_id {other[0]!r} is neither ENU nor NED by name; taken as NED "
                "(pad frame) with an FRD body, unconverted"
            )
        truth = build_trajectory((t, p.reshape(-1, 3), q.reshape(-1, 4)), None)
    return camera, truth
