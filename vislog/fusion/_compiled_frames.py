"""Per-frame kernels of the smoother, compiled (numba): the attitude geometry and the gate.

Frame by frame, where numpy would run a few dozen array operations over the whole log
(:func:`rotation_geometry`: ``log``, ``exp`` and the right Jacobian of SO(3);
:func:`loo_nis`: the two-sided gate's 3x3 quadratic forms); the same formulas as the numpy
paths (:mod:`vislog.geometry.so3`, :mod:`vislog.fusion.motion`, :mod:`vislog.fusion.gating`),
which the tests compare them with. Loaded only when the compiled engine runs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog._jit import njit

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["loo_nis", "rotation_geometry"]

_FM = {"reassoc", "contract"}  # as vislog.fusion._compiled: no finite-math assumptions


@njit(fastmath=_FM, nogil=True)
def _loo_nis(
    z: FloatArray, x: FloatArray, P: FloatArray, R: FloatArray, exclude: BoolArray,
    nis: FloatArray, pd: BoolArray,
) -> None:  # fmt: skip
    """Per frame and block: ``r^T C^-1 r`` with ``r = z - x_b`` and ``C = R -+ P_s`` (+ for
    excluded), ``C`` plus ``1e-12 trace(R)`` on its diagonal; by cofactors (``pd``: det > 0)."""
    F, B = z.shape[0], z.shape[1]
    C = np.empty((3, 3))
    r = np.empty(3)
    for f in range(F):
        for b in range(B):
            sgn = 1.0 if exclude[f, b] else -1.0
            tr = 1e-12 * (R[f, b, 0, 0] + R[f, b, 1, 1] + R[f, b, 2, 2])
            for i in range(3):
                r[i] = z[f, b, i] - x[f, 3 * b + i]
                for j in range(3):
                    C[i, j] = R[f, b, i, j] + sgn * P[f, 3 * b + i, 3 * b + j]
                C[i, i] += tr
            c00 = C[1, 1] * C[2, 2] - C[1, 2] * C[2, 1]
            c01 = C[1, 2] * C[2, 0] - C[1, 0] * C[2, 2]
            c02 = C[1, 0] * C[2, 1] - C[1, 1] * C[2, 0]
            det = C[0, 0] * c00 + C[0, 1] * c01 + C[0, 2] * c02
            a0 = c00 * r[0] + (C[0, 2] * C[2, 1] - C[0, 1] * C[2, 2]) * r[1]
            a0 += (C[0, 1] * C[1, 2] - C[0, 2] * C[1, 1]) * r[2]
            a1 = c01 * r[0] + (C[0, 0] * C[2, 2] - C[0, 2] * C[2, 0]) * r[1]
            a1 += (C[0, 2] * C[1, 0] - C[0, 0] * C[1, 2]) * r[2]
            a2 = c02 * r[0] + (C[0, 1] * C[2, 0] - C[0, 0] * C[2, 1]) * r[1]
            a2 += (C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0]) * r[2]
            quad = r[0] * a0 + r[1] * a1 + r[2] * a2
            pd[f, b] = det > 0.0
            nis[f, b] = quad / det if det != 0.0 else 0.0


def loo_nis(
    z: FloatArray, x: FloatArray, P: FloatArray, R: FloatArray, exclude: BoolArray
) -> tuple[FloatArray, BoolArray]:
    """The two-sided gate's statistics (:func:`vislog.fusion.gating.loo_outliers`), compiled.

    Parameters
    ----------
    z : (F, B, 3), R : (F, B, 3, 3)
        Measurement blocks and their covariances.
    x : (F, n), P : (F, >= 3B, >= 3B)
        Smoothed states and covariances (block ``b``: states ``3b .. 3b+2``).
    exclude : (F, B) bool
        Measurements left out of the smoothing (tested with ``R + P_s``, the others with
        ``R - P_s``).

    Returns
    -------
    nis : (F, B)
        ``r^T C^-1 r`` (0 where ``det C`` is 0).
    pd : (F, B) bool
        ``det C > 0``.
    """
    F, B = z.shape[0], z.shape[1]
    nis = np.empty((F, B))
    pd = np.empty((F, B), dtype=np.bool_)
    c_ = np.ascontiguousarray
    _loo_nis(c_(z, dtype=np.float64), c_(x, dtype=np.float64), c_(P, dtype=np.float64),
             c_(R, dtype=np.float64), c_(exclude, dtype=np.bool_), nis, pd)  # fmt: skip
    return nis, pd


@njit(fastmath=_FM, nogil=True, inline="always")
def _log3(M: FloatArray, out: FloatArray) -> None:
    """``out = log(M)`` (rotation vector, rad), as :func:`vislog.geometry.so3.log_so3`: the
    quaternion by Shepperd's largest-diagonal method, ``qw >= 0``, angle ``2 atan2(|v|, qw)``."""
    m00, m11, m22 = M[0, 0], M[1, 1], M[2, 2]
    tr = m00 + m11 + m22
    k, best = 0, tr
    if m00 > best:
        k, best = 1, m00
    if m11 > best:
        k, best = 2, m11
    if m22 > best:
        k = 3
    if k == 0:
        w, x, y, z = 1 + tr, M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]
    elif k == 1:
        w, x, y, z = M[2, 1] - M[1, 2], 1 + m00 - m11 - m22, M[0, 1] + M[1, 0], M[0, 2] + M[2, 0]
    elif k == 2:
        w, x, y, z = M[0, 2] - M[2, 0], M[0, 1] + M[1, 0], 1 - m00 + m11 - m22, M[1, 2] + M[2, 1]
    else:
        w, x, y, z = M[1, 0] - M[0, 1], M[0, 2] + M[2, 0], M[1, 2] + M[2, 1], 1 - m00 - m11 + m22
    nrm = np.sqrt(w * w + x * x + y * y + z * z)
    if w < 0:
        nrm = -nrm
    w, x, y, z = w / nrm, x / nrm, y / nrm, z / nrm
    sv = np.sqrt(x * x + y * y + z * z)
    scale = 2.0 if sv < 1e-12 else 2.0 * np.arctan2(sv, w) / sv
    out[0], out[1], out[2] = x * scale, y * scale, z * scale


@njit(fastmath=_FM, nogil=True)
def _rotation_geometry(
    R_ref: FloatArray, R_meas: FloatArray, pose_ok: BoolArray, phi: FloatArray, Et: FloatArray,
    Jr: FloatArray, dz: FloatArray,
) -> None:  # fmt: skip
    """Per frame: ``phi``, ``exp(phi)^T``, ``J_r(phi)`` and ``dz`` (:func:`rotation_geometry`)."""
    F = R_ref.shape[0]
    M = np.empty((3, 3))
    W = np.empty((3, 3))
    W2 = np.empty((3, 3))
    for k in range(F):
        dz[k] = 0.0
        if pose_ok[k]:
            for i in range(3):
                for j in range(3):
                    M[i, j] = (
                        R_ref[k, 0, i] * R_meas[k, 0, j]
                        + R_ref[k, 1, i] * R_meas[k, 1, j]
                        + R_ref[k, 2, i] * R_meas[k, 2, j]
                    )
            _log3(M, dz[k])
        p = phi[k]
        p[:] = 0.0
        if k > 0:
            for i in range(3):
                for j in range(3):
                    M[i, j] = (
                        R_ref[k - 1, 0, i] * R_ref[k, 0, j]
                        + R_ref[k - 1, 1, i] * R_ref[k, 1, j]
                        + R_ref[k - 1, 2, i] * R_ref[k, 2, j]
                    )
            _log3(M, p)
        W[0, 0], W[0, 1], W[0, 2] = 0.0, -p[2], p[1]
        W[1, 0], W[1, 1], W[1, 2] = p[2], 0.0, -p[0]
        W[2, 0], W[2, 1], W[2, 2] = -p[1], p[0], 0.0
        for i in range(3):
            for j in range(3):
                W2[i, j] = W[i, 0] * W[0, j] + W[i, 1] * W[1, j] + W[i, 2] * W[2, j]
        t2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        t = np.sqrt(t2)
        if t2 < 1e-12:  # exp: Rodrigues (as vislog.geometry.so3.exp_so3)
            a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
        else:
            a, b = np.sin(t) / t, (1.0 - np.cos(t)) / (t * t)
        if t2 < 1e-10:  # J_r (as vislog.fusion.motion.right_jacobian_so3)
            ja, jb = 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
        else:
            ja, jb = (1.0 - np.cos(t)) / (t * t), (t - np.sin(t)) / (t * t * t)
        for i in range(3):
            for j in range(3):
                e = 1.0 if i == j else 0.0
                Et[k, j, i] = e + a * W[i, j] + b * W2[i, j]
                Jr[k, i, j] = e - ja * W[i, j] + jb * W2[i, j]


def rotation_geometry(
    R_ref: FloatArray, R_meas: FloatArray, pose_ok: BoolArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The attitude problem's geometry at ``R_ref`` ``(F, 3, 3)``, compiled.

    Returns ``phi (F, 3)`` with ``phi_k = log(R_ref,k-1^T R_ref,k)`` (``phi_0 = 0``),
    ``exp(phi_k)^T`` and ``J_r(phi_k)`` ``(F, 3, 3)``, and ``dz = log(R_ref^T R_meas)`` ``(F, 3)``
    (zero where not ``pose_ok``): the same formulas as :func:`vislog.geometry.so3.log_so3`,
    :func:`~vislog.geometry.so3.exp_so3` and :func:`vislog.fusion.motion.right_jacobian_so3`,
    frame by frame (their trigonometric functions from libm rather than numpy's vector loops:
    equal to about 1e-15).
    """
    F = R_ref.shape[0]
    phi, dz = np.empty((F, 3)), np.empty((F, 3))
    Et, Jr = np.empty((F, 3, 3)), np.empty((F, 3, 3))
    c_ = np.ascontiguousarray
    _rotation_geometry(c_(R_ref, dtype=np.float64), c_(R_meas, dtype=np.float64),
                       c_(pose_ok, dtype=np.bool_), phi, Et, Jr, dz)  # fmt: skip
    return phi, Et, Jr, dz
