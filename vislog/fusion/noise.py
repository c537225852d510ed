"""Noise levels from the data: measurement noise from local differences, process noise by ML.

Measurement noise (used when a series comes without covariances): for a smooth trajectory
sampled at a few tens of hertz, the third difference of consecutive measurements
``z_k - 3 z_k-1 + 3 z_k-2 - z_k-3`` is dominated by white measurement noise, whose variance it
multiplies by 20 (a difference-based estimator in the manner of Rice, Ann. Stat. 12, 1984). A
rolling median over ``window`` samples (divided by 0.4549, the median of chi-square with 1 dof)
gives a per-frame, per-axis variance that follows the noise as it changes along the flight
(e.g. with the height). For rotations the second difference of the body-frame increments
``log(R_k-1^T R_k)`` plays the same part.

Process noise: the spectral density ``q`` maximizing the (robust) innovation log-likelihood of
the forward filter, by golden-section search over ``log10 q``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["difference_noise_var", "golden_max_log10"]

_CHI2_1_MEDIAN = 0.45494
_THIRD_DIFF_GAIN = 20.0


def difference_noise_var(
    d3: FloatArray, idx: NDArray[np.intp], n_frames: int, *, window: int = 61, floor: float = 1e-10
) -> FloatArray:
    """Per-frame, per-axis noise variance from third differences of the measurements.

    Parameters
    ----------
    d3 : (M, 3)
        Third differences of consecutive valid measurements (module docstring).
    idx : (M,) int
        Frame each difference belongs to (e.g. the middle of its stencil), increasing.
    n_frames : int
        Number of frames ``F`` of the output.
    window : int
        Differences per rolling median.
    floor : float
        Smallest variance returned (noise-free data stay well posed).

    Returns
    -------
    (F, 3) ndarray
        Variance per frame (frames between differences take the nearest one's); NaN when
        there are fewer than 1 difference.
    """
    out = np.full((n_frames, 3), np.nan)
    M = d3.shape[0]
    if M == 0:
        return out
    sq = d3 * d3
    w = int(min(window, M))
    half = w // 2
    # The rolling median at every (w // 8)-th position, linearly interpolated between them.
    step = max(1, w // 8)
    win = sliding_window_view(sq, w, axis=0)  # (M - w + 1, 3, w), a view
    at = np.arange(0, win.shape[0], step)
    if at[-1] != win.shape[0] - 1:
        at = np.append(at, win.shape[0] - 1)
    coarse = np.median(win[at], axis=-1)
    pos = np.arange(win.shape[0])
    med = np.stack([np.interp(pos, at, coarse[:, j]) for j in range(3)], axis=1)
    med = np.concatenate([np.repeat(med[:1], half, 0), med, np.repeat(med[-1:], w - 1 - half, 0)])
    var = np.maximum(med / (_THIRD_DIFF_GAIN * _CHI2_1_MEDIAN), floor)
    frames = np.arange(n_frames)
    j = np.clip(np.searchsorted(idx, frames), 0, M - 1)
    jm = np.clip(j - 1, 0, M - 1)
    nearer = np.abs(idx[jm] - frames) < np.abs(idx[j] - frames)
    return var[np.where(nearer, jm, j)]


def golden_max_log10(
    f: Callable[[float], float], lo: float, hi: float, *, iterations: int = 18
) -> float:
    """``q`` in ``[10^lo, 10^hi]`` maximizing ``f(q)``, golden-section search on ``log10 q``."""
    g = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = f(10.0**x1), f(10.0**x2)
    for _ in range(iterations):
        if f1 >= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = f(10.0**x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = f(10.0**x2)
    return float(10.0 ** (x1 if f1 >= f2 else x2))
