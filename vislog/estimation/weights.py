"""Per-corner weights of the refinement from the front ends' pixel standard deviations.

A track log may carry each observation's pixel standard deviation ``sigma_px`` (px, per image
axis; :attr:`vislog.data.TrackLog.sigma_px`, ``docs/video.md`` for how the front ends estimate
it). The refinement (:func:`~vislog.estimation.refine.refine_pose`) then divides each residual
by its sigma, i.e. weights its square by ``1 / sigma²``: the cost becomes a χ² (unitless) and
the Gauss-Newton information ``J^T W J`` the inverse of the pose covariance directly, with no
noise level estimated from the residuals.

The rule for a frame, with ``known`` the valid points whose sigma is finite and positive:

- no known point: the frame is refined as without sigmas (weight 1 per point, residuals in px;
  the covariance scaled by ``noise_px²`` or by the residuals' variance): the same numbers as a
  log without the column;
- some known points: those keep their sigma; the other valid points get ``noise_px`` if it is
  given, else the median of the frame's known sigmas. The frame is *whitened*.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["effective_sigma"]


def effective_sigma(
    sigma_px: FloatArray | None, mask: BoolArray, noise_px: float | None = None
) -> tuple[FloatArray, BoolArray] | None:
    """Each point's sigma as the refinement uses it (module docstring), or None.

    Parameters
    ----------
    sigma_px : (F, N) or None
        Pixel standard deviations, px (NaN where unknown).
    mask : (F, N) bool
        The valid points.
    noise_px : float, optional
        The sigma of a valid point without one, in a frame with some (px); default the median
        of the frame's known sigmas.

    Returns
    -------
    (sigma, whitened) or None
        ``sigma (F, N)``: finite and positive everywhere (1.0 in frames without any known
        sigma and outside ``mask``); ``whitened (F,)``: the frames with a known sigma. None
        when no frame has one (``sigma_px`` None, or no finite positive entry on ``mask``):
        the caller then runs the unweighted path unchanged.
    """
    if sigma_px is None:
        return None
    s = np.asarray(sigma_px, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        known = mask & np.isfinite(s) & (s > 0)
    whitened: BoolArray = np.asarray(known.any(axis=1))
    if not whitened.any():
        return None
    if noise_px is not None:
        fill = np.full(s.shape[0], float(noise_px))
    else:
        fill = np.ones(s.shape[0])
        rows = np.flatnonzero(whitened)
        fill[rows] = np.nanmedian(np.where(known[rows], s[rows], np.nan), axis=1)
    out = np.where(known, s, fill[:, None])
    out = np.where(mask & whitened[:, None], out, 1.0).astype(np.float64)
    return out, whitened
