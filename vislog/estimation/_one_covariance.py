"""The pose covariance of the one-frame path (:func:`vislog.estimation.frame.estimate_frame`).

:func:`pose_covariance` is :func:`vislog.estimation.uncertainty.pose_covariance` for one frame,
on the refinement's information where it has it (:mod:`vislog.estimation._one_pose`), the same
numbers to rounding (``tests/estimation/test_frame.py``, ``test_weighted_refine.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._one_pose import (
    OnePose,
    _project,
    design,
    finite,
    reference_points,
    safe_inv,
)

FloatArray = NDArray[np.float64]

__all__ = ["pose_covariance"]


def pose_covariance(
    est: OnePose,
    x: FloatArray,
    x0: FloatArray,
    n_ref: FloatArray,
    d0: float,
    focal: tuple[float, float],
    noise_px: float | None,
    scale: FloatArray | None = None,
) -> FloatArray:
    """Covariance ``(6, 6)`` of the pose error ``(δ, ε)`` (rad², m²), NaN where not finite.

    From the refinement's ``J^T J`` and cost when it has them, else at the pose
    (:func:`~vislog.estimation.uncertainty.pose_covariance`). With ``scale`` (``1 / sigma``
    per point, as given to :func:`refine`) the frame is whitened: ``(J^T W J)^{-1}``.
    """
    count = x.shape[0]
    dof = max(2 * count - 6, 1)
    if est.info is not None and est.cost is not None:
        sigma2 = est.cost / dof if noise_px is None else float(noise_px) ** 2
        if scale is not None:  # whitened: the variance factor, at least the sigmas' own
            sigma2 = max(est.cost / dof, 1.0) if noise_px is None else 1.0
        inv = safe_inv(est.info)
        if inv is not None:
            cov = sigma2 * inv
            if finite(cov):
                return cov
    if count < 4 or not (finite(est.R) and finite(est.p)):
        return np.full((6, 6), np.nan)
    fx, fy = float(focal[0]), float(focal[1])
    X0 = reference_points(x0, n_ref, d0)
    Rcc0 = est.R.T
    u, v, iz = _project(X0, Rcc0, -(Rcc0 @ est.p))
    J = design(u, v, iz, fx, fy, scale)
    if noise_px is None:
        ru = (u - x[:, 0]) * fx
        rv = (v - x[:, 1]) * fy
        if scale is not None:
            ru, rv = ru * scale, rv * scale
        sigma2 = float(ru @ ru + rv @ rv) / dof
        if scale is not None:
            sigma2 = max(sigma2, 1.0)
    else:
        sigma2 = 1.0 if scale is not None else float(noise_px) ** 2
    inv = safe_inv(J @ J.T)
    return np.full((6, 6), np.nan) if inv is None else sigma2 * inv
