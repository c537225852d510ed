"""The smoother's two-sided chi-square gate (:mod:`vislog.fusion.smoother`): leave-one-out tests."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.problem import _Problem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__: list[str] = []


def _quadratic_inverse3(C: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``det C`` and ``r^T C^-1 r`` of ``(F, 3, 3)`` matrices and ``(F, 3)`` vectors.

    By the adjugate (cofactors), elementwise over the frames: ``C^-1 = adj(C) / det C``
    (NaN-free where ``det C`` is 0: the quadratic form is then 0, and callers test ``det``).
    """
    a, b, c = C[:, 0, 0], C[:, 0, 1], C[:, 0, 2]
    d, e, f = C[:, 1, 0], C[:, 1, 1], C[:, 1, 2]
    g, h, i = C[:, 2, 0], C[:, 2, 1], C[:, 2, 2]
    A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors of the first row
    det = a * A_ + b * B_ + c * C_
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    adj_r0 = A_ * x + (c * h - b * i) * y + (b * f - c * e) * z
    adj_r1 = B_ * x + (a * i - c * g) * y + (c * d - a * f) * z
    adj_r2 = C_ * x + (b * g - a * h) * y + (a * e - b * d) * z
    quad = x * adj_r0 + y * adj_r1 + z * adj_r2
    return det, np.where(det != 0, quad, 0.0) / np.where(det != 0, det, 1.0)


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
