"""Batched RANSAC for the reference homography: outlier tracks are rejected before estimation.

All frames and hypotheses are solved at once: for each frame, ``iterations`` minimal samples of
4 distinct valid correspondences are drawn (from the given ``numpy.random.Generator``), each
gives a DLT homography (:func:`vislog.estimation.discrete.estimate_homography`), and the
hypothesis with the most inliers wins (transfer error into the *current* image,
``||pi(A^{-1} x0) - x||``, below the threshold: the image noise is in the current image, so the
threshold means pixels there whatever the distance to the reference; ties broken by the smaller
total error). A local-optimization step refits on the winner's inliers
and re-selects them, twice (LO-RANSAC), with a threshold that never falls below the
99 % radius of the noise estimated from the median transfer error.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import inv3
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.discrete import MIN_POINTS, estimate_homography
from vislog.estimation.status import Status

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def transfer_errors(A: FloatArray, x: FloatArray, x0: FloatArray) -> FloatArray:
    """``||pi(A^{-1} x0_j) - x_j||`` (current image) for ``A (F, 3, 3)``, ``x, x0 (F, N, 2)``."""
    Ai, _ = inv3(np.where(np.isfinite(A), A, 0.0))
    x0h = np.concatenate([x0, np.ones_like(x0[..., :1])], axis=-1)
    y = x0h @ np.swapaxes(Ai, 1, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        pred = y[..., :2] / y[..., 2:3]
        e = np.hypot(pred[..., 0] - x[..., 0], pred[..., 1] - x[..., 1])
    return np.where(np.isfinite(e), e, np.inf)


def ransac_homography_inliers(
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    *,
    threshold: float,
    rng: np.random.Generator,
    iterations: int = 64,
    chunk_frames: int = 512,
) -> BoolArray:
    """Inlier mask ``(F, N)`` of the reference homography for every frame.

    Parameters
    ----------
    x, x0 : (F, N, 2)
        Normalized current and reference points.
    mask : (F, N) bool
        Valid correspondences; frames with fewer than 4 keep their mask.
    threshold : float
        Inlier threshold on the transfer error into the current image, normalized units
        (px / f).
    rng : numpy.random.Generator
        Source of the random samples (deterministic for a seed).
    iterations : int
        Hypotheses per frame (64 find an all-inlier sample with probability
        ``1 - 1e-7`` at 30 % outliers).
    """
    F = x.shape[0]
    out = mask.copy()
    for s in range(0, F, chunk_frames):
        sl = slice(s, min(s + chunk_frames, F))
        out[sl] = _ransac_chunk(x[sl], x0[sl], mask[sl], threshold, rng, iterations)
    return out


@_quiet
def _ransac_chunk(
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    threshold: float,
    rng: np.random.Generator,
    K: int,
) -> BoolArray:
    F, N, _ = x.shape
    count = mask.sum(axis=1)
    enough = count >= MIN_POINTS
    if N < MIN_POINTS or not np.any(enough):
        return mask.copy()
    keys = rng.random((F, K, N))
    keys[~np.broadcast_to(mask[:, None, :], keys.shape)] = np.inf
    sample = np.argpartition(keys, MIN_POINTS - 1, axis=2)[..., :MIN_POINTS]  # (F, K, 4)
    fi = np.arange(F)[:, None, None]
    xs = x[fi, sample].reshape(F * K, MIN_POINTS, 2)
    x0s = x0[fi, sample].reshape(F * K, MIN_POINTS, 2)
    valid = np.take_along_axis(np.broadcast_to(mask[:, None, :], keys.shape), sample, axis=2)
    hyp = estimate_homography(xs, x0s, valid.reshape(F * K, MIN_POINTS))
    A, status = hyp.A.reshape(F, K, 3, 3), hyp.status
    good = (status == Status.OK).reshape(F, K)
    err = transfer_errors(
        A.reshape(F * K, 3, 3),
        np.repeat(x, K, axis=0),
        np.repeat(x0, K, axis=0),
    ).reshape(F, K, N)
    inl = (err < threshold) & mask[:, None, :] & good[..., None]
    n_in = inl.sum(axis=2)
    tot = np.where(inl, err, 0.0).sum(axis=2)
    score = n_in - tot / (threshold * (N + 1))  # more inliers first, then smaller error
    score[~good] = -1.0
    best = np.argmax(score, axis=1)
    best_inl = inl[np.arange(F), best]
    # Local optimization: refit on the inliers and re-select, twice. The threshold adapts to the
    # noise: with the median transfer error m of all valid points (inliers are the majority),
    # sigma ~ m / 1.1774 (Rayleigh median) and 3.03 sigma is the 99 % radius of 2-D Gaussian
    # noise; a threshold tighter than that would drop good points and weaken the estimate.
    res = best_inl
    for _ in range(2):
        fit = estimate_homography(x, x0, res)
        A2, st2 = fit.A, fit.status
        e2 = transfer_errors(np.where(np.isfinite(A2), A2, 0.0), x, x0)
        med = np.nanmedian(np.where(mask, e2, np.nan), axis=1)
        thr = np.maximum(threshold, 3.03 * np.where(np.isfinite(med), med, 0.0) / 1.1774)
        inl2 = (e2 < thr[:, None]) & mask & (st2 == Status.OK)[:, None]
        use2 = inl2.sum(axis=1) >= MIN_POINTS
        res = np.where(use2[:, None], inl2, res)
    return np.where(enough[:, None], res, mask)
