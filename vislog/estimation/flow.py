"""Image velocities from feature tracks, for logs whose tracker measured no optical flow.

Each feature's track is differentiated along time with the second-order finite difference for
non-uniform steps: where the feature is also seen in the previous and the next frame (frame
indices ``k-1`` and ``k+1``), with steps ``h- = t_k - t_{k-1}`` and ``h+ = t_{k+1} - t_k``,

.. math:: \\dot u_k \\approx \\frac{h_-^2 (u_{k+1} - u_k) + h_+^2 (u_k - u_{k-1})}
                                    {h_- h_+ (h_- + h_+)}

(exact for quadratics; the plain central difference when ``h- = h+``). At the two ends of a
track the one-sided first-order difference is used; a feature seen in a single frame gets NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def velocities_from_tracks(
    t_ns: IntArray, frame: IntArray, feature_id: IntArray, u_px: FloatArray, v_px: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per-observation image velocities (px/s) from the tracks themselves.

    Parameters
    ----------
    t_ns, frame, feature_id : (K,) int64
        Observation time (ns), frame index and feature id.
    u_px, v_px : (K,) float64
        Pixel coordinates.

    Returns
    -------
    du_pxps, dv_pxps : (K,) float64
        In the input order; NaN where the feature has no neighbour in an adjacent frame.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    fr = np.asarray(frame, dtype=np.int64)
    fid = np.asarray(feature_id, dtype=np.int64)
    uv = np.stack([np.asarray(u_px, dtype=np.float64), np.asarray(v_px, dtype=np.float64)], 1)
    K = t.shape[0]
    out = np.full((K, 2), np.nan)
    if K == 0:
        return out[:, 0], out[:, 1]
    order = np.lexsort((fr, fid))
    f_s, id_s, t_o = fr[order], fid[order], t[order]
    uv_s = uv[order]
    prev_ok = np.zeros(K, dtype=bool)
    next_ok = np.zeros(K, dtype=bool)
    same_prev = (id_s[1:] == id_s[:-1]) & (f_s[1:] == f_s[:-1] + 1)
    prev_ok[1:] = same_prev
    next_ok[:-1] = same_prev
    hm = np.full(K, np.nan)
    hp = np.full(K, np.nan)
    # Steps from the integer stamps: exact, and the same for any time origin (epoch stamps
    # near 1.7e18 ns would lose 0.2 us to float64 seconds before the subtraction).
    step_s = (t_o[1:] - t_o[:-1]) * 1e-9
    hm[1:] = step_s
    hp[:-1] = step_s
    dprev = np.full((K, 2), np.nan)
    dnext = np.full((K, 2), np.nan)
    dprev[1:] = uv_s[1:] - uv_s[:-1]
    dnext[:-1] = uv_s[1:] - uv_s[:-1]
    both = prev_ok & next_ok & (hm > 0) & (hp > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        central = (hm[:, None] ** 2 * dnext + hp[:, None] ** 2 * dprev) / (
            (hm * hp * (hm + hp))[:, None]
        )
        fwd = dnext / hp[:, None]
        bwd = dprev / hm[:, None]
    res = np.full((K, 2), np.nan)
    only_next = next_ok & ~prev_ok & (hp > 0)
    only_prev = prev_ok & ~next_ok & (hm > 0)
    res[both] = central[both]
    res[only_next] = fwd[only_next]
    res[only_prev] = bwd[only_prev]
    out[order] = res
    return out[:, 0], out[:, 1]
