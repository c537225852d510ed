"""Small batched linear-algebra kernels shared by the estimators (numpy only).

Everything works on stacks: ``(F, ...)``. The kernels avoid per-matrix LAPACK dispatch where a
closed form or a few stacked matrix products do the job (see ``docs/performance.md``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg_one import sym3_eigh_one, sym3_eigvals_one, sym3_null_vector_one

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_F = TypeVar("_F", bound=Callable[..., Any])

#: Shared numerical tolerances of the planar estimators (trace-normalized moment matrices):
#: an eigenvalue below ``RANK_TOL`` means a rank-deficient constraint matrix (rank < 8);
#: a 2×2 point scatter with smallest/largest eigenvalue below ``COLLINEAR_TOL`` is collinear
#: (perpendicular spread under 1/1000 of the spread along the line); a Schur complement whose
#: relevant eigenvalue is below ``SCHUR_MIN_EIG`` is solved on the full 9×9 problem instead
#: (thin configurations, where the 3×3 elimination would lose digits).
RANK_TOL = 1e-11
COLLINEAR_TOL = 1e-6
SCHUR_MIN_EIG = 1e-3


def quiet(func: _F) -> _F:
    """Run ``func`` with numpy's floating-point warnings off: NaN frames are data here."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return func(*args, **kwargs)

    return cast(_F, wrapper)


# A fixed start vector for inverse iteration with no zero component (any generic vector works).
_START9 = np.array([0.31, -0.52, 0.27, 0.44, 0.36, -0.21, -0.29, 0.18, 0.25])
_START9_B = np.array([-0.12, 0.33, 0.41, -0.37, 0.22, 0.29, 0.35, -0.27, 0.11])


def similarity_matrix(c: FloatArray, k: FloatArray) -> FloatArray:
    """``T`` with ``T @ (x, y, 1) = (k (x - cx), k (y - cy), 1)``; ``(F, 3, 3)``."""
    F = c.shape[0]
    T = np.zeros((F, 3, 3))
    T[:, 0, 0] = k
    T[:, 1, 1] = k
    T[:, 0, 2] = -k * c[:, 0]
    T[:, 1, 2] = -k * c[:, 1]
    T[:, 2, 2] = 1.0
    return T


def similarity_inverse(c: FloatArray, k: FloatArray) -> FloatArray:
    """Inverse of :func:`similarity_matrix`; ``(F, 3, 3)``."""
    F = c.shape[0]
    Ti = np.zeros((F, 3, 3))
    Ti[:, 0, 0] = 1.0 / k
    Ti[:, 1, 1] = 1.0 / k
    Ti[:, 0, 2] = c[:, 0]
    Ti[:, 1, 2] = c[:, 1]
    Ti[:, 2, 2] = 1.0
    return Ti


def cross_rows(a: FloatArray, b: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """The two independent rows of ``hat((a, b, 1)) M (x, y, 1)`` as coefficients of vec(M).

    ``vec`` is row-major (``M.reshape(9)``). Row 0 is ``-(Mq)_2 + b (Mq)_3`` and row 1 is
    ``(Mq)_1 - a (Mq)_3`` with ``q = (x, y, 1)``. Shapes ``(F, N)`` in, ``(F, N, 2, 9)`` out.
    """
    F, N = x.shape
    C = np.zeros((F, N, 2, 9))
    one = 1.0
    # row 0: [0 0 0 | -q | b q]
    C[..., 0, 3] = -x
    C[..., 0, 4] = -y
    C[..., 0, 5] = -one
    C[..., 0, 6] = b * x
    C[..., 0, 7] = b * y
    C[..., 0, 8] = b
    # row 1: [q | 0 0 0 | -a q]
    C[..., 1, 0] = x
    C[..., 1, 1] = y
    C[..., 1, 2] = one
    C[..., 1, 6] = -a * x
    C[..., 1, 7] = -a * y
    C[..., 1, 8] = -a
    return C


def smallest_eigvecs(
    M: FloatArray, iterations: int = 3
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Smallest and (estimated) second-smallest eigenpairs of symmetric PSD ``(F, 9, 9)`` stacks.

    Inverse iteration on ``M / tr(M) + 1e-12 I`` with one batched inverse and stacked
    mat-vecs; the second eigenvalue is a Rayleigh quotient after deflated inverse iteration
    (an upper bound that converges quickly when the gap to the third eigenvalue is large,
    which is the degenerate case it is used to detect).

    Returns
    -------
    v1 : (F, 9)
        Unit eigenvector of the smallest eigenvalue.
    lam1, lam2 : (F,)
        Smallest and second-smallest eigenvalues of ``M / tr(M)``.
    """
    tr = np.trace(M, axis1=1, axis2=2)
    Mn = M / np.where(tr > 0, tr, 1.0)[:, None, None]
    Minv = np.linalg.inv(Mn + 1e-12 * np.eye(9))
    v = np.broadcast_to(_START9, (M.shape[0], 9))
    for _ in range(iterations):
        v = np.einsum("fij,fj->fi", Minv, v)
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    u = np.broadcast_to(_START9_B, (M.shape[0], 9)).copy()
    for _ in range(iterations + 1):
        u = u - np.sum(u * v, axis=1, keepdims=True) * v
        u = np.einsum("fij,fj->fi", Minv, u)
        u = u - np.sum(u * v, axis=1, keepdims=True) * v
        u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    lam1 = np.einsum("fi,fij,fj->f", v, Mn, v)
    lam2 = np.einsum("fi,fij,fj->f", u, Mn, u)
    return v, lam1, lam2


def safe_sqrt(a: FloatArray) -> FloatArray:
    return np.sqrt(np.maximum(a, 0.0))


def monomials(x: FloatArray, y: FloatArray) -> FloatArray:
    """``(x², xy, x, y², y, 1)`` of each point: ``(F, N)`` in, ``(F, N, 6)`` out.

    The distinct entries of ``q q^T`` for ``q = (x, y, 1)``; :func:`moments_from_rows` turns
    weighted sums of them into 3×3 moment matrices.
    """
    F, N = x.shape
    P = np.empty((F, N, 6))
    np.multiply(x, x, out=P[..., 0])
    np.multiply(x, y, out=P[..., 1])
    P[..., 2] = x
    np.multiply(y, y, out=P[..., 3])
    P[..., 4] = y
    P[..., 5] = 1.0
    return P


#: Where each entry of ``q q^T`` (row-major) sits in :func:`monomials`.
_QQ_INDEX = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])


def moments_from_rows(sums: FloatArray) -> FloatArray:
    """Weighted monomial sums ``(F, R, 6)`` (``weights @ monomials``) -> ``(F, R, 3, 3)`` matrices."""
    F, R, _ = sums.shape
    Q = sums[:, :, _QQ_INDEX]
    # The gather's memory order depends on F (C-contiguous for F = 1, frames innermost for
    # F > 1), and so does the layout of what is computed from it elementwise; matmul then takes
    # BLAS for one layout and its own loop for the other, which round differently. Contiguous
    # always: a frame's result does not depend on the other frames of its batch.
    return np.ascontiguousarray(Q).reshape(F, R, 3, 3)


def point_moments(
    w: FloatArray, a: FloatArray, b: FloatArray, x: FloatArray, y: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Weighted moment matrices of ``q = (x, y, 1)``: ``sum_j c_j q_j q_j^T`` for four weights.

    Returns ``Q1, Qa, Qb, Qr`` (each ``(F, 3, 3)``) for ``c = w, w a, w b, w (a² + b²)``. With
    ``s0 = (0, -1, b)``, ``s1 = (1, 0, -a)`` the normal matrix of the rows ``hat((a, b, 1)) M q``
    is ``sum_j (s0 s0^T + s1 s1^T) ⊗ q q^T = [[Q1, 0, -Qa], [0, Q1, -Qb], [-Qa, -Qb, Qr]]``.
    One stacked matmul ``(F, 4, N) @ (F, N, 6)`` computes all of them.
    """
    F, N = x.shape
    Wt = np.empty((F, 4, N))
    Wt[:, 0] = w
    Wt[:, 1] = w * a
    Wt[:, 2] = w * b
    Wt[:, 3] = w * (a * a + b * b)
    Q = moments_from_rows(Wt @ monomials(x, y))
    return Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]


@dataclass(frozen=True, slots=True)
class CurrentPoints:
    """The current image's points of a stack of frames, Hartley-normalized, with their moments.

    Both planar estimators start from these (the discrete one with the reference points, the
    differential one with the image velocities); :func:`vislog.estimation.pipeline.estimate_stack`
    computes them once for both when they use the same points.

    Attributes
    ----------
    mask : (F, N) bool
        The points used (finite).
    w : (F, N)
        ``mask`` as 0/1 weights; ``count`` ``(F,)`` their sums (at least 1).
    u, v : (F, N)
        Normalized coordinates ``k (x - c)`` (mean distance √2 from the origin).
    c : (F, 2), k : (F,)
        Centroid and scale of the normalization (:func:`similarity_matrix`).
    P : (F, N, 6)
        :func:`monomials` of ``(u, v)``.
    Q1 : (F, 3, 3)
        ``sum_j w_j q_j q_j^T`` with ``q = (u, v, 1)``.
    spread : (F,)
        :func:`spread_ratio_uv` of ``(u, v)`` (0 for collinear points), from ``Q1``.
    """

    mask: BoolArray
    w: FloatArray
    count: FloatArray
    u: FloatArray
    v: FloatArray
    c: FloatArray
    k: FloatArray
    P: FloatArray
    Q1: FloatArray
    spread: FloatArray


def current_points(x: FloatArray, mask: BoolArray) -> CurrentPoints:
    """:class:`CurrentPoints` of normalized points ``x`` ``(F, N, 2)`` under ``mask`` ``(F, N)``.

    ``x`` must be finite where ``mask`` is set; other entries are ignored.
    """
    m = np.asarray(mask, dtype=bool)
    xs = x if m.all() else np.where(m[..., None], x, 0.0)
    w = m.astype(np.float64)
    count = np.maximum(w.sum(axis=1), 1.0)
    u, v, c, k = hartley_uv(
        np.ascontiguousarray(xs[..., 0]), np.ascontiguousarray(xs[..., 1]), w, count
    )
    P = monomials(u, v)
    sums = w[:, None, :] @ P  # (F, 1, 6)
    Q1 = moments_from_rows(sums)[:, 0]
    spread = _spread_from_sums(sums[:, 0, 0], sums[:, 0, 3], sums[:, 0, 1])
    return CurrentPoints(m, w, count, u, v, c, k, P, Q1, spread)


def inv3(M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Inverse and determinant of ``(F, 3, 3)`` stacks by the adjugate (elementwise, no LAPACK)."""
    adj = adjugate3(M)
    det = np.einsum("fi,fi->f", M[:, 0, :], adj[:, :, 0])
    safe = np.where(det != 0, det, np.finfo(float).tiny)
    return adj / safe[:, None, None], det


def adjugate3(M: FloatArray) -> FloatArray:
    """Adjugate (transposed cofactor matrix) of ``(F, 3, 3)`` stacks."""
    a = M
    adj = np.empty_like(M)
    adj[:, 0, 0] = a[:, 1, 1] * a[:, 2, 2] - a[:, 1, 2] * a[:, 2, 1]
    adj[:, 0, 1] = a[:, 0, 2] * a[:, 2, 1] - a[:, 0, 1] * a[:, 2, 2]
    adj[:, 0, 2] = a[:, 0, 1] * a[:, 1, 2] - a[:, 0, 2] * a[:, 1, 1]
    adj[:, 1, 0] = a[:, 1, 2] * a[:, 2, 0] - a[:, 1, 0] * a[:, 2, 2]
    adj[:, 1, 1] = a[:, 0, 0] * a[:, 2, 2] - a[:, 0, 2] * a[:, 2, 0]
    adj[:, 1, 2] = a[:, 0, 2] * a[:, 1, 0] - a[:, 0, 0] * a[:, 1, 2]
    adj[:, 2, 0] = a[:, 1, 0] * a[:, 2, 1] - a[:, 1, 1] * a[:, 2, 0]
    adj[:, 2, 1] = a[:, 0, 1] * a[:, 2, 0] - a[:, 0, 0] * a[:, 2, 1]
    adj[:, 2, 2] = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    return adj


def sym3_eigvals(S: FloatArray) -> FloatArray:
    """Eigenvalues of symmetric ``(F, 3, 3)`` stacks, ascending, in closed form (Smith 1961)."""
    if S.shape[0] == 1:
        try:
            return sym3_eigvals_one(S)
        except ZeroDivisionError:  # x/0 of overflowed entries, where numpy gives inf/NaN
            pass
    q = np.trace(S, axis1=1, axis2=2) / 3.0
    p1 = S[:, 0, 1] ** 2 + S[:, 0, 2] ** 2 + S[:, 1, 2] ** 2
    d0 = S[:, 0, 0] - q
    d1 = S[:, 1, 1] - q
    d2 = S[:, 2, 2] - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    ps = np.where(p > 0, p, 1.0)
    Bm = (S - q[:, None, None] * np.eye(3)) / ps[:, None, None]
    r = (
        Bm[:, 0, 0] * (Bm[:, 1, 1] * Bm[:, 2, 2] - Bm[:, 1, 2] * Bm[:, 2, 1])
        - Bm[:, 0, 1] * (Bm[:, 1, 0] * Bm[:, 2, 2] - Bm[:, 1, 2] * Bm[:, 2, 0])
        + Bm[:, 0, 2] * (Bm[:, 1, 0] * Bm[:, 2, 1] - Bm[:, 1, 1] * Bm[:, 2, 0])
    ) / 2.0
    phi = np.arccos(np.clip(r, -1.0, 1.0)) / 3.0
    e1 = q + 2.0 * p * np.cos(phi)
    e3 = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    e2 = 3.0 * q - e1 - e3
    return np.stack([e3, e2, e1], axis=1)


def sym3_null_vector(S: FloatArray, shift: FloatArray | None = None) -> FloatArray:
    """Unit vector spanning the (near-)null space of a rank-2 symmetric ``(F, 3, 3)`` stack.

    Of ``S - shift I`` when ``shift`` ``(F,)`` is given (an eigenvalue of ``S``: its
    eigenvector). The adjugate of a rank-2 symmetric matrix is ``c v v^T`` with ``v`` its null
    vector; the largest column is taken, then sharpened by one power step with the adjugate.
    Only the upper triangle of ``S`` is read (elementwise, per component).
    """
    if S.shape[0] == 1:
        return sym3_null_vector_one(S, None if shift is None else shift)
    s00, s01, s02 = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    s11, s12, s22 = S[:, 1, 1], S[:, 1, 2], S[:, 2, 2]
    if shift is not None:
        s00, s11, s22 = s00 - shift, s11 - shift, s22 - shift
    a00, a01, a02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    a11, a12, a22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    n0 = a00 * a00 + a01 * a01 + a02 * a02
    n1 = a01 * a01 + a11 * a11 + a12 * a12
    n2 = a02 * a02 + a12 * a12 + a22 * a22
    k = n1 > n0
    v0, v1, v2, nv = (
        np.where(k, a01, a00),
        np.where(k, a11, a01),
        np.where(k, a12, a02),
        np.maximum(n0, n1),
    )
    k = n2 > nv
    v0, v1, v2, nv = (
        np.where(k, a02, v0),
        np.where(k, a12, v1),
        np.where(k, a22, v2),
        np.maximum(nv, n2),
    )
    inv = 1.0 / np.maximum(np.sqrt(nv), 1e-300)
    v0, v1, v2 = v0 * inv, v1 * inv, v2 * inv
    out = np.empty((S.shape[0], 3))
    out[:, 0] = a00 * v0 + a01 * v1 + a02 * v2
    out[:, 1] = a01 * v0 + a11 * v1 + a12 * v2
    out[:, 2] = a02 * v0 + a12 * v1 + a22 * v2
    return out / np.maximum(norm_last(out), 1e-300)[:, None]


def matvec(M: FloatArray, v: FloatArray) -> FloatArray:
    """``M @ v`` for stacks ``(F, n, n)``, ``(F, n)``."""
    return (M @ v[..., None])[..., 0]


def hartley_uv(
    u: FloatArray, v: FloatArray, w: FloatArray, n: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Hartley normalization of separate, contiguous coordinate arrays ``(F, N)``.

    ``w`` holds the 0/1 weights and ``n`` their per-frame sums (at least 1); masked entries of
    ``u, v`` must be finite (they are ignored). Returns ``un, vn, c (F, 2), k (F,)``.
    """
    cu = np.einsum("fn,fn->f", w, u) / n
    cv = np.einsum("fn,fn->f", w, v) / n
    du = u - cu[:, None]
    dv = v - cv[:, None]
    # sqrt(du² + dv²) rather than np.hypot (2× slower): normalized coordinates cannot overflow.
    mean = np.einsum("fn,fn->f", w, np.sqrt(du * du + dv * dv)) / n
    k = np.sqrt(2.0) / np.where(mean > 1e-300, mean, 1.0)
    du *= k[:, None]
    dv *= k[:, None]
    return du, dv, np.stack([cu, cv], axis=1), k


def spread_ratio_uv(un: FloatArray, vn: FloatArray, w: FloatArray) -> FloatArray:
    """Smallest over largest eigenvalue of the weighted 2×2 scatter of centred points ``(F, N)``."""
    sxx = np.einsum("fn,fn,fn->f", w, un, un)
    syy = np.einsum("fn,fn,fn->f", w, vn, vn)
    sxy = np.einsum("fn,fn,fn->f", w, un, vn)
    return _spread_from_sums(sxx, syy, sxy)


def _spread_from_sums(sxx: FloatArray, syy: FloatArray, sxy: FloatArray) -> FloatArray:
    half_tr = 0.5 * (sxx + syy)
    rad = np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    lo = half_tr - rad
    hi = half_tr + rad
    return np.asarray(np.where(hi > 0, np.maximum(lo, 0.0) / np.where(hi > 0, hi, 1.0), 0.0))


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a × b`` over the last axis (size 3), with broadcasting; lighter than ``np.cross``."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def norm_last(v: FloatArray) -> FloatArray:
    """Euclidean norm over the last axis (``np.linalg.norm(v, axis=-1)`` without its overhead)."""
    return np.asarray(np.sqrt(np.einsum("...i,...i->...", v, v)))


def sym3_eigh(S: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``np.linalg.eigh`` for symmetric ``(F, 3, 3)`` stacks in closed form (4-5× faster).

    Returns the eigenvalues ``(F, 3)``, ascending, and unit eigenvectors as the columns of
    ``(F, 3, 3)`` (signs arbitrary, as LAPACK's); only the upper triangle of ``S`` is read.

    Notes
    -----
    The robust scheme of Eberly (*A Robust Eigensolver for 3×3 Symmetric Matrices*, Geometric
    Tools, 2014), arranged for batches and for accuracy. On the deviator ``B = (S - qI)/p``
    (``q = tr S / 3``, ``p² = ||S - qI||²_F / 6``) the eigenvalues are ``2 cos(φ + 2πk/3)`` with
    ``φ = arccos(det B / 2) / 3`` (Smith 1961). Where ``det B < 0`` the frame works on ``-B``, so
    the isolated eigenvalue is always the largest, ``β = 2 cos φ``, at least ``√3`` from the
    other two; its eigenvector is the longest cross product of two rows of ``B - βI``. The other
    two come from the 2×2 projection of ``B`` on the orthogonal complement, solved without
    cancellation; their eigenvalues come from that 2×2 problem too, not from ``arccos`` near ±1,
    which would lose half the digits of a nearly repeated pair. Residuals ``||S v - λ v|| / ||S||``
    and orthogonality are at LAPACK's level for random, repeated, nearly repeated, zero and tiny
    matrices (``tests/estimation/test_linalg.py``).
    """
    F = S.shape[0]
    if F == 1:
        try:
            return sym3_eigh_one(S)
        except ZeroDivisionError:  # 0/0 or x/0 of overflowed entries, where numpy gives inf/NaN
            pass
    a00, a11, a22 = S[:, 0, 0], S[:, 1, 1], S[:, 2, 2]
    a01, a02, a12 = S[:, 0, 1], S[:, 0, 2], S[:, 1, 2]
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    p = np.sqrt(p2 * (1.0 / 6.0))
    flat = p == 0.0  # S = qI: handled at the end (NaN propagates)
    ip = 1.0 / np.where(flat, 1.0, p)
    b00 *= ip
    b11 *= ip
    b22 *= ip
    c01, c02, c12 = a01 * ip, a02 * ip, a12 * ip
    det = (
        b00 * (b11 * b22 - c12 * c12)
        - c01 * (c01 * b22 - c12 * c02)
        + c02 * (c01 * c12 - b11 * c02)
    )
    top = det >= 0.0
    sg = np.where(top, 1.0, -1.0)
    b00 *= sg
    b11 *= sg
    b22 *= sg
    c01 *= sg
    c02 *= sg
    c12 *= sg
    beta = 2.0 * np.cos(np.arccos(np.minimum(np.abs(0.5 * det), 1.0)) * (1.0 / 3.0))
    r00, r11, r22 = b00 - beta, b11 - beta, b22 - beta
    # Cross products of the rows (r00, c01, c02), (c01, r11, c12), (c02, c12, r22) of B - βI.
    x0, y0, z0 = c01 * c12 - c02 * r11, c02 * c01 - r00 * c12, r00 * r11 - c01 * c01
    x1, y1, z1 = c01 * r22 - c02 * c12, c02 * c02 - r00 * r22, r00 * c12 - c01 * c02
    x2, y2, z2 = r11 * r22 - c12 * c12, c12 * c02 - c01 * r22, c01 * c12 - r11 * c02
    n0 = x0 * x0 + y0 * y0 + z0 * z0
    n1 = x1 * x1 + y1 * y1 + z1 * z1
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    k = n1 > n0
    wx, wy, wz = np.where(k, x1, x0), np.where(k, y1, y0), np.where(k, z1, z0)
    nw = np.maximum(n0, n1)
    k = n2 > nw
    wx, wy, wz = np.where(k, x2, wx), np.where(k, y2, wy), np.where(k, z2, wz)
    nw = np.maximum(nw, n2)
    ok = nw > 0.0
    inv = 1.0 / np.sqrt(np.where(ok, nw, 1.0))
    wx = np.where(ok, wx * inv, 1.0)
    wy *= inv
    wz *= inv
    # Orthonormal complement (u, v) of w and the 2×2 projection [[m00, m01], [m01, m11]].
    k = np.abs(wx) > np.abs(wy)
    ux, uy, uz = np.where(k, -wz, 0.0), np.where(k, 0.0, wz), np.where(k, wx, -wy)
    iu = 1.0 / np.sqrt(ux * ux + uy * uy + uz * uz)
    ux *= iu
    uy *= iu
    uz *= iu
    vx, vy, vz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
    bu0 = b00 * ux + c01 * uy + c02 * uz
    bu1 = c01 * ux + b11 * uy + c12 * uz
    bu2 = c02 * ux + c12 * uy + b22 * uz
    m00 = ux * bu0 + uy * bu1 + uz * bu2
    m01 = vx * bu0 + vy * bu1 + vz * bu2
    m11 = (
        vx * (b00 * vx + c01 * vy + c02 * vz)
        + vy * (c01 * vx + b11 * vy + c12 * vz)
        + vz * (c02 * vx + c12 * vy + b22 * vz)
    )
    d = 0.5 * (m00 - m11)
    r = np.sqrt(d * d + m01 * m01)
    half = 0.5 * (m00 + m11)
    # (c, s): the eigenvector of the larger eigenvalue half + r in the (u, v) basis.
    ad = np.abs(d)
    nn = np.sqrt(2.0 * r * (r + ad))
    rep = ~(nn > 0.0)  # a repeated pair: any basis will do
    inn = 1.0 / np.where(rep, 1.0, nn)
    k = d >= 0.0
    c = np.where(rep, 1.0, np.where(k, (r + ad) * inn, m01 * inn))
    s = np.where(rep, 0.0, np.where(k, m01 * inn, (r + ad) * inn))
    # Eigenpairs of sg·B: (half - r, e_lo), (half + r, e_hi), (β, w); for sg = -1 the order flips.
    e_hi = (c * ux + s * vx, c * uy + s * vy, c * uz + s * vz)
    e_lo = (c * vx - s * ux, c * vy - s * uy, c * vz - s * uz)
    w = (wx, wy, wz)
    ps = p * sg
    evals = np.empty((F, 3))
    evals[:, 0] = q + ps * np.where(top, half - r, beta)
    evals[:, 1] = q + ps * (half + r)
    evals[:, 2] = q + ps * np.where(top, beta, half - r)
    V = np.empty((F, 3, 3))
    for i in range(3):
        V[:, i, 0] = np.where(top, e_lo[i], w[i])
        V[:, i, 1] = e_hi[i]
        V[:, i, 2] = np.where(top, w[i], e_lo[i])
    if flat.any():
        evals[flat] = q[flat, None]
        V[flat] = np.eye(3)
    return evals, V


def safe_inv(H: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Batched inverse of symmetric PSD matrices ``(F, k, k)`` that never raises.

    Each matrix is trace-normalized and given a ``1e-15`` ridge (so none is exactly
    singular); a non-finite or zero matrix gives NaN. Returns the inverses and a mask of the
    frames whose inverse is finite.
    """
    k = H.shape[-1]
    tr = np.trace(H, axis1=1, axis2=2)
    fine = np.isfinite(H).all(axis=(1, 2)) & (tr > 0)
    sc = np.where(fine, tr, 1.0)
    Hn = np.where(fine[:, None, None], H / sc[:, None, None], np.eye(k)) + 1e-15 * np.eye(k)
    inv, pd = spd_inverse(Hn)
    redo = np.flatnonzero(~pd)
    if redo.size:  # not numerically positive definite: LU with pivoting, as before
        inv[redo] = np.linalg.inv(Hn[redo])
    inv /= sc[:, None, None]
    fine &= np.isfinite(inv).all(axis=(1, 2))
    inv[~fine] = np.nan
    return inv, fine


def spd_inverse(A: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Inverse of symmetric positive definite ``(F, k, k)`` stacks by Cholesky, elementwise.

    ``A = L Lᵀ`` column by column, ``Y = L⁻¹`` by forward substitution, ``A⁻¹ = Yᵀ Y``, each
    entry a contiguous ``(F,)`` array: about ``k³ / 2`` elementwise operations instead of one
    LAPACK call per matrix (for ``k = 6`` and thousands of frames several times faster than
    ``np.linalg.inv``; Cholesky is backward stable on positive definite matrices). Only the
    lower triangle of ``A`` is read. Returns the inverses and a mask of the matrices whose pivots
    were all positive and finite; the others' entries are garbage for the caller to redo.
    """
    F, k = A.shape[0], A.shape[-1]
    L: list[list[FloatArray]] = [[np.zeros(0)] * k for _ in range(k)]
    ok = np.ones(F, dtype=bool)
    for j in range(k):
        s = np.array(A[:, j, j])
        for p in range(j):
            s -= L[j][p] * L[j][p]
        ok &= s > 0
        ljj = np.sqrt(np.where(s > 0, s, np.nan))
        L[j][j] = ljj
        for i in range(j + 1, k):
            col = np.array(A[:, i, j])
            for p in range(j):
                col -= L[i][p] * L[j][p]
            L[i][j] = col / ljj
    # Y = L⁻¹, lower triangular: Y[i][c] = (δ_ic - Σ_{c<=p<i} L[i][p] Y[p][c]) / L[i][i].
    Y: list[list[FloatArray]] = [[np.zeros(0)] * k for _ in range(k)]
    for i in range(k):
        Y[i][i] = 1.0 / L[i][i]
        for c in range(i):
            acc = L[i][c] * Y[c][c]
            for p in range(c + 1, i):
                acc += L[i][p] * Y[p][c]
            Y[i][c] = -acc / L[i][i]
    inv = np.empty((F, k, k))
    for a in range(k):
        for b in range(a + 1):
            acc = Y[a][a] * Y[a][b]  # Σ_{i >= a} Y[i][a] Y[i][b] (Y lower: i >= max(a, b) = a)
            for i in range(a + 1, k):
                acc = acc + Y[i][a] * Y[i][b]
            inv[:, a, b] = acc
            inv[:, b, a] = acc
    ok &= np.isfinite(inv).all(axis=(1, 2))
    return inv, ok
