"""Synthetic logs for the I/O tests (seeded; independent of the estimators)."""

from __future__ import annotations

import numpy as np

from vislog.data import Reference, TrackLog, Trajectory
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3, quat_wxyz_from_matrix


def make_tracks(
    rng: np.random.Generator, n_frames: int, n_feat: int, *, velocities: bool = True
) -> TrackLog:
    """Tracks with random visibility (some frames lose features), ns time stamps."""
    frames, fids = [], []
    for f in range(n_frames):
        keep = np.flatnonzero(rng.random(n_feat) > 0.2)
        frames.append(np.full(keep.size, f))
        fids.append(keep)
    frame = np.concatenate(frames)
    fid = np.concatenate(fids)
    t_frame = 1_000_000_000 + np.cumsum(rng.integers(30_000_000, 36_000_000, n_frames))
    k = frame.size
    u = rng.uniform(0, 640, k)
    v = rng.uniform(0, 480, k)
    u[rng.random(k) < 0.02] = np.nan
    du = rng.normal(0, 50, k) if velocities else None
    dv = rng.normal(0, 50, k) if velocities else None
    return TrackLog(
        t_ns=t_frame[frame], frame=frame, feature_id=fid, u_px=u, v_px=v, du_pxps=du, dv_pxps=dv
    )


def make_trajectory(rng: np.random.Generator, t_ns: np.ndarray, *, vel: bool = True) -> Trajectory:
    n = t_ns.size
    R = exp_so3(rng.normal(0, 0.5, (n, 3)))
    return Trajectory(
        t_ns=t_ns,
        p_w_b=rng.normal(0, 2, (n, 3)),
        q_w_b=quat_wxyz_from_matrix(R),
        v_b=rng.normal(0, 1, (n, 3)) if vel else None,
        omega_b=rng.normal(0, 1, (n, 3)) if vel else None,
    )


def make_camera() -> CameraModel:
    K = np.array([[512.25, 0.0, 321.5], [0.0, 511.75, 239.25], [0.0, 0.0, 1.0]])
    return CameraModel(
        K=K, D=[-0.12, 0.034, 0.0011, -0.0007, 0.002], model="plumb_bob", width=640, height=480
    )


def make_reference(rng: np.random.Generator, n_feat: int) -> Reference:
    R_w_c0 = exp_so3(rng.normal(0, 0.1, 3)) @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    return Reference(
        distance_m=2.25,
        normal_c0=np.array([0.0, 0.0, 1.0]),
        feature_ids=np.arange(n_feat),
        uv_px=rng.uniform(50, 400, (n_feat, 2)),
        R_w_c0=R_w_c0,
        p_w_c0=np.array([0.1, -0.2, -2.25]),
    )
