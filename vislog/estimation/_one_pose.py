"""The discrete estimator for one frame (paper §3.1, §3.3): DLT, decomposition, refinement.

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
from vislog.estimation.refine import REFINE_COST_TOL, REFINE_STEP_TOL
from vislog.estimation.status import Status

FloatArray = NDArray[np.float64]

_TINY = float(np.finfo(float).tiny)
_SQRT2 = math.sqrt(2.0)
_QQ = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])
_EYE3 = np.eye(3)
_EYE6 = np.eye(6)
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
    """One frame's discrete estimate: the fields of :class:`DiscreteEstimate` for ``F = 1``.

    ``R`` ``(3, 3)`` is ``R_c0_c``, ``p`` ``(3,)`` ``p_c0_c`` (m), ``n`` ``(3,)`` the normal
    in ``c``, ``d`` m; ``R_all (2, 3, 3)``, ``p_all``, ``n_all`` ``(2, 3)`` the candidates.
    ``info`` ``(6, 6)`` and ``cost`` (px²) are the refinement's last Gauss-Newton normal matrix
    and final cost (None where not refined).
    """

    status: int
    R: FloatArray
    p: FloatArray
    n: FloatArray
    d: float
    R_all: FloatArray
    p_all: FloatArray
    n_all: FloatArray
    choice: int
    score: float
    runner_up: float
    eig_ratio: float
    iterations: int = 0
    info: FloatArray | None = None
    cost: float | None = None


def failed_pose(status: int, eig_ratio: float = math.nan) -> OnePose:
    """A frame without a usable pose: NaN numbers, candidate 0 (as the batched path)."""
    return OnePose(
        status=status, R=_NAN33, p=_NAN3, n=_NAN3, d=math.nan,
        R_all=np.full((2, 3, 3), np.nan), p_all=np.full((2, 3), np.nan),
        n_all=np.full((2, 3), np.nan), choice=0, score=math.nan, runner_up=math.nan,
        eig_ratio=eig_ratio,
    )  # fmt: skip


def hartley(u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray, float, float, float]:
    """Hartley normalization of ``n`` points: ``un, vn`` (mean distance √2), centroid, scale."""
    n = u.shape[0]
    cu = float(u.sum()) / n
    cv = float(v.sum()) / n
    du = u - cu
    dv = v - cv
    mean = float(np.sqrt(du * du + dv * dv).sum()) / n
    k = _SQRT2 / (mean if mean > 1e-300 else 1.0)
    return du * k, dv * k, cu, cv, k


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
    """One frame's current points, Hartley-normalized, with their monomials and moment ``Q1``."""

    u: FloatArray
    v: FloatArray
    cu: float
    cv: float
    k: float
    P: FloatArray
    Q1: FloatArray
    spread: float


def current(x: FloatArray) -> Current:
    """:class:`Current` of the ``(n, 2)`` points ``x``."""
    u, v, cu, cv, k = hartley(np.ascontiguousarray(x[:, 0]), np.ascontiguousarray(x[:, 1]))
    P = monomials(u, v)
    s = P.sum(axis=0)
    Q1 = s[_QQ].reshape(3, 3)
    sl = s.tolist()
    return Current(u, v, cu, cv, k, P, Q1, spread(sl[0], sl[3], sl[1]))


@dataclass(frozen=True, slots=True)
class ReferenceSide:
    """The reference points' share of the DLT, the same for every frame that sees them:
    Hartley weights ``Wt`` ``(3, n)`` (``u0, v0, u0² + v0²``), their spread, ``T0^-1`` and
    ``T0^-T T0^-1``."""

    Wt: FloatArray
    spread0: float
    T0i: FloatArray
    G0: FloatArray


def reference_side(x0: FloatArray) -> ReferenceSide:
    """:class:`ReferenceSide` of the ``(n, 2)`` reference points ``x0``."""
    u0n, v0n, c0u, c0v, k0 = hartley(np.ascontiguousarray(x0[:, 0]), np.ascontiguousarray(x0[:, 1]))
    T0i = _similarity_inv(c0u, c0v, k0)
    return ReferenceSide(
        Wt=np.stack([u0n, v0n, u0n * u0n + v0n * v0n]),
        spread0=spread(float(u0n @ u0n), float(v0n @ v0n), float(u0n @ v0n)),
        T0i=T0i,
        G0=T0i.T @ T0i,
    )


def homography(
    cur: Current, ref: ReferenceSide
) -> tuple[int, FloatArray, float, FloatArray, FloatArray, FloatArray]:
    """Eq. (4) by the batched DLT's steps: status, ``A`` (``σ2 = 1``, positive depth),
    ``eig_ratio``, ``eigh(A^T A)`` and the mean point ``(cx, cy, 1)``."""
    Qw = moments(ref.Wt @ cur.P)
    spread0 = ref.spread0
    Q1, Qa, Qb, Qr = cur.Q1, Qw[0], Qw[1], Qw[2]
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
    A = ref.T0i @ An @ _similarity(cur.cu, cur.cv, cur.k)
    if not finite(A):
        A = np.where(np.isfinite(A), A, 0.0)
    ev_A, V_A = sym3_eigh((A.T @ A)[None])
    s2 = float(ev_A[0, 1]) if ev_A[0, 1] > 0 else 1.0
    A = A / math.sqrt(s2)
    # Positive depth: sum_j x0_j^T A x_j > 0 from the cross moments (discrete._homography).
    crossm = np.stack([Qa[:, 2], Qb[:, 2], Q1[:, 2]])
    sgn = float(((ref.G0 @ An) * crossm).sum())
    if sgn < 0:
        A = -A
    xm = np.array([cur.cu, cur.cv, 1.0])
    return status, A, eig_ratio, ev_A[0] / s2, V_A[0], xm


def _cross(a: list[float], b: list[float]) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _mv(M: list[list[float]], v: list[float]) -> list[float]:
    return [r[0] * v[0] + r[1] * v[1] + r[2] * v[2] for r in M]


def decompose(
    A: FloatArray, xm: FloatArray, ev: FloatArray, V: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, bool]:
    """The two positive-depth ``(R, p/d, n)`` of ``A`` (:func:`~vislog.estimation.discrete.
    decompose_homography`, MASKS Alg. 5.2): ``(2, 3, 3)``, ``(2, 3)``, ``(2, 3)``, at_reference.

    On Python floats (3-vectors and 3×3 products are cheaper so than as numpy calls).
    """
    w0, w1, w2 = ev.tolist()
    s3sq = w0 / (w1 if w1 > 0 else 1.0)
    s1sq = w2 / (w1 if w1 > 0 else 1.0)
    spr = s1sq - s3sq
    if spr < AT_REFERENCE_TOL:
        U_, _, Vt_ = np.linalg.svd(A)
        R_polar = np.broadcast_to(U_ @ Vt_, (2, 3, 3)).copy()
        return R_polar, np.zeros((2, 3)), np.full((2, 3), np.nan), True
    Vl = V.tolist()
    v1 = [r[2] for r in Vl]
    v2 = [r[1] for r in Vl]
    v3 = [r[0] for r in Vl]
    c12 = _cross(v1, v2)
    if c12[0] * v3[0] + c12[1] * v3[1] + c12[2] * v3[2] < 0:
        v1, v2, v3 = [-e for e in v1], [-e for e in v2], [-e for e in v3]
    den = math.sqrt(spr)
    a = math.sqrt(max(1.0 - s3sq, 0.0))
    b = math.sqrt(max(s1sq - 1.0, 0.0))
    Al = A.tolist()
    Av2 = _mv(Al, v2)
    mx, my, mz = xm.tolist()
    Rs, pds, ns = [], [], []
    for sg in (1.0, -1.0):
        u = [(a * v1[i] + sg * b * v3[i]) / den for i in range(3)]
        Au = _mv(Al, u)
        n = _cross(v2, u)
        c = _cross(Av2, Au)
        # R = W U^T with W = [A v2, A u, (A v2) × (A u)], U = [v2, u, v2 × u].
        R = [[Av2[i] * v2[j] + Au[i] * u[j] + c[i] * n[j] for j in range(3)] for i in range(3)]
        side = -1.0 if n[0] * mx + n[1] * my + n[2] * mz < 0 else 1.0
        AR = [[Al[i][j] - R[i][j] for j in range(3)] for i in range(3)]
        Rs.append(R)
        ns.append([e * side for e in n])
        pds.append([e * side for e in _mv(AR, n)])
    return np.array(Rs), np.array(pds), np.array(ns), False


def pose_linear(cur: Current, ref: ReferenceSide, n_ref: FloatArray, d0: float) -> OnePose:
    """The paper's linear discrete estimate of one frame (:func:`estimate_pose_linear`)."""
    status, A, eig_ratio, ev_A, V_A, xm = homography(cur, ref)
    if status != Status.OK:
        return failed_pose(status, eig_ratio)
    Rs, pds, ns, at_ref = decompose(A, xm, ev_A, V_A)
    detA = float(A[0] @ cross(A[1], A[2]))
    d = d0 / detA if detA != 0 else math.copysign(math.inf, detA) * d0
    ps = pds * d
    scores = np.sqrt(((ns - Rs.transpose(0, 2, 1) @ n_ref) ** 2).sum(axis=1)).tolist()
    scores = [s if math.isfinite(s) else math.inf for s in scores]
    choice = 0 if scores[0] <= scores[1] else 1
    if not d > 0:
        out = failed_pose(Status.NO_SOLUTION, eig_ratio)
        out.choice = choice
        return out
    score, other = scores[choice], scores[1 - choice]
    if at_ref:
        status, score, other = Status.AT_REFERENCE, math.nan, math.nan
    return OnePose(
        status=status, R=Rs[choice], p=ps[choice], n=ns[choice], d=d, R_all=Rs, p_all=ps,
        n_all=ns, choice=choice, score=score, runner_up=other, eig_ratio=eig_ratio,
    )  # fmt: skip


def exp_so3(wx: float, wy: float, wz: float) -> FloatArray:
    """Rodrigues' formula (:func:`vislog.geometry.so3.exp_so3`) of one rotation vector, rad."""
    xx, yy, zz = wx * wx, wy * wy, wz * wz
    t2 = xx + yy + zz
    if t2 < 1e-12:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    bxy, bxz, byz = b * wx * wy, b * wx * wz, b * wy * wz
    return np.array(
        [
            [1.0 - b * (yy + zz), bxy - a * wz, bxz + a * wy],
            [bxy + a * wz, 1.0 - b * (xx + zz), byz - a * wx],
            [bxz - a * wy, byz + a * wx, 1.0 - b * (xx + yy)],
        ]
    )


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


def refine(
    est: OnePose,
    x: FloatArray,
    x0: FloatArray,
    n_ref: FloatArray,
    d0: float,
    focal: tuple[float, float],
    max_iterations: int = 10,
    scale: FloatArray | None = None,
) -> OnePose:
    """Gauss-Newton on the reprojection error (:func:`~vislog.estimation.refine.refine_pose`).

    ``est`` must be usable (``OK`` or ``AT_REFERENCE``); returns the refined estimate with the
    last step's ``J^T J`` (px²) and final cost (px²) where it moved (``iterations > 0``).
    ``scale (n,)``: ``1 / sigma`` of each point (1/px), dividing its residuals (then
    ``J^T W J`` and the cost are unitless, a χ²); None: residuals in px.
    """
    fx, fy = float(focal[0]), float(focal[1])
    X0 = reference_points(x0, n_ref, d0)
    xu = x[:, 0]
    xv = x[:, 1]
    Rcc0 = est.R.T.copy()
    t = -(Rcc0 @ est.p)
    u, v, iz = _project(X0, Rcc0, t)
    if scale is None:
        fxs: float | FloatArray = fx
        fys: float | FloatArray = fy
    else:
        fxs, fys = fx * scale, fy * scale
    r = np.concatenate([(u - xu) * fxs, (v - xv) * fys])
    cost = float(r @ r)
    R_lin, t_lin, cost_lin = Rcc0, t, cost
    iters = 0
    H = _EYE6
    c_prev = cost
    for step in range(max_iterations):
        J = design(u, v, iz, fx, fy, scale)
        H = J @ J.T
        g = J @ r
        Hd = H + (1e-12 * trace(H)) * _EYE6
        delta = -np.linalg.solve(Hd, g)
        dl = delta.tolist()
        dR = exp_so3(dl[0], dl[1], dl[2])
        Rcc0 = dR @ Rcc0
        t = dR @ t + delta[3:]
        u, v, iz = _project(X0, Rcc0, t)
        r = np.concatenate([(u - xu) * fxs, (v - xv) * fys])
        cost = float(r @ r)
        iters = step + 1
        if step >= 1:
            moving = (c_prev - cost) > REFINE_COST_TOL * c_prev and max(map(abs, dl)) > (
                REFINE_STEP_TOL
            )
            if not moving:
                break
        c_prev = cost
    if not cost <= cost_lin * (1.0 + 1e-9) + 1e-300:
        Rcc0, t, iters, cost = R_lin, t_lin, 0, cost_lin
    R = Rcc0.T
    p = -(R @ t)
    n = R.T @ n_ref
    d = d0 - float(p @ n_ref)
    return OnePose(
        status=Status.OK if d > 0 else Status.NO_SOLUTION, R=R, p=p, n=n, d=d,
        R_all=est.R_all, p_all=est.p_all, n_all=est.n_all, choice=est.choice, score=est.score,
        runner_up=est.runner_up, eig_ratio=est.eig_ratio, iterations=iters,
        info=H if iters > 0 else None, cost=cost if iters > 0 else None,
    )  # fmt: skip


def safe_inv(H: FloatArray) -> FloatArray | None:
    """:func:`~vislog.estimation._linalg.safe_inv` of one matrix (None where not finite)."""
    tr = trace(H)
    if not (tr > 0 and finite(H)):
        return None
    k = H.shape[0]
    inv = np.linalg.inv(H / tr + 1e-15 * np.eye(k)) / tr
    return inv if finite(inv) else None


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
        if scale is not None:
            sigma2 = 1.0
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
    if scale is not None:
        sigma2 = 1.0
    elif noise_px is None:
        ru = (u - x[:, 0]) * fx
        rv = (v - x[:, 1]) * fy
        sigma2 = float(ru @ ru + rv @ rv) / dof
    else:
        sigma2 = float(noise_px) ** 2
    inv = safe_inv(J @ J.T)
    return np.full((6, 6), np.nan) if inv is None else sigma2 * inv


def transfer_rms(
    R: FloatArray, p: FloatArray, x0: FloatArray, x: FloatArray, n_ref: FloatArray, d0: float,
    focal: tuple[float, float],
) -> float:  # fmt: skip
    """RMS transfer error, px (:func:`~vislog.estimation.reprojection.transfer_rms`)."""
    H = R.T @ (d0 * _EYE3 - np.outer(p, n_ref))
    XYZ = H @ np.column_stack([x0, np.ones(x0.shape[0])]).T
    iZ = 1.0 / XYZ[2]
    ru = (XYZ[0] * iZ - x[:, 0]) * focal[0]
    rv = (XYZ[1] * iZ - x[:, 1]) * focal[1]
    sq = ru * ru + rv * rv
    m = np.isfinite(sq)
    return math.sqrt(float(sq[m].sum()) / int(m.sum())) if m.any() else math.nan
