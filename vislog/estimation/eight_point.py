"""The differential ("continuous") 8-point algorithm of Ma, Košecká & Sastry (IJCV 2000), batched.

This is the general-scene baseline the paper compares its planar differential algorithm with
(Shakernia et al., CDC 1999, §4, Figs. 2-3). It follows MASKS Alg. 5.3 step by step (below;
``docs/evaluation.md`` compares it with the planar estimator) and returns the result in THIS
PAPER's convention.

Conventions
-----------
- Camera frame: optical (x right, y down, z along the optical axis).
- A static point ``X`` (camera frame) moves as ``Ẋ = −(ω̂ X + v)`` (paper eq. 2), where ``ω``
  (rad/s) and ``v`` are the camera's angular and linear velocity in the camera frame. MASKS
  writes ``Ẋ = +(ω̂ X + v)``; the algorithm below runs in the MASKS convention and negates
  ``(ω, v)`` at the very end.
- Image points are normalized ``x = (x1, x2, 1) = X / Z`` and image velocities ``u = ẋ`` are in
  normalized units per second (1/s). Only the direction of ``v`` is observable (unit vector).

Algorithm (MASKS convention)
----------------------------
1. Continuous epipolar constraint ``uᵀ v̂ x + xᵀ s x = 0`` with ``s = ½(ω̂v̂ + v̂ω̂)``. Row
   ``χ_j = [x×u, x1², 2x1x2, 2x1x3, x2², 2x2x3, x3²]`` times ``e = [v; s11 s12 s13 s22 s23 s33]``.
   ``e`` is the null vector of ``χ`` (N ≥ 8), computed as the eigenvector of the smallest
   eigenvalue of the column-equilibrated ``χᵀχ`` (9×9, stacked); scaled so ``‖e[0:3]‖ = 1``.
2. Projection of ``s`` onto the symmetric epipolar space: ``s = V1 diag(λ1, λ2, λ3) V1ᵀ``
   (descending, ``det V1 = +1``), ``σ1 = (2λ1+λ2−λ3)/3``, ``σ2 = (λ1+2λ2+λ3)/3``,
   ``σ3 = (2λ3+λ2−λ1)/3`` (the orthogonal projection onto ``λ2 = λ1 + λ3``).
3. ``λ = σ1 − σ3`` (``= ‖ω‖``), ``θ = arccos(−σ2/λ)``, ``V = V1 R_Yᵀ(θ/2 − π/2)``,
   ``U = −V R_Y(θ)``; four candidates ``(ω̂, v̂) = (U R_Z(±π/2) Σ_λ Uᵀ, V R_Z(±π/2) Σ_1 Vᵀ)`` and
   ``(V R_Z(±π/2) Σ_λ Vᵀ, U R_Z(±π/2) Σ_1 Uᵀ)``. Since ``Q R_Z(π/2) Σ_1 Qᵀ = hat(det(Q) Q e3)``
   for orthogonal ``Q``, the candidate vectors are read off the third columns of ``U`` and ``V``.
4. The candidate whose ``v*`` maximises ``v*ᵀ v0`` gives ``ω``; ``v = v0``.
5. The sign of ``e`` only flips ``v``; it is fixed by positive depth,
   ``Z_j = (x̂v)ᵀ x̂(u − ω̂x) / ‖x̂(u − ω̂x)‖²``: the majority of the ``Z_j`` must be positive.

Degenerate frames are data: a :class:`~vislog.estimation.status.Status` code per frame and NaN
outputs, never an exception. (Points on one plane, the landing pad's case, make ``χ`` rank
deficient: the reason the paper needs its planar estimators.) A rank-deficient constraint matrix whose flow is explained by a
pure rotation (including zero motion) is reported as ``NO_TRANSLATION`` with the rotation-only
least-squares ``ω`` (``v_dir`` NaN); any other rank deficiency is ``DEGENERATE``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.estimation.status import Status, StatusResult
from vislog.geometry.so3 import rot_y

__all__ = [
    "MIN_POINTS",
    "RANK_TOL",
    "ROTATION_FIT_TOL",
    "EightPointEstimate",
    "estimate_velocity_eight_point",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Minimum number of valid points.
MIN_POINTS = 8
#: A frame is rank deficient when ``σ8 / σ1`` of the equilibrated ``χ`` is below this. Since
#: ``χᵀχ`` squares the singular values, ratios below ~1e-7 cannot be resolved in float64.
RANK_TOL = 1e-6
#: A rank-deficient frame is ``NO_TRANSLATION`` when a pure rotation explains its flow to this
#: relative RMS residual.
ROTATION_FIT_TOL = 1e-6


@dataclass(frozen=True, slots=True, kw_only=True)
class EightPointEstimate(StatusResult):
    """Per-frame result of :func:`estimate_velocity_eight_point` (paper convention).

    Attributes
    ----------
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes; ``.ok`` (usable: ``OK``, or
        ``NO_TRANSLATION`` with a valid ``omega`` and NaN ``v_dir``) and ``.reason()`` read
        them.
    omega : (F, 3) float
        Camera angular velocity ω (rad/s), camera frame; NaN where not usable.
    v_dir : (F, 3) float
        Unit direction of the camera linear velocity v, camera frame; NaN unless ``OK``.
    cond : (F,) float
        Condition number of the 8-dimensional row space: ``σ1/σ8`` of the column-equilibrated
        constraint matrix ``χ`` (``inf`` when rank deficient, NaN when not computed). Large
        values mean the estimate is ill-conditioned. The output table's ``velocity_cond``
        column (eight-point).
    residual : (F,) float
        ``‖χ e‖/σ8`` (``≈ σ9/σ8``) of the equilibrated ``χ``: 0 for noise-free data, near 1
        when the null vector is not distinguishable from the next singular direction.
    n_points : (F,) int64
        Number of valid (masked-in and finite) points used.
    depth_positive : (F,) float
        Fraction of valid points with positive depth ``Z_j`` for the returned sign of ``v``.
    """

    status: NDArray[np.int8]
    omega: FloatArray
    v_dir: FloatArray
    cond: FloatArray
    residual: FloatArray
    n_points: NDArray[np.int64]
    depth_positive: FloatArray


def _chi_rows(x3: FloatArray, u3: FloatArray) -> FloatArray:
    """Rows ``χ_j`` of the continuous epipolar constraint; ``(F, N, 3) x2 -> (F, N, 9)``."""
    c = np.cross(x3, u3)
    x1, x2, x3c = x3[..., 0], x3[..., 1], x3[..., 2]
    q = np.stack([x1 * x1, 2 * x1 * x2, 2 * x1 * x3c, x2 * x2, 2 * x2 * x3c, x3c * x3c], axis=-1)
    return np.concatenate([c, q], axis=-1)


def _rotation_only_fit(
    x3: FloatArray, u3: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Least-squares ω of a pure rotation (MASKS convention) and its relative RMS residual.

    Pure rotation: ``u = (I − x e3ᵀ) ω̂ x = −(I − x e3ᵀ) x̂ ω`` (first two rows). Shapes
    ``(F, N, 3)``, weights ``(F, N)``; returns ``ω (F, 3)`` and ``rms(u − Jω)/rms(u)`` ``(F,)``
    (0 when both are 0).
    """
    F, N, _ = x3.shape
    xh = np.zeros((F, N, 3, 3))
    xh[..., 0, 1] = -x3[..., 2]
    xh[..., 0, 2] = x3[..., 1]
    xh[..., 1, 0] = x3[..., 2]
    xh[..., 1, 2] = -x3[..., 0]
    xh[..., 2, 0] = -x3[..., 1]
    xh[..., 2, 1] = x3[..., 0]
    P = np.eye(3) - x3[..., :, None] * np.array([0.0, 0.0, 1.0])
    J = -(P @ xh)[..., :2, :] * np.sqrt(w)[..., None, None]  # (F, N, 2, 3)
    r = u3[..., :2] * np.sqrt(w)[..., None]  # (F, N, 2)
    Jf = J.reshape(F, 2 * N, 3)
    rf = r.reshape(F, 2 * N)
    JtJ = np.swapaxes(Jf, 1, 2) @ Jf
    Jtr = np.einsum("fki,fk->fi", Jf, rf)
    omega = (np.linalg.pinv(JtJ) @ Jtr[..., None])[..., 0]
    res = rf - np.einsum("fki,fi->fk", Jf, omega)
    num = np.sqrt(np.sum(res * res, axis=1))
    den = np.sqrt(np.sum(rf * rf, axis=1))
    rel = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))
    return omega, rel


def _null_vector(chi: FloatArray) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
    """Step 1: the null vector ``e`` of ``χ (F, N, 9)``, its ``σ1/σ8``, rank test and residual."""
    # Step 1: null vector of χ via the column-equilibrated normal matrix χᵀχ (F, 9, 9).
    M = np.swapaxes(chi, 1, 2) @ chi
    dg = np.sqrt(np.einsum("fii->fi", M))
    dsafe = np.where(dg > 0, dg, 1.0)
    Mn = M / (dsafe[:, :, None] * dsafe[:, None, :])
    evals, evecs = np.linalg.eigh(Mn)
    lam_max = np.maximum(evals[:, -1], 0.0)
    lam8 = np.maximum(evals[:, 1], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.sqrt(lam_max / lam8)
    rank_def = ~(lam8 > (RANK_TOL**2) * lam_max)
    # Two steps of iterative refinement with the residual taken from χ itself (not χᵀχ): this
    # brings the null vector's error from ~eps·cond² (normal equations) down to ~eps·cond.
    chin = chi / dsafe[:, None, :]
    inv_l = np.where(evals[:, 1:] > 0, 1.0 / np.where(evals[:, 1:] > 0, evals[:, 1:], 1.0), 0.0)
    Q = evecs[:, :, 1:]
    en = evecs[:, :, 0]
    for _ in range(2):
        g = np.einsum("fni,fn->fi", chin, np.einsum("fni,fi->fn", chin, en))
        en = en - np.einsum("fik,fk->fi", Q, inv_l * np.einsum("fik,fi->fk", Q, g))
        en = en / np.linalg.norm(en, axis=1, keepdims=True)
    e = en / dsafe
    with np.errstate(divide="ignore", invalid="ignore"):
        residual = np.linalg.norm(np.einsum("fni,fi->fn", chin, en), axis=1) / np.sqrt(lam8)
    return e, cond, rank_def, residual


def _candidates(e: FloatArray) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Steps 2-4: ``(v_ok, ω, v)`` in MASKS convention from the null vectors ``e (F, 9)``."""
    F = e.shape[0]
    v_norm = np.linalg.norm(e[:, :3], axis=1)
    v_ok = v_norm > 1e-12 * np.linalg.norm(e, axis=1)
    vn_safe = np.where(v_ok, v_norm, 1.0)
    v0 = e[:, :3] / vn_safe[:, None]
    s6 = e[:, 3:] / vn_safe[:, None]
    S = np.empty((F, 3, 3))
    S[:, 0, 0], S[:, 0, 1], S[:, 0, 2] = s6[:, 0], s6[:, 1], s6[:, 2]
    S[:, 1, 0], S[:, 1, 1], S[:, 1, 2] = s6[:, 1], s6[:, 3], s6[:, 4]
    S[:, 2, 0], S[:, 2, 1], S[:, 2, 2] = s6[:, 2], s6[:, 4], s6[:, 5]

    # Step 2: eigen-decomposition of s (descending, det V1 = +1) and projection.
    ls, Vs = np.linalg.eigh(S)
    lam1, lam2, lam3 = ls[:, 2], ls[:, 1], ls[:, 0]
    V1 = Vs[:, :, ::-1].copy()
    flip = np.linalg.det(V1) < 0
    V1[flip, :, 2] *= -1.0
    sig1 = np.maximum((2 * lam1 + lam2 - lam3) / 3.0, 0.0)
    sig2 = (lam1 + 2 * lam2 + lam3) / 3.0
    sig3 = np.minimum((2 * lam3 + lam2 - lam1) / 3.0, 0.0)

    # Step 3: λ, θ and the four candidates (third columns of U and V).
    lam = sig1 - sig3
    theta = np.arctan2(2.0 * np.sqrt(sig1 * -sig3), -sig2)
    V = V1 @ np.swapaxes(rot_y(theta / 2.0 - np.pi / 2.0), 1, 2)
    U = -V @ rot_y(theta)
    detV = np.linalg.det(V)[:, None]
    detU = np.linalg.det(U)[:, None]
    ve = detV * V[:, :, 2]
    ue = detU * U[:, :, 2]
    # candidates (ω*, v*): (λ ue, ve), (−λ ue, −ve), (λ ve, ue), (−λ ve, −ue)
    w_cand = np.stack(
        [lam[:, None] * ue, -lam[:, None] * ue, lam[:, None] * ve, -lam[:, None] * ve], 1
    )
    v_cand = np.stack([ve, -ve, ue, -ue], axis=1)

    # Step 4: the candidate whose v* is closest to v0.
    k = np.argmax(np.einsum("fci,fi->fc", v_cand, v0), axis=1)
    omega_m = w_cand[np.arange(F), k]
    v_m = v0
    return v_ok, omega_m, v_m


def _sign_by_depth(
    x3: FloatArray,
    u3: FloatArray,
    m: BoolArray,
    n_valid: NDArray[np.int64],
    omega_m: FloatArray,
    v_m: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Step 5: ``v`` signed for positive depth, and the fraction of points in front."""
    # Step 5: sign of v by positive depth (a sign flip of e flips v only).
    r = u3 - np.cross(omega_m[:, None, :], x3)
    xr = np.cross(x3, r)
    xv = np.cross(x3, v_m[:, None, :])
    num = np.einsum("fni,fni->fn", xv, xr)
    den = np.einsum("fni,fni->fn", xr, xr)
    depth = num / np.where(den > 0, den, 1.0)
    n_pos = np.sum((depth > 0) & m, axis=1)
    n_neg = np.sum((depth < 0) & m, axis=1)
    tie_sign = np.sum(np.where(m, depth, 0.0), axis=1) < 0
    neg = (n_neg > n_pos) | ((n_neg == n_pos) & tie_sign)
    v_m = np.where(neg[:, None], -v_m, v_m)
    n_safe = np.maximum(n_valid, 1)
    depth_positive = np.where(neg, n_neg, n_pos) / n_safe
    return v_m, depth_positive


def estimate_velocity_eight_point(
    x: ArrayLike, xdot: ArrayLike, mask: ArrayLike | None = None
) -> EightPointEstimate:
    """Camera velocity (ω, direction of v) from image points and velocities of a general scene.

    The differential 8-point algorithm (Ma, Košecká, Sastry, IJCV 2000; MASKS Alg. 5.3;
    the steps in the module docstring), batched over frames with no per-frame Python loop.

    Parameters
    ----------
    x : (F, N, 2) float
        Normalized image points ``(x1, x2)`` (``K⁻¹``-undistorted pixel coordinates).
    xdot : (F, N, 2) float
        Normalized image velocities ``ẋ`` (1/s) of the same points.
    mask : (F, N) bool, optional
        Valid points (default: all). Masked-out rows contribute nothing; points with non-finite
        ``x`` or ``xdot`` are dropped as well.

    Returns
    -------
    EightPointEstimate
        Per frame: status, ``omega`` (rad/s) and unit ``v_dir`` in the camera frame in the
        paper's convention ``Ẋ = −(ω̂X + v)``, conditioning and residual.

    Examples
    --------
    Points at depths 2-4 m, the camera translating along ``x`` at 1 m/s and pitching at
    0.3 rad/s:

    >>> import numpy as np
    >>> from vislog.estimation.eight_point import estimate_velocity_eight_point
    >>> rng = np.random.default_rng(0)
    >>> X = np.column_stack([rng.uniform(-1, 1, (12, 2)), rng.uniform(2, 4, 12)])
    >>> omega, v = np.array([0.0, 0.3, 0.0]), np.array([1.0, 0.0, 0.0])
    >>> Xdot = -(np.cross(omega, X) + v)  # paper eq. (2)
    >>> x = X[:, :2] / X[:, 2:]
    >>> xdot = (Xdot[:, :2] - x * Xdot[:, 2:]) / X[:, 2:]
    >>> est = estimate_velocity_eight_point(x[None], xdot[None])
    >>> est.ok.tolist(), est.reason(0)
    ([True], 'ok')
    >>> (np.round(est.omega[0], 9) + 0.0).tolist(), (np.round(est.v_dir[0], 9) + 0.0).tolist()
    ([0.0, 0.3, 0.0], [1.0, 0.0, 0.0])

    Raises
    ------
    ValueError
        If the array shapes do not fit (a programming error, not a data condition).
    """
    xa = np.asarray(x, dtype=np.float64)
    ua = np.asarray(xdot, dtype=np.float64)
    if xa.ndim != 3 or xa.shape[-1] != 2:
        raise ValueError(f"x must have shape (F, N, 2), got {xa.shape}")
    if ua.shape != xa.shape:
        raise ValueError(f"xdot must have the shape of x {xa.shape}, got {ua.shape}")
    F, N, _ = xa.shape
    if mask is None:
        m_in = np.ones((F, N), dtype=bool)
    else:
        m_in = np.asarray(mask, dtype=bool)
        if m_in.shape != (F, N):
            raise ValueError(f"mask must have shape {(F, N)}, got {m_in.shape}")
    finite = np.all(np.isfinite(xa), axis=-1) & np.all(np.isfinite(ua), axis=-1)
    m = m_in & finite
    n_in = m_in.sum(axis=1)
    n_valid = m.sum(axis=1).astype(np.int64)
    wgt = m.astype(np.float64)

    x3 = np.concatenate([np.where(m[..., None], xa, 0.0), np.ones((F, N, 1))], axis=-1)
    u3 = np.concatenate([np.where(m[..., None], ua, 0.0), np.zeros((F, N, 1))], axis=-1)

    chi = _chi_rows(x3, u3) * wgt[..., None]
    e, cond, rank_def, residual = _null_vector(chi)
    v_ok, omega_m, v_m = _candidates(e)
    v_m, depth_positive = _sign_by_depth(x3, u3, m, n_valid, omega_m, v_m)

    # Paper convention Ẋ = −(ω̂X + v): negate both.
    omega = -omega_m
    v_dir = -v_m

    # Status per frame.
    status = np.full(F, Status.OK, dtype=np.int8)
    enough = n_valid >= MIN_POINTS
    status[(n_in < MIN_POINTS)] = Status.TOO_FEW_POINTS
    status[(n_in >= MIN_POINTS) & ~enough] = Status.NONFINITE
    bad_rank = enough & (rank_def | ~v_ok | ~np.all(np.isfinite(e), axis=1))
    omega_rot = np.full((F, 3), np.nan)
    if np.any(bad_rank):
        idx = np.flatnonzero(bad_rank)
        w_rot, rel = _rotation_only_fit(x3[idx], u3[idx], wgt[idx])
        pure = rel <= ROTATION_FIT_TOL
        status[idx[pure]] = Status.NO_TRANSLATION
        status[idx[~pure]] = Status.DEGENERATE
        omega_rot[idx[pure]] = 0.0 - w_rot[pure]  # 0.0 - : no negative zeros
    ok = status == Status.OK
    omega = np.where(ok[:, None], omega, omega_rot)
    v_dir = np.where(ok[:, None], v_dir, np.nan)
    cond = np.where(enough, np.where(rank_def, np.inf, cond), np.nan)
    residual = np.where(ok, residual, np.nan)
    depth_positive = np.where(ok, depth_positive, np.nan)
    return EightPointEstimate(
        status=status,
        omega=omega,
        v_dir=v_dir,
        cond=cond,
        residual=residual,
        n_points=n_valid,
        depth_positive=depth_positive,
    )
