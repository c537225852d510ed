r"""Discrete planar estimator (paper §3.1, §3.3): homography to the reference image, then pose.

The paper's equations implemented here, in this project's names (``docs/conventions.md``):

- **Eq. (1)**, rigid motion: a point ``X`` in the current camera frame ``c`` has the coordinates
  ``X0 = R X + p`` in the reference camera frame ``c0``, with ``R = R_c0_c`` and ``p = p_c0_c``
  (m). (The paper's eq. (1) relates the camera and the inertial frame; its Proposition 1 applies
  it between "camera frame 0" and "camera frame 1", as here.)
- **Eq. (3)**, perspective projection: ``x = π(X) = X / Z`` (normalized image point, ``Z`` the
  depth), so ``Z x = X``.
- **Eq. (4)** and Proposition 1, the planar essential matrix (Euclidean homography): the pad
  plane is ``n^T X = d`` in ``c`` (unit ``n`` from the camera toward the pad, ``d > 0`` m), so

  .. math::  A = R + \frac{1}{d} p n^T, \qquad Z_0 x_0 = Z A x \quad(x_0 \sim A x).

  :func:`estimate_homography` finds ``A`` linearly from ``x_0 × A x = 0`` (≥ 4 points, no three
  collinear: the paper's "general configuration") and scales it to ``σ2(A) = 1``
  (``σ2(R + u n^T) = 1``), signed so that ``x0^T A x > 0`` (positive depth).
  :func:`decompose_homography` splits it into the two physically possible ``(R, p/d, n)``.
- **Proposition 5**, metric scale: with the reference plane ``n_c0^T X0 = d0``,
  ``det A = d0 / d``, so ``d = d0 / det A`` and ``p = d (p/d)``.
- **§3.3**, disambiguation: the known reference normal gives ``n ≈ R^T n_c0`` for the true
  solution; the candidate minimizing ``||n_k - R_k^T n_c0||`` is chosen.

:func:`estimate_pose_linear` is the paper's linear estimator (the steps above);
:func:`refine_pose` refines its pose by Gauss-Newton on the reprojection error
(:mod:`vislog.estimation.reprojection`).

References
----------
O. Shakernia, Y. Ma, T. J. Koo, S. Sastry, "Vision guided landing of an unmanned air vehicle",
IEEE CDC 1999, §3.1, §3.3.
Y. Ma, S. Soatto, J. Košecká, S. Sastry, *An Invitation to 3-D Vision*, Alg. 5.2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import (
    COLLINEAR_TOL,
    RANK_TOL,
    SCHUR_MIN_EIG,
    CurrentPoints,
    cross3,
    current_points,
    hartley_uv,
    inv3,
    matvec,
    moments_from_rows,
    norm_last,
    safe_sqrt,
    similarity_inverse,
    similarity_matrix,
    smallest_eigvecs,
    spread_ratio_uv,
    sym3_eigh,
    sym3_eigvals,
    sym3_null_vector,
)
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.discrete_result import DiscreteEstimate, HomographyEstimate
from vislog.estimation.refine import REFINE_COST_TOL, REFINE_STEP_TOL, refine_pose
from vislog.estimation.reprojection import (
    reference_points_3d,
    reprojection_residuals,
    reprojection_rms,
    transfer_rms,
)
from vislog.estimation.status import Status

__all__ = [
    "AT_REFERENCE_TOL",
    "GAP_TOL",
    "MIN_POINTS",
    "REFINE_COST_TOL",
    "REFINE_STEP_TOL",
    "DiscreteEstimate",
    "HomographyEstimate",
    "decompose_homography",
    "estimate_homography",
    "estimate_pose_linear",
    "reference_points_3d",
    "refine_pose",
    "reprojection_residuals",
    "reprojection_rms",
    "transfer_rms",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Minimum number of points of the discrete (homography) estimator.
MIN_POINTS = 4
#: Relative spread ``sigma1^2 - sigma3^2`` of A below which the camera is "at the reference".
AT_REFERENCE_TOL = 1e-10
#: The largest admissible ratio lambda1/lambda2 of the reduced moment matrix (above it the
#: null vector of the DLT is not distinguished from the next: a degenerate configuration).
GAP_TOL = 0.25


def _prepare(
    x: FloatArray, x0: FloatArray, mask: BoolArray | None
) -> tuple[FloatArray, FloatArray, BoolArray, NDArray[np.int8]]:
    """Validate; drop non-finite points; zero the masked-out ones; statuses of too few points.

    ``x0`` may be ``(N, 2)``: one set of reference points shared by all frames. It is returned
    as is when every point of every frame is used, else broadcast to ``(F, N, 2)``.
    """
    x = np.asarray(x, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    if x.ndim != 3 or x.shape[-1] != 2 or x0.shape not in (x.shape, x.shape[1:]):
        raise ValueError(
            f"x must have shape (F, N, 2) and x0 the same or (N, 2); got {x.shape} and {x0.shape}"
        )
    F, N, _ = x.shape
    m = np.ones((F, N), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if m.shape != (F, N):
        raise ValueError(f"mask must have shape {(F, N)}, got {m.shape}")
    # (a + b) is finite exactly when a and b are (coordinates never overflow).
    finite = np.isfinite(x[..., 0] + x[..., 1]) & np.isfinite(x0[..., 0] + x0[..., 1])
    dropped = (m & ~finite).any(axis=1)
    m = m & finite
    count = m.sum(axis=1)
    status = np.zeros(F, dtype=np.int8)
    few = count < MIN_POINTS
    status[few & dropped] = Status.NONFINITE
    status[few & ~dropped] = Status.TOO_FEW_POINTS
    if not m.all():
        x = np.where(m[..., None], x, 0.0)
        x0 = np.where(m[..., None], x0, 0.0)
    return x, x0, m, status


@_quiet
def estimate_homography(
    x: FloatArray, x0: FloatArray, mask: BoolArray | None = None
) -> HomographyEstimate:
    r"""Hartley-normalized DLT of the planar essential matrix ``A`` (eq. (4)), ``x0 ~ A x``.

    Parameters
    ----------
    x, x0 : (F, N, 2)
        Normalized current and reference image points (``x = X/Z``, eq. (3)), matched by
        index; ``x0`` may be ``(N, 2)``, the same reference points in every frame.
    mask : (F, N) bool, optional
        Valid correspondences; non-finite points are dropped automatically.

    Returns
    -------
    HomographyEstimate
        ``A`` (scaled so ``σ2(A) = 1``, signed so ``sum_j x0_j^T A x_j > 0``; NaN where the
        status is not OK), ``status`` and ``eig_ratio``; unpacks as ``A, status, eig_ratio``.

    Notes
    -----
    Proposition 1 gives ``Z0 x0 = Z A x`` for each point, so ``x0 × A x = \hat x_0 A x = 0``:
    two independent rows per correspondence. ``vec(A)`` (row-major) is the eigenvector of the
    smallest eigenvalue of the 9×9 normal matrix
    ``M = [[Q1, 0, -Qa], [0, Q1, -Qb], [-Qa, -Qb, Qr]]`` built from point moments
    (:func:`~vislog.estimation._linalg.moments_from_rows`). It is found exactly, without a 9×9
    eigen-solver: for an eigenvalue ``λ``, ``a1 = (Q1 - λ)^{-1} Qa a3``,
    ``a2 = (Q1 - λ)^{-1} Qb a3`` and ``a3`` spans the null space of the 3×3 Schur complement
    ``S(λ) = Qr - λ - Qa (Q1 - λ)^{-1} Qa - Qb (Q1 - λ)^{-1} Qb``; one Rayleigh-quotient
    update of ``λ`` (from ``λ = 0``) and a second solve converge to machine precision. This
    equals the last right-singular vector of the stacked DLT matrix (MASKS Alg. 5.2, step 1).

    Examples
    --------
    The camera moved 1 m straight toward a pad 2 m below the reference: ``A = diag(1, 1, 2)``.

    >>> import numpy as np
    >>> from vislog.estimation.discrete import estimate_homography
    >>> x0 = np.array([[-0.2, -0.1], [0.3, -0.2], [0.1, 0.25], [-0.25, 0.2], [0.0, 0.05]])
    >>> A, status, eig_ratio = estimate_homography(2.0 * x0[None], x0[None])
    >>> status.tolist(), bool(eig_ratio[0] < 1e-12)
    ([0], True)
    >>> (np.round(A[0], 12) + 0.0).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]
    """
    A, status, eig_ratio, _, _, _ = _homography(x, x0, mask)
    return HomographyEstimate(A=A, status=status, eig_ratio=eig_ratio)


def _homography(
    x: FloatArray, x0: FloatArray, mask: BoolArray | None, current: CurrentPoints | None = None
) -> tuple[FloatArray, NDArray[np.int8], FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`estimate_homography` plus the eigen-decomposition of ``A^T A`` and the mean point."""
    x, x0, m, status = _prepare(x, x0, mask)
    F, N, _ = x.shape
    cur = current if current is not None and np.array_equal(current.mask, m) else None
    if cur is None:
        cur = current_points(x, m)
    w, n, c, k = cur.w, cur.count, cur.c, cur.k
    # Moments of the current points q weighted by w times (u0, v0, u0² + v0²): one matmul.
    if x0.ndim == 2:
        # One set of reference points, all used in every frame: normalize it once.
        u0n, v0n, c0, k0 = hartley_uv(
            x0[None, :, 0].copy(), x0[None, :, 1].copy(), np.ones((1, N)), np.full(1, float(N))
        )
        Wt = np.stack([u0n, v0n, u0n * u0n + v0n * v0n], axis=1)  # (1, 3, N): broadcasts
        spread0 = np.broadcast_to(spread_ratio_uv(u0n, v0n, np.ones((1, N))), (F,))
        c0, k0 = np.broadcast_to(c0, (F, 2)), np.broadcast_to(k0, (F,))
    else:
        u0n, v0n, c0, k0 = hartley_uv(
            np.ascontiguousarray(x0[..., 0]), np.ascontiguousarray(x0[..., 1]), w, n
        )
        Wt = np.empty((F, 3, N))
        np.multiply(w, u0n, out=Wt[:, 0])
        np.multiply(w, v0n, out=Wt[:, 1])
        Wt[:, 2] = w * (u0n * u0n + v0n * v0n)
        spread0 = spread_ratio_uv(u0n, v0n, w)
    Qw = moments_from_rows(Wt @ cur.P)
    Q1, Qa, Qb, Qr = cur.Q1, Qw[:, 0], Qw[:, 1], Qw[:, 2]
    tr = 2.0 * np.trace(Q1, axis1=1, axis2=2) + np.trace(Qr, axis1=1, axis2=2)
    sc = np.where(tr > 0, tr, 1.0)[:, None, None]
    Q1, Qa, Qb, Qr = Q1 / sc, Qa / sc, Qb / sc, Qr / sc
    eye = np.eye(3)
    # Collinear points (in either image) leave the DLT rank deficient.
    collinear = (cur.spread < COLLINEAR_TOL) | (spread0 < COLLINEAR_TOL)
    lam = np.zeros(F)
    eig_ratio = np.full(F, np.nan)
    h = np.zeros((F, 9))
    rank_low = np.zeros(F, dtype=bool)
    ev0_mid = np.ones(F)
    for it in range(2):
        shift = lam[:, None, None] * eye if it else 0.0  # λ = 0 in the first step
        Q1i, _ = inv3(Q1 - shift)
        Ga = Q1i @ Qa
        Gb = Q1i @ Qb
        S = Qr - shift - Qa @ Ga - Qb @ Gb
        ev = sym3_eigvals(S)
        if it == 0:
            eig_ratio = ev[:, 0] / np.where(ev[:, 1] > 0, ev[:, 1], np.finfo(float).tiny)
            rank_low = ev[:, 1] < RANK_TOL
            ev0_mid = ev[:, 1]
        h3 = sym3_null_vector(S, ev[:, 0])
        h1 = matvec(Ga, h3)
        h2 = matvec(Gb, h3)
        h = np.concatenate([h1, h2, h3], axis=1)
        hh = np.einsum("fi,fi->f", h, h)
        h = h / np.sqrt(hh)[:, None]
        # The Rayleigh quotient of h: M h = (0, 0, S a3) for this h, so h^T M h / h^T h is
        # ev0 |h3|² / |h|² with the unit h3 (the next λ; unused after the last step).
        lam = np.maximum(ev[:, 0] / hh, 0.0)
    # Thin configurations: the 3×3 Schur complement loses digits to cancellation, so those frames
    # take the exact route: inverse iteration on the full 9×9 normal matrix.
    hard = np.flatnonzero(ev0_mid < SCHUR_MIN_EIG)
    if hard.size:
        Z = np.zeros((hard.size, 3, 3))
        q1, qa, qb, qr = Q1[hard], Qa[hard], Qb[hard], Qr[hard]
        M = np.block([[q1, Z, -qa], [Z, q1, -qb], [-qa, -qb, qr]])
        hh, l1, l2 = smallest_eigvecs(M)
        h[hard] = hh
        eig_ratio[hard] = l1 / np.where(l2 > 0, l2, np.finfo(float).tiny)
        rank_low[hard] = l2 < RANK_TOL
    degenerate = collinear | rank_low | (eig_ratio > GAP_TOL)
    status[(status == Status.OK) & degenerate] = Status.DEGENERATE
    An = h.reshape(F, 3, 3)
    A = similarity_inverse(c0, k0) @ An @ similarity_matrix(c, k)
    # sigma2 normalization from the eigenvalues of A^T A (closed form, robust when they repeat);
    # the eigen-decomposition is kept for the decomposition step.
    A = np.where(np.isfinite(A), A, 0.0)
    ev_A, V_A = sym3_eigh(np.swapaxes(A, 1, 2) @ A)
    s2 = np.where(ev_A[:, 1] > 0, ev_A[:, 1], 1.0)
    A = A / np.sqrt(s2)[:, None, None]
    ev_A = ev_A / s2[:, None]
    # Positive depth: sum_j x0_j^T A x_j > 0, from the cross moments sum_j x0n_j qn_j^T
    # (rows: third columns of Qa, Qb, Q1) and G = T0^-T A T^-1 = T0^-T T0^-1 An.
    cross = np.stack([Qa[:, :, 2], Qb[:, :, 2], Q1[:, :, 2]], axis=1)
    T0i = similarity_inverse(c0, k0)
    G = np.swapaxes(T0i, 1, 2) @ T0i @ An
    sgn = np.einsum("fij,fij->f", G, cross)
    A = A * np.where(sgn < 0, -1.0, 1.0)[:, None, None]
    bad = status != Status.OK
    A[bad] = np.nan
    eig_ratio[status == Status.TOO_FEW_POINTS] = np.nan
    eig_ratio[status == Status.NONFINITE] = np.nan
    xm = np.concatenate([c, np.ones((F, 1))], axis=1)
    return A, status, eig_ratio, ev_A, V_A, xm


@_quiet
def decompose_homography(
    A: FloatArray, x_mean: FloatArray, eig: tuple[FloatArray, FloatArray] | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """The two positive-depth decompositions ``A = R + (p/d) n^T`` (MASKS Alg. 5.2).

    Parameters
    ----------
    A : (F, 3, 3)
        Normalized planar essential matrix (``sigma2 = 1``).
    x_mean : (F, 3)
        A homogeneous image point in the current image (the mean of the observed points) used
        for the positive-depth test ``n^T x > 0``.
    eig : (eigenvalues (F, 3), eigenvectors (F, 3, 3)), optional
        ``eigh(A^T A)`` (ascending) if already computed.

    Returns
    -------
    R : (F, 2, 3, 3), p_over_d : (F, 2, 3), n : (F, 2, 3)
        The candidates; at the reference pose (``A ≈ R``) both are ``(R, 0, NaN)``.
    at_reference : (F,) bool
        ``sigma1^2 - sigma3^2 < AT_REFERENCE_TOL``.

    Notes
    -----
    With :math:`A^TA = V \\mathrm{diag}(\\sigma_1^2, 1, \\sigma_3^2) V^T`, ``det V = 1``,
    :math:`u_{1,2} = (\\sqrt{1-\\sigma_3^2} v_1 \\pm \\sqrt{\\sigma_1^2-1} v_3) /
    \\sqrt{\\sigma_1^2 - \\sigma_3^2}`, :math:`U_k = [v_2, u_k, \\hat v_2 u_k]`,
    :math:`W_k = [A v_2, A u_k, \\widehat{A v_2} A u_k]`, :math:`R_k = W_k U_k^T`,
    :math:`n_k = \\hat v_2 u_k`, :math:`p_k/d = (A - R_k) n_k`; the sign pair
    :math:`(-p_k/d, -n_k)` is taken where it gives positive depth.
    """
    F = A.shape[0]
    Af = np.where(np.isfinite(A), A, 0.0)
    # ascending: s3^2, s2^2 (=1), s1^2
    w, V = sym3_eigh(np.swapaxes(Af, 1, 2) @ Af) if eig is None else eig
    s3sq = w[:, 0] / np.where(w[:, 1] > 0, w[:, 1], 1.0)
    s1sq = w[:, 2] / np.where(w[:, 1] > 0, w[:, 1], 1.0)
    v1, v2, v3 = V[:, :, 2], V[:, :, 1], V[:, :, 0]
    detV = np.einsum("fi,fi->f", cross3(v1, v2), v3)
    flip = np.where(detV < 0, -1.0, 1.0)[:, None]
    v1, v2, v3 = v1 * flip, v2 * flip, v3 * flip
    spread = s1sq - s3sq
    at_ref = spread < AT_REFERENCE_TOL
    den = safe_sqrt(np.where(at_ref, 1.0, spread))[:, None]
    a = safe_sqrt(1.0 - s3sq)[:, None]
    b = safe_sqrt(s1sq - 1.0)[:, None]
    Rs = np.empty((F, 2, 3, 3))
    pds = np.empty((F, 2, 3))
    ns = np.empty((F, 2, 3))
    Av2 = matvec(Af, v2)
    for kidx, sgn in enumerate((1.0, -1.0)):
        u = (a * v1 + sgn * b * v3) / den
        u = np.where(at_ref[:, None], v1, u)
        Au = matvec(Af, u)
        U = np.stack([v2, u, cross3(v2, u)], axis=2)
        W = np.stack([Av2, Au, cross3(Av2, Au)], axis=2)
        R = W @ np.swapaxes(U, 1, 2)
        n = cross3(v2, u)
        pd = matvec(Af - R, n)
        side = np.where(np.einsum("fi,fi->f", n, x_mean) < 0, -1.0, 1.0)[:, None]
        Rs[:, kidx] = R
        ns[:, kidx] = n * side
        pds[:, kidx] = pd * side
    if np.any(at_ref):
        # A = R exactly: p = 0 and the normal is undefined; the rotation is the polar factor.
        U_, _, Vt_ = np.linalg.svd(Af[at_ref])
        Rref = U_ @ Vt_
        Rs[at_ref] = Rref[:, None]
        pds[at_ref] = 0.0
        ns[at_ref] = np.nan
    return Rs, pds, ns, at_ref


def _select(
    status: NDArray[np.int8],
    A: FloatArray,
    Rs: FloatArray,
    ps: FloatArray,
    ns: FloatArray,
    d: FloatArray,
    n_c0: FloatArray,
    eig_ratio: FloatArray,
    iterations: NDArray[np.int64],
    at_ref: BoolArray,
) -> DiscreteEstimate:
    F = A.shape[0]
    # ||n_k - R_k^T n_c0|| for both candidates.
    Rtn = np.einsum("fkji,j->fki", Rs, n_c0)
    scores = norm_last(ns - Rtn)
    scores = np.where(np.isfinite(scores), scores, np.inf)
    choice = np.argmin(scores, axis=1)
    idx = np.arange(F)
    R = Rs[idx, choice]
    p = ps[idx, choice]
    n = ns[idx, choice]
    score = scores[idx, choice]
    other = scores[idx, 1 - choice]
    status = status.copy()
    status[(status == Status.OK) & at_ref] = Status.AT_REFERENCE
    score = np.where(at_ref, np.nan, score)
    other = np.where(at_ref, np.nan, other)
    bad = (status != Status.OK) & (status != Status.AT_REFERENCE)
    for arr in (R, p, n, d, Rs, ps, ns, score, other):
        arr[bad] = np.nan
    return DiscreteEstimate(
        status=status,
        A=A,
        R=R,
        p=p,
        n=n,
        d=d,
        R_all=Rs,
        p_all=ps,
        n_all=ns,
        choice=choice.astype(np.int64),
        score=score,
        runner_up_score=other,
        eig_ratio=eig_ratio,
        iterations=iterations,
    )


@_quiet
def estimate_pose_linear(
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray | None = None,
    *,
    n_c0: FloatArray,
    d0: float,
) -> DiscreteEstimate:
    """The paper's linear discrete estimator: DLT, decomposition, disambiguation, metric scale.

    Eq. (4) by :func:`estimate_homography`, its two positive-depth decompositions
    (:func:`decompose_homography`), the choice by the reference normal (§3.3) and the metric
    scale ``d = d0 / det A`` (Proposition 5).

    Parameters
    ----------
    x, x0 : (F, N, 2)
        Normalized current and reference image points, matched by index; ``x0`` may be
        ``(N, 2)``, the same reference points in every frame (the common case of a pad whose
        features are all seen: their normalization is then computed once).
    mask : (F, N) bool, optional
        Valid correspondences (ragged counts per frame).
    n_c0 : (3,)
        Pad normal in the reference camera frame (normalized here); ``(0, 0, 1)`` for a
        reference image taken looking straight down at the pad.
    d0 : float
        Distance of the reference camera to the pad plane, m: the metric scale of ``p`` and
        ``d``.

    Returns
    -------
    DiscreteEstimate
        ``R = R_c0_c``, ``p = p_c0_c`` (m), ``n`` (in ``c``), ``d = d0 / det A`` (m); the
        candidate minimizing ``||n - R^T n_c0||`` is chosen.

    Examples
    --------
    The pad 2 m below the reference camera (``n_c0 = e3``); the camera then moved 0.3 m to the
    right and 1 m down toward the pad, without rotating:

    >>> import numpy as np
    >>> from vislog.estimation.discrete import estimate_pose_linear
    >>> x0 = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2], [0.05, 0.1]])
    >>> X0 = 2.0 * np.column_stack([x0, np.ones(5)])  # the pad points in c0, m
    >>> X = X0 - np.array([0.3, 0.0, 1.0])  # in the current camera frame (eq. (1), R = I)
    >>> x = X[:, :2] / X[:, 2:]  # eq. (3)
    >>> est = estimate_pose_linear(x[None], x0[None], n_c0=np.array([0.0, 0.0, 1.0]), d0=2.0)
    >>> est.ok.tolist(), est.reason(0)
    ([True], 'ok')
    >>> (np.round(est.p[0], 9) + 0.0).tolist(), np.round(est.d, 9).tolist()
    ([0.3, 0.0, 1.0], [1.0])
    >>> bool(np.allclose(est.R[0], np.eye(3)))
    True
    """
    return _pose_linear(x, x0, mask, n_c0=n_c0, d0=d0)


def _pose_linear(
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray | None,
    *,
    n_c0: FloatArray,
    d0: float,
    current: CurrentPoints | None = None,
) -> DiscreteEstimate:
    """:func:`estimate_pose_linear`, reusing the current points' normalization ``current``.

    ``current`` is :func:`~vislog.estimation._linalg.current_points` of ``x`` under the valid
    correspondences, if already computed (ignored when its mask differs).
    """
    n_ref = np.asarray(n_c0, dtype=np.float64)
    n_ref = n_ref / np.linalg.norm(n_ref)
    A, status, eig_ratio, ev_A, V_A, xm = _homography(x, x0, mask, current)
    Rs, pds, ns, at_ref = decompose_homography(A, xm, (ev_A, V_A))
    Af = np.where(np.isfinite(A), A, 0.0)
    detA = np.einsum("fi,fi->f", Af[:, 0], cross3(Af[:, 1], Af[:, 2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        d = d0 / detA
    nonpos = ~(d > 0) & (status == Status.OK)
    status = status.copy()
    status[nonpos] = Status.NO_SOLUTION
    ps = pds * d[:, None, None]
    return _select(
        status, A, Rs, ps, ns, d, n_ref, eig_ratio, np.zeros(A.shape[0], dtype=np.int64), at_ref
    )
