"""Nonlinear refinement of the discrete estimator's pose on the reprojection error.

:func:`refine_pose` (re-exported by :mod:`vislog.estimation.discrete`) takes the linear estimate
of :func:`~vislog.estimation.discrete.estimate_pose_linear` and minimizes the reprojection error
of the pad's reference points (:mod:`vislog.estimation.reprojection`) by batched Gauss-Newton.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import matvec
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.discrete_result import DiscreteEstimate
from vislog.estimation.reprojection import reference_points_3d
from vislog.estimation.status import Status
from vislog.geometry.so3 import exp_so3

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["REFINE_COST_TOL", "REFINE_STEP_TOL", "refine_pose", "refine_pose_information"]

#: Gauss-Newton stops for a frame once a step lowers its cost by less than this fraction, or once
#: the step itself is below ``REFINE_STEP_TOL`` (rad for rotation, m for translation).
REFINE_COST_TOL = 1e-5
REFINE_STEP_TOL = 1e-12


def _gauss_newton(
    X0: FloatArray,
    xs: FloatArray,
    w: FloatArray,
    focal_px: tuple[float, float],
    Rcc0: FloatArray,
    t: FloatArray,
    max_iterations: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.int64], FloatArray, FloatArray]:
    """Gauss-Newton steps of :func:`refine_pose` from ``(Rcc0, t)`` (updated in place).

    ``X0 (F, N, 3)`` reference points in ``c0``, ``xs (F, N, 2)`` observed points (0 where
    masked out), ``w (F, N)`` each residual's scale: 0/1 (masked out / used, residuals in px),
    or ``1 / sigma`` (1/px) on the used points, which weights a squared residual by
    ``1 / sigma²`` (:mod:`vislog.estimation.weights`). Returns the refined ``R_c_c0 (F, 3, 3)``,
    ``t (F, 3)``, the iterations per frame (0 where the linear pose was kept), the Gauss-Newton
    normal matrix ``J^T W J`` ``(F, 6, 6)`` of each frame's last step (px² with 0/1 weights,
    unitless with ``1 / sigma``; undamped; the pose covariance's information,
    :mod:`vislog.estimation.uncertainty`) and the final cost ``(F,)`` (px², or a χ²).
    """
    N = xs.shape[1]
    fx, fy = float(focal_px[0]), float(focal_px[1])
    xs_u = xs[..., 0]
    xs_v = xs[..., 1]
    fxw = fx * w
    fyw = fy * w
    F_ = xs.shape[0]

    def residual(Rm: FloatArray, tv: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        X = X0 @ np.swapaxes(Rm, 1, 2) + tv[:, None, :]
        Z = X[..., 2]
        Z = np.where(np.abs(Z) > 1e-12, Z, 1e-12)
        iz = 1.0 / Z
        u = X[..., 0] * iz
        v = X[..., 1] * iz
        r = np.empty((F_, 2 * N))
        r[:, :N] = (u - xs_u) * fxw
        r[:, N:] = (v - xs_v) * fyw
        return r, np.stack([u, v, iz], axis=0), np.einsum("fk,fk->f", r, r)

    def jacobian(
        u: FloatArray, v: FloatArray, iz: FloatArray, a: FloatArray, b: FloatArray
    ) -> FloatArray:
        # Rows of d pi(exp(dθ) X + dt) at dθ = dt = 0, layout (F, 6, 2N): x rows then y rows.
        J = np.zeros((u.shape[0], 6, 2 * N))
        uv_ = u * v
        J[:, 0, :N] = -uv_ * a
        J[:, 1, :N] = (1.0 + u * u) * a
        J[:, 2, :N] = -v * a
        J[:, 3, :N] = iz * a
        J[:, 5, :N] = -u * iz * a
        J[:, 0, N:] = -(1.0 + v * v) * b
        J[:, 1, N:] = uv_ * b
        J[:, 2, N:] = u * b
        J[:, 4, N:] = iz * b
        J[:, 5, N:] = -v * iz * b
        return J

    r, uvz, cost = residual(Rcc0, t)
    R_lin, t_lin, cost_lin = Rcc0.copy(), t.copy(), cost.copy()
    eye6 = np.eye(6)
    iters = np.zeros(F_, dtype=np.int64)
    H_last = np.zeros((F_, 6, 6))
    sel = np.arange(F_)
    c_prev = cost.copy()
    for step in range(max_iterations):
        J = jacobian(uvz[0][sel], uvz[1][sel], uvz[2][sel], fxw[sel], fyw[sel])
        H = J @ np.swapaxes(J, 1, 2)
        H_last[sel] = H
        g = matvec(J, r[sel])
        # Gauss-Newton with a tiny relative damping (keeps near-singular frames finite).
        H += (1e-12 * np.trace(H, axis1=1, axis2=2))[:, None, None] * eye6
        delta = np.asarray(-np.linalg.solve(H, g[..., None])[..., 0], dtype=np.float64)
        dR = exp_so3(delta[:, :3])
        Rcc0[sel] = dR @ Rcc0[sel]
        t[sel] = matvec(dR, t[sel]) + delta[:, 3:]
        if sel.size == F_:
            r, uvz, cost = residual(Rcc0, t)
        else:
            X = X0[sel] @ np.swapaxes(Rcc0[sel], 1, 2) + t[sel][:, None, :]
            Z = X[..., 2]
            iz = 1.0 / np.where(np.abs(Z) > 1e-12, Z, 1e-12)
            u = X[..., 0] * iz
            v = X[..., 1] * iz
            r[sel, :N] = (u - xs_u[sel]) * fxw[sel]
            r[sel, N:] = (v - xs_v[sel]) * fyw[sel]
            uvz[0][sel], uvz[1][sel], uvz[2][sel] = u, v, iz
            cost[sel] = np.einsum("fk,fk->f", r[sel], r[sel])
        iters[sel] += 1
        # Every frame takes two steps; a frame goes on only while a step still lowers its cost
        # noticeably (relative decrease above REFINE_COST_TOL) and is not negligibly small.
        if step >= 1:
            c_new = cost[sel]
            moving = ((c_prev - c_new) > REFINE_COST_TOL * c_prev) & (
                np.abs(delta).max(axis=1) > REFINE_STEP_TOL
            )
            sel = sel[moving]
            if sel.size == 0:
                break
        c_prev = cost[sel]
    # Safeguard: a frame whose cost did not go down keeps its linear solution.
    worse = ~(cost <= cost_lin * (1.0 + 1e-9) + 1e-300)
    Rcc0[worse] = R_lin[worse]
    t[worse] = t_lin[worse]
    iters[worse] = 0
    cost = np.where(worse, cost_lin, cost)
    return Rcc0, t, iters, H_last, cost


@_quiet
def refine_pose(
    est: DiscreteEstimate,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray | None = None,
    *,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float] = (1.0, 1.0),
    max_iterations: int = 10,
    sigma_px: FloatArray | None = None,
) -> DiscreteEstimate:
    """Refine the pose by batched Gauss-Newton on the reprojection error.

    The reference points are known in 3-D: ``X0_j = d0 x0_j / (n_c0^T x0_j)`` in ``c0``
    (:func:`reference_points_3d`; eq. (3) with the depth fixed by the plane). Starting from the
    linear solution, the camera pose ``X = R_c_c0 X0 + t`` (eq. (1) inverted) is updated on the
    left, ``R_c_c0 <- exp(dθ) R_c_c0``, ``t <- exp(dθ) t + dt``, minimizing
    :math:`\\sum_j \\| f \\odot (\\pi(X_j) - x_j) \\|^2 / \\sigma_j^2` (pixels when
    ``focal_px = (fx, fy)``; ``π`` is eq. (3); ``σ_j = 1`` without ``sigma_px``). Every frame takes two Gauss-Newton steps; only frames whose last step
    still lowered the cost by more than ``REFINE_COST_TOL`` (relative) go on, up to
    ``max_iterations``. A frame whose final cost is not lower than the linear solution's keeps
    the linear pose. Afterwards ``n = R_c0_c^T n_c0`` and ``d = d0 - n_c0^T p_c0_c`` are
    consistent with the pose. Frames whose status is not usable are passed through unchanged.

    Parameters
    ----------
    est : DiscreteEstimate
        The linear estimate (:func:`estimate_pose_linear`) of the same frames.
    x, x0 : (F, N, 2)
        Normalized current and reference image points as given to it (``x0`` may be
        ``(N, 2)``).
    mask : (F, N) bool, optional
        Valid correspondences.
    n_c0 : (3,)
        Pad normal in the reference camera frame (normalized here).
    d0 : float
        Distance of the reference camera to the pad plane, m (the metric scale).
    focal_px : (float, float)
        ``(fx, fy)``: weights the residuals in pixels (the noise is isotropic in pixels).
    max_iterations : int
        Most Gauss-Newton steps per frame.
    sigma_px : (F, N), optional
        Each point's pixel standard deviation (px, finite and positive on the valid points;
        :func:`~vislog.estimation.weights.effective_sigma`): its residual is divided by it.

    Returns
    -------
    DiscreteEstimate
        ``est`` with the refined ``R``, ``p``, ``n``, ``d``, ``iterations`` and, where the
        refined pose puts the camera behind the plane (``d <= 0``), status ``NO_SOLUTION``;
        the candidates, choice and scores are the linear estimate's.

    Examples
    --------
    >>> import numpy as np
    >>> from vislog.estimation.discrete import estimate_pose_linear, refine_pose
    >>> x0 = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2], [0.05, 0.1]])
    >>> x = 2.0 * x0[None] + np.array([1e-3, 0.0])  # 1 mm-ish of image noise on every point
    >>> n_c0 = np.array([0.0, 0.0, 1.0])
    >>> lin = estimate_pose_linear(x, x0[None], n_c0=n_c0, d0=2.0)
    >>> ref = refine_pose(lin, x, x0[None], n_c0=n_c0, d0=2.0, focal_px=(500.0, 500.0))
    >>> ref.ok.tolist(), bool(ref.iterations[0] >= 2), bool(abs(ref.d[0] - 1.0) < 1e-3)
    ([True], True, True)
    """
    return refine_pose_information(
        est, x, x0, mask, n_c0=n_c0, d0=d0, focal_px=focal_px, max_iterations=max_iterations,
        sigma_px=sigma_px,
    )[0]  # fmt: skip


@_quiet
def refine_pose_information(
    est: DiscreteEstimate,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray | None = None,
    *,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float] = (1.0, 1.0),
    max_iterations: int = 10,
    sigma_px: FloatArray | None = None,
) -> tuple[DiscreteEstimate, FloatArray, FloatArray]:
    """:func:`refine_pose`, also returning each frame's Gauss-Newton information and cost.

    With ``sigma_px`` the information is ``J^T W J`` (``W = diag(1 / σ²)``, unitless) and the
    cost a χ²; a frame whose sigmas are all 1 gets the same numbers as without them.

    Returns
    -------
    est : DiscreteEstimate
        As :func:`refine_pose`.
    information : (F, 6, 6)
        ``J^T J`` (px², undamped) of the frame's last Gauss-Newton step, in the left
        perturbation ``(δ, ε)`` of ``R_c_c0, t`` (:func:`refine_pose`); NaN for frames not
        refined (not usable, or whose linear pose was kept: ``iterations == 0``).
    cost : (F,)
        Final sum of squared pixel residuals, px² (NaN where not refined).
    """
    n_ref = np.asarray(n_c0, dtype=np.float64)
    n_ref = n_ref / np.linalg.norm(n_ref)
    x = np.asarray(x, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.ndim == 2:  # the same reference points in every frame
        x0 = np.broadcast_to(x0, x.shape)
    m: BoolArray = np.asarray(np.isfinite(x).all(axis=2) & np.isfinite(x0).all(axis=2))
    if mask is not None:
        m &= np.asarray(mask, dtype=bool)
    ok = (est.status == Status.OK) | (est.status == Status.AT_REFERENCE)
    if not np.any(ok):
        F = est.R.shape[0]
        return est, np.full((F, 6, 6), np.nan), np.full(F, np.nan)
    idx = np.flatnonzero(ok)
    X0 = reference_points_3d(np.where(m[idx, :, None], x0[idx], 0.0), n_ref, d0)
    xs = np.where(m[idx, :, None], x[idx], 0.0)
    w = m[idx].astype(np.float64)
    if sigma_px is not None:
        w = np.where(m[idx], 1.0 / np.asarray(sigma_px, dtype=np.float64)[idx], 0.0)
    Rcc0 = np.swapaxes(est.R[idx], 1, 2).copy()
    t = -np.einsum("fij,fj->fi", Rcc0, est.p[idx])
    Rcc0, t, iters, H, cost = _gauss_newton(X0, xs, w, focal_px, Rcc0, t, max_iterations)
    R_c0_c = np.swapaxes(Rcc0, 1, 2)
    p = -np.einsum("fij,fj->fi", R_c0_c, t)
    n = np.einsum("fji,j->fi", R_c0_c, n_ref)
    d = d0 - p @ n_ref
    R_all = est.R_all.copy()
    p_all = est.p_all.copy()
    n_all = est.n_all.copy()
    status = est.status.copy()
    status[idx] = np.where(d > 0, Status.OK, Status.NO_SOLUTION)
    out_R = est.R.copy()
    out_p = est.p.copy()
    out_n = est.n.copy()
    out_d = est.d.copy()
    out_R[idx] = R_c0_c
    out_p[idx] = p
    out_n[idx] = n
    out_d[idx] = d
    it = est.iterations.copy()
    it[idx] = iters
    info = np.full((est.R.shape[0], 6, 6), np.nan)
    cost_all = np.full(est.R.shape[0], np.nan)
    kept = iters > 0
    info[idx[kept]] = H[kept]
    cost_all[idx[kept]] = cost[kept]
    out = replace(
        est,
        status=status,
        R=out_R,
        p=out_p,
        n=out_n,
        d=out_d,
        R_all=R_all,
        p_all=p_all,
        n_all=n_all,
        iterations=it,
    )
    return out, info, cost_all
