"""Recordings written at test time by independent writers, for the recording reader's tests.

Writers: ``rosbags`` (rosbag2 with MCAP or sqlite3 storage, zstd chunks, ROS 1 bags), the
Foxglove SDK (protobuf Foxglove schemas in MCAP) and the ``mcap`` library (JSON Foxglove
schemas). A recording is described writer-independently as a list of :class:`Msg`:
``(topic, kind, log_time_ns, fields)``, where ``kind`` names a message type in :data:`KINDS`
and ``fields`` holds plain values (stamps in ns, lists, bytes). Each writer builds its own
messages from that, so the reader is checked against what was meant, not against itself.
"""

from __future__ import annotations

import base64
import itertools
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: kind -> (ROS type, Foxglove schema or None)
KINDS = {
    "compressed": ("sensor_msgs/msg/CompressedImage", "foxglove.CompressedImage"),
    "raw": ("sensor_msgs/msg/Image", "foxglove.RawImage"),
    "camera_info": ("sensor_msgs/msg/CameraInfo", "foxglove.CameraCalibration"),
    "pose": ("geometry_msgs/msg/PoseStamped", "foxglove.PoseInFrame"),
    "pose_cov": ("geometry_msgs/msg/PoseWithCovarianceStamped", None),
    "odometry": ("nav_msgs/msg/Odometry", None),
    "tf": ("tf2_msgs/msg/TFMessage", "foxglove.FrameTransforms"),
    "frame_transform": (None, "foxglove.FrameTransform"),
}


@dataclass
class Msg:
    """One message to write: ``fields`` per kind (see the ``_ros_*``/``_fox_*`` builders).

    - compressed: ``stamp_ns, frame_id, format, data``
    - raw: ``stamp_ns, frame_id, encoding, width, height, step, data``
    - camera_info: ``stamp_ns, frame_id, width, height, model, K (9), D``
    - pose: ``stamp_ns, frame_id, p (3), q_wxyz (4)``
    - odometry: pose fields + ``child_frame_id, v (3), w (3)``
    - tf / frame_transform: ``transforms``: list of ``(stamp_ns, parent, child, p, q_wxyz)``
    """

    topic: str
    kind: str
    log_time_ns: int
    fields: dict[str, Any] = field(default_factory=dict)


def _sec(t_ns: int) -> tuple[int, int]:
    return int(t_ns) // 1_000_000_000, int(t_ns) % 1_000_000_000


# --------------------------------------------------------------------------------------------
# ROS (rosbags)


def _ros_msg(ts: Any, kind: str, f: dict[str, Any], ros1: bool) -> Any:
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(stamp_ns: int, frame: str, seq: int = 0) -> Any:
        s, n = _sec(stamp_ns)
        if ros1:
            return T["std_msgs/msg/Header"](seq=seq, stamp=Time(sec=s, nanosec=n), frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=Time(sec=s, nanosec=n), frame_id=frame)

    def vec(v: Any, name: str = "geometry_msgs/msg/Vector3") -> Any:
        return T[name](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(q: Any) -> Any:
        return T["geometry_msgs/msg/Quaternion"](
            x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])
        )

    def pose(p: Any, q: Any) -> Any:
        return T["geometry_msgs/msg/Pose"](
            position=vec(p, "geometry_msgs/msg/Point"), orientation=quat(q)
        )

    u8 = lambda b: np.frombuffer(bytes(b), dtype=np.uint8)  # noqa: E731
    if kind == "compressed":
        return T["sensor_msgs/msg/CompressedImage"](
            header=header(f["stamp_ns"], f.get("frame_id", "cam")),
            format=f["format"],
            data=u8(f["data"]),
        )
    if kind == "raw":
        return T["sensor_msgs/msg/Image"](
            header=header(f["stamp_ns"], f.get("frame_id", "cam")),
            height=f["height"],
            width=f["width"],
            encoding=f["encoding"],
            is_bigendian=0,
            step=f["step"],
            data=u8(f["data"]),
        )
    if kind == "camera_info":
        roi = T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        mats = {
            "d": np.asarray(f["D"], dtype=np.float64),
            "k": np.asarray(f["K"], dtype=np.float64),
            "r": np.eye(3).ravel(),
            "p": np.hstack([np.asarray(f["K"]).reshape(3, 3), np.zeros((3, 1))]).ravel(),
        }
        if ros1:
            mats = {k.upper(): v for k, v in mats.items()}
        return T["sensor_msgs/msg/CameraInfo"](
            header=header(f["stamp_ns"], f.get("frame_id", "cam")),
            height=f["height"],
            width=f["width"],
            distortion_model=f["model"],
            binning_x=0,
            binning_y=0,
            roi=roi,
            **mats,
        )
    if kind == "pose":
        return T["geometry_msgs/msg/PoseStamped"](
            header=header(f["stamp_ns"], f["frame_id"]), pose=pose(f["p"], f["q_wxyz"])
        )
    if kind == "pose_cov":
        return T["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=header(f["stamp_ns"], f["frame_id"]),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose(f["p"], f["q_wxyz"]), covariance=np.zeros(36)
            ),
        )
    if kind == "odometry":
        cov = np.zeros(36)
        return T["nav_msgs/msg/Odometry"](
            header=header(f["stamp_ns"], f["frame_id"]),
            child_frame_id=f["child_frame_id"],
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose(f["p"], f["q_wxyz"]), covariance=cov
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(f["v"]), angular=vec(f["w"])),
                covariance=cov,
            ),
        )
    if kind == "tf":
        trs = [
            T["geometry_msgs/msg/TransformStamped"](
                header=header(st, parent),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](translation=vec(p), rotation=quat(q)),
            )
            for st, parent, child, p, q in f["transforms"]
        ]
        return T["tf2_msgs/msg/TFMessage"](transforms=trs)
    raise ValueError(f"no ROS message for kind {kind}")


def _ros2_store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _ros1_store() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in ts.types:
        ts.register(
            get_types_from_msg(
                "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
            )
        )
    return ts


def write_rosbag2(
    path: Path,
    msgs: list[Msg],
    *,
    storage: str = "mcap",
    compress: bool = True,
    split_at: list[int] | None = None,
    file_compression: bool = False,
) -> Path:
    """A rosbag2 directory written by ``rosbags`` (``storage`` ``"mcap"`` or ``"sqlite3"``).

    ``compress``: zstd chunk compression (MCAP storage only; rosbags' storage mode).
    ``file_compression``: whole-file zstd (``--compression-mode file``: ``.mcap.zstd`` files).
    ``split_at``: message indices where a new split file starts; the parts are written as
    separate bags and joined under one ``metadata.yaml`` listing every file, as
    ``ros2 bag record --max-bag-size`` lays them out (``<name>_0.mcap``, ``<name>_1.mcap``...).
    """
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    bounds = [0, *(split_at or []), len(msgs)]
    parts = [msgs[a:b] for a, b in itertools.pairwise(bounds)]
    path = Path(path)
    metas = []
    ext = (".mcap" if storage == "mcap" else ".db3") + (".zstd" if file_compression else "")
    tmp_root = path.parent / f".{path.name}.parts"
    shutil.rmtree(tmp_root, ignore_errors=True)
    tmp_root.mkdir(parents=True)
    ts = _ros2_store()
    topics = {m.topic: KINDS[m.kind][0] for m in msgs}
    for i, part in enumerate(parts):
        d = tmp_root / f"{path.name}_{i}"
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        w = Writer(d, version=9, storage_plugin=plugin)
        if file_compression:
            w.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
        elif compress and storage == "mcap":
            w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w:
            conns = {t: w.add_connection(t, typ, typestore=ts) for t, typ in topics.items()}
            for m in part:
                raw = ts.serialize_cdr(_ros_msg(ts, m.kind, m.fields, False), topics[m.topic])
                w.write(conns[m.topic], m.log_time_ns, raw)
        metas.append(
            (d, yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"])
        )
    path.mkdir(parents=True)
    info = metas[0][1]
    info["relative_file_paths"] = []
    info["files"] = []
    for d, m in metas:
        name = f"{d.name}{ext}"
        shutil.move(d / f"{d.name}{ext}", path / name)
        info["relative_file_paths"].append(name)
        info["files"].extend({**f, "path": name} for f in m["files"])
    counts: dict[str, int] = {}
    for m in msgs:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    info["message_count"] = len(msgs)
    for t in info["topics_with_message_count"]:
        t["message_count"] = counts.get(t["topic_metadata"]["name"], 0)
    if msgs:
        t0 = min(m.log_time_ns for m in msgs)
        info["starting_time"] = {"nanoseconds_since_epoch": t0}
        info["duration"] = {"nanoseconds": max(m.log_time_ns for m in msgs) - t0}
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    shutil.rmtree(tmp_root)
    return path


def write_rosbag1(path: Path, msgs: list[Msg], *, compression: str = "none") -> Path:
    """A ROS 1 ``.bag`` written by ``rosbags.rosbag1.Writer`` (CameraInfo with ``K``/``D``).

    ``compression``: chunk compression, ``"none"``, ``"bz2"`` or ``"lz4"``.
    """
    from rosbags.rosbag1 import Writer

    ts = _ros1_store()
    topics = {m.topic: KINDS[m.kind][0] for m in msgs}
    w = Writer(Path(path))
    if compression != "none":
        w.set_compression(Writer.CompressionFormat[compression.upper()])
    with w:
        conns = {t: w.add_connection(t, typ, typestore=ts) for t, typ in topics.items()}
        for m in msgs:
            raw = ts.serialize_ros1(_ros_msg(ts, m.kind, m.fields, True), topics[m.topic])
            w.write(conns[m.topic], m.log_time_ns, raw)
    return Path(path)


# --------------------------------------------------------------------------------------------
# Foxglove


def _fox_protobuf(kind: str, f: dict[str, Any]) -> Any:
    from foxglove import messages as M

    def ts(t_ns: int) -> Any:
        s, n = _sec(t_ns)
        return M.Timestamp(sec=s, nsec=n)

    def v3(v: Any) -> Any:
        return M.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def qt(q: Any) -> Any:
        return M.Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))

    def ft(st: int, parent: str, child: str, p: Any, q: Any) -> Any:
        return M.FrameTransform(
            timestamp=ts(st),
            parent_frame_id=parent,
            child_frame_id=child,
            translation=v3(p),
            rotation=qt(q),
        )

    if kind == "compressed":
        return M.CompressedImage(
            timestamp=ts(f["stamp_ns"]),
            frame_id=f.get("frame_id", "cam"),
            data=bytes(f["data"]),
            format=f["format"],
        )
    if kind == "raw":
        return M.RawImage(
            timestamp=ts(f["stamp_ns"]),
            frame_id=f.get("frame_id", "cam"),
            width=f["width"],
            height=f["height"],
            encoding=f["encoding"],
            step=f["step"],
            data=bytes(f["data"]),
        )
    if kind == "camera_info":
        return M.CameraCalibration(
            timestamp=ts(f["stamp_ns"]),
            frame_id=f.get("frame_id", "cam"),
            width=f["width"],
            height=f["height"],
            distortion_model=f["model"],
            D=[float(x) for x in f["D"]],
            K=[float(x) for x in f["K"]],
        )
    if kind == "pose":
        return M.PoseInFrame(
            timestamp=ts(f["stamp_ns"]),
            frame_id=f["frame_id"],
            pose=M.Pose(position=v3(f["p"]), orientation=qt(f["q_wxyz"])),
        )
    if kind == "tf":
        return M.FrameTransforms(transforms=[ft(*t) for t in f["transforms"]])
    if kind == "frame_transform":
        return ft(*f["transforms"][0])
    raise ValueError(f"no Foxglove message for kind {kind}")


_FOX_CHANNELS = {
    "compressed": "CompressedImageChannel",
    "raw": "RawImageChannel",
    "camera_info": "CameraCalibrationChannel",
    "pose": "PoseInFrameChannel",
    "tf": "FrameTransformsChannel",
    "frame_transform": "FrameTransformChannel",
}


def write_foxglove_protobuf(path: Path, msgs: list[Msg]) -> Path:
    """An MCAP file of protobuf Foxglove schemas, written by the Foxglove SDK (zstd chunks)."""
    import foxglove
    from foxglove import channels

    ctx = foxglove.Context()
    with foxglove.open_mcap(Path(path), allow_overwrite=True, context=ctx):
        chans: dict[str, Any] = {}
        for m in msgs:
            if m.topic not in chans:
                cls = getattr(channels, _FOX_CHANNELS[m.kind])
                chans[m.topic] = cls(m.topic, context=ctx)
            chans[m.topic].log(_fox_protobuf(m.kind, m.fields), log_time=m.log_time_ns)
    return Path(path)


def _fox_json(kind: str, f: dict[str, Any]) -> dict[str, Any]:
    def ts(t_ns: int) -> dict[str, int]:
        s, n = _sec(t_ns)
        return {"sec": s, "nsec": n}

    def v3(v: Any) -> dict[str, float]:
        return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}

    def qt(q: Any) -> dict[str, float]:
        return {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])}

    def ft(st: int, parent: str, child: str, p: Any, q: Any) -> dict[str, Any]:
        return {
            "timestamp": ts(st),
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": v3(p),
            "rotation": qt(q),
        }

    b64 = lambda b: base64.b64encode(bytes(b)).decode()  # noqa: E731
    if kind == "compressed":
        return {
            "timestamp": ts(f["stamp_ns"]),
            "frame_id": f.get("frame_id", "cam"),
            "format": f["format"],
            "data": b64(f["data"]),
        }
    if kind == "raw":
        keys = ("width", "height", "encoding", "step")
        return {
            "timestamp": ts(f["stamp_ns"]),
            "frame_id": f.get("frame_id", "cam"),
            **{k: f[k] for k in keys},
            "data": b64(f["data"]),
        }
    if kind == "camera_info":
        return {
            "timestamp": ts(f["stamp_ns"]),
            "frame_id": f.get("frame_id", "cam"),
            "width": f["width"],
            "height": f["height"],
            "distortion_model": f["model"],
            "D": [float(x) for x in f["D"]],
            "K": [float(x) for x in f["K"]],
            "R": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
            "P": [
                float(x)
                for x in np.hstack([np.asarray(f["K"]).reshape(3, 3), np.zeros((3, 1))]).ravel()
            ],
        }
    if kind == "pose":
        return {
            "timestamp": ts(f["stamp_ns"]),
            "frame_id": f["frame_id"],
            "pose": {"position": v3(f["p"]), "orientation": qt(f["q_wxyz"])},
        }
    if kind == "tf":
        return {"transforms": [ft(*t) for t in f["transforms"]]}
    if kind == "frame_transform":
        return ft(*f["transforms"][0])
    raise ValueError(f"no Foxglove message for kind {kind}")


def write_foxglove_json(path: Path, msgs: list[Msg], *, chunk_size: int = 1024 * 1024) -> Path:
    """An MCAP file of JSON Foxglove schemas, written by the ``mcap`` library's Writer."""
    from mcap.writer import CompressionType, Writer

    with Path(path).open("wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="", library="vislog-tests")
        chans: dict[str, int] = {}
        for m in msgs:
            if m.topic not in chans:
                name = KINDS[m.kind][1]
                sid = w.register_schema(
                    name=name, encoding="jsonschema", data=json.dumps({"title": name}).encode()
                )
                chans[m.topic] = w.register_channel(
                    topic=m.topic, message_encoding="json", schema_id=sid
                )
            data = json.dumps(_fox_json(m.kind, m.fields)).encode()
            w.add_message(
                chans[m.topic], log_time=m.log_time_ns, data=data, publish_time=m.log_time_ns
            )
        w.finish()
    return Path(path)


WRITERS = {
    "rosbag2-mcap": lambda p, msgs: write_rosbag2(p / "bag", msgs, storage="mcap"),
    "rosbag2-sqlite3": lambda p, msgs: write_rosbag2(p / "bag", msgs, storage="sqlite3"),
    "ros1": lambda p, msgs: write_rosbag1(p / "rec.bag", msgs),
    "foxglove-protobuf": lambda p, msgs: write_foxglove_protobuf(p / "rec.mcap", msgs),
    "foxglove-json": lambda p, msgs: write_foxglove_json(p / "rec.mcap", msgs),
}


# --------------------------------------------------------------------------------------------
# Content


def image_stream(
    topic: str,
    n: int,
    *,
    t0_ns: int = 1_700_000_000_000_000_000,
    period_ns: int = 33_333_333,
    size: int = 256,
    seed: int = 0,
    shuffle_log: bool = False,
    fmt: str = "jpeg",
    frame_id: str = "cam_optical",
) -> list[Msg]:
    """``n`` compressed-image messages with distinct payloads (random bytes; not decoded here).

    Stamps are ``t0 + k period`` (k = 0..n-1). The recorder's ``log_time`` is a different
    clock (``1e9`` ns earlier plus jitter) and, with ``shuffle_log``, its order is a seeded
    permutation of the stamp order: messages lie in the file out of stamp order.
    """
    rng = np.random.default_rng(seed)
    stamps = t0_ns + period_ns * np.arange(n, dtype=np.int64)
    order = rng.permutation(n) if shuffle_log else np.arange(n)
    msgs = []
    for pos, k in enumerate(order):
        data = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        log = int(t0_ns - 1_000_000_000 + pos * period_ns + int(rng.integers(0, 1000)))
        msgs.append(
            Msg(
                topic,
                "compressed",
                log,
                {"stamp_ns": int(stamps[k]), "frame_id": frame_id, "format": fmt, "data": data},
            )
        )
    return msgs


def camera_info(
    topic: str,
    stamp_ns: int,
    *,
    model: str = "plumb_bob",
    frame_id: str = "cam_optical",
    log_time_ns: int | None = None,
) -> Msg:
    """A calibration message with a lens of ``model`` and non-zero coefficients."""
    D = {
        "plumb_bob": [-0.21, 0.045, 0.0012, -0.0008, 0.003],
        "rational_polynomial": [-0.2, 0.04, 0.001, -0.0007, 0.002, 0.01, -0.003, 0.0004],
        "equidistant": [0.05, -0.01, 0.002, -0.0003],
        "kannala_brandt": [0.05, -0.01, 0.002, -0.0003],
    }[model]
    K = [410.5, 0.0, 319.2, 0.0, 408.7, 241.3, 0.0, 0.0, 1.0]
    return Msg(
        topic,
        "camera_info",
        stamp_ns if log_time_ns is None else log_time_ns,
        {
            "stamp_ns": stamp_ns,
            "frame_id": frame_id,
            "width": 640,
            "height": 480,
            "model": model,
            "K": K,
            "D": D,
        },
    )


# --------------------------------------------------------------------------------------------
# A flight, for integration tests


def _enu_flu(p_ned: Any, q_wxyz_ned: Any) -> tuple[list[float], list[float]]:
    """NED/FRD pose -> ENU/FLU (REP-103): ``p_enu = (y, x, -z)``, ``R = M R_ned_frd F``."""
    M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    F = np.diag([1.0, -1.0, -1.0])
    w, x, y, z = np.asarray(q_wxyz_ned, dtype=np.float64) / np.linalg.norm(q_wxyz_ned)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    Re = M @ R @ F
    # Shepperd's method on the largest diagonal term, so any rotation converts.
    tr = np.trace(Re)
    i = int(np.argmax([tr, Re[0, 0], Re[1, 1], Re[2, 2]]))
    if i == 0:
        s = 2 * np.sqrt(1 + tr)
        q = [s / 4, (Re[2, 1] - Re[1, 2]) / s, (Re[0, 2] - Re[2, 0]) / s, (Re[1, 0] - Re[0, 1]) / s]
    else:
        a, b, c = (i - 1, i % 3, (i + 1) % 3)
        s = 2 * np.sqrt(1 + Re[a, a] - Re[b, b] - Re[c, c])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (Re[c, b] - Re[b, c]) / s
        q[1 + a] = s / 4
        q[1 + b] = (Re[a, b] + Re[b, a]) / s
        q[1 + c] = (Re[a, c] + Re[c, a]) / s
    return list(M @ np.asarray(p_ned, dtype=np.float64)), [float(v) for v in q]


def flight_messages(
    images: list[tuple[int, bytes]],
    *,
    camera: Any = None,
    truth: Any = None,
    image_topic: str = "/camera/image_raw/compressed",
    image_format: str = "jpeg",
    truth_kind: str = "pose",
    truth_topic: str = "/mocap/pose",
    log_delay_ns: int = 3_000_000,
) -> list[Msg]:
    """Messages of a recorded flight, in the order a recorder would write them.

    Parameters
    ----------
    images : list of (stamp_ns, encoded bytes)
        The camera's frames (e.g. JPEGs of a rendered flight).
    camera : vislog.geometry.camera.CameraModel, optional
        Written once as CameraInfo / CameraCalibration on ``<ns>/camera_info`` beside the
        image topic (ROS naming), with its model name and coefficients.
    truth : vislog.data.Trajectory, optional
        In the pad frame (NED/FRD); written in ENU/FLU (REP-103) with frame ``map`` as
        ``truth_kind`` (``pose``, ``odometry`` with the twist in FLU, or ``tf`` with child
        ``base_link``).
    log_delay_ns : int
        Recorder receive time = stamp + this delay (a different clock from the stamps).
    """
    msgs: list[Msg] = []
    for stamp, data in images:
        f = {
            "stamp_ns": int(stamp),
            "frame_id": "camera_optical",
            "format": image_format,
            "data": data,
        }
        msgs.append(Msg(image_topic, "compressed", int(stamp) + log_delay_ns, f))
    if camera is not None:
        base = image_topic.removesuffix("/compressed")
        ns = base.rsplit("/", 1)[0]
        t0 = int(images[0][0]) if images else 0
        cam = {
            "stamp_ns": t0,
            "frame_id": "camera_optical",
            "width": int(camera.width),
            "height": int(camera.height),
            "model": camera.model if camera.model != "none" else "plumb_bob",
            "K": [float(v) for v in np.asarray(camera.K).ravel()],
            "D": [float(v) for v in camera.D] if camera.model != "none" else [0.0] * 5,
        }
        msgs.append(Msg(f"{ns}/camera_info", "camera_info", t0 + log_delay_ns - 1, cam))
    if truth is not None:
        for k in range(len(truth)):
            st = int(truth.t_ns[k])
            p, q = _enu_flu(truth.p_w_b[k], truth.q_w_b[k])
            if truth_kind == "tf":
                f = {"transforms": [(st, "map", "base_link", p, q)]}
            else:
                f = {"stamp_ns": st, "frame_id": "map", "p": p, "q_wxyz": q}
            if truth_kind == "odometry":
                F = np.array([1.0, -1.0, -1.0])
                v = truth.v_b[k] if truth.v_b is not None else np.zeros(3)
                w = truth.omega_b[k] if truth.omega_b is not None else np.zeros(3)
                f |= {"child_frame_id": "base_link", "v": list(v * F), "w": list(w * F)}
            msgs.append(Msg(truth_topic, truth_kind, st + log_delay_ns + 1, f))
    return sorted(msgs, key=lambda m: m.log_time_ns)
