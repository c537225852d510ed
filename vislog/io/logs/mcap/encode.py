"""Encoding vislog's values as the JSON payloads of its MCAP messages (``docs/log-format.md``).

The inverse of :mod:`vislog.io.logs.mcap.decode`: one ``bytes`` payload per message, written with
``orjson`` (NaN and inf as JSON ``null``), Foxglove quaternions in ``(x, y, z, w)`` order.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import orjson

from vislog.data import Reference, TrackLog, Trajectory
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import quat_wxyz_from_matrix
from vislog.io.logs.mcap import schemas as S


def stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def tracks_payloads(tracks: TrackLog) -> tuple[np.ndarray, list[bytes]]:
    order = np.lexsort((tracks.feature_id, tracks.frame))
    frame = tracks.frame[order]
    n = frame.shape[0]
    if n == 0:
        return np.zeros(0, np.int64), []
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    ends = np.r_[starts[1:], n]
    t_frame = tracks.t_ns[order][starts]
    ids = tracks.feature_id[order].tolist()
    cols = {"u_px": tracks.u_px[order], "v_px": tracks.v_px[order]}
    if tracks.du_pxps is not None and tracks.dv_pxps is not None:
        cols["du_pxps"] = tracks.du_pxps[order]
        cols["dv_pxps"] = tracks.dv_pxps[order]
    if tracks.sigma_px is not None:
        cols["sigma_px"] = tracks.sigma_px[order]
    # Python lists slice and serialise faster than numpy views; orjson writes NaN as null
    # (inf is made NaN first).
    lists = [(k, np.where(np.isfinite(v), v, np.nan).tolist()) for k, v in cols.items()]
    frames = frame[starts].tolist()
    times = t_frame.tolist()
    dumps = orjson.dumps
    out = []
    for j, (a, b) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        msg: dict[str, Any] = {"timestamp": stamp(times[j]), "frame": frames[j], "ids": ids[a:b]}
        for k, v in lists:
            msg[k] = v[a:b]
        out.append(dumps(msg))
    return t_frame, out


def _finite_rows(a: np.ndarray) -> list[list[float]]:
    """Rows as Python lists with inf made NaN (orjson writes NaN as null)."""
    return np.where(np.isfinite(a), a, np.nan).tolist()


def _sec_nsec(t_ns: np.ndarray) -> tuple[list[int], list[int]]:
    t = np.asarray(t_ns, dtype=np.int64)
    return (t // 1_000_000_000).tolist(), (t % 1_000_000_000).tolist()


def pose_payloads(traj: Trajectory) -> list[bytes]:
    rows = _finite_rows(np.column_stack([traj.p_w_b, traj.q_w_b]))  # x y z qw qx qy qz
    secs, nsecs = _sec_nsec(traj.t_ns)
    frame_id = S.FRAME_PAD
    dumps = orjson.dumps
    return [
        dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": frame_id,
                "pose": {
                    "position": {"x": r[0], "y": r[1], "z": r[2]},
                    # Foxglove's order is x, y, z, w.
                    "orientation": {"x": r[4], "y": r[5], "z": r[6], "w": r[3]},
                },
            }
        )
        for sec, nsec, r in zip(secs, nsecs, rows, strict=True)
    ]


def twist_payloads(traj: Trajectory) -> list[bytes]:
    n = len(traj)
    v = traj.v_b if traj.v_b is not None else np.full((n, 3), np.nan)
    w = traj.omega_b if traj.omega_b is not None else np.full((n, 3), np.nan)
    rows = _finite_rows(np.column_stack([v, w]))
    secs, nsecs = _sec_nsec(traj.t_ns)
    frame_id = S.FRAME_BODY
    dumps = orjson.dumps
    return [
        dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": frame_id,
                "linear": {"x": r[0], "y": r[1], "z": r[2]},
                "angular": {"x": r[3], "y": r[4], "z": r[5]},
            }
        )
        for sec, nsec, r in zip(secs, nsecs, rows, strict=True)
    ]


def frame_transform_payloads(
    traj: Trajectory, R_b_c: np.ndarray | None, p_b_c: np.ndarray | None
) -> tuple[np.ndarray, list[bytes]]:
    """``foxglove.FrameTransforms`` at each time with a finite pose: ``pad_ned -> body_frd``
    (the pose ``p_w_b``, ``q_w_b``) and, with a mount, ``body_frd -> camera_optical``
    (``p_b_c``, ``R_b_c``). Returns the times (ns) and the payloads."""
    from vislog.geometry.so3 import quat_wxyz_from_matrix

    pose = np.column_stack([traj.p_w_b, traj.q_w_b])
    ok = np.all(np.isfinite(pose), axis=1)
    t_ns = np.asarray(traj.t_ns, dtype=np.int64)[ok]
    rows = pose[ok].tolist()
    secs, nsecs = _sec_nsec(t_ns)
    cam: dict[str, Any] | None = None
    if R_b_c is not None:
        qc = quat_wxyz_from_matrix(np.asarray(R_b_c, dtype=np.float64)).tolist()
        pc = np.zeros(3) if p_b_c is None else np.asarray(p_b_c, dtype=np.float64)
        cam = {
            "parent_frame_id": S.FRAME_BODY,
            "child_frame_id": S.FRAME_CAMERA,
            "translation": {"x": float(pc[0]), "y": float(pc[1]), "z": float(pc[2])},
            "rotation": {"x": qc[1], "y": qc[2], "z": qc[3], "w": qc[0]},
        }
    payloads = []
    for sec, nsec, r in zip(secs, nsecs, rows, strict=True):
        ts = {"sec": sec, "nsec": nsec}
        tfs: list[dict[str, Any]] = [
            {
                "timestamp": ts,
                "parent_frame_id": S.FRAME_PAD,
                "child_frame_id": S.FRAME_BODY,
                "translation": {"x": r[0], "y": r[1], "z": r[2]},
                "rotation": {"x": r[4], "y": r[5], "z": r[6], "w": r[3]},
            }
        ]
        if cam is not None:
            tfs.append({"timestamp": ts, **cam})
        payloads.append(orjson.dumps({"transforms": tfs}))
    return t_ns, payloads


def camera_payload(camera: CameraModel, t_ns: int) -> bytes:
    model = {"none": "plumb_bob", "equidistant": "kannala_brandt"}.get(camera.model, camera.model)
    D = camera.D if camera.model != "none" else np.zeros(5)
    P = np.zeros((3, 4))
    P[:, :3] = camera.K
    return orjson.dumps(
        {
            "timestamp": stamp(t_ns),
            "frame_id": "camera_optical",
            "width": int(camera.width),
            "height": int(camera.height),
            "distortion_model": model,
            "D": D.tolist(),
            "K": camera.K.ravel().tolist(),
            "R": np.eye(3).ravel().tolist(),
            "P": P.ravel().tolist(),
        }
    )


def reference_payload(ref: Reference, t_ns: int, image_name: str | None) -> bytes:
    assert ref.R_w_c0 is not None and ref.p_w_c0 is not None
    return orjson.dumps(
        {
            "timestamp": stamp(t_ns),
            "distance_m": float(ref.distance_m),
            "normal_c0": ref.normal_c0.tolist(),
            "ids": ref.feature_ids.tolist(),
            "u_px": ref.uv_px[:, 0].tolist(),
            "v_px": ref.uv_px[:, 1].tolist(),
            "p_w_c0_m": ref.p_w_c0.tolist(),
            "q_w_c0": quat_wxyz_from_matrix(ref.R_w_c0).tolist(),
            "R_w_c0": ref.R_w_c0.ravel().tolist(),
            "q_b_c": quat_wxyz_from_matrix(ref.R_b_c).tolist(),
            "R_b_c": ref.R_b_c.ravel().tolist(),
            "p_b_c_m": ref.p_b_c.tolist(),
            "image_name": image_name,
        }
    )


def frame_times(
    frames: np.ndarray, tracks: TrackLog | None, estimates: Trajectory | None
) -> np.ndarray:
    """Time stamps (ns) of per-frame status rows.

    Frames that have observations take the tracks' time; if some have none, the estimates'
    times are used when they match the rows 1:1, else the missing frames' times are
    interpolated (extrapolated linearly at the ends) from the tracks' frame -> time map.
    """
    if tracks is not None and tracks.n_observations:
        uf, idx = np.unique(tracks.frame, return_index=True)
        tf = tracks.t_ns[idx]
        pos = np.clip(np.searchsorted(uf, frames), 0, uf.size - 1)
        hit = uf[pos] == frames
        if np.all(hit):
            return np.asarray(tf[pos], dtype=np.int64)
        if estimates is not None and len(estimates) == frames.shape[0]:
            return estimates.t_ns
        out = np.asarray(tf[pos], dtype=np.int64).copy()
        miss = ~hit
        if uf.size == 1:
            raise ValueError("estimate_status has frames without tracks and no time base for them")
        fx, tx = uf.astype(np.float64), tf.astype(np.float64)
        t_miss = np.interp(frames[miss], fx, tx)
        lo, hi = frames[miss] < fx[0], frames[miss] > fx[-1]
        t_miss[lo] = tx[0] + (frames[miss][lo] - fx[0]) * (tx[1] - tx[0]) / (fx[1] - fx[0])
        t_miss[hi] = tx[-1] + (frames[miss][hi] - fx[-1]) * (tx[-1] - tx[-2]) / (fx[-1] - fx[-2])
        out[miss] = np.rint(t_miss).astype(np.int64)
        return out
    if estimates is not None and len(estimates) == frames.shape[0]:
        return estimates.t_ns
    raise ValueError(
        "estimate_status needs tracks (its frames' times) or estimates that match it 1:1"
    )


def status_payloads(
    t_ns: np.ndarray, frames: np.ndarray, pose_status: Any, velocity_status: Any
) -> list[bytes]:
    """``vislog.EstimateStatus`` payloads, one per frame."""
    ps = [str(s) for s in pose_status]
    vs = [str(s) for s in velocity_status]
    return [
        orjson.dumps({"timestamp": stamp(t), "frame": f, "pose_status": p, "velocity_status": v})
        for t, f, p, v in zip(t_ns.tolist(), frames.tolist(), ps, vs, strict=True)
    ]


CONTROL_KEYS = ("T_M_N", "T_T_N", "a1s_rad", "b1s_rad")


def controls_payloads(t_ns: np.ndarray, controls: Any) -> list[bytes]:
    """``vislog.HelicopterControls`` payloads (NaN as null), one per time stamp."""
    tm, tt, a1, b1 = (
        [
            v if math.isfinite(v) else None
            for v in np.asarray(controls[k], dtype=np.float64).tolist()
        ]
        for k in CONTROL_KEYS
    )
    secs, nsecs = _sec_nsec(t_ns)
    dumps = orjson.dumps
    # The keys of CONTROL_KEYS, in its order, written out (this runs at the control rate).
    return [
        dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "T_M_N": m,
                "T_T_N": t,
                "a1s_rad": a,
                "b1s_rad": b,
            }
        )
        for sec, nsec, m, t, a, b in zip(secs, nsecs, tm, tt, a1, b1, strict=True)
    ]


def deck_pose_payloads(t_ns: np.ndarray, p_m: np.ndarray, q_wxyz: np.ndarray) -> list[bytes]:
    """``foxglove.PoseInFrame`` messages of the deck pose (``/vislog/deck/pose``, frame ``ned``).

    ``t_ns`` (N,), ``p_m`` (N, 3) pad centre in NED, ``q_wxyz`` (N, 4) deck-to-NED rotation.
    """
    rows = _finite_rows(np.column_stack([p_m, q_wxyz]))
    secs, nsecs = _sec_nsec(t_ns)
    return [
        orjson.dumps(
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": S.FRAME_NED,
                "pose": {
                    "position": {"x": r[0], "y": r[1], "z": r[2]},
                    "orientation": {"x": r[4], "y": r[5], "z": r[6], "w": r[3]},
                },
            }
        )
        for sec, nsec, r in zip(secs, nsecs, rows, strict=True)
    ]
