"""The error of a front end's tracks against the true projection of their reference features
(shared by ``bench_video.py`` and ``bench_recording.py --accuracy``)."""

from __future__ import annotations

from typing import Any

import numpy as np


def track_errors_px(
    tracks: Any, reference: Any, cam: Any, p_w_c: np.ndarray, R_w_c: np.ndarray
) -> np.ndarray:
    """``(n,)`` px: each observation of a known feature against the projection, at its frame's
    true camera pose ``p_w_c[f]``, ``R_w_c[f]``, of the pad point (on ``z_w = 0``) that the
    reference camera sees at the feature's reference pixel."""
    from vislog.sim.camera_sim import project_points

    assert reference.p_w_c0 is not None and reference.R_w_c0 is not None
    sel = tracks.feature_id >= 0
    idx = np.searchsorted(reference.feature_ids, tracks.feature_id[sel])
    xy = cam.normalized_from_pixel(reference.uv_px[idx])
    rays = np.column_stack([xy, np.ones(len(xy))]) @ reference.R_w_c0.T
    pts = reference.p_w_c0 + (-reference.p_w_c0[2] / rays[:, 2])[:, None] * rays
    fr = tracks.frame[sel]
    truth = np.empty((fr.size, 2))
    for f in np.unique(fr):
        m = fr == f
        truth[m], _ = project_points(cam, pts[m], p_w_c[f], R_w_c[f])
    return np.linalg.norm(np.column_stack([tracks.u_px[sel], tracks.v_px[sel]]) - truth, axis=1)
