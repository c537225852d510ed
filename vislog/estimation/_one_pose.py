"""The discrete estimator for one frame (paper §3.1, §3.3): DLT and decomposition (the
refinement is :mod:`vislog.estimation._one_refine`).

The batched code of :mod:`vislog.estimation.discrete` and :mod:`vislog.estimation.refine`,
step by step on one frame's valid points: ``(n,)`` numpy vectors for what runs over the points
and ``(3, 3)`` matrices (or Python floats) for the rest, so that no ``(F, ...)`` stack, mask
gather or per-frame validation is paid. Every step computes the same quantity as the batched
step of the same name (the same Hartley normalization, moment matrices, Schur complement and
Rayleigh updates for eq. (4), the same decomposition, disambiguation by the reference normal,
Proposition 5's scale and Gauss-Newton schedule), so the numbers agree with the batched path to
rounding (``tests/estimation/test_frame.py``). The DLT takes the points with equal weights; the
refinement and the pose covariance divide each residual by the point's sigma where the frame
has them (``scale = 1 / sigma``, :mod:`vislog.estimation.weights`), as the batched path does.

Shapes: ``x, x0`` ``(n, 2)`` normalized current and reference image points (finite, the ones
used), ``n_ref`` ``(3,)`` the unit pad normal in ``c0``, ``d0`` m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation import _floats as fl
from vislog.estimation._linalg import (
    COLLINEAR_TOL,
    RANK_TOL,
    SCHUR_MIN_EIG,
    smallest_eigvecs,
    sym3_eigh,
    sym3_eigvals,
    sym3_null_vector,
)
from vislog.estimation.discrete import AT_REFERENCE_TOL, GAP_TOL
from vislog.estimation.status import Status

FloatArray = NDArray[np.float64]

_TINY = float(np.finfo(float).tiny)
#: ``ndarray.sum``'s reduction without its Python wrapper (``a.sum(axis=k)`` is
#: ``np.add.reduce(a, axis=k)``; ``a.sum()`` is ``np.add.reduce(a, axis=None)``).
_SUM = np.add.reduce
_SQRT2 = math.sqrt(2.0)
_QQ = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])
_EYE3 = np.eye(3)
_NAN3 = np.full(3, np.nan)
_NAN33 = np.full((3, 3), np.nan)


def finite(a: FloatArray) -> bool:
    """Every entry of ``a`` finite (its sum is, unless the finite entries overflow it)."""
    return math.isfinite(float(a.sum()))


def trace(M: FloatArray) -> float:
    """Trace of a square matrix, summed left to right."""
    return float(sum(M.diagonal().tolist()))


@dataclass(slots=True)
class OnePose:
    """One frame's discrete estimate: the fields of :class:`DiscreteEstimate` for ``F = 1`` that
    the one-frame path reads.

    ``R`` ``(3, 3)`` is ``R_c0_c``, ``p`` ``(3,)`` ``p_c0_c`` (m), ``n`` ``(3,)`` the normal
    in ``c``, ``d`` m (the chosen candidate; the one-frame path reads no other).
    ``info`` ``(6, 6)`` and ``cost`` (px²) are the refinement's last Gauss-Newton normal matrix
    and final cost (None where not refined); ``rms_px`` the RMS reprojection error of the points
    at the returned pose, px (None where some point was not in front of the camera).
    """

    status: int
    R: FloatArray
    p: FloatArray
    n: FloatArray
    d: float
    choice: int
    score: float
    runner_up: float
    eig_ratio: float
    iterations: int = 0
    info: FloatArray | None = None
    cost: float | None = None
    rms_px: float | None = None


def failed_pose(status: int, eig_ratio: float = math.nan) -> OnePose:
    """A frame without a usable pose: NaN numbers, candidate 0 (as the batched path)."""
    return OnePose(
        status=status, R=_NAN33, p=_NAN3, n=_NAN3, d=math.nan,
        choice=0, score=math.nan, runner_up=math.nan,
        eig_ratio=eig_ratio,
    )  # fmt: skip


def hartley(x: FloatArray, out: FloatArray) -> tuple[float, float, float]:
    """Hartley normalization of the ``(n, 2)`` points ``x``: ``(un, vn)`` (mean distance √2)
    written into the rows of ``out`` ``(2, n)``; returns the centroid ``(cu, cv)`` and the scale.

    On the rows of ``xᵀ`` (each contiguous, so the sums of contiguous ``u`` and ``v`` vectors),
    elementwise on both rows at once."""
    n = x.shape[0]
    xt = x.T.copy()
    cu = float(_SUM(xt[0])) / n
    cv = float(_SUM(xt[1])) / n
    d = xt - np.array([[cu], [cv]])
    dd = d * d
    mean = float(_SUM(np.sqrt(dd[0] + dd[1]))) / n
    k = _SQRT2 / (mean if mean > 1e-300 else 1.0)
    np.multiply(d, k, out=out)
    return cu, cv, k


def monomials(u: FloatArray, v: FloatArray) -> FloatArray:
    """``(u², uv, u, v², v, 1)`` per point, ``(n, 6)`` (:func:`vislog.estimation._linalg.monomials`)."""
    return np.column_stack([u * u, u * v, u, v * v, v, np.ones_like(u)])


def moments(sums: FloatArray) -> FloatArray:
    """Monomial sums ``(R, 6)`` -> moment matrices ``(R, 3, 3)``."""
    return sums[:, _QQ].reshape(-1, 3, 3)


def spread(sxx: float, syy: float, sxy: float) -> float:
    """Smallest over largest eigenvalue of a 2×2 scatter (0 when collinear)."""
    half = 0.5 * (sxx + syy)
    rad = math.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    hi = half + rad
    return max(half - rad, 0.0) / hi if hi > 0 else 0.0


def inv3(M: FloatArray) -> FloatArray:
    """Inverse of a ``(3, 3)`` matrix by the adjugate (a zero determinant divides by ``tiny``)."""
    (a, b, c), (d, e, f), (g, h, i) = M.tolist()
    adj = [
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ]
    det = a * adj[0][0] + b * adj[1][0] + c * adj[2][0]
    return np.array(adj) / (det if det != 0 else _TINY)


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a × b`` of two 3-vectors."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _similarity(cu: float, cv: float, k: float) -> FloatArray:
    return np.array([[k, 0.0, -k * cu], [0.0, k, -k * cv], [0.0, 0.0, 1.0]])


def _similarity_inv(cu: float, cv: float, k: float) -> FloatArray:
    return np.array([[1.0 / k, 0.0, cu], [0.0, 1.0 / k, cv], [0.0, 0.0, 1.0]])


@dataclass(slots=True)
class Current:
    """One frame's current points, Hartley-normalized: ``u, v`` ``(n,)``, centroid, scale, the
    products ``P9`` ``(n, 9)`` of ``h = (u, v, 1)`` (``h_i h_j`` at ``3 i + j``: the monomials of
    every moment matrix), ``Q1 = Σ h hᵀ`` (rows of floats) and the spread of the points;
    ``W`` ``(6, n)`` the weights of the planar velocity's moments, rows 0 and 1 ``u, v``, the
    rest written by :func:`vislog.estimation._one_velocity.planar`."""

    u: FloatArray
    v: FloatArray
    cu: float
    cv: float
    k: float
    P9: FloatArray
    Q1: fl.Mat
    spread: float
    W: FloatArray


def current(x: FloatArray) -> Current:
    """:class:`Current` of the ``(n, 2)`` points ``x``."""
    n = x.shape[0]
    W = np.empty((6, n))
    cu, cv, k = hartley(x, W[:2])
    h = np.ones((n, 3))
    h[:, :2] = W[:2].T
    P9 = (h[:, :, None] * h[:, None, :]).reshape(n, 9)
    Q1 = fl.m3(_SUM(P9, axis=0).tolist())
    return Current(h[:, 0], h[:, 1], cu, cv, k, P9, Q1, spread(Q1[0][0], Q1[1][1], Q1[0][1]), W)


@dataclass(frozen=True, slots=True)
class ReferenceSide:
    """The reference points' share of the DLT and of the refinement, the same for every frame
    that sees them: Hartley weights ``Wt`` ``(3, n)`` (``u0, v0, u0² + v0²``), their spread,
    ``T0^-1`` and ``T0^-T T0^-1`` (rows of floats), the homogeneous points ``x0h`` ``(n, 3)``
    and the pad points in ``c0`` (m, :func:`reference_points`), homogeneous: ``X0h`` ``(n, 4)``."""

    Wt: FloatArray
    spread0: float
    T0i: fl.Mat
    G0: fl.Mat
    x0h: FloatArray
    X0h: FloatArray


def reference_side(x0: FloatArray, n_ref: FloatArray, d0: float) -> ReferenceSide:
    """:class:`ReferenceSide` of the ``(n, 2)`` reference points ``x0`` (pad normal ``n_ref``
    ``(3,)`` in ``c0``, distance ``d0`` m)."""
    uv0n = np.empty((2, x0.shape[0]))
    c0u, c0v, k0 = hartley(x0, uv0n)
    u0n, v0n = uv0n
    T0i = [[1.0 / k0, 0.0, c0u], [0.0, 1.0 / k0, c0v], [0.0, 0.0, 1.0]]
    return ReferenceSide(
        Wt=np.stack([u0n, v0n, u0n * u0n + v0n * v0n]),
        spread0=spread(float(u0n @ u0n), float(v0n @ v0n), float(u0n @ v0n)),
        T0i=T0i,
        G0=fl.mtm(T0i, T0i),
        x0h=np.column_stack([x0, np.ones(x0.shape[0])]),
        X0h=np.column_stack([reference_points(x0, n_ref, d0), np.ones(x0.shape[0])]),
    )


def _schur_step(
    Q1: fl.Mat, Qa: fl.Mat, Qb: fl.Mat, Qr: fl.Mat, lam: float
) -> tuple[fl.Mat, fl.Mat, fl.Mat]:
    """``Ga = (Q1 - λI)^-1 Qa``, ``Gb`` and the Schur complement ``S = Qr - λI - Qa Ga - Qb Gb``."""
    (a, b, c), (d, e, f), (g, h, i) = Q1
    Q1i = fl.inv3([[a - lam, b, c], [d, e - lam, f], [g, h, i - lam]])
    Ga = fl.mm(Q1i, Qa)
    Gb = fl.mm(Q1i, Qb)
    p0, p1, p2, p3, p4, p5, p6, p7, p8 = fl.mm9(Qa, Ga)
    q0, q1, q2, q3, q4, q5, q6, q7, q8 = fl.mm9(Qb, Gb)
    (r0, r1, r2), (r3, r4, r5), (r6, r7, r8) = Qr
    S = [
        [r0 - lam - p0 - q0, r1 - p1 - q1, r2 - p2 - q2],
        [r3 - p3 - q3, r4 - lam - p4 - q4, r5 - p5 - q5],
        [r6 - p6 - q6, r7 - p7 - q7, r8 - lam - p8 - q8],
    ]
    return Ga, Gb, S


def homography(
    cur: Current, ref: ReferenceSide
) -> tuple[int, fl.Mat, float, fl.Vec, fl.Mat, fl.Vec]:
    """Eq. (4) by the batched DLT's steps: status, ``A`` (``σ2 = 1``, positive depth),
    ``eig_ratio``, ``eigh(A^T A)`` (values, vectors as columns) and the mean point
    ``(cx, cy, 1)``; 3×3 algebra on floats, the frame's sums in one product."""
    try:
        return _homography_floats(cur, ref)
    except fl.FLOAT_ERRORS:  # overflowed or NaN sums: the numpy arithmetic handles them
        status, A, eig_ratio, ev, V, xm = _homography_arrays(cur, ref)
        return status, A.tolist(), eig_ratio, ev.tolist(), V.tolist(), xm.tolist()


def _homography_floats(
    cur: Current, ref: ReferenceSide
) -> tuple[int, fl.Mat, float, fl.Vec, fl.Mat, fl.Vec]:
    Qw = (ref.Wt @ cur.P9).tolist()
    Q1, Qa, Qb, Qr = cur.Q1, fl.m3(Qw[0]), fl.m3(Qw[1]), fl.m3(Qw[2])
    tr = 2.0 * fl.trace(Q1) + fl.trace(Qr)
    sc = tr if tr > 0 else 1.0
    Q1, Qa, Qb, Qr = fl.div(Q1, sc), fl.div(Qa, sc), fl.div(Qb, sc), fl.div(Qr, sc)
    collinear = cur.spread < COLLINEAR_TOL or ref.spread0 < COLLINEAR_TOL
    lam = 0.0
    eig_ratio, rank_low, ev_mid = math.nan, False, 1.0
    h: list[float] = []
    for it in range(2):
        Ga, Gb, S = _schur_step(Q1, Qa, Qb, Qr, lam)
        ev = fl.sym3_eigvals(S)
        if it == 0:
            eig_ratio = ev[0] / (ev[1] if ev[1] > 0 else _TINY)
            rank_low = ev[1] < RANK_TOL
            ev_mid = ev[1]
        h3 = fl.sym3_null_vector(S, ev[0])
        x0, x1, x2 = fl.mv(Ga, h3)
        y0, y1, y2 = fl.mv(Gb, h3)
        z0, z1, z2 = h3
        # |h|² summed from 0.0 in h's order (0.0 + a square is the square)
        hh = (
            x0 * x0 + x1 * x1 + x2 * x2 + y0 * y0 + y1 * y1 + y2 * y2 + z0 * z0 + z1 * z1
            + z2 * z2
        )  # fmt: skip
        sh = math.sqrt(hh)
        h = [x0 / sh, x1 / sh, x2 / sh, y0 / sh, y1 / sh, y2 / sh, z0 / sh, z1 / sh, z2 / sh]
        lam = max(ev[0] / hh, 0.0)
    if ev_mid < SCHUR_MIN_EIG:
        Z = np.zeros((3, 3))
        q1, qa, qb, qr = np.array(Q1), np.array(Qa), np.array(Qb), np.array(Qr)
        M = np.block([[q1, Z, -qa], [Z, q1, -qb], [-qa, -qb, qr]])
        hv, l1, l2 = smallest_eigvecs(M[None])
        h = hv[0].tolist()
        l1f, l2f = float(l1[0]), float(l2[0])
        eig_ratio = l1f / (l2f if l2f > 0 else _TINY)
        rank_low = l2f < RANK_TOL
    status = Status.DEGENERATE if (collinear or rank_low or eig_ratio > GAP_TOL) else Status.OK
    An = fl.m3(h)
    k, cu, cv = cur.k, cur.cu, cur.cv
    A = fl.mm(fl.mm(ref.T0i, An), [[k, 0.0, -k * cu], [0.0, k, -k * cv], [0.0, 0.0, 1.0]])
    if not fl.finite(A):
        A = [[a if math.isfinite(a) else 0.0 for a in r] for r in A]
    ev_A, V_A = fl.sym3_eigh(fl.mtm(A, A))
    s2 = ev_A[1] if ev_A[1] > 0 else 1.0
    A = fl.div(A, math.sqrt(s2))
    # Positive depth: sum_j x0_j^T A x_j > 0 from the cross moments (discrete._homography).
    GA = fl.mm(ref.G0, An)
    (g0, g1, g2), (g3, g4, g5), (g6, g7, g8) = GA
    sgn = (
        (g0 * Qa[0][2] + g3 * Qb[0][2] + g6 * Q1[0][2])
        + (g1 * Qa[1][2] + g4 * Qb[1][2] + g7 * Q1[1][2])
        + (g2 * Qa[2][2] + g5 * Qb[2][2] + g8 * Q1[2][2])
    )
    if sgn < 0:
        A = fl.scale(A, -1.0)
    return status, A, eig_ratio, [e / s2 for e in ev_A], V_A, [cu, cv, 1.0]


def _homography_arrays(
    cur: Current, ref: ReferenceSide
) -> tuple[int, FloatArray, float, FloatArray, FloatArray, FloatArray]:
    """:func:`homography` in numpy (the frames whose sums overflow or are NaN)."""
    Qw = moments(ref.Wt @ monomials(cur.u, cur.v))
    spread0 = ref.spread0
    Q1, Qa, Qb, Qr = np.array(cur.Q1), Qw[0], Qw[1], Qw[2]
    tr = 2.0 * trace(Q1) + trace(Qr)
    sc = tr if tr > 0 else 1.0
    Q1, Qa, Qb, Qr = Q1 / sc, Qa / sc, Qb / sc, Qr / sc
    collinear = cur.spread < COLLINEAR_TOL or spread0 < COLLINEAR_TOL
    lam = 0.0
    eig_ratio, rank_low, ev_mid = math.nan, False, 1.0
    h = np.zeros(9)
    for it in range(2):
        shift = lam * _EYE3
        Q1i = inv3(Q1 - shift)
        Ga = Q1i @ Qa
        Gb = Q1i @ Qb
        S = Qr - shift - Qa @ Ga - Qb @ Gb
        ev = sym3_eigvals(S[None])[0].tolist()
        if it == 0:
            eig_ratio = ev[0] / (ev[1] if ev[1] > 0 else _TINY)
            rank_low = ev[1] < RANK_TOL
            ev_mid = ev[1]
        h3 = sym3_null_vector(S[None], np.array([ev[0]]))[0]
        h = np.concatenate([Ga @ h3, Gb @ h3, h3])
        hh = float(h @ h)
        h = h / math.sqrt(hh)
        lam = max(ev[0] / hh, 0.0)
    if ev_mid < SCHUR_MIN_EIG:
        Z = np.zeros((3, 3))
        M = np.block([[Q1, Z, -Qa], [Z, Q1, -Qb], [-Qa, -Qb, Qr]])
        hv, l1, l2 = smallest_eigvecs(M[None])
        h = hv[0]
        l1f, l2f = float(l1[0]), float(l2[0])
        eig_ratio = l1f / (l2f if l2f > 0 else _TINY)
        rank_low = l2f < RANK_TOL
    status = Status.DEGENERATE if (collinear or rank_low or eig_ratio > GAP_TOL) else Status.OK
    An = h.reshape(3, 3)
    A = np.array(ref.T0i) @ An @ _similarity(cur.cu, cur.cv, cur.k)
    if not finite(A):
        A = np.where(np.isfinite(A), A, 0.0)
    ev_A, V_A = sym3_eigh((A.T @ A)[None])
    s2 = float(ev_A[0, 1]) if ev_A[0, 1] > 0 else 1.0
    A = A / math.sqrt(s2)
    crossm = np.stack([Qa[:, 2], Qb[:, 2], Q1[:, 2]])
    sgn = float(((np.array(ref.G0) @ An) * crossm).sum())
    if sgn < 0:
        A = -A
    xm = np.array([cur.cu, cur.cv, 1.0])
    return status, A, eig_ratio, ev_A[0] / s2, V_A[0], xm


def decompose(
    A: fl.Mat, xm: fl.Vec, ev: fl.Vec, V: fl.Mat
) -> tuple[list[fl.Mat], list[fl.Vec], list[fl.Vec], bool]:
    """The two positive-depth ``(R, p/d, n)`` of ``A`` (:func:`~vislog.estimation.discrete.
    decompose_homography`, MASKS Alg. 5.2): two of each, and at_reference.

    On Python floats (3-vectors and 3×3 products are cheaper so than as numpy calls).
    """
    w0, w1, w2 = ev
    s3sq = w0 / (w1 if w1 > 0 else 1.0)
    s1sq = w2 / (w1 if w1 > 0 else 1.0)
    spr = s1sq - s3sq
    nan3 = [math.nan] * 3
    if spr < AT_REFERENCE_TOL:
        U_, _, Vt_ = np.linalg.svd(np.array(A))
        R_polar = (U_ @ Vt_).tolist()
        return [R_polar, R_polar], [[0.0] * 3, [0.0] * 3], [nan3, nan3], True
    v1 = [r[2] for r in V]
    v2 = [r[1] for r in V]
    v3 = [r[0] for r in V]
    if fl.dot(fl.cross(v1, v2), v3) < 0:
        v1, v2, v3 = [-e for e in v1], [-e for e in v2], [-e for e in v3]
    den = math.sqrt(spr)
    a = math.sqrt(max(1.0 - s3sq, 0.0))
    b = math.sqrt(max(s1sq - 1.0, 0.0))
    Av2 = fl.mv(A, v2)
    mx, my, mz = xm
    Rs, pds, ns = [], [], []
    for sg in (1.0, -1.0):
        sb = sg * b
        u = [
            (a * v1[0] + sb * v3[0]) / den,
            (a * v1[1] + sb * v3[1]) / den,
            (a * v1[2] + sb * v3[2]) / den,
        ]
        Au = fl.mv(A, u)
        n = fl.cross(v2, u)
        c = fl.cross(Av2, Au)
        # R = W U^T with W = [A v2, A u, (A v2) × (A u)], U = [v2, u, v2 × u].
        (p0, p1, p2), (q0, q1, q2), (c0, c1, c2) = Av2, Au, c
        (e0, e1, e2), (f0, f1, f2), (g0, g1, g2) = v2, u, n
        R = [
            [p0 * e0 + q0 * f0 + c0 * g0, p0 * e1 + q0 * f1 + c0 * g1, p0 * e2 + q0 * f2 + c0 * g2],
            [p1 * e0 + q1 * f0 + c1 * g0, p1 * e1 + q1 * f1 + c1 * g1, p1 * e2 + q1 * f2 + c1 * g2],
            [p2 * e0 + q2 * f0 + c2 * g0, p2 * e1 + q2 * f1 + c2 * g1, p2 * e2 + q2 * f2 + c2 * g2],
        ]
        side = -1.0 if n[0] * mx + n[1] * my + n[2] * mz < 0 else 1.0
        Rs.append(R)
        ns.append([e * side for e in n])
        pds.append([e * side for e in fl.mv(fl.sub(A, R), n)])
    return Rs, pds, ns, False


def pose_linear(cur: Current, ref: ReferenceSide, n_ref: FloatArray, d0: float) -> OnePose:
    """The paper's linear discrete estimate of one frame (:func:`estimate_pose_linear`)."""
    status, A, eig_ratio, ev_A, V_A, xm = homography(cur, ref)
    if status != Status.OK:
        return failed_pose(status, eig_ratio)
    Rs, pds, ns, at_ref = decompose(A, xm, ev_A, V_A)
    detA = fl.dot(A[0], fl.cross(A[1], A[2]))
    d = d0 / detA if detA != 0 else math.copysign(math.inf, detA) * d0
    ps = [[e * d for e in pd] for pd in pds]
    nr = n_ref.tolist()
    scores = []
    for R, (n0, n1, n2) in zip(Rs, ns, strict=True):
        r0, r1, r2 = fl.mtv(R, nr)
        # |n - R^T n_ref|, summed as sum() from 0 did (0 + x is x for a square x)
        s = math.sqrt((n0 - r0) ** 2 + (n1 - r1) ** 2 + (n2 - r2) ** 2)
        scores.append(s if math.isfinite(s) else math.inf)
    choice = 0 if scores[0] <= scores[1] else 1
    if not d > 0:
        out = failed_pose(Status.NO_SOLUTION, eig_ratio)
        out.choice = choice
        return out
    score, other = scores[choice], scores[1 - choice]
    if at_ref:
        status, score, other = Status.AT_REFERENCE, math.nan, math.nan
    return OnePose(
        status=status, R=np.array(Rs[choice]), p=np.array(ps[choice]), n=np.array(ns[choice]),
        d=d, choice=choice, score=score, runner_up=other,
        eig_ratio=eig_ratio,
    )  # fmt: skip


def reference_points(x0: FloatArray, n_ref: FloatArray, d0: float) -> FloatArray:
    """``X0 = d0 x0 / (n^T x0)`` in ``c0``, ``(n, 3)`` m (:func:`reference_points_3d`)."""
    xh = np.column_stack([x0, np.ones(x0.shape[0])])
    return d0 * xh / (xh @ n_ref)[:, None]


def _project(X0: FloatArray, Rcc0: FloatArray, t: FloatArray) -> tuple[FloatArray, ...]:
    X = X0 @ Rcc0.T + t
    Z = X[:, 2]
    if not float(np.abs(Z).min()) > 1e-12:
        Z = np.where(np.abs(Z) > 1e-12, Z, 1e-12)
    iz = 1.0 / Z
    return X[:, 0] * iz, X[:, 1] * iz, iz


_SIGNS_X = np.array([-1.0, 1.0, -1.0, 1.0, 1.0, -1.0])[:, None]
_SIGNS_Y = np.array([-1.0, 1.0, 1.0, 1.0, 1.0, -1.0])[:, None]


def design(
    u: FloatArray, v: FloatArray, iz: FloatArray, fx: float, fy: float,
    scale: FloatArray | None = None,
) -> FloatArray:  # fmt: skip
    """``J^T`` ``(6, 2n)`` of the pixel residuals in the left perturbation ``(δ, ε)``.

    The ``u`` rows ``f_x (-uv, 1 + u², -v, 1/Z, 0, -u/Z)``, then the ``v`` rows
    ``f_y (-(1 + v²), uv, u, 0, 1/Z, -v/Z)`` (eq. (3) differentiated); each point's columns
    times ``scale (n,)`` (``1 / sigma``, 1/px) where given.
    """
    zero = np.zeros_like(u)
    uv_ = u * v
    Jx = np.array([uv_, 1.0 + u * u, v, iz, zero, u * iz])
    Jy = np.array([1.0 + v * v, uv_, u, zero, iz, v * iz])
    if scale is not None:
        Jx = Jx * scale
        Jy = Jy * scale
    return np.concatenate([Jx * (fx * _SIGNS_X), Jy * (fy * _SIGNS_Y)], axis=1)


def safe_inv(H: FloatArray) -> FloatArray | None:
    """:func:`~vislog.estimation._linalg.safe_inv` of one matrix (None where not finite)."""
    tr = trace(H)
    if not (tr > 0 and finite(H)):
        return None
    k = H.shape[0]
    inv = np.linalg.inv(H / tr + 1e-15 * np.eye(k)) / tr
    return inv if finite(inv) else None


def transfer_rms(
    R: FloatArray, p: FloatArray, side: ReferenceSide, x: FloatArray, n_ref: FloatArray,
    d0: float, focal: tuple[float, float],
) -> float:  # fmt: skip
    """RMS transfer error, px (:func:`~vislog.estimation.reprojection.transfer_rms`), of the
    reference points ``side.x0h`` ``(n, 3)`` to ``x`` ``(n, 2)``."""
    Rl, pl, nl = R.tolist(), p.tolist(), n_ref.tolist()
    M = [[(d0 if i == j else 0.0) - pl[i] * nl[j] for j in range(3)] for i in range(3)]
    XYZ = side.x0h @ np.array(fl.mtm(Rl, M)).T
    r = (XYZ[:, :2] / XYZ[:, 2:] - x) * focal
    sq = (r * r).sum(axis=1)
    total = float(sq.sum())
    if math.isfinite(total):
        return math.sqrt(total / sq.shape[0])
    m = np.isfinite(sq)
    return math.sqrt(float(sq[m].sum()) / int(m.sum())) if m.any() else math.nan
