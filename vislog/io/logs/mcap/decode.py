"""Decoding the JSON messages of a vislog log into arrays (orjson and pyarrow paths).

The tracks (``vislog.FeatureTracks``) are decoded by pyarrow's JSON reader (C++, on its thread
pool) when their messages have the plain layout (:func:`arrow_tracks`), and otherwise, like
every other JSON message, with ``orjson`` while the garbage collector is paused; the orjson
result is the reference (``tests/io/test_mcap_arrow_decode.py`` checks that both agree).
Foxglove quaternions are ``(x, y, z, w)``, vislog's ``(w, x, y, z)``; poses whose ``frame_id``
names an ENU frame (REP-103/105) are converted to NED with an FRD body here. NaN is written as
JSON ``null`` and read back as NaN.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterable, Iterator, Mapping
from itertools import chain
from typing import Any

import numpy as np
import orjson

from vislog.data import Reference, TrackLog, Trajectory, in_frame_order
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_FRD_FLU, R_NED_ENU
from vislog.geometry.so3 import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from vislog.io._arrow import to_numpy

# Frame ids taken as ENU (REP-103/105); the body is then FLU.
_ENU_NAMES = frozenset({"map", "odom", "world", "earth", "enu"})


@contextlib.contextmanager
def no_gc() -> Iterator[None]:
    """Pause the cyclic garbage collector while millions of small objects are created.

    Decoding builds lists of floats only (no reference cycles); with the collector running,
    its repeated full passes over the young objects cost 3-4x the decoding itself.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def json_batch(datas: list[bytes], topic: str, warnings: list[str]) -> list[Any]:
    loads = orjson.loads
    with no_gc():
        try:
            return [loads(d) for d in datas]
        except orjson.JSONDecodeError:
            pass
        out = []
        bad = 0
        for d in datas:
            try:
                out.append(loads(d))
            except orjson.JSONDecodeError:
                bad += 1
    warnings.append(f"{topic}: {bad} messages are not valid JSON and were skipped")
    return out


def stamp_ns(msgs: list[Any], log_time: list[int]) -> np.ndarray:
    try:
        return np.array(
            [m["timestamp"]["sec"] * 1_000_000_000 + m["timestamp"]["nsec"] for m in msgs],
            dtype=np.int64,
        )
    except (KeyError, TypeError):
        return np.asarray(log_time[: len(msgs)], dtype=np.int64)


def float_array(values: Iterable[Any], count: int | None = None) -> np.ndarray:
    """float64 array of numbers where ``None`` (JSON null) becomes NaN."""
    if count is not None:
        items = list(values) if not isinstance(values, list) else values
        try:
            return np.fromiter(items, dtype=np.float64, count=count)
        except TypeError:
            return np.array(items, dtype=np.float64)
    vals = list(values)
    return np.array(vals, dtype=np.float64) if vals else np.zeros(0)


def _chain_floats(msgs: list[Any], key: str, count: int) -> np.ndarray:
    try:
        return np.fromiter(chain.from_iterable(m[key] for m in msgs), dtype=np.float64, count=count)
    except TypeError:  # nulls (NaN) present
        return np.array(list(chain.from_iterable(m[key] for m in msgs)), dtype=np.float64)


def decode_tracks_orjson(msgs: list[Any], log_time: list[int]) -> TrackLog:
    t_msg = stamp_ns(msgs, log_time)
    counts = np.fromiter((len(m["ids"]) for m in msgs), dtype=np.int64, count=len(msgs))
    frames = np.fromiter((m["frame"] for m in msgs), dtype=np.int64, count=len(msgs))
    ids = np.fromiter(
        chain.from_iterable(m["ids"] for m in msgs), dtype=np.int64, count=int(counts.sum())
    )
    total = int(counts.sum())
    u = _chain_floats(msgs, "u_px", total)
    v = _chain_floats(msgs, "v_px", total)
    du = dv = None
    if msgs and all("du_pxps" in m and "dv_pxps" in m for m in msgs):
        du = _chain_floats(msgs, "du_pxps", total)
        dv = _chain_floats(msgs, "dv_pxps", total)
    sigma = None
    if any("sigma_px" in m for m in msgs):
        # a message without the field (or with another length) has unknown sigmas
        sig = [
            m["sigma_px"] if len(m.get("sigma_px") or ()) == n else [None] * n
            for m, n in zip(msgs, counts.tolist(), strict=True)
        ]
        sigma = np.array(list(chain.from_iterable(sig)), dtype=np.float64).reshape(-1)
    return _track_log(t_msg, counts, frames, ids, u, v, du, dv, sigma)


def _track_log(
    t_msg: np.ndarray,
    counts: np.ndarray,
    frames: np.ndarray,
    ids: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    du: np.ndarray | None,
    dv: np.ndarray | None,
    sigma: np.ndarray | None = None,
) -> TrackLog:
    """A :class:`TrackLog` from per-message columns (``counts`` observations each), sorted by
    (frame, id) when the messages were not."""
    frame = np.repeat(frames, counts)
    t_ns = np.repeat(t_msg, counts)
    if not in_frame_order(frame, ids):
        order = np.lexsort((ids, frame))
        frame, ids, t_ns, u, v = frame[order], ids[order], t_ns[order], u[order], v[order]
        if du is not None and dv is not None:
            du, dv = du[order], dv[order]
        if sigma is not None:
            sigma = sigma[order]
    return TrackLog(
        t_ns=t_ns, frame=frame, feature_id=ids, u_px=u, v_px=v, du_pxps=du, dv_pxps=dv,
        sigma_px=sigma,
    )  # fmt: skip


_ARROW_JSON: tuple[Any, Any] | None = None


def _arrow_json() -> tuple[Any, Any]:
    """pyarrow's JSON reader with the ``vislog.FeatureTracks`` schema (built on first use)."""
    global _ARROW_JSON
    if _ARROW_JSON is None:
        import pyarrow as pa
        import pyarrow.json as pj

        floats = pa.list_(pa.float64())
        schema = pa.schema(
            [
                ("timestamp", pa.struct([("sec", pa.int64()), ("nsec", pa.int64())])),
                ("frame", pa.int64()),
                ("ids", pa.list_(pa.int64())),
                ("u_px", floats),
                ("v_px", floats),
                ("du_pxps", floats),
                ("dv_pxps", floats),
                ("sigma_px", floats),
            ]
        )
        parse = pj.ParseOptions(
            explicit_schema=schema, unexpected_field_behavior="ignore", newlines_in_values=False
        )
        _ARROW_JSON = (pj, parse)
    return _ARROW_JSON


def arrow_tracks(datas: list[bytes], log_time: list[int]) -> TrackLog | None:
    """``vislog.FeatureTracks`` payloads decoded by pyarrow's JSON reader, or ``None``.

    The fast path for the common case: one compact JSON object per message (no newline inside),
    every message with ``frame``, ``ids``, ``u_px`` and ``v_px`` of matching lengths, and image
    velocities in all messages or in none. The payloads are joined into newline-delimited JSON
    and parsed in C++ on pyarrow's thread pool, without the GIL and without a Python object per
    number (about 1.7x faster than orjson on two cores, and it overlaps with estimation). Any
    other input returns ``None``, and the caller decodes with orjson, whose result (warnings and
    errors included) is the reference: ``tests/io/test_mcap_arrow_decode.py`` checks that both
    agree.
    """
    if not datas:
        return None
    buf = b"\n".join(datas)
    pj, parse = _arrow_json()
    import pyarrow as pa
    import pyarrow.compute as pc

    # Blocks of 1-16 MiB: several per batch for the thread pool, few enough for the whole log.
    read = pj.ReadOptions(block_size=min(max(len(buf) // 8, 1 << 20), 16 << 20), use_threads=True)
    try:
        tab = pj.read_json(pa.BufferReader(buf), read_options=read, parse_options=parse)
    except (pa.ArrowException, ValueError):
        # Also where a message spans lines: the part before its first newline is not a JSON
        # object. (Empty lines are skipped, so an empty message shows in the row count.)
        return None
    if tab.num_rows != len(datas):
        return None
    cols = {name: tab.column(name).combine_chunks() for name in tab.column_names}

    def lengths(name: str) -> np.ndarray | None:
        arr = cols[name]
        if arr.null_count:
            return None
        return to_numpy(pc.list_value_length(arr)).astype(np.int64)

    def values(name: str) -> np.ndarray:
        return to_numpy(cols[name].flatten())

    frames = cols["frame"]
    counts = lengths("ids")
    ids_flat = cols["ids"].flatten()
    if frames.null_count or counts is None or ids_flat.null_count:
        return None
    for name in ("u_px", "v_px"):
        n = lengths(name)
        if n is None or not np.array_equal(n, counts):
            return None
    du = dv = None
    vel_nulls = cols["du_pxps"].null_count + cols["dv_pxps"].null_count
    if vel_nulls == 0:
        for name in ("du_pxps", "dv_pxps"):
            n = lengths(name)
            if n is None or not np.array_equal(n, counts):
                return None
        du, dv = values("du_pxps"), values("dv_pxps")
    elif vel_nulls != 2 * len(datas):  # velocities in some messages only: orjson's rules apply
        return None
    sigma = None
    sig_nulls = cols["sigma_px"].null_count
    if sig_nulls == 0:
        n = lengths("sigma_px")
        if n is None or not np.array_equal(n, counts):
            return None
        sigma = values("sigma_px")
    elif sig_nulls != len(datas):  # sigmas in some messages only: orjson's rules apply
        return None
    ts = cols["timestamp"]
    sec, nsec = ts.field("sec"), ts.field("nsec")
    if ts.null_count or sec.null_count or nsec.null_count:
        t_msg = np.asarray(log_time[: len(datas)], dtype=np.int64)
    else:
        t_msg = to_numpy(sec) * 1_000_000_000 + to_numpy(nsec)
    ids = to_numpy(ids_flat)
    return _track_log(
        t_msg, counts, to_numpy(frames), ids, values("u_px"), values("v_px"), du, dv, sigma
    )


def decode_track_payloads(
    datas: list[bytes], log_time: list[int], topic: str, warnings: list[str]
) -> TrackLog:
    """``vislog.FeatureTracks`` payloads as a :class:`TrackLog` (pyarrow, else orjson)."""
    fast = arrow_tracks(datas, log_time)
    if fast is not None:
        return fast
    with no_gc():
        msgs = json_batch(datas, topic, warnings)
        return decode_tracks_orjson(msgs, log_time)


def enu_frame(frame_id: str) -> bool:
    f = frame_id.strip().lstrip("/").lower()
    return f in _ENU_NAMES or f.endswith("_enu")


def ned_frame(frame_id: str) -> bool:
    f = frame_id.strip().lstrip("/").lower()
    return f.endswith("ned")


def to_ned(p: np.ndarray, q_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ENU world / FLU body -> NED world / FRD body (REP-103): ``R_ned_frd = M R_enu_flu F``."""
    R = matrix_from_quat_wxyz(q_wxyz)
    R_ned = R_NED_ENU @ R @ R_FRD_FLU
    return p @ R_NED_ENU.T, quat_wxyz_from_matrix(R_ned)


def decode_poses(
    msgs: list[Any], log_time: list[int], topic: str, warnings: list[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = stamp_ns(msgs, log_time)
    p = np.array(
        [[m["pose"]["position"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64
    ).reshape(-1, 3)
    q = np.array(
        [[m["pose"]["orientation"].get(k) for k in "wxyz"] for m in msgs], dtype=np.float64
    ).reshape(-1, 4)
    frame_ids = {str(m.get("frame_id", "")) for m in msgs}
    if any(enu_frame(f) for f in frame_ids):
        warnings.append(
            f"{topic}: frame_id {sorted(frame_ids)[0]!r} taken as ENU with an FLU body; "
            "converted to NED/FRD"
        )
        enu = np.array([enu_frame(str(m.get("frame_id", ""))) for m in msgs])
        p[enu], q[enu] = to_ned(p[enu], q[enu])
    return t, p, q


def decode_twists(
    msgs: list[Any], log_time: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = stamp_ns(msgs, log_time)
    lin = np.array([[m["linear"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64)
    ang = np.array([[m["angular"].get(k) for k in "xyz"] for m in msgs], dtype=np.float64)
    return t, lin.reshape(-1, 3), ang.reshape(-1, 3)


def build_trajectory(
    poses: tuple[np.ndarray, np.ndarray, np.ndarray],
    twists: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
) -> Trajectory:
    t, p, q = poses
    order = np.argsort(t, kind="stable")
    t, p, q = t[order], p[order], q[order]
    v = w = None
    if twists is not None:
        tt, lin, ang = twists
        o2 = np.argsort(tt, kind="stable")
        tt, lin, ang = tt[o2], lin[o2], ang[o2]
        v = np.full((t.size, 3), np.nan)
        w = np.full((t.size, 3), np.nan)
        if tt.size:
            k = np.clip(np.searchsorted(tt, t), 0, tt.size - 1)
            hit = tt[k] == t
            v[hit], w[hit] = lin[k[hit]], ang[k[hit]]
        if np.all(np.isnan(v)):
            v = None
        if np.all(np.isnan(w)):
            w = None
    return Trajectory(t_ns=t, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)


def decode_camera(msg: Mapping[str, Any], topic: str, warnings: list[str]) -> CameraModel | None:
    K = msg.get("K", msg.get("k"))
    D = msg.get("D", msg.get("d", []))
    try:
        K_arr = np.asarray(K, dtype=np.float64).ravel()
        if K_arr.size != 9 or K_arr[0] == 0:
            warnings.append(f"{topic}: the camera is uncalibrated (K[0] == 0); ignored")
            return None
        model = str(msg.get("distortion_model") or "")
        D_arr = np.asarray(D if D is not None else [], dtype=np.float64).ravel()
        if not model:
            model = (
                "plumb_bob"
                if D_arr.size in (4, 5)
                else ("none" if D_arr.size == 0 else "rational_polynomial")
            )
        return CameraModel(
            K=K_arr.reshape(3, 3),
            D=D_arr,
            model=model,
            width=int(msg.get("width", 0) or 0),
            height=int(msg.get("height", 0) or 0),
        )
    except (TypeError, ValueError) as err:
        warnings.append(f"{topic}: unusable camera calibration ({err}); ignored")
        return None


def decode_reference(msg: Mapping[str, Any], topic: str, warnings: list[str]) -> Reference | None:
    try:
        R_w_c0 = (
            np.asarray(msg["R_w_c0"], dtype=np.float64).reshape(3, 3)
            if msg.get("R_w_c0") is not None
            else (matrix_from_quat_wxyz(msg["q_w_c0"]) if msg.get("q_w_c0") is not None else None)
        )
        R_b_c = (
            np.asarray(msg["R_b_c"], dtype=np.float64).reshape(3, 3)
            if msg.get("R_b_c") is not None
            else (matrix_from_quat_wxyz(msg["q_b_c"]) if msg.get("q_b_c") is not None else None)
        )
        kwargs: dict[str, Any] = {}
        if R_b_c is not None:
            kwargs["R_b_c"] = R_b_c
        if msg.get("p_b_c_m") is not None:
            kwargs["p_b_c"] = msg["p_b_c_m"]
        if msg.get("normal_c0") is not None:
            kwargs["normal_c0"] = msg["normal_c0"]
        return Reference(
            distance_m=float(msg["distance_m"]),
            feature_ids=np.asarray(msg.get("ids", []), dtype=np.int64),
            uv_px=np.column_stack(
                [float_array(msg.get("u_px", [])), float_array(msg.get("v_px", []))]
            ),
            R_w_c0=R_w_c0,
            p_w_c0=msg.get("p_w_c0_m"),
            **kwargs,
        )
    except (KeyError, TypeError, ValueError) as err:
        warnings.append(f"{topic}: unusable reference message ({err}); ignored")
        return None
