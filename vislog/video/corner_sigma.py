r"""Per-corner pixel uncertainty: the first-order covariance of ``cornerSubPix``'s estimate.

A corner refined by ``cv2.cornerSubPix`` is the point ``q`` with
``Σ_i w_i g_i g_i^T (q - p_i) = 0`` over the window's pixels ``p_i`` (gradients ``g_i``, DN/px;
OpenCV's weights ``w_i = exp(-(dx/h)² - (dy/h)²)`` of the offsets from the window's centre,
``h`` its half-side). The image noise enters through the gradients: with white noise of
standard deviation ``σ_n`` (DN), a central-difference gradient component has variance
``σ_n² / 2``, and to first order (at the true corner ``g_i^T (q - p_i) = 0`` on the edges) the
corner's covariance is the sandwich

.. math:: \Sigma_q = \tfrac{\sigma_n^2}{2} N^{-1} M N^{-1}, \quad
   N = \sum_i w_i g_i g_i^T, \quad M = \sum_i w_i^2 \lVert p_i - q \rVert^2 g_i g_i^T

(px²; Förstner's corner covariance for this estimator). The scalar the tracks carry,
``sigma_px``, is its RMS per image axis, ``sqrt(trace(Σ_q) / 2)`` px (the refinement's weights
are isotropic per corner). The same expression serves the corners of AprilTag's edge fit and
of KLT, over the window their marker's corners are refined in.

**Noise** (:func:`image_noise_sigma`): Immerkær's operator (a difference of two Laplacians,
``[[1, -2, 1], [-2, 4, -2], [1, -2, 1]]``, which cancels any image that is linear over 3 × 3
pixels and gives ``6 σ_n`` of white noise), with the median of its magnitude instead of the
mean so that the pad's edges do not count (``σ_n = median|L| / (6 · 0.6745)``, the MAD of a
Gaussian), on every fifth pixel of every fifth row (12,000 pixels of a 640 × 480 frame). It is
floored at the 8-bit quantization noise, ``sqrt(1/12)`` DN.

**Gradients** (:func:`corner_sigma_px`): central differences ``(I[x+1] - I[x-1]) / 2`` at every
pixel of the ``(2h + 1)²`` window centred on the corner's nearest pixel.

**Assumptions**: the noise is white and the same over the frame (shot noise's dependence on the
grey level is ignored; saturated pixels have less noise; a JPEG's blocks are not white); the
corner's error is noise-driven (the blurred corner's fixed offset, the lens model's error and a
wrong decode are not in it); first order. ``tests/video/test_corner_sigma.py`` compares it with
the scatter of refined corners of rendered markers over noise draws (``docs/video.md``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["QUANTIZATION_SIGMA", "corner_sigma_px", "image_noise_sigma"]

#: Standard deviation of 8-bit rounding, DN: the floor of :func:`image_noise_sigma`.
QUANTIZATION_SIGMA = math.sqrt(1.0 / 12.0)
#: MAD of a unit Gaussian (its median absolute value).
_MAD_GAUSS = 0.6744897501960817


def image_noise_sigma(gray: NDArray[np.uint8], step: int = 5) -> float:
    """Standard deviation of the image noise, DN (module docstring, "Noise").

    ``gray (H, W)`` 8-bit; ``step``: the stride over rows and columns of the pixels used.
    """
    g = np.asarray(gray)
    if g.ndim != 2 or g.shape[0] < 3 or g.shape[1] < 3:
        return QUANTIZATION_SIGMA

    def at(r0: int, c0: int) -> NDArray[np.int32]:  # the pixels at offset (r0, c0), as int32
        return np.asarray(g[r0 : g.shape[0] - 2 + r0 : step, c0 : g.shape[1] - 2 + c0 : step],
                          dtype=np.int32)  # fmt: skip

    lap = 4 * at(1, 1) - 2 * (at(0, 1) + at(2, 1) + at(1, 0) + at(1, 2))
    lap += at(0, 0) + at(0, 2) + at(2, 0) + at(2, 2)
    a = np.abs(lap).ravel()
    med = float(np.partition(a, a.size // 2)[a.size // 2]) if a.size else 0.0
    return max(med / (6.0 * _MAD_GAUSS), QUANTIZATION_SIGMA)


def corner_sigma_px(
    gray: NDArray[np.uint8],
    uv_px: FloatArray,
    half_px: IntArray | int,
    noise_sigma: float | None = None,
) -> FloatArray:
    """Förstner standard deviation of each corner, px (module docstring).

    Parameters
    ----------
    gray : (H, W) uint8
        The frame the corners were refined on.
    uv_px : (n, 2)
        Corner pixels ``(u, v)`` (column, row; OpenCV's pixel centres).
    half_px : (n,) int or int
        Half-side of each corner's window, px (the refinement's ``winSize``).
    noise_sigma : float, optional
        The frame's noise, DN; default :func:`image_noise_sigma` of ``gray``.

    Returns
    -------
    (n,)
        ``sqrt(trace(σ_n² N^{-1}) / 2)`` px; NaN for a corner whose window leaves the image, a
        non-finite corner, or a structure tensor without two independent directions.
    """
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    n = uv.shape[0]
    out = np.full(n, np.nan)
    if n == 0:
        return out
    sn = image_noise_sigma(gray) if noise_sigma is None else float(noise_sigma)
    half = np.broadcast_to(np.asarray(half_px, dtype=np.int64), (n,))
    g = np.asarray(gray)
    H, W = g.shape[:2]
    finite: NDArray[np.bool_] = np.asarray(np.isfinite(uv).all(axis=1))
    c = np.where(finite[:, None], np.rint(uv), 0.0).astype(np.int64)
    # every corner on the largest window, its own window's weights (0 outside it): one pass
    inside = finite & (c[:, 0] - half >= 1) & (c[:, 0] + half <= W - 2) & (c[:, 1] - half >= 1)
    inside &= (c[:, 1] + half <= H - 2) & (half >= 1)
    k = np.flatnonzero(inside)
    if k.size == 0:
        return out
    hk = half[k].astype(np.float64)
    hmax = int(half[k].max())
    off = np.arange(-hmax, hmax + 1)
    ext = np.arange(-hmax - 1, hmax + 2)  # the window and a pixel around it
    r_idx = np.clip(c[k, 1][:, None] + ext[None, :], 0, H - 1)  # (m, w + 2)
    c_idx = np.clip(c[k, 0][:, None] + ext[None, :], 0, W - 1)
    patch = g[r_idx[:, :, None], c_idx[:, None, :]].astype(np.float64)
    gx = 0.5 * (patch[:, 1:-1, 2:] - patch[:, 1:-1, :-2])  # (m, w, w)
    gy = 0.5 * (patch[:, 2:, 1:-1] - patch[:, :-2, 1:-1])
    # cornerSubPix's window weights exp(-(x/h)² - (y/h)²) on the grid offsets, |x|, |y| <= h
    t = off[None, :] / hk[:, None]
    e = np.where(np.abs(off)[None, :] <= half[k][:, None], np.exp(-t * t), 0.0)  # (m, w)
    wgt = e[:, :, None] * e[:, None, :]
    dx = (c[k, 0][:, None] + off[None, :] - uv[k, 0][:, None])[:, None, :]  # pixel - corner
    dy = (c[k, 1][:, None] + off[None, :] - uv[k, 1][:, None])[:, :, None]
    wa, wb, wd = wgt * gx * gx, wgt * gx * gy, wgt * gy * gy
    a, b, d = wa.sum(axis=(1, 2)), wb.sum(axis=(1, 2)), wd.sum(axis=(1, 2))
    # the gradient noise's share: Σ w² |p - q|² g g^T (var of a gradient component σ²/2)
    r2 = wgt * (dx * dx + dy * dy)
    ma, mb, md = (r2 * wa).sum(axis=(1, 2)), (r2 * wb).sum(axis=(1, 2)), (r2 * wd).sum(axis=(1, 2))
    det = a * d - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        # N^-1 M N^-1 with N = [[a, b], [b, d]], M = [[ma, mb], [mb, md]]
        ia, ib, id_ = d / det, -b / det, a / det
        c00 = ia * (ma * ia + mb * ib) + ib * (mb * ia + md * ib)
        c11 = ib * (ma * ib + mb * id_) + id_ * (mb * ib + md * id_)
        var = 0.5 * sn * sn * (c00 + c11)
        good = (det > 1e-12 * (a + d) ** 2) & np.isfinite(var) & (var > 0)
        out[k] = np.where(good, np.sqrt(0.5 * np.where(good, var, 0.0)), np.nan)
    return out
