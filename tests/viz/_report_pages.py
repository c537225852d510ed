"""Estimate and truth tables written for the HTML report tests, and a reader of a page's figures.

The truth is a descent at 100 Hz with a closed-form path; the estimates are every fourth truth
sample plus seeded Gaussian noise of known 1σ (written in the ``*_std_*`` columns), with a few
failed frames (``too_few_points``, NaN numbers) and optionally a one-frame position spike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from _plotly_pages import page_figures

from vislog.geometry.so3 import matrix_from_euler_zyx, quat_wxyz_from_matrix

__all__ = [
    "FAILED",
    "TRACK_PX",
    "frame_gray",
    "page_figures",
    "write_case",
    "write_video_and_tracks",
]

SIGMA_P_M = 0.05
SIGMA_V_MPS = 0.1
FAILED = (5, 40, 41)


def write_case(
    tmp: Path,
    *,
    n_est: int = 200,
    seed: int = 0,
    name: str = "est",
    spike: tuple[int, float] | None = None,
    all_failed: bool = False,
    t_shift_s: float = 0.0,
    raw_offset_m: float | None = None,
) -> tuple[Path, Path]:
    """``tmp/truth.csv`` and ``tmp/<name>.csv``; returns their paths.

    ``spike = (k, dx_m)`` adds ``dx_m`` to the north position of estimate frame ``k``;
    ``t_shift_s`` is added to the estimate stamps (a late clock); ``raw_offset_m`` adds the
    ``raw_*`` pose columns of a smoothed table: the positions plus that offset.
    """
    rng = np.random.default_rng(seed)
    n_truth = 4 * n_est
    t = np.round(np.arange(n_truth) * 0.01, 10)
    T = t[-1] + 0.01
    p = np.column_stack([2 * np.exp(-3 * t / T), np.exp(-3 * t / T), -(5.0 - 4.8 * t / T)])
    yaw = 0.4 * np.exp(-t / T)
    q = quat_wxyz_from_matrix(matrix_from_euler_zyx(0.02 * np.sin(t), 0 * t, yaw))
    v = np.column_stack([0.3 * np.cos(t), 0 * t, 0.6 + 0 * t])
    w = np.column_stack([0 * t, 0 * t, 0.1 * np.sin(t)])
    truth = tmp / "truth.csv"
    cols = ["t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"]
    cols += ["vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps"]
    if not truth.exists():
        pd.DataFrame(np.column_stack([t, p, q, v, w]), columns=cols).to_csv(truth, index=False)
    k = np.arange(0, n_truth, 4)
    pe = p[k] + rng.normal(scale=SIGMA_P_M, size=(n_est, 3))
    ve = v[k] + rng.normal(scale=SIGMA_V_MPS, size=(n_est, 3))
    qe = q[k].copy()
    fail = np.zeros(n_est, dtype=bool)
    fail[list(FAILED)] = True
    if all_failed:
        fail[:] = True
    if spike is not None:
        pe[spike[0], 0] += spike[1]
    we = w[k].copy()
    for arr in (pe, qe, ve, we):
        arr[fail] = np.nan
    est: dict[str, Any] = {
        "t_s": t[k] + t_shift_s, "frame": np.arange(n_est), "n_features": np.full(n_est, 16),
        "pose_status": np.where(fail, "too_few_points", "ok"),
        "velocity_status": np.where(fail, "too_few_points", "ok"),
        "x_m": pe[:, 0], "y_m": pe[:, 1], "z_m": pe[:, 2],
        "qw": qe[:, 0], "qx": qe[:, 1], "qy": qe[:, 2], "qz": qe[:, 3],
        "vx_mps": ve[:, 0], "vy_mps": ve[:, 1], "vz_mps": ve[:, 2],
        "wx_radps": we[:, 0], "wy_radps": we[:, 1], "wz_radps": we[:, 2],
    }  # fmt: skip
    for c in ("x_std_m", "y_std_m", "z_std_m"):
        est[c] = np.where(fail, np.nan, SIGMA_P_M)
    for c in ("vx_std_mps", "vy_std_mps", "vz_std_mps"):
        est[c] = np.where(fail, np.nan, SIGMA_V_MPS)
    if raw_offset_m is not None:
        for c in ("x_m", "y_m", "z_m"):
            est["raw_" + c] = est[c] + raw_offset_m
        for c in ("qw", "qx", "qy", "qz"):
            est["raw_" + c] = est[c]
    path = tmp / f"{name}.csv"
    pd.DataFrame(est).to_csv(path, index=False)
    return truth, path


#: The tracks of :func:`write_video_and_tracks`: feature id -> pixel (column, row), every frame.
TRACK_PX = {7: (40.0, 30.0), 8: (120.0, 30.0), 9: (40.0, 90.0), 10: (120.0, 90.0)}


def frame_gray(k: int) -> int:
    """The uniform gray level of video frame ``k``: distinct per frame, away from 0 and 255."""
    return 30 + (k * 7) % 190


def write_video_and_tracks(tmp: Path, n_frames: int = 200) -> tuple[Path, Path]:
    """``tmp/video.avi`` (MJPG, 160x120, frame ``k`` uniformly :func:`frame_gray` ``(k)``),
    written by OpenCV's VideoWriter, and ``tmp/tracks.csv`` (every frame: the features of
    :data:`TRACK_PX`) written by pandas; returns both paths."""
    import cv2

    video = tmp / "video.avi"
    wr = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (160, 120))
    for k in range(n_frames):
        wr.write(np.full((120, 160, 3), frame_gray(k), dtype=np.uint8))
    wr.release()
    rows = [(0.04 * k, k, fid, u, v) for k in range(n_frames) for fid, (u, v) in TRACK_PX.items()]
    tracks = tmp / "tracks.csv"
    pd.DataFrame(rows, columns=["t_s", "frame", "feature_id", "u_px", "v_px"]).to_csv(
        tracks, index=False
    )
    return video, tracks
