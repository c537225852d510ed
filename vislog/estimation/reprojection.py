"""Reprojection of the pad's reference points into the current image, for a pose estimate.

The reference points are known in 3-D once ``d0`` and ``n_c0`` are: a reference image point
``x0`` (normalized) lies on the pad plane ``n_c0^T X0 = d0`` at ``X0 = d0 x0 / (n_c0^T x0)``
(paper eq. (3), ``λ x = q``, with the depth fixed by the plane). For a pose ``(R, p)`` of the
current camera in the reference camera frame ``c0`` (``X0 = R X + p``, paper eq. (1); frames in
``docs/conventions.md``) its current image is ``π(R^T (X0 - p))`` with ``π`` the perspective
projection of paper eq. (3). The residuals against the observed points ``x`` measure the pose;
:func:`~vislog.estimation.discrete.refine_pose` minimizes them.

Examples
--------
>>> import numpy as np
>>> from vislog.estimation.reprojection import reference_points_3d, transfer_rms
>>> x0 = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
>>> reference_points_3d(x0, np.array([0.0, 0.0, 1.0]), 2.0)[0].tolist()
[-0.2, -0.2, 2.0]
>>> R, p = np.eye(3)[None], np.zeros((1, 3))  # at the reference pose: x = x0
>>> transfer_rms(R, p, x0, x0[None], np.ones((1, 4), bool), np.array([0.0, 0.0, 1.0]), 2.0)
array([0.])
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import quiet as _quiet

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["reference_points_3d", "reprojection_residuals", "reprojection_rms", "transfer_rms"]


def reference_points_3d(x0: FloatArray, n_c0: FloatArray, d0: float) -> FloatArray:
    """Back-project reference image points onto the pad plane: ``X0 = d0 x0 / (n_c0^T x0)``.

    Parameters
    ----------
    x0 : (..., 2)
        Normalized reference image points.
    n_c0 : (3,)
        Pad normal in the reference camera frame ``c0`` (normalized here).
    d0 : float
        Distance of the reference camera to the pad plane, m.

    Returns
    -------
    (..., 3)
        The points in ``c0``, m (non-finite where ``n_c0^T x0 = 0``).
    """
    x0 = np.asarray(x0, dtype=np.float64)
    xh = np.concatenate([x0, np.ones_like(x0[..., :1])], axis=-1)
    n = np.asarray(n_c0, dtype=np.float64)
    n = n / np.linalg.norm(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        return d0 * xh / (xh @ n)[..., None]


def reprojection_residuals(
    R_c0_c: FloatArray, p_c0_c: FloatArray, X0: FloatArray, x: FloatArray
) -> FloatArray:
    """Residuals ``π(R^T (X0 - p)) - x`` of known 3-D reference points, normalized units.

    Parameters
    ----------
    R_c0_c : (F, 3, 3)
        Rotation of the current camera in the reference camera frame.
    p_c0_c : (F, 3)
        Position of the current camera in ``c0``, m.
    X0 : (F, N, 3)
        Reference points in ``c0``, m (:func:`reference_points_3d`).
    x : (F, N, 2)
        Observed normalized current image points.

    Returns
    -------
    (F, N, 2)
        Predicted minus observed image points.
    """
    X = (X0 - p_c0_c[:, None, :]) @ R_c0_c  # rows: (R^T (X0 - p))^T
    with np.errstate(divide="ignore", invalid="ignore"):
        return X[..., :2] / X[..., 2:3] - x


@_quiet
def reprojection_rms(
    R_c0_c: FloatArray,
    p_c0_c: FloatArray,
    X0: FloatArray,
    x: FloatArray,
    mask: BoolArray,
    focal_px: tuple[float, float] = (1.0, 1.0),
) -> FloatArray:
    """RMS reprojection error per frame of known 3-D reference points.

    Parameters
    ----------
    R_c0_c, p_c0_c, X0, x
        As in :func:`reprojection_residuals`.
    mask : (F, N) bool
        Points to include (non-finite residuals are left out as well).
    focal_px : (float, float)
        ``(fx, fy)`` to express the error in pixels; ``(1, 1)`` keeps normalized units.

    Returns
    -------
    (F,)
        RMS of the residual norms (NaN for a frame without points).
    """
    r = reprojection_residuals(R_c0_c, p_c0_c, X0, x)
    sq = (focal_px[0] * r[..., 0]) ** 2 + (focal_px[1] * r[..., 1]) ** 2
    m = mask & np.isfinite(sq)
    sq = np.where(m, sq, 0.0)
    cnt = m.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(sq.sum(axis=1) / cnt)


@_quiet
def transfer_rms(
    R_c0_c: FloatArray,
    p_c0_c: FloatArray,
    x0: FloatArray,
    x: FloatArray,
    mask: BoolArray,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float] = (1.0, 1.0),
) -> FloatArray:
    """:func:`reprojection_rms` of the reference points ``X0 = d0 x0 / (n_c0^T x0)``, from ``x0``.

    The depth scale cancels in the projection: ``π(R^T (X0 - p)) = π(H x0)`` with the
    homography of the pose ``H = R^T (d0 I - p n_c0^T)`` (MASKS eq. (5.20)), so the reference
    points need not be back-projected and gathered in 3-D.

    Parameters
    ----------
    R_c0_c : (F, 3, 3)
        Rotation of the current camera in the reference camera frame.
    p_c0_c : (F, 3)
        Position of the current camera in ``c0``, m.
    x0 : (F, N, 2) or (N, 2)
        Normalized reference image points (``(N, 2)``: shared by all frames).
    x : (F, N, 2)
        Observed normalized current image points.
    mask : (F, N) bool
        Points to include (non-finite residuals are left out as well).
    n_c0 : (3,)
        Pad normal in ``c0``.
    d0 : float
        Distance of the reference camera to the pad plane, m.
    focal_px : (float, float)
        ``(fx, fy)`` to express the error in pixels; ``(1, 1)`` keeps normalized units.

    Returns
    -------
    (F,)
        RMS transfer error per frame (px with ``focal_px``; NaN for a frame without points).
    """
    n = np.asarray(n_c0, dtype=np.float64)
    n = n / np.linalg.norm(n)
    H = np.swapaxes(R_c0_c, 1, 2) @ (d0 * np.eye(3) - p_c0_c[:, :, None] * n[None, None, :])
    if x0.ndim == 2:  # the same reference points in every frame: one matmul, (F, 3, N)
        XYZ = H @ np.concatenate([x0, np.ones((x0.shape[0], 1))], axis=1).T
        X, Y, iZ = XYZ[:, 0], XYZ[:, 1], 1.0 / XYZ[:, 2]
    else:
        u0, v0 = x0[..., 0], x0[..., 1]
        h = H[..., None]  # (F, 3, 3, 1): broadcasts against (F, N)
        X = h[:, 0, 0] * u0 + h[:, 0, 1] * v0 + h[:, 0, 2]
        Y = h[:, 1, 0] * u0 + h[:, 1, 1] * v0 + h[:, 1, 2]
        iZ = 1.0 / (h[:, 2, 0] * u0 + h[:, 2, 1] * v0 + h[:, 2, 2])
    ru = X * iZ
    ru -= x[..., 0]
    ru *= focal_px[0]
    rv = Y * iZ
    rv -= x[..., 1]
    rv *= focal_px[1]
    sq = ru * ru
    sq += rv * rv
    m = np.asarray(mask, dtype=bool)
    if m.all():
        # A sum of squares is finite exactly when every term is: the masked sum is only needed
        # when some frame's is not.
        total = sq.sum(axis=1)
        if np.isfinite(total).all():
            return np.sqrt(total / sq.shape[1])
    m = m & np.isfinite(sq)
    return np.sqrt(np.where(m, sq, 0.0).sum(axis=1) / m.sum(axis=1))
