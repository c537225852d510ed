r"""Per-frame covariances of the discrete pose and the differential velocities (first order).

**Pose** (:func:`pose_covariance_c`). The refined pose minimizes the reprojection error of the
pad's reference points (:func:`~vislog.estimation.refine.refine_pose`): ``X = R_c_c0 X0 + t``,
perturbed on the left, ``R_c_c0 ← exp(δ) R_c_c0``, ``t ← exp(δ) t + ε`` (camera frame). With
``J`` the ``2N × 6`` Jacobian of the pixel residuals ``f ⊙ (π(X_j) - x_j)`` (eq. (3)) in
``(δ, ε)`` at the estimate, the covariance is the Gauss-Newton one, ``σ² (J^T J)^{-1}``, with
``σ²`` the known pixel noise variance or ``||r||² / (2N - 6)`` of the residuals. (For the linear
pose of ``refine=False`` the same expression is the bound it would attain if it were efficient:
optimistic.) Where the points carry pixel standard deviations ``σ_j`` (a *whitened* frame,
:mod:`vislog.estimation.weights`), the residuals are divided by them and the covariance is
``s² (J^T W J)^{-1}``, ``W = diag(1 / σ_j²)``: the same weights as the refinement's, scaled by
the a-posteriori variance factor ``s² = max(r^T W r / (2N - 6), 1)`` (``s² = 1`` where
``noise_px`` is given). The front ends' sigmas are the image noise's share of a corner's error
(``docs/video.md``), a lower bound on it: the factor lets the residuals widen the covariance
where the corners are worse than their sigmas say (blur, a marker's fixed offsets), never
narrow it below the sigmas.

**Velocity, paper's route** (:func:`planar_velocity_cov`). The 8-dof ``B`` of eq. (7) is a local
reparametrization of ``(v, ω, n)`` (``n`` a unit vector, 2 dof) through eq. (5), so to first
order the planar estimator's ``(v, ω)`` has the covariance of the 8-parameter least squares of
eq. (6) in ``(v, ω, n)`` at its estimate, marginalized over ``n``; ``σ²`` from the residuals
has ``2N - 8`` degrees of freedom. The distance ``d`` of the pose scales ``v = d (v/d)``: its
variance ``n^T Σ_ε n`` adds ``(v/d)(v/d)^T var(d)``.

**Frames** (:func:`pose_cov_body`, :func:`velocity_cov_body`). The output's error states are
``[δθ_b, δp_w]`` with ``R_w_b,true = R_w_b exp(δθ_b)`` and ``p_w_b,true = p_w_b + δp_w``, and
``[v_b, ω_b]``: from ``R_w_b = R_w_c0 R_c_c0^T R_b_c^T`` and ``p_w_b = R_w_c0 p_c0_c + p_w_c0 -
R_w_b p_b_c``, ``δθ_b = -R_b_c δ`` and ``δp_w = -R_w_c ε - R_w_b [p_b_c]_× R_b_c δ``; from
``ω_b = R_b_c ω_c`` and ``v_b = R_b_c v_c - ω_b × p_b_c``, ``[v_b, ω_b] = T [v_c, ω_c]`` with
``T = [[R_b_c, [p_b_c]_× R_b_c], [0, R_b_c]]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import cross3, safe_inv
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.pose_aided import flow_design
from vislog.estimation.reprojection import reference_points_3d
from vislog.geometry.so3 import hat

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "planar_velocity_cov",
    "pose_cov_body",
    "pose_covariance",
    "pose_covariance_c",
    "velocity_cov_body",
]


@_quiet
def pose_covariance_c(
    R_c0_c: FloatArray,
    p_c0_c: FloatArray,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    *,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float],
    noise_px: float | None = None,
    sigma_px: FloatArray | None = None,
    whitened: BoolArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Gauss-Newton covariance of the pose error ``(δ, ε)`` (module docstring).

    Parameters
    ----------
    R_c0_c : (F, 3, 3), p_c0_c : (F, 3)
        The estimated pose of the current camera in ``c0`` (eq. (1)), m.
    x, x0 : (F, N, 2)
        Normalized current and reference image points (``x0`` may be ``(N, 2)``).
    mask : (F, N) bool
        The correspondences used.
    n_c0 : (3,)
        Pad normal in ``c0``.
    d0 : float
        Reference distance, m.
    focal_px : (float, float)
        ``(f_x, f_y)``: residuals in pixels.
    noise_px : float, optional
        Known pixel noise standard deviation; default: from the residuals, ``2N - 6`` dof.
    sigma_px, whitened : (F, N), (F,), optional
        Each point's sigma (px) and the whitened frames
        (:func:`~vislog.estimation.weights.effective_sigma`): their residuals are divided by
        the sigmas and their ``σ²`` is 1.

    Returns
    -------
    cov : (F, 6, 6)
        Covariance of ``(δ, ε)``: rad² and m²; NaN where the pose is not finite or fewer than 4
        points were used.
    sigma2 : (F,)
        The pixel noise variance used, px².
    """
    n_ref = np.asarray(n_c0, dtype=np.float64)
    n_ref = n_ref / np.linalg.norm(n_ref)
    x0 = np.asarray(x0, dtype=np.float64)
    # Finiteness of the reference points once (x0 may be one (N, 2) set for every frame).
    fin0 = np.isfinite(x0[..., 0] + x0[..., 1])
    m = np.asarray(mask, dtype=bool) & np.isfinite(x[..., 0] + x[..., 1]) & fin0
    x0 = np.broadcast_to(x0, x.shape)
    good = np.isfinite(R_c0_c).all(axis=(1, 2)) & np.isfinite(p_c0_c).all(axis=1)
    count = m.sum(axis=1)
    good &= count >= 4
    Rs = np.where(good[:, None, None], R_c0_c, np.eye(3))
    ps = np.where(good[:, None], p_c0_c, 0.0)
    X0 = reference_points_3d(np.where(m[..., None], x0, 0.0), n_ref, d0)
    # X = R_c_c0 X0 + t with R_c_c0 = R_c0_c^T, t = -R_c_c0 p: row vectors times R_c0_c
    # (stacked matmuls; einsum without optimize is several times slower here).
    t = -(ps[:, None, :] @ Rs)
    X = X0 @ Rs + t
    Z = X[..., 2]
    iz = 1.0 / np.where(np.abs(Z) > 1e-12, Z, 1e-12)
    u = X[..., 0] * iz
    v = X[..., 1] * iz
    fx, fy = float(focal_px[0]), float(focal_px[1])
    w = m.astype(np.float64)
    if sigma_px is not None:
        w = np.where(m, 1.0 / np.asarray(sigma_px, dtype=np.float64), 0.0)
    N = u.shape[1]
    fxw, fyw = fx * w, fy * w
    D = np.zeros((u.shape[0], 6, 2 * N))  # J^T: the x rows, then the y rows
    uv_ = u * v
    D[:, 0, :N] = -uv_ * fxw
    D[:, 1, :N] = (1.0 + u * u) * fxw
    D[:, 2, :N] = -v * fxw
    D[:, 3, :N] = iz * fxw
    D[:, 5, :N] = -u * iz * fxw
    D[:, 0, N:] = -(1.0 + v * v) * fyw
    D[:, 1, N:] = uv_ * fyw
    D[:, 2, N:] = u * fyw
    D[:, 4, N:] = iz * fyw
    D[:, 5, N:] = -v * iz * fyw
    H = D @ np.swapaxes(D, 1, 2)
    if noise_px is None:
        ru = np.where(m, u - x[..., 0], 0.0) * fx
        rv = np.where(m, v - x[..., 1], 0.0) * fy
        if sigma_px is not None:  # whitened residuals (w is 1 in the frames without sigmas)
            ru, rv = ru * w, rv * w
        sigma2 = (np.einsum("fn,fn->f", ru, ru) + np.einsum("fn,fn->f", rv, rv)) / np.maximum(
            2 * count - 6, 1
        )
    else:
        sigma2 = np.full(x.shape[0], float(noise_px) ** 2)
    if whitened is not None:
        sigma2 = np.where(whitened, _variance_factor(sigma2, noise_px), sigma2)
    Hinv, fine = safe_inv(H)
    good &= fine
    cov = sigma2[:, None, None] * Hinv
    cov[~good] = np.nan
    sigma2 = np.where(good, sigma2, np.nan)
    return cov, sigma2


def _variance_factor(chi2_dof: FloatArray, noise_px: float | None) -> FloatArray:
    """The factor of ``(J^T W J)^{-1}`` in a whitened frame (module docstring): the residuals'
    ``χ² / (2N - 6)`` but at least 1, or 1 where ``noise_px`` is given (it then stands only for
    the points without a sigma)."""
    if noise_px is not None:
        return np.ones_like(chi2_dof)
    return np.maximum(chi2_dof, 1.0)


def pose_covariance(
    R_c0_c: FloatArray,
    p_c0_c: FloatArray,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    usable: BoolArray,
    *,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float],
    noise_px: float | None = None,
    information: FloatArray | None = None,
    cost: FloatArray | None = None,
    sigma_px: FloatArray | None = None,
    whitened: BoolArray | None = None,
) -> FloatArray:
    """:func:`pose_covariance_c` of the ``usable`` frames, reusing the refinement's information.

    ``information`` and ``cost`` are :func:`~vislog.estimation.refine.refine_pose_information`'s
    (``J^T J`` of the last Gauss-Newton step, the final cost): where finite, the covariance is
    ``σ² (J^T J)^{-1}`` with ``σ² = cost / (2N - 6)`` (or ``noise_px²``; in the ``whitened``
    frames, whose information is ``J^T W J`` with the ``sigma_px`` weights and whose cost is a
    χ², the variance factor of the module docstring) at no
    extra cost; the other usable frames (``refine=False``, or a kept linear pose) get
    :func:`pose_covariance_c`. Returns ``(F, 6, 6)``, NaN where not ``usable``.
    """
    F = x.shape[0]
    cov = np.full((F, 6, 6), np.nan)
    if information is not None and cost is not None:
        count = np.asarray(mask, dtype=bool).sum(axis=1)
        if noise_px is None:
            sigma2 = cost / np.maximum(2 * count - 6, 1)
        else:
            sigma2 = np.full(F, float(noise_px) ** 2)
        if whitened is not None:
            sigma2 = np.where(whitened, _variance_factor(sigma2, noise_px), sigma2)
        cov = sigma2[:, None, None] * safe_inv(information)[0]
    cov[~usable] = np.nan
    redo = np.flatnonzero(usable & ~np.isfinite(cov).all(axis=(1, 2)))
    if redo.size:
        x0r = x0 if np.ndim(x0) == 2 else x0[redo]
        cov[redo] = pose_covariance_c(
            R_c0_c[redo], p_c0_c[redo], x[redo], x0r, mask[redo], n_c0=n_c0, d0=d0,
            focal_px=focal_px, noise_px=noise_px,
            sigma_px=None if sigma_px is None else sigma_px[redo],
            whitened=None if whitened is None else whitened[redo],
        )[0]  # fmt: skip
    return cov


@_quiet
def planar_velocity_cov(
    x: FloatArray,
    xdot: FloatArray,
    mask: BoolArray,
    *,
    omega: FloatArray,
    v_over_d: FloatArray,
    n: FloatArray,
    d: FloatArray,
    focal_px: tuple[float, float],
    flow_noise_pxps: float | None = None,
    pose_cov: FloatArray | None = None,
) -> FloatArray:
    """First-order covariance of the paper's planar ``(v, ω)`` (camera frame), ``(F, 6, 6)``.

    Parameters
    ----------
    x, xdot : (F, N, 2)
        Normalized image points and velocities (1/s).
    mask : (F, N) bool
        The points used.
    omega, v_over_d, n : (F, 3)
        The planar estimate (:func:`~vislog.estimation.differential.estimate_velocity_planar`):
        rad/s, 1/s and its unit normal (NaN when ``v ≈ 0``: then the normal's two columns are
        dropped and ``(v, ω)`` come from the 6-parameter system at ``n = 0``).
    d : (F,)
        The pose's distance to the plane, m.
    focal_px : (float, float)
        ``(f_x, f_y)``.
    flow_noise_pxps : float, optional
        Known flow noise (px/s); default from the residuals with ``2N - 8`` dof.
    pose_cov : (F, 6, 6), optional
        Pose error covariance ``(δ, ε)``: adds the share of ``var(d) = n^T Σ_ε n``.

    Returns
    -------
    (F, 6, 6)
        Covariance of ``(v, ω)``, (m/s)², (rad/s)²; NaN where the inputs are not finite.
    """
    F = x.shape[0]
    m = np.asarray(mask, dtype=bool) & np.isfinite(x).all(axis=2) & np.isfinite(xdot).all(axis=2)
    count = m.sum(axis=1)
    good: BoolArray = np.asarray(
        np.isfinite(omega).all(axis=1)
        & np.isfinite(v_over_d).all(axis=1)
        & np.isfinite(d)
        & (count >= 4)
    )
    no_n: BoolArray = np.asarray(~np.isfinite(n).all(axis=1))
    nn = np.where(no_n[:, None], 0.0, n)
    dd = np.where(good, d, 1.0)
    v = np.where(good[:, None], v_over_d, 0.0) * dd[:, None]
    om = np.where(good[:, None], omega, 0.0)
    xs = np.where(m[..., None], x, 0.0)
    w = m.astype(np.float64)
    xh = np.concatenate([xs, np.ones_like(xs[..., :1])], axis=-1)
    rho = np.einsum("fnk,fk->fn", xh, nn) / dd[:, None]
    w2 = np.concatenate([w, w], axis=1)
    D6 = flow_design(xs, rho, focal_px)
    # Normal tangent directions t1, t2 ⟂ n: ∂flow/∂α = -P_j v (t^T x_j) / d.
    ref = np.where(np.abs(nn[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    t1 = cross3(nn, ref)
    t1 = t1 / np.maximum(np.linalg.norm(t1, axis=1), 1e-300)[:, None]
    t2 = cross3(nn, t1)
    f = np.asarray(focal_px, dtype=np.float64)
    Pv = np.concatenate([(v[:, 0:1] - xs[..., 0] * v[:, 2:3]) * f[0],
                         (v[:, 1:2] - xs[..., 1] * v[:, 2:3]) * f[1]], axis=1)  # fmt: skip
    Dn = np.stack(
        [-Pv * np.tile(np.einsum("fnk,fk->fn", xh, t), 2) / dd[:, None] for t in (t1, t2)],
        axis=1,
    )
    D = np.concatenate([D6, Dn], axis=1) * w2[:, None, :]  # (F, 8, 2N)
    H = D @ np.swapaxes(D, 1, 2)
    pred = (np.concatenate([v, om], axis=1)[:, None, :] @ D6)[:, 0]
    y = np.concatenate([xdot[..., 0] * f[0], xdot[..., 1] * f[1]], axis=1)
    r = np.where(w2 > 0, y - pred, 0.0)
    if flow_noise_pxps is None:
        sigma2 = np.einsum("fk,fk->f", r, r) / np.maximum(2 * count - 8, 1)
    else:
        sigma2 = np.full(F, float(flow_noise_pxps) ** 2)
    cov = safe_inv(H)[0][:, :6, :6]
    if np.any(no_n):
        cov[no_n] = safe_inv(H[no_n, :6, :6])[0]
    cov = sigma2[:, None, None] * cov
    if pose_cov is not None:
        Se = np.asarray(pose_cov, dtype=np.float64)[:, 3:, 3:]
        var_d = np.einsum("fi,fij,fj->f", nn, Se, nn)
        var_d = np.where(np.isfinite(var_d), var_d, 0.0)
        vd = np.where(good[:, None], v_over_d, 0.0)
        cov[:, :3, :3] += var_d[:, None, None] * np.einsum("fi,fj->fij", vd, vd)
    cov[~good] = np.nan
    return np.asarray(cov, dtype=np.float64)


def pose_cov_body(
    cov_c: FloatArray, R_w_c: FloatArray, R_w_b: FloatArray, R_b_c: FloatArray, p_b_c: FloatArray
) -> FloatArray:
    """``[δθ_b, δp_w]`` covariance from the ``(δ, ε)`` one (module docstring), ``(F, 6, 6)``.

    ``R_w_c, R_w_b`` are ``(F, 3, 3)``; the mount ``R_b_c (3, 3)``, ``p_b_c (3,)`` (m).
    """
    F = cov_c.shape[0]
    M = np.zeros((F, 6, 6))
    M[:, :3, :3] = -R_b_c
    M[:, 3:, :3] = -R_w_b @ (hat(np.asarray(p_b_c, dtype=np.float64)) @ R_b_c)
    M[:, 3:, 3:] = -R_w_c
    return np.asarray(M @ cov_c @ np.swapaxes(M, 1, 2), dtype=np.float64)


def velocity_cov_body(cov_c: FloatArray, R_b_c: FloatArray, p_b_c: FloatArray) -> FloatArray:
    """``[v_b, ω_b]`` covariance from the camera-frame ``[v_c, ω_c]`` one, ``(F, 6, 6)``."""
    T = np.zeros((6, 6))
    T[:3, :3] = R_b_c
    T[:3, 3:] = hat(np.asarray(p_b_c, dtype=np.float64)) @ R_b_c
    T[3:, 3:] = R_b_c
    return np.asarray(T @ cov_c @ T.T, dtype=np.float64)
