"""Rolling-shutter correction of the observations: each corner moved to its frame's time.

A rolling-shutter camera reads row ``v`` at ``t_v = t_0 + v tau`` (``tau`` the line delay,
s per row; Kalibr's ``RollingShutter::temporalOffset(k) = lineDelay * k[1]``), while a frame's
time stamp ``t_0`` is that of row 0. A point observed at ``(u, v)`` with image velocity
``(du, dv)`` (px/s; the tracks' finite differences) was, to first order, at

    u_0 = u - v tau du,    v_0 = v - v tau dv

at ``t_0`` (the correction VINS-Mono applies with its ``rolling_shutter_tr``, there about
mid-frame). The row used is the observed one, so no fixed-point pass is needed. The measured
image velocity of a point that drifts across rows is stretched by the readout, ``dv_meas =
dv (1 + dv tau)`` to first order (the same for ``du``); it is divided back. A point without a
finite image velocity (a track seen in one frame only) is left as observed.

The estimators call :func:`rolling_shutter_corrected` on every stack of frames with its
camera's ``line_delay_s`` (:func:`vislog.estimation.pipeline.estimate_stack`), before the linear
pose and its refinement, so the poses and velocities are those of row 0's time.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vislog.estimation.stacking import FrameStack

__all__ = ["rolling_shutter_corrected"]


def rolling_shutter_corrected(stack: FrameStack, line_delay_s: float) -> FrameStack:
    """``stack`` with pixels and image velocities moved to row 0's time (module docstring).

    Parameters
    ----------
    stack : FrameStack
        Pixels ``uv_px (F, N, 2)`` (measured, distorted: their row is the sensor row) and image
        velocities ``duv_pxps (F, N, 2)``.
    line_delay_s : float
        Seconds per row.

    Returns
    -------
    FrameStack
        The same frames and masks with corrected ``uv_px`` and ``duv_pxps``; ``stack`` itself
        when ``line_delay_s`` is 0 (a global shutter).
    """
    if not line_delay_s:
        return stack
    uv = stack.uv_px
    duv = stack.duv_pxps
    stretch = 1.0 + duv[..., 1:2] * line_delay_s  # (F, N, 1): readout stretch of the flow
    duv0 = duv / stretch
    dt = uv[..., 1:2] * line_delay_s  # (F, N, 1) s after row 0
    finite = np.isfinite(duv0[..., 0:1] + duv0[..., 1:2])
    uv0 = np.where(finite, uv - dt * np.where(finite, duv0, 0.0), uv)
    return dataclasses.replace(stack, uv_px=uv0, duv_pxps=np.where(finite, duv0, duv))
