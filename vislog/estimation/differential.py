r"""Differential planar estimator (paper §3.2, corrected eq. (10)): image velocities -> (ω, v/d, n).

The paper's equations implemented here, in this project's names (``docs/conventions.md``):

- **Eq. (2)**, motion of a static point in the camera frame: :math:`\dot X = -(\hat\omega X + v)`
  where ``ω`` (rad/s) and ``v`` (m/s) are the camera's angular and linear velocity in the camera
  frame (``ω_c``, ``v_c = R_w_c^T ṗ_w_c``); ``\hat ω X = ω × X``.
- **Eq. (3)**, perspective projection: ``x = X / Z``, with ``e3 = (0, 0, 1)`` the optical axis.
- **Eq. (5)** and Proposition 2, the planar differential essential matrix (continuous
  homography): with the pad plane ``n^T X = d`` in the camera frame, ``Ẋ = -B X`` with

  .. math::  B = \hat\omega + \frac{1}{d} v n^T .

- **Eq. (6)**, Proposition 3, the planar differential epipolar constraint, for every normalized
  image point ``x`` with velocity ``ẋ``:

  .. math::  \dot x = -(I - x e_3^T) B x .

- **Eq. (7)**, the stacked constraints ``Ẋ = G b`` (``b = vec(B)`` row-major): two independent
  rows per point, rank 8 for points in general configuration (Proposition 4). Since
  ``(I - x e_3^T) x = 0``, ``B + ξI`` explains the same flow: ``I`` spans the kernel, and the
  least-squares solution is taken with minimum norm, ``B_L`` (``tr B_L = 0``).
  :func:`estimate_continuous_homography` solves it.
- **Theorem 1**, the kernel component: with ``γ1 ≥ γ2 ≥ γ3`` the eigenvalues of
  ``B_L + B_L^T``, ``B = B_L - (γ2/2) I`` gives ``λ2(B + B^T) = 0`` (Lemma 1: ``B + B^T`` has
  eigenvalues ``λ1 ≥ 0 = λ2 ≥ λ3``).
- **Eqs. (8)-(10)**, Theorem 2, the decomposition (:func:`decompose_continuous_homography`):
  with ``α = ||v/d||``, ``ṽ = (v/d)/√α`` and ``ñ = √α n``, the eigenpairs of ``B + B^T`` are
  (eq. (8)) ``λ1 = β + α``, ``u1 = (ṽ + ñ)/||ṽ + ñ||`` and ``λ3 = β - α``,
  ``u3 = (ṽ - ñ)/||ṽ - ñ||`` (``β = ṽ^T ñ``), so ``α = (λ1 - λ3)/2`` and (eq. (9))
  ``||ṽ + ñ||² = 2 λ1``, ``||ṽ - ñ||² = -2 λ3``. Eq. (10), as corrected (the printed
  equation is garbled):

  .. math::
     \tilde v_1 = \sqrt{\lambda_1/2}\, u_1 + \sqrt{-\lambda_3/2}\, u_3, \qquad
     \tilde n_1 = \sqrt{\lambda_1/2}\, u_1 - \sqrt{-\lambda_3/2}\, u_3, \qquad
     \hat\omega_1 = B - \tilde v_1 \tilde n_1^T ,

  the second solution swapping ``ṽ`` and ``ñ`` (``u3 → -u3``). Then ``n = ñ/||ñ||`` and
  ``v/d = ||ñ|| ṽ``. Because ``λ2 = 0`` exactly, ``ṽ ñ^T + ñ ṽ^T = B + B^T`` and
  ``B - ṽ ñ^T`` is exactly skew even with noise (the paper's projection onto so(3) is then the
  identity). Of the sign pairs ``(±ṽ, ±ñ)`` the one with positive depth (``n^T x > 0`` at the
  mean image point) is kept: two physically possible solutions remain, the true one and
  ``v⁺/d = s||v/d|| n``, ``n⁺ = s (v/d)/||v/d||`` with ``s = sign(v^T e3)`` (the paper's
  text has ``s = +1``, which holds only when ``v^T e3 > 0``).
- **§3.3**, disambiguation: the candidate whose normal is closer to a prior (from the discrete
  estimate, ``R_c0_c^T n_c0``, or from a known attitude) is chosen
  (:func:`estimate_velocity_planar`); the metric velocity is ``v = d (v/d)`` with ``d`` from
  the discrete estimator (Proposition 5).

References
----------
Shakernia, Ma, Koo, Sastry, CDC 1999, §3.2; Ma, Soatto, Košecká, Sastry, *An Invitation to 3-D
Vision*, §5.4 (continuous homography).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import (
    COLLINEAR_TOL,
    RANK_TOL,
    SCHUR_MIN_EIG,
    CurrentPoints,
    cross3,
    cross_rows,
    current_points,
    inv3,
    matvec,
    moments_from_rows,
    norm_last,
    safe_sqrt,
    similarity_inverse,
    similarity_matrix,
    sym3_eigh,
)
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.status import Status, StatusResult
from vislog.geometry.so3 import vee

__all__ = [
    "MIN_POINTS",
    "NO_TRANSLATION_TOL",
    "ContinuousHomographyEstimate",
    "PlanarVelocityEstimate",
    "decompose_continuous_homography",
    "estimate_continuous_homography",
    "estimate_velocity_planar",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Minimum number of points of the differential planar estimator.
MIN_POINTS = 4
#: ``λ1 - λ3`` (1/s) of ``B + B^T`` below which ``v ≈ 0`` and the normal is unobservable.
NO_TRANSLATION_TOL = 1e-9


@dataclass(frozen=True, slots=True, kw_only=True)
class ContinuousHomographyEstimate(StatusResult):
    """Result of :func:`estimate_continuous_homography`; arrays over frames ``F``.

    Unpacks as ``B, status, schur_min_eig = estimate_continuous_homography(...)``.

    Attributes
    ----------
    B : (F, 3, 3)
        ``B`` of eq. (5) with ``λ2(B + B^T) = 0`` (Theorem 1), 1/s; NaN where the status is not
        OK.
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes (``OK``, ``TOO_FEW_POINTS``,
        ``NONFINITE``, ``DEGENERATE``).
    schur_min_eig : (F,)
        See :class:`PlanarVelocityEstimate`.
    """

    B: FloatArray
    status: NDArray[np.int8]
    schur_min_eig: FloatArray

    def __iter__(self) -> Iterator[FloatArray | NDArray[np.int8]]:
        return iter((self.B, self.status, self.schur_min_eig))


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanarVelocityEstimate(StatusResult):
    """Batched result of the differential planar estimator; arrays over frames ``F``.

    Attributes
    ----------
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes; ``.ok`` and ``.reason()`` read them.
    B : (F, 3, 3)
        Continuous homography of eq. (5) with ``λ2(B + B^T) = 0``, 1/s.
    omega : (F, 3)
        Angular velocity of the camera in the camera frame, rad/s.
    v_over_d : (F, 3)
        Linear velocity over plane distance, camera frame, 1/s.
    n : (F, 3)
        Unit plane normal, camera frame (NaN when ``v ≈ 0``).
    omega_all, v_over_d_all, n_all : (F, 2, 3)
        The two positive-depth candidates (eq. (10) and its swap).
    choice : (F,) int64
        Chosen candidate.
    score, runner_up_score : (F,)
        ``||n_k - n_prior||`` of the chosen and the other candidate (NaN without a prior).
    schur_min_eig : (F,)
        Smallest eigenvalue of the 2×2 block of the trace-normalized Schur complement that
        determines ``B`` off its kernel (eq. (7) after eliminating the first two rows of ``B``):
        0 is degenerate (collinear points), well-conditioned frames are ~1e-3 or more; NaN for
        frames with too few points. The output table's ``velocity_cond`` column (planar).
    """

    status: NDArray[np.int8]
    B: FloatArray
    omega: FloatArray
    v_over_d: FloatArray
    n: FloatArray
    omega_all: FloatArray
    v_over_d_all: FloatArray
    n_all: FloatArray
    choice: NDArray[np.int64]
    score: FloatArray
    runner_up_score: FloatArray
    schur_min_eig: FloatArray


@_quiet
def estimate_continuous_homography(
    x: FloatArray, xdot: FloatArray, mask: BoolArray | None = None
) -> ContinuousHomographyEstimate:
    """Minimum-norm least squares for ``B`` (eq. (7)), then the ``γ2`` fix (Theorem 1).

    Parameters
    ----------
    x : (F, N, 2)
        Normalized image points.
    xdot : (F, N, 2)
        Their velocities, 1/s (normalized units per second).
    mask : (F, N) bool, optional
        Valid points; non-finite points or velocities are dropped automatically.

    Returns
    -------
    ContinuousHomographyEstimate
        ``B`` with ``λ2(B + B^T) = 0`` (NaN where the status is not OK), ``status`` and
        ``schur_min_eig``; unpacks as ``B, status, schur_min_eig``.

    Notes
    -----
    Per point, the two independent rows of :math:`\\hat x B x = -\\hat x \\dot x` are the two
    components of the flow equation (6). The points are Hartley-normalized (``x̃ = T x``,
    ``B̃ = T B T^{-1}``); the normal matrix ``M = C^T C`` has the block form
    ``[[Q1, 0, -Qa], [0, Q1, -Qb], [-Qa, -Qb, Qr]]`` of point moments and is solved by block
    elimination with 3×3 closed forms (no 9×9 solver); its kernel ``vec(I)`` is removed by taking
    the trace-free (minimum-norm) solution.

    Examples
    --------
    A pure rotation about the optical axis, ``ω = (0, 0, 0.5)`` rad/s: ``B = ω̂``.

    >>> import numpy as np
    >>> from vislog.estimation.differential import estimate_continuous_homography
    >>> x = np.array([[-0.2, -0.1], [0.3, -0.2], [0.1, 0.25], [-0.25, 0.2], [0.0, 0.05]])
    >>> xdot = 0.5 * np.column_stack([x[:, 1], -x[:, 0]])  # eq. (6) with B = ω̂
    >>> B, status, _ = estimate_continuous_homography(x[None], xdot[None])
    >>> status.tolist(), (np.round(B[0], 12) + 0.0).tolist()
    ([0], [[0.0, -0.5, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    """
    B, status, schur_min_eig, _, _ = _continuous_homography(x, xdot, mask)
    return ContinuousHomographyEstimate(B=B, status=status, schur_min_eig=schur_min_eig)


def _continuous_homography(
    x: FloatArray, xdot: FloatArray, mask: BoolArray | None, current: CurrentPoints | None = None
) -> tuple[FloatArray, NDArray[np.int8], FloatArray, tuple[FloatArray, FloatArray], FloatArray]:
    """:func:`estimate_continuous_homography` plus ``eigh(B + B^T)`` and the mean point."""
    x = np.asarray(x, dtype=np.float64)
    xdot = np.asarray(xdot, dtype=np.float64)
    if x.ndim != 3 or x.shape[-1] != 2 or xdot.shape != x.shape:
        raise ValueError(f"x and xdot must both have shape (F, N, 2); got {x.shape}, {xdot.shape}")
    F, N, _ = x.shape
    m = np.ones((F, N), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if m.shape != (F, N):
        raise ValueError(f"mask must have shape {(F, N)}, got {m.shape}")
    finite = np.isfinite(x[..., 0] + x[..., 1]) & np.isfinite(xdot[..., 0] + xdot[..., 1])
    dropped = (m & ~finite).any(axis=1)
    m = m & finite
    count = m.sum(axis=1)
    status = np.zeros(F, dtype=np.int8)
    few = count < MIN_POINTS
    status[few & dropped] = Status.NONFINITE
    status[few & ~dropped] = Status.TOO_FEW_POINTS
    cur = current if current is not None and np.array_equal(current.mask, m) else None
    if cur is None:
        cur = current_points(x, m)
    w, a, b, c, k = cur.w, cur.u, cur.v, cur.c, cur.k
    xd = xdot if m.all() else np.where(m[..., None], xdot, 0.0)
    ad = xd[..., 0] * k[:, None]
    bd = xd[..., 1] * k[:, None]
    # One matmul with the monomials of q = (a, b, 1): the moment matrices Qa, Qb, Qr (weights
    # w a, w b, w (a² + b²); Q1 is the current points') and the right-hand side C^T y with
    # y_j = (ḃ, -ȧ), whose blocks are (-Σȧq, -Σḃq, Σ(aȧ + bḃ)q).
    Wt = np.empty((F, 6, N))
    np.multiply(w, a, out=Wt[:, 0])
    np.multiply(w, b, out=Wt[:, 1])
    Wt[:, 2] = w * (a * a + b * b)
    Wt[:, 3] = -w * ad
    Wt[:, 4] = -w * bd
    Wt[:, 5] = w * (a * ad + b * bd)
    sums = Wt @ cur.P  # (F, 6, 6)
    Qw = moments_from_rows(sums[:, :3])
    Q1, Qa, Qb, Qr = cur.Q1, Qw[:, 0], Qw[:, 1], Qw[:, 2]
    G = sums[:, 3:][:, :, [2, 4, 5]]  # (F, 3, 3): row i is block i of g (q = P's a, b, 1)
    tr = 2.0 * np.trace(Q1, axis1=1, axis2=2) + np.trace(Qr, axis1=1, axis2=2)
    sc = np.where(tr > 0, tr, 1.0)
    Q1, Qa, Qb, Qr = (Q / sc[:, None, None] for Q in (Q1, Qa, Qb, Qr))
    G = G / sc[:, None, None]
    # Block elimination: b1 = Q1^-1 (g1 + Qa b3), b2 = Q1^-1 (g2 + Qb b3), S b3 = r3, where the
    # Schur complement S has the kernel e3 (the identity's third row), so b3[2] = 0 picks one
    # solution and the minimum-norm one follows by removing the trace below.
    Q1i, _ = inv3(Q1)
    Ga = Q1i @ Qa
    Gb = Q1i @ Qb
    S = Qr - Qa @ Ga - Qb @ Gb
    y1 = matvec(Q1i, G[:, 0])
    y2 = matvec(Q1i, G[:, 1])
    r3 = G[:, 2] + matvec(Qa, y1) + matvec(Qb, y2)
    s11, s12, s22 = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det2 = s11 * s22 - s12 * s12
    half_tr = 0.5 * (s11 + s22)
    schur_min_eig = half_tr - np.sqrt(
        np.maximum(half_tr * half_tr - det2, 0.0)
    )  # λmin of the 2×2 block
    safe = np.where(np.abs(det2) > 0, det2, np.finfo(float).tiny)
    b3 = np.zeros((F, 3))
    b3[:, 0] = (s22 * r3[:, 0] - s12 * r3[:, 1]) / safe
    b3[:, 1] = (s11 * r3[:, 1] - s12 * r3[:, 0]) / safe
    b1 = y1 + matvec(Ga, b3)
    b2 = y2 + matvec(Gb, b3)
    Bn = np.stack([b1, b2, b3], axis=1)
    # Thin configurations lose digits in the Schur complement: solve those frames on the full
    # least-squares problem instead (normal equations completed by the kernel direction, then
    # refinement on the true residual, the corrected semi-normal equations).
    hard = np.flatnonzero(schur_min_eig < SCHUR_MIN_EIG)
    if hard.size:
        Bn[hard] = _solve_full(a[hard], b[hard], ad[hard], bd[hard], w[hard])
    collinear = cur.spread < COLLINEAR_TOL
    schur_min_eig = np.where(collinear, 0.0, schur_min_eig)
    status[(status == Status.OK) & ((schur_min_eig < RANK_TOL) | collinear)] = Status.DEGENERATE
    # Back to the original coordinates: B = T^-1 B̃ T.
    BL = similarity_inverse(c, k) @ Bn @ similarity_matrix(c, k)
    BL = BL - (np.trace(BL, axis1=1, axis2=2) / 3.0)[:, None, None] * np.eye(3)
    BL = np.where(np.isfinite(BL), BL, 0.0)
    # One closed-form eigh (robust to repeated eigenvalues) serves both the γ2 fix and the
    # decomposition: B + B^T = BL + BL^T - γ2 I has the same eigenvectors.
    gam, U = sym3_eigh(BL + np.swapaxes(BL, 1, 2))
    B = BL - (gam[:, 1] / 2.0)[:, None, None] * np.eye(3)
    lam = gam - gam[:, 1:2]
    bad = status != Status.OK
    B[bad] = np.nan
    schur_min_eig[few] = np.nan
    xm = np.concatenate([c, np.ones((F, 1))], axis=1)
    return B, status, schur_min_eig, (lam, U), xm


def _solve_full(
    a: FloatArray, b: FloatArray, ad: FloatArray, bd: FloatArray, w: FloatArray
) -> FloatArray:
    """Minimum-norm least squares for ``B̃`` from the stacked rows (slow, exact); ``(F, 3, 3)``."""
    F = a.shape[0]
    C = cross_rows(a, b, a, b) * w[..., None, None]  # (F, N, 2, 9)
    y = np.stack([bd, -ad], axis=2) * w[..., None]
    C = C.reshape(F, -1, 9)
    yf = y.reshape(F, -1)
    M = np.matmul(np.swapaxes(C, 1, 2), C)
    tr = np.trace(M, axis1=1, axis2=2)
    scale = np.where(tr > 0, tr, 1.0)
    e = np.eye(3).reshape(9) / np.sqrt(3.0)
    Mc = M / scale[:, None, None] + np.outer(e, e) / 9.0 + 1e-14 * np.eye(9)
    Minv = np.linalg.inv(Mc)
    sol = matvec(Minv, matvec(np.swapaxes(C, 1, 2), yf) / scale[:, None])
    for _ in range(2):
        r = yf - matvec(C, sol)
        sol = sol + matvec(Minv, matvec(np.swapaxes(C, 1, 2), r) / scale[:, None])
    return sol.reshape(F, 3, 3)


@_quiet
def decompose_continuous_homography(
    B: FloatArray, x_mean: FloatArray, eig: tuple[FloatArray, FloatArray] | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """The two positive-depth decompositions ``B = ω̂ + (v/d) n^T`` (corrected eq. (10)).

    Parameters
    ----------
    B : (F, 3, 3)
        Continuous homography with ``λ2(B + B^T) = 0``.
    x_mean : (F, 3)
        A homogeneous image point (mean of the observed points) for the test ``n^T x > 0``.
    eig : (eigenvalues (F, 3), eigenvectors (F, 3, 3)), optional
        ``eigh(B + B^T)`` (ascending) if already computed.

    Returns
    -------
    omega : (F, 2, 3), v_over_d : (F, 2, 3), n : (F, 2, 3)
        Candidates. For ``v ≈ 0`` both are ``(vee(B), 0, NaN)``.
    no_translation : (F,) bool

    Notes
    -----
    With eigenvalues ``λ1 ≥ λ2 = 0 ≥ λ3`` and unit eigenvectors ``u1, u3`` of ``B + B^T``:
    :math:`\\tilde v_1 = \\sqrt{\\lambda_1/2} u_1 + \\sqrt{-\\lambda_3/2} u_3`,
    :math:`\\tilde n_1 = \\sqrt{\\lambda_1/2} u_1 - \\sqrt{-\\lambda_3/2} u_3`,
    :math:`\\hat\\omega_1 = B - \\tilde v_1 \\tilde n_1^T`; the second solution swaps
    :math:`\\tilde v` and :math:`\\tilde n`. Then :math:`n = \\tilde n / \\|\\tilde n\\|`,
    :math:`v/d = \\|\\tilde n\\| \\tilde v`, and the sign pair :math:`(-\\tilde v, -\\tilde n)`
    is taken where it gives positive depth.
    """
    F = B.shape[0]
    Bf = np.where(np.isfinite(B), B, 0.0)
    # ascending: λ3, λ2, λ1
    lam, U = sym3_eigh(Bf + np.swapaxes(Bf, 1, 2)) if eig is None else eig
    l1, l3 = lam[:, 2], lam[:, 0]
    u1, u3 = U[:, :, 2], U[:, :, 0]
    no_t = (l1 - l3) < NO_TRANSLATION_TOL
    a = safe_sqrt(l1 / 2.0)[:, None]
    b = safe_sqrt(-l3 / 2.0)[:, None]
    vt = a * u1 + b * u3
    nt = a * u1 - b * u3
    omegas = np.empty((F, 2, 3))
    vds = np.empty((F, 2, 3))
    ns = np.empty((F, 2, 3))
    # ω̂ = skew part of B - ṽ ñ^T, and vee(a b^T) = -(a × b) / 2.
    omega_B = vee(Bf)
    for kidx, (vv, nn) in enumerate(((vt, nt), (nt, vt))):
        norm_n = norm_last(nn)
        safe = np.where(norm_n > 0, norm_n, 1.0)[:, None]
        n = nn / safe
        vd = vv * safe
        side = np.where(np.einsum("fi,fi->f", n, x_mean) < 0, -1.0, 1.0)[:, None]
        omegas[:, kidx] = omega_B + 0.5 * cross3(vv, nn)
        ns[:, kidx] = n * side
        vds[:, kidx] = vd * side
    if np.any(no_t):
        omegas[no_t] = vee(Bf[no_t])[:, None]
        vds[no_t] = 0.0
        ns[no_t] = np.nan
    return omegas, vds, ns, no_t


@_quiet
def estimate_velocity_planar(
    x: FloatArray,
    xdot: FloatArray,
    mask: BoolArray | None = None,
    *,
    n_prior: FloatArray | None = None,
) -> PlanarVelocityEstimate:
    """The paper's differential planar estimator with disambiguation by a known normal.

    Eq. (7) and Theorem 1 by :func:`estimate_continuous_homography`, the two positive-depth
    decompositions of eq. (10) (:func:`decompose_continuous_homography`), and the choice of the
    one whose normal is closer to ``n_prior`` (§3.3). The result is ``v/d``: multiply by the
    distance ``d`` of the discrete estimator (Proposition 5) for the metric ``v``.

    Parameters
    ----------
    x, xdot : (F, N, 2)
        Normalized image points and their velocities (1/s).
    mask : (F, N) bool, optional
        Valid points; non-finite points or velocities are dropped automatically.
    n_prior : (3,) or (F, 3), optional
        Expected plane normal in the camera frame: from the discrete estimate
        (``R_c0_c^T n_c0``) or from a known attitude alone (``R_w_c^T n_w``). The candidate with
        the smaller ``||n - n_prior||`` is chosen. Without it, the candidate whose normal is
        closer to the optical axis is chosen (and the scores are NaN). A non-finite prior makes
        the frame ``NO_POSE``.

    Returns
    -------
    PlanarVelocityEstimate
        ``ω`` (rad/s), ``v/d`` (1/s) and ``n`` in the camera frame, both candidates, the choice
        and its scores.

    Examples
    --------
    A camera 2 m above a level pad (``n = e3``) moving at 0.3 m/s along ``x`` and 0.5 m/s toward
    the pad while yawing at 0.2 rad/s:

    >>> import numpy as np
    >>> from vislog.estimation.differential import estimate_velocity_planar
    >>> x = np.array([[-0.2, -0.1], [0.3, -0.2], [0.1, 0.25], [-0.25, 0.2], [0.0, 0.05]])
    >>> X = 2.0 * np.column_stack([x, np.ones(5)])  # on the plane Z = 2 m
    >>> omega, v = np.array([0.0, 0.0, 0.2]), np.array([0.3, 0.0, 0.5])
    >>> Xdot = -(np.cross(omega, X) + v)  # eq. (2)
    >>> xdot = (Xdot[:, :2] - x * Xdot[:, 2:]) / X[:, 2:]  # d/dt of eq. (3)
    >>> est = estimate_velocity_planar(x[None], xdot[None], n_prior=np.array([0.0, 0.0, 1.0]))
    >>> est.ok.tolist(), est.reason(0)
    ([True], 'ok')
    >>> (np.round(est.omega[0], 9) + 0.0).tolist(), (np.round(est.v_over_d[0], 9) + 0.0).tolist()
    ([0.0, 0.0, 0.2], [0.15, 0.0, 0.25])
    """
    return _velocity_planar(x, xdot, mask, n_prior=n_prior)


def _velocity_planar(
    x: FloatArray,
    xdot: FloatArray,
    mask: BoolArray | None,
    *,
    n_prior: FloatArray | None,
    current: CurrentPoints | None = None,
) -> PlanarVelocityEstimate:
    """:func:`estimate_velocity_planar`, reusing the current points' normalization ``current``.

    ``current`` is :func:`~vislog.estimation._linalg.current_points` of ``x`` under the points
    used, if already computed (ignored when its mask differs).
    """
    x = np.asarray(x, dtype=np.float64)
    B, status, schur_min_eig, eig, xm = _continuous_homography(x, xdot, mask, current)
    F = B.shape[0]
    omegas, vds, ns, no_t = decompose_continuous_homography(B, xm, eig)
    status = status.copy()
    status[(status == Status.OK) & no_t] = Status.NO_TRANSLATION
    if n_prior is None:
        prior = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (F, 3))
    else:
        prior = np.broadcast_to(np.asarray(n_prior, dtype=np.float64), (F, 3))
    scores = norm_last(ns - prior[:, None, :])
    scores = np.where(np.isfinite(scores), scores, np.inf)
    choice = np.argmin(scores, axis=1)
    idx = np.arange(F)
    omega = omegas[idx, choice]
    vd = vds[idx, choice]
    n = ns[idx, choice]
    score = scores[idx, choice]
    other = scores[idx, 1 - choice]
    if n_prior is None:
        score = np.full(F, np.nan)
        other = np.full(F, np.nan)
    else:
        no_prior = ~np.isfinite(prior).all(axis=1) & (status == Status.OK)
        status[no_prior] = Status.NO_POSE
        score = np.where(no_t, np.nan, score)
        other = np.where(no_t, np.nan, other)
    bad = (status != Status.OK) & (status != Status.NO_TRANSLATION)
    for arr in (omega, vd, n, score, other, omegas, vds, ns):
        arr[bad] = np.nan
    return PlanarVelocityEstimate(
        status=status,
        B=B,
        omega=omega,
        v_over_d=vd,
        n=n,
        omega_all=omegas,
        v_over_d_all=vds,
        n_all=ns,
        choice=choice.astype(np.int64),
        score=score,
        runner_up_score=other,
        schur_min_eig=schur_min_eig,
    )
