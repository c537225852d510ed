"""The smoother's two-sided chi-square gate (:mod:`vislog.fusion.smoother`): leave-one-out tests."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.problem import _Problem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__: list[str] = []


def _adjugate_times3(C: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``det C`` ``(F,)`` and ``adj(C) r`` ``(F, 3)`` of ``(F, 3, 3)`` matrices and ``(F, 3)``
    vectors, by cofactors, elementwise over the frames (``C^-1 r = adj(C) r / det C``)."""
    a, b, c = C[:, 0, 0], C[:, 0, 1], C[:, 0, 2]
    d, e, f = C[:, 1, 0], C[:, 1, 1], C[:, 1, 2]
    g, h, i = C[:, 2, 0], C[:, 2, 1], C[:, 2, 2]
    A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors of the first row
    det = a * A_ + b * B_ + c * C_
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    adj_r0 = A_ * x + (c * h - b * i) * y + (b * f - c * e) * z
    adj_r1 = B_ * x + (a * i - c * g) * y + (c * d - a * f) * z
    adj_r2 = C_ * x + (b * g - a * h) * y + (a * e - b * d) * z
    return det, np.stack([adj_r0, adj_r1, adj_r2], axis=1)


def _quadratic_inverse3(C: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``det C`` and ``r^T C^-1 r`` of ``(F, 3, 3)`` matrices and ``(F, 3)`` vectors.

    By the adjugate (cofactors), elementwise over the frames: ``C^-1 = adj(C) / det C``
    (NaN-free where ``det C`` is 0: the quadratic form is then 0, and callers test ``det``).
    """
    det, adj_r = _adjugate_times3(C, r)
    quad = np.sum(r * adj_r, axis=1)
    return det, np.where(det != 0, quad, 0.0) / np.where(det != 0, det, 1.0)


def loo_errors(
    prob: _Problem, x: FloatArray, P: FloatArray, exclude: BoolArray
) -> tuple[FloatArray, BoolArray]:
    """Leave-one-out prediction errors of the used measurements, ``(F, B, 3)``, and where
    they are defined ``(F, B)``.

    A used measurement ``z`` with smoothed ``x_s, P_s`` (this measurement included) and
    covariance ``R``: the smoother without it predicts ``m`` with covariance ``C``, and
    ``z - x_s = R (C + R)^-1 (z - m)`` with ``C + R = R (R - P_s)^-1 R``, so
    ``z - m = R (R - P_s)^-1 (z - x_s)``: every measurement's error against all the
    others, from one smoothing (the identity behind :func:`loo_outliers`; for a linear
    smoother, the leave-one-out cross-validation of Wahba, *Spline Models for Observational
    Data*, SIAM 1990, ch. 4). Defined where the measurement is used and ``R - P_s`` is
    positive definite (rounding can make it singular where the smoother leans on the
    measurement alone).
    """
    B = prob.z.shape[1]
    err = np.zeros(prob.z.shape)
    ok = prob.valid & ~exclude
    for b in range(B):
        s = slice(3 * b, 3 * b + 3)
        R = prob.R[:, b]
        C = R - P[:, s, s]
        det, adj_r = _adjugate_times3(C, prob.z[:, b] - x[:, s])
        pd = (det > 0) & (C[:, 0, 0] > 0) & (C[:, 0, 0] * C[:, 1, 1] > C[:, 0, 1] * C[:, 1, 0])
        ok[:, b] &= pd
        sol = adj_r / np.where(pd, det, 1.0)[:, None]
        err[:, b] = np.where(ok[:, b, None], np.einsum("fij,fj->fi", R, sol), 0.0)
    return err, ok


def loo_terms(
    prob: _Problem, solutions: list[tuple[FloatArray, FloatArray]], exclude: BoolArray,
    blocks: tuple[int, ...] | None = None,
) -> FloatArray:  # fmt: skip
    """Per-frame cross-validation terms of each smoothing ``(x, P)`` of ``prob``, ``(S, F)``;
    their sums are the scores (lower is better).

    Per measurement block (of ``blocks``; None: all), the frame's squared leave-one-out
    error (:func:`loo_errors`) over the sum of the block's ``tr R`` over the frames scored
    (dimensionless: each block counts alike whatever its unit), summed over the blocks;
    zero on the frames where some solution's error is not defined, so that all are scored
    on the same measurements.
    """
    errs = [loo_errors(prob, x, P, exclude) for x, P in solutions]
    ok = np.logical_and.reduce([o for _, o in errs])
    trR = np.trace(prob.R, axis1=-2, axis2=-1)  # (F, B)
    den = np.sum(np.where(ok, trR, 0.0), axis=0)
    den = np.where(den > 0, den, 1.0)
    sel = list(range(prob.z.shape[1])) if blocks is None else list(blocks)
    return np.stack(
        [np.sum((np.where(ok[..., None], e * e, 0.0).sum(axis=2) / den)[:, sel], axis=1)
         for e, _ in errs]
    )  # fmt: skip


def loo_outliers(prob: _Problem, x: FloatArray, P: FloatArray, exclude: BoolArray | None,
                 gate: float, compiled: bool = True) -> BoolArray:  # fmt: skip
    """Two-sided (leave-one-out) chi-square test of every measurement against the smoothed log.

    A used measurement with residual ``r = z - x_s`` is tested with ``r^T (R - P_s)^-1 r``, its
    normalized innovation against all the other measurements (before and after it); an
    excluded one with ``r^T (R + P_s)^-1 r``. True where the NIS exceeds ``gate``.
    ``compiled``: by :func:`vislog.fusion._compiled_frames.loo_nis`, else in numpy (the same numbers).
    """
    ex = np.zeros(prob.valid.shape, bool) if exclude is None else exclude
    if compiled:
        from vislog.fusion._compiled_frames import loo_nis  # numba: loaded when first used

        nis, pd = loo_nis(prob.z, x, P, prob.R, ex)
        return prob.valid & pd & (nis > gate)
    B = prob.z.shape[1]
    out = np.zeros(prob.valid.shape, dtype=bool)
    for b in range(B):
        s = slice(3 * b, 3 * b + 3)
        r = prob.z[:, b] - x[:, s]
        Ps = P[:, s, s]
        C = np.where(ex[:, b, None, None], prob.R[:, b] + Ps, prob.R[:, b] - Ps)
        C = C + np.eye(3) * 1e-12 * np.trace(prob.R[:, b], axis1=-2, axis2=-1)[:, None, None]
        det, nis_b = _quadratic_inverse3(C, r)
        out[:, b] = prob.valid[:, b] & (det > 0) & (nis_b > gate)
    return out
