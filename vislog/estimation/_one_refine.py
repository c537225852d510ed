"""The one-frame refinement (paper §3.1's discrete pose, refined): Gauss-Newton on the
reprojection error, split from :mod:`vislog.estimation._one_pose`, whose linear estimate it
refines.

:func:`refine` is :func:`vislog.estimation.refine.refine_pose` on one frame's points: the same
Gauss-Newton schedule, damping and stopping rule, its normal equations as one product of the
points' ``[J r]`` rows (:func:`_normal`), its 6×6 solve by numpy's own kernel (:func:`solve`,
bit for bit ``np.linalg.solve``). Shapes: ``x`` ``(n, 2)`` normalized current points (finite,
the ones used), ``X0h`` ``(n, 4)`` their pad points in ``c0`` (m), homogeneous.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numpy.typing import NDArray

from vislog.estimation import _floats as fl
from vislog.estimation._one_pose import OnePose, ReferenceSide
from vislog.estimation.refine import REFINE_COST_TOL, REFINE_STEP_TOL
from vislog.estimation.status import Status

FloatArray = NDArray[np.float64]

_EYE6 = np.eye(6)

# numpy.linalg.solve's own kernel (LAPACK gesv as a gufunc) and its singular-matrix handler:
# calling them directly skips solve()'s argument checks and conversions, two thirds of its cost
# on a 6×6 system, with the same result and the same LinAlgError on a singular matrix. A numpy
# without them (private names) uses np.linalg.solve itself.
_GESV = getattr(getattr(np.linalg, "_umath_linalg", None), "solve1", None)
_SINGULAR = getattr(getattr(np.linalg, "_linalg", None), "_raise_linalgerror_singular", None)


def solve(A: FloatArray, b: FloatArray) -> FloatArray:
    """``np.linalg.solve(A, b)`` of one float64 system ``(k, k)``, ``(k,)`` (bit for bit)."""
    if _GESV is None or _SINGULAR is None:
        return np.asarray(np.linalg.solve(A, b))
    with np.errstate(
        call=_SINGULAR, invalid="call", over="ignore", divide="ignore", under="ignore"
    ):
        return np.asarray(_GESV(A, b, signature="dd->d"))


def _solve_quiet(A: FloatArray, b: FloatArray) -> list[float]:
    """:func:`solve` for a caller under ``np.errstate(invalid="ignore")`` (the refinement in
    :func:`~vislog.estimation.frame.estimate_frame`): the kernel alone, without entering the
    error state that turns a singular matrix into ``LinAlgError``. A singular matrix gives NaN
    there, so any non-finite result is solved again by :func:`solve`: the same numbers, and the
    same LinAlgError where :func:`solve` raises one. The solution as a list of floats."""
    if _GESV is None or _SINGULAR is None:
        return solve(A, b).tolist()
    out = _GESV(A, b, signature="dd->d").tolist()
    total = 0.0
    for e in out:
        total += e
    return out if math.isfinite(total) else solve(A, b).tolist()


def exp_so3(wx: float, wy: float, wz: float) -> fl.Mat:
    """Rodrigues' formula (:func:`vislog.geometry.so3.exp_so3`) of one rotation vector (rad):
    the rows of ``R``."""
    xx, yy, zz = wx * wx, wy * wy, wz * wz
    t2 = xx + yy + zz
    if t2 < 1e-12:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    bxy, bxz, byz = b * wx * wy, b * wx * wz, b * wy * wz
    return [
        [1.0 - b * (yy + zz), bxy - a * wz, bxz + a * wy],
        [bxy + a * wz, 1.0 - b * (xx + zz), byz - a * wx],
        [bxz - a * wy, byz + a * wx, 1.0 - b * (xx + yy)],
    ]


def _combination(fx: float, fy: float) -> FloatArray:
    """``C`` ``(36, 14)``: the ``u`` row of :func:`design` and the residual ``f (u - x)``, then
    the ``v`` row and ``f (v - y)``, as linear combinations of the products ``b_i b_j`` (column
    ``6 i + j``) of ``b = (u, v, 1, 1/Z, x, y)``."""
    U, V, ONE, IZ, X, Y = range(6)

    def col(i: int, j: int) -> int:
        return 6 * i + j

    C = np.zeros((36, 14))
    terms = [
        # u rows: f_x (-uv, 1 + u², -v, 1/Z, 0, -u/Z)
        (0, [(U, V, -fx)]), (1, [(ONE, ONE, fx), (U, U, fx)]), (2, [(V, ONE, -fx)]),
        (3, [(IZ, ONE, fx)]), (5, [(U, IZ, -fx)]),
        # its residual, px
        (6, [(U, ONE, fx), (X, ONE, -fx)]),
        # v rows: f_y (-(1 + v²), uv, u, 0, 1/Z, -v/Z)
        (7, [(ONE, ONE, -fy), (V, V, -fy)]), (8, [(U, V, fy)]), (9, [(U, ONE, fy)]),
        (11, [(IZ, ONE, fy)]), (12, [(V, IZ, -fy)]),
        # its residual, px
        (13, [(V, ONE, fy), (Y, ONE, -fy)]),
    ]  # fmt: skip
    for row, products in terms:
        for i, j, c in products:
            C[col(i, j), row] = c
    return C


#: ``(fx, fy)`` -> :func:`_combination`.
_COMBINATIONS: dict[tuple[float, float], FloatArray] = {}


class _Work:
    """The buffers of a refinement of ``n`` points and the views :func:`_normal` reads and
    writes, made once per point count and thread (:func:`_work`) instead of once per
    Gauss-Newton step: ``X`` ``(n, 3)`` the points
    in ``c``, ``b`` ``(n, 6)`` (:func:`_normal`), ``O`` ``(n, 6, 6)`` the products ``b ⊗ b``,
    ``F`` ``(n, 14)`` their combination by ``C``. Views of fresh arrays and of these buffers
    have the same shapes, strides and contiguity, so every product is the same BLAS call."""

    __slots__ = (
        "F", "F2", "FT", "M", "M12", "O", "O36", "X", "Xxy", "Z", "b", "b1", "b2", "bxy", "iz", "izc",
    )  # fmt: skip

    def __init__(self, x: FloatArray) -> None:
        n = x.shape[0]
        self.M = np.empty((4, 3))
        self.M12 = self.M.reshape(12)
        self.X = np.empty((n, 3))
        self.Z, self.Xxy = self.X[:, 2], self.X[:, :2]
        self.b = b = np.ones((n, 6))
        b[:, 4:] = x
        self.iz, self.bxy, self.izc = b[:, 3], b[:, :2], b[:, 3:4]
        self.b1, self.b2 = b[:, :, None], b[:, None, :]
        self.O = np.empty((n, 6, 6))
        self.O36 = self.O.reshape(n, 36)
        self.F = np.empty((n, 14))
        self.F2 = self.F.reshape(2 * n, 7)
        self.FT = self.F2.T


#: This thread's :class:`_Work` per point count: the buffers are overwritten by each
#: refinement, which returns nothing that views them (its normal matrices are fresh products).
_WORKS = threading.local()


def _work(x: FloatArray) -> _Work:
    """A :class:`_Work` for the ``(n, 2)`` points ``x`` (its ``x, y`` columns set to them)."""
    works: dict[int, _Work] | None = getattr(_WORKS, "by_n", None)
    if works is None:
        works = _WORKS.by_n = {}
    n = x.shape[0]
    w = works.get(n)
    if w is None:
        if len(works) >= 64:
            works.clear()
        w = works[n] = _Work(x)
    else:
        w.b[:, 4:] = x
    return w


def _normal(
    X0h: FloatArray, Rcc0: fl.Mat, t: fl.Vec, w: _Work, C: FloatArray,
    scale: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, float, bool]:  # fmt: skip
    """Gauss-Newton's ``J^T J`` ``(6, 6)``, ``J^T r`` ``(6,)`` and cost ``r^T r`` (px²) at the
    pose ``(Rcc0, t)`` (``X_c = Rcc0 X0 + t``; ``X0h = (X0, 1)`` ``(n, 4)``), and whether every
    point is in front of the camera (``Z > 1e-12``: else ``Z`` is clamped, as the batched path).

    ``w.b`` ``(n, 6)`` holds ``(u, v, 1, 1/Z, x, y)`` per point (its ``u, v, 1/Z`` columns are
    written here): ``(b ⊗ b) C`` holds per point the rows ``[J_u, r_u]`` and ``[J_v, r_v]`` of
    :func:`design` and the residuals; as ``(2n, 7)`` rows, their product with themselves is
    ``[[J^T J, J^T r], [r^T J, r^T r]]``. ``scale (n,)`` (``1 / sigma``, 1/px) multiplies each
    point's two rows: then ``J^T W J``, ``J^T W r`` and the χ² ``r^T W r``.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = Rcc0
    w.M12[:] = (r00, r10, r20, r01, r11, r21, r02, r12, r22, t[0], t[1], t[2])  # [Rcc0^T; t]
    np.matmul(X0h, w.M, out=w.X)
    Z = w.Z
    front = float(np.minimum.reduce(Z)) > 1e-12
    if not front and not float(np.abs(Z).min()) > 1e-12:
        Z = np.where(np.abs(Z) > 1e-12, Z, 1e-12)
    np.divide(1.0, Z, out=w.iz)
    np.multiply(w.Xxy, w.izc, out=w.bxy)
    np.multiply(w.b1, w.b2, out=w.O)
    np.matmul(w.O36, C, out=w.F)
    if scale is not None:
        w.F *= scale[:, None]
    G = w.FT @ w.F2
    return G[:6, :6], G[:6, 6], float(G[6, 6]), front


def refine(
    est: OnePose,
    x: FloatArray,
    side: ReferenceSide,
    n_ref: FloatArray,
    d0: float,
    focal: tuple[float, float],
    max_iterations: int = 10,
    scale: FloatArray | None = None,
) -> OnePose:
    """Gauss-Newton on the reprojection error (:func:`~vislog.estimation.refine.refine_pose`).

    ``est`` must be usable (``OK`` or ``AT_REFERENCE``); ``side.X0h`` holds the pad points
    ``(n, 4)`` (homogeneous) of ``x``'s reference points. Returns the refined estimate with the last step's
    ``J^T J`` (px²) and final cost (px²) where it moved (``iterations > 0``).
    ``scale (n,)``: ``1 / sigma`` of each point (1/px), dividing its residuals (then
    ``J^T W J`` and the cost are unitless, a χ², and the pose's reprojection RMS is left to the
    caller's transfer); None: residuals in px.
    """
    fx, fy = float(focal[0]), float(focal[1])
    C = _COMBINATIONS.get((fx, fy))
    if C is None:
        if len(_COMBINATIONS) >= 16:
            _COMBINATIONS.clear()
        C = _COMBINATIONS[(fx, fy)] = _combination(fx, fy)
    X0h = side.X0h
    b = _work(x)
    Rcc0 = fl.transpose(est.R.tolist())
    t = [-e for e in fl.mv(Rcc0, est.p.tolist())]
    H, g, cost, front = _normal(X0h, Rcc0, t, b, C, scale)
    R_lin, t_lin, cost_lin, front_lin = Rcc0, t, cost, front
    iters = 0
    H_used = _EYE6
    c_prev = cost
    for step in range(max_iterations):
        H_used = H
        h0, h1, h2, h3, h4, h5 = H.diagonal().tolist()
        tr = h0 + h1 + h2 + h3 + h4 + h5  # float(H.trace()): the same sum, left to right
        dl = [-e for e in _solve_quiet(H + (1e-12 * tr) * _EYE6, g)]
        dR = exp_so3(dl[0], dl[1], dl[2])
        Rcc0 = fl.mm(dR, Rcc0)
        dt = fl.mv(dR, t)
        t = [dt[0] + dl[3], dt[1] + dl[4], dt[2] + dl[5]]
        H, g, cost, front = _normal(X0h, Rcc0, t, b, C, scale)
        iters = step + 1
        if step >= 1:
            moving = (c_prev - cost) > REFINE_COST_TOL * c_prev and max(map(abs, dl)) > (
                REFINE_STEP_TOL
            )
            if not moving:
                break
        c_prev = cost
    if not cost <= cost_lin * (1.0 + 1e-9) + 1e-300:
        Rcc0, t, iters, cost, front = R_lin, t_lin, 0, cost_lin, front_lin
    R = fl.transpose(Rcc0)
    p = [-e for e in fl.mv(R, t)]
    nr = n_ref.tolist()
    d = d0 - fl.dot(p, nr)
    return OnePose(
        status=Status.OK if d > 0 else Status.NO_SOLUTION, R=np.array(R), p=np.array(p),
        n=np.array(fl.mtv(R, nr)), d=d,
        choice=est.choice, score=est.score, runner_up=est.runner_up, eig_ratio=est.eig_ratio,
        iterations=iters, info=H_used if iters > 0 else None, cost=cost if iters > 0 else None,
        rms_px=math.sqrt(cost / x.shape[0]) if front and scale is None else None,
    )  # fmt: skip
