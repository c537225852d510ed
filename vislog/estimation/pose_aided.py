r"""Pose-aided differential estimator: ``(v, ω)`` from image velocities at a known plane.

When the frame's discrete pose is known, so are the pad plane's unit normal ``n`` and distance
``d`` in the current camera frame, and the planar differential epipolar constraint (paper
eq. (6) with eq. (5), ``B = ω̂ + v n^T / d``) is **linear in the six unknowns** ``(v, ω)``.
With ``x = (a, b, 1)`` a normalized image point and ``ρ = n^T x / d`` its inverse depth
(eq. (3) on the plane ``n^T X = d``), eq. (6) reads

.. math::

   \dot a = a b\,\omega_1 - (1 + a^2)\,\omega_2 + b\,\omega_3 - \rho\,(v_1 - a v_3), \qquad
   \dot b = (1 + b^2)\,\omega_1 - a b\,\omega_2 - a\,\omega_3 - \rho\,(v_2 - b v_3),

two rows per point of a ``2N × 6`` linear system ``J θ = ẋ`` with ``θ = (v, ω)`` (camera frame,
m/s and rad/s), solved here by least squares with the rows in pixels (``f_x``, ``f_y``: the image
noise is isotropic in pixels), batched over frames. Unlike the paper's route (the 8-dof ``B``
of eq. (7), decomposed by eq. (10), then scaled by ``d``), nothing is decomposed and no candidate
has to be chosen: the normal is not re-estimated from the flow, which removes two unknowns and
the ill-conditioning of the decomposition. With independent Gaussian flow noise the solution is
the maximum-likelihood one given the pose (the problem is linear: Gauss-Newton would not move
it), and its covariance is ``σ² (J^T J)^{-1}``.

The covariance also carries, to first order, the pose's own uncertainty (``n`` and ``d`` enter
``J``): with the pose error ``(δ, ε)`` of :func:`vislog.estimation.uncertainty.pose_covariance_c`
(``n ← exp(δ) n``, ``d ← d + n^T ε``), ``dρ_j = (δ·(n × x_j) - ρ_j n^T ε) / d`` and
``dθ = (J^T J)^{-1} Σ_j J_j^T (P_j v) dρ_j`` with ``P_j = [[1, 0, -a], [0, 1, -b]]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation._linalg import safe_inv
from vislog.estimation.status import Status, StatusResult

__all__ = [
    "COND_TOL",
    "MIN_POINTS",
    "PoseAidedVelocityEstimate",
    "estimate_velocity_pose_aided",
    "flow_design",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Minimum number of points (6 unknowns, 2 rows per point; 4 as for the other planar estimators).
MIN_POINTS = 4
#: Frames whose trace-normalized ``J^T J`` has ``1 / tr(inverse)`` below this are degenerate.
COND_TOL = 1e-12


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseAidedVelocityEstimate(StatusResult):
    """Result of :func:`estimate_velocity_pose_aided`; arrays over frames ``F``.

    Attributes
    ----------
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes (``OK``, ``TOO_FEW_POINTS``,
        ``NONFINITE``, ``DEGENERATE``, ``NO_POSE`` where ``n`` or ``d`` is not finite).
    v, omega : (F, 3)
        Linear (m/s) and angular (rad/s) velocity of the camera in the camera frame (paper
        convention ``Ẋ = -(ω̂ X + v)``); NaN where the status is not OK.
    cov : (F, 6, 6)
        Covariance of ``(v, ω)`` (camera frame; (m/s)², (rad/s)²): ``σ² (J^T J)^{-1}`` plus the
        pose's share when ``pose_cov`` was given; NaN where the status is not OK.
    sigma2_px : (F,)
        The flow noise variance used, (px/s)²: the given one, or ``||r||² / (2N - 6)`` of the
        residuals.
    cond : (F,)
        ``1 / tr(M^{-1})`` of ``M = J^T J / tr(J^T J)``, between ``λmin(M) / 6`` and
        ``λmin(M)`` (0 degenerate, below :data:`COND_TOL` the frame is ``DEGENERATE``; the
        ``velocity_cond`` column with ``--velocity-method pose-aided``).
    n_points : (F,) int64
        Points used.
    """

    status: NDArray[np.int8]
    v: FloatArray
    omega: FloatArray
    cov: FloatArray
    sigma2_px: FloatArray
    cond: FloatArray
    n_points: NDArray[np.int64]


def flow_design(
    x: FloatArray, rho: FloatArray, focal_px: tuple[float, float] = (1.0, 1.0)
) -> FloatArray:
    """Eq. (6) in ``θ = (v, ω)`` at inverse depths ``rho``, transposed: ``(F, 6, 2N)``.

    Column block ``[:, :, :N]`` holds the ``ȧ`` rows of the ``N`` points, ``[:, :, N:]`` the
    ``ḃ`` rows (``J^T`` in the module docstring's notation, so ``J^T J`` is ``D @ D^T``).

    Parameters
    ----------
    x : (F, N, 2)
        Normalized image points ``(a, b)``.
    rho : (F, N)
        Inverse depths ``n^T x / d``, 1/m.
    focal_px : (float, float)
        ``(f_x, f_y)``: the rows are scaled to pixels (px/s per unit of ``θ``).
    """
    a = x[..., 0]
    b = x[..., 1]
    F, N = a.shape
    fx, fy = float(focal_px[0]), float(focal_px[1])
    D = np.zeros((F, 6, 2 * N))
    D[:, 0, :N] = -fx * rho
    D[:, 2, :N] = fx * rho * a
    D[:, 3, :N] = fx * a * b
    D[:, 4, :N] = -fx * (1.0 + a * a)
    D[:, 5, :N] = fx * b
    D[:, 1, N:] = -fy * rho
    D[:, 2, N:] = fy * rho * b
    D[:, 3, N:] = fy * (1.0 + b * b)
    D[:, 4, N:] = -fy * a * b
    D[:, 5, N:] = -fy * a
    return D


def _pose_share(
    D: FloatArray,
    x: FloatArray,
    w: FloatArray,
    rho: FloatArray,
    theta: FloatArray,
    n: FloatArray,
    d: FloatArray,
    Hinv: FloatArray,
    pose_cov: FloatArray,
    focal_px: tuple[float, float],
) -> FloatArray:
    """``G Σ_pose G^T``: the velocity covariance inherited from the pose (module docstring)."""
    N = x.shape[1]
    v = theta[:, :3]
    # c_j = P_j v in pixels (the change of the predicted flow per unit of -dρ_j), and
    # s_j = J_j^T c_j = D[:, :, j] c_j^a + D[:, :, N + j] c_j^b: (F, 6, N).
    ca = (v[:, 0:1] - x[..., 0] * v[:, 2:3]) * (focal_px[0] * w)
    cb = (v[:, 1:2] - x[..., 1] * v[:, 2:3]) * (focal_px[1] * w)
    sj = D[:, :, :N] * ca[:, None, :] + D[:, :, N:] * cb[:, None, :]
    # dρ_j / d(δ, ε) = ((n × x_j)^T, -ρ_j n^T) / d, as rows over the points: (F, 6, N), with
    # n × (a, b, 1) = (n1 - n2 b, n2 a - n0, n0 b - n1 a) written out (contiguous (F, N) rows;
    # a cross product over a last axis of 3 is strided and several times slower).
    a, b = x[..., 0], x[..., 1]
    n0, n1, n2 = n[:, 0:1], n[:, 1:2], n[:, 2:3]
    inv_d = (1.0 / d)[:, None]
    Et = np.empty((x.shape[0], 6, N))
    Et[:, 0] = (n1 - n2 * b) * inv_d
    Et[:, 1] = (n2 * a - n0) * inv_d
    Et[:, 2] = (n0 * b - n1 * a) * inv_d
    for k in range(3):
        Et[:, 3 + k] = (rho * -n[:, k : k + 1]) * inv_d
    A = sj @ np.swapaxes(Et, 1, 2)  # Σ_j J_j^T c_j dρ_j/d(δ, ε)
    G = Hinv @ A
    return np.asarray(G @ pose_cov @ np.swapaxes(G, 1, 2), dtype=np.float64)


@_quiet
def estimate_velocity_pose_aided(
    x: FloatArray,
    xdot: FloatArray,
    mask: BoolArray | None = None,
    *,
    n: FloatArray,
    d: FloatArray,
    focal_px: tuple[float, float] = (1.0, 1.0),
    flow_noise_pxps: float | None = None,
    pose_cov: FloatArray | None = None,
) -> PoseAidedVelocityEstimate:
    """Linear least squares for ``(v, ω)`` from eq. (6) at a known plane (module docstring).

    Parameters
    ----------
    x, xdot : (F, N, 2)
        Normalized image points and their velocities (1/s).
    mask : (F, N) bool, optional
        Valid points; non-finite points or velocities are dropped automatically.
    n : (F, 3)
        Unit pad normal in the current camera frame (from the discrete pose).
    d : (F,)
        Distance of the camera to the pad plane, m (from the discrete pose).
    focal_px : (float, float)
        ``(f_x, f_y)``: residuals in pixels (px/s) for the weighting and ``σ²``.
    flow_noise_pxps : float, optional
        Known standard deviation of the image-velocity noise, px/s; default: estimated per
        frame from the residuals (``2N - 6`` degrees of freedom).
    pose_cov : (F, 6, 6), optional
        Covariance of the pose error ``(δ, ε)`` of
        :func:`~vislog.estimation.uncertainty.pose_covariance_c`; its first-order effect on
        ``(v, ω)`` is added to ``cov``.

    Returns
    -------
    PoseAidedVelocityEstimate

    Examples
    --------
    A camera 2 m above a level pad moving at 0.3 m/s along ``x`` and 0.5 m/s toward the pad
    while yawing at 0.2 rad/s (noise-free: exact):

    >>> import numpy as np
    >>> from vislog.estimation.pose_aided import estimate_velocity_pose_aided
    >>> x = np.array([[-0.2, -0.1], [0.3, -0.2], [0.1, 0.25], [-0.25, 0.2], [0.0, 0.05]])
    >>> X = 2.0 * np.column_stack([x, np.ones(5)])
    >>> omega, v = np.array([0.0, 0.0, 0.2]), np.array([0.3, 0.0, 0.5])
    >>> Xdot = -(np.cross(omega, X) + v)
    >>> xdot = (Xdot[:, :2] - x * Xdot[:, 2:]) / X[:, 2:]
    >>> est = estimate_velocity_pose_aided(
    ...     x[None], xdot[None], n=np.array([[0.0, 0.0, 1.0]]), d=np.array([2.0]))
    >>> est.ok.tolist(), (np.round(est.v[0], 9) + 0.0).tolist()
    ([True], [0.3, 0.0, 0.5])
    >>> (np.round(est.omega[0], 9) + 0.0).tolist()
    [0.0, 0.0, 0.2]
    """
    x = np.asarray(x, dtype=np.float64)
    xdot = np.asarray(xdot, dtype=np.float64)
    if x.ndim != 3 or x.shape[-1] != 2 or xdot.shape != x.shape:
        raise ValueError(f"x and xdot must both have shape (F, N, 2); got {x.shape}, {xdot.shape}")
    F, N, _ = x.shape
    m = np.ones((F, N), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    finite = np.isfinite(x[..., 0] + x[..., 1]) & np.isfinite(xdot[..., 0] + xdot[..., 1])
    dropped = (m & ~finite).any(axis=1)
    m = m & finite
    count = m.sum(axis=1).astype(np.int64)
    n = np.broadcast_to(np.asarray(n, dtype=np.float64), (F, 3))
    d = np.broadcast_to(np.asarray(d, dtype=np.float64), (F,))
    status = np.zeros(F, dtype=np.int8)
    few = count < MIN_POINTS
    status[few & dropped] = Status.NONFINITE
    status[few & ~dropped] = Status.TOO_FEW_POINTS
    no_pose = ~(np.isfinite(n).all(axis=1) & np.isfinite(d) & (d > 0))
    status[(status == Status.OK) & no_pose] = Status.NO_POSE
    xs = np.where(m[..., None], x, 0.0)
    w = m.astype(np.float64)
    nn = np.where(no_pose[:, None], 0.0, n)
    dd = np.where(no_pose, 1.0, d)
    rho = (xs[..., 0] * nn[:, None, 0] + xs[..., 1] * nn[:, None, 1] + nn[:, None, 2]) / dd[:, None]
    w2 = np.concatenate([w, w], axis=1)
    D = flow_design(xs, rho, focal_px) * w2[:, None, :]
    y = np.concatenate([xdot[..., 0] * focal_px[0], xdot[..., 1] * focal_px[1]], axis=1)
    y = np.where(w2 > 0, y, 0.0)
    H = D @ np.swapaxes(D, 1, 2)
    g = (D @ y[..., None])[..., 0]
    # Trace-normalized with a 1e-15 ridge (safe_inv): 1 / tr(M^-1), between λmin/6 and λmin of
    # the normalized M, measures the conditioning for free.
    Hinv, fine = safe_inv(H)
    tr = np.trace(H, axis1=1, axis2=2)
    cond = np.where(fine, 1.0 / (tr * np.trace(Hinv, axis1=1, axis2=2)), 0.0)
    status[(status == Status.OK) & ~(cond > COND_TOL)] = Status.DEGENERATE
    ok = status == Status.OK
    Hinv = np.where(ok[:, None, None], Hinv, np.eye(6))
    theta = (Hinv @ np.where(ok[:, None], g, 0.0)[..., None])[..., 0]
    r = y - (theta[:, None, :] @ D)[:, 0]
    dof = np.maximum(2 * count - 6, 1)
    if flow_noise_pxps is None:
        sigma2 = np.einsum("fk,fk->f", r, r) / dof
    else:
        sigma2 = np.full(F, float(flow_noise_pxps) ** 2)
    cov = sigma2[:, None, None] * Hinv
    if pose_cov is not None:
        pc = np.where(ok[:, None, None], np.asarray(pose_cov, dtype=np.float64), 0.0)
        pc = np.where(np.isfinite(pc), pc, 0.0)
        cov = cov + _pose_share(D, xs, w, rho, theta, nn, dd, Hinv, pc, focal_px)
    theta[~ok] = np.nan
    cov[~ok] = np.nan
    cond[few] = np.nan
    sigma2 = np.where(ok, sigma2, np.nan)
    return PoseAidedVelocityEstimate(
        status=status,
        v=theta[:, :3].copy(),
        omega=theta[:, 3:].copy(),
        cov=cov,
        sigma2_px=sigma2,
        cond=cond,
        n_points=count,
    )
