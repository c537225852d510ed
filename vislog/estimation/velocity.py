"""The per-log pipeline's velocity step: one of three differential estimators, with covariances.

:func:`frame_velocities` runs the method chosen by :func:`~vislog.estimation.pipeline.estimate_stack`'s
``velocity_method``:

- ``"pose-aided"`` (the default): :func:`~vislog.estimation.pose_aided.estimate_velocity_pose_aided`
  with the frame's pose (its normal and distance), eq. (6) linear in ``(v, ω)``. Frames without
  a usable pose fall back to the paper's planar route, which needs the pose as well (``d`` and
  the disambiguation): where it then has no pose, the status is ``PLANAR_FALLBACK``.
- ``"planar"``: the paper's algorithm exactly (``B`` of eq. (7), decomposed by eq. (10),
  disambiguated with the pose's normal and scaled by its ``d``;
  :mod:`vislog.estimation.differential`).
- ``"eight-point"``: the differential 8-point baseline, scaled to m/s with the depths from the
  pose; no covariance (NaN).

Everything is in the camera frame here (``v_c`` m/s, ``ω_c`` rad/s, paper convention).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.estimation import differential, discrete
from vislog.estimation._linalg import cross3
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.pose_aided import estimate_velocity_pose_aided
from vislog.estimation.status import Status
from vislog.estimation.uncertainty import planar_velocity_cov

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["VELOCITY_METHODS", "FrameVelocities", "frame_velocities"]

#: The velocity estimators: pose-aided (default), the paper's planar one, the 8-point baseline.
VELOCITY_METHODS = ("pose-aided", "planar", "eight-point")


@dataclass(frozen=True, slots=True)
class FrameVelocities:
    """Camera-frame velocities of a stack of frames and their diagnostics (arrays over ``F``).

    ``omega_c`` (rad/s) and ``v_c`` (m/s) ``(F, 3)``; ``code`` status codes; ``cond`` the
    ``velocity_cond`` column; ``choice``, ``score``, ``runner_up`` the planar disambiguation
    (0 and NaN for the other methods); ``cov_c`` ``(F, 6, 6)`` the covariance of
    ``[v_c, ω_c]``.
    """

    omega_c: FloatArray
    v_c: FloatArray
    code: NDArray[np.int8]
    cond: FloatArray
    choice: IntArray
    score: FloatArray
    runner_up: FloatArray
    cov_c: FloatArray


def _planar(
    x: FloatArray,
    xdot: FloatArray,
    vmask: BoolArray,
    d: FloatArray,
    n_prior: FloatArray,
    cur: Any,
    focal: tuple[float, float],
    flow_noise_pxps: float | None,
    pose_cov_c: FloatArray | None,
) -> FrameVelocities:
    vel = differential._velocity_planar(x, xdot, vmask, n_prior=n_prior, current=cur)
    if pose_cov_c is None:  # no covariances asked for
        cov = np.full((x.shape[0], 6, 6), np.nan)
    else:
        cov = planar_velocity_cov(
            x, xdot, vmask, omega=vel.omega, v_over_d=vel.v_over_d, n=vel.n, d=d,
            focal_px=focal, flow_noise_pxps=flow_noise_pxps, pose_cov=pose_cov_c,
        )  # fmt: skip
    return FrameVelocities(
        omega_c=vel.omega,
        v_c=vel.v_over_d * d[:, None],
        code=vel.status.copy(),
        cond=vel.schur_min_eig,
        choice=vel.choice,
        score=vel.score,
        runner_up=vel.runner_up_score,
        cov_c=cov,
    )


def frame_velocities(
    x: FloatArray,
    xdot: FloatArray,
    vmask: BoolArray,
    est: discrete.DiscreteEstimate,
    n_prior: FloatArray,
    cur: Any,
    method: str,
    *,
    pose_ok: BoolArray,
    pose_cov_c: FloatArray | None,
    focal: tuple[float, float],
    flow_noise_pxps: float | None = None,
) -> FrameVelocities:
    """The velocity step of the pipeline (module docstring).

    Parameters
    ----------
    x, xdot : (F, N, 2)
        Normalized points and velocities (1/s); ``vmask (F, N)`` the points with both.
    est : DiscreteEstimate
        The frames' (refined) poses; ``n_prior (F, 3)`` their normals in the camera frame.
    cur : CurrentPoints or None
        The current points' normalization, if computed for ``vmask``.
    method : {"pose-aided", "planar", "eight-point"}
    pose_ok : (F,) bool
        Frames whose pose is usable; ``pose_cov_c (F, 6, 6)`` its ``(δ, ε)`` covariance
        (:func:`~vislog.estimation.uncertainty.pose_covariance_c`), or None to compute no
        covariances (``cov_c`` NaN).
    focal : (float, float)
        ``(f_x, f_y)``, px.
    flow_noise_pxps : float, optional
        Known flow noise, px/s (default: from the residuals).
    """
    F = x.shape[0]
    if method == "planar":
        return _planar(x, xdot, vmask, est.d, n_prior, cur, focal, flow_noise_pxps, pose_cov_c)
    if method == "eight-point":
        from vislog.estimation.eight_point import estimate_velocity_eight_point

        ep = estimate_velocity_eight_point(x, xdot, vmask)
        v_c = _metric_velocity_from_direction(x, xdot, vmask, ep.omega, ep.v_dir, est)
        return FrameVelocities(
            omega_c=ep.omega,
            v_c=v_c,
            code=np.asarray(ep.status, dtype=np.int8).copy(),
            cond=np.asarray(ep.cond, dtype=np.float64),
            choice=np.zeros(F, dtype=np.int64),
            score=np.full(F, np.nan),
            runner_up=np.full(F, np.nan),
            cov_c=np.full((F, 6, 6), np.nan),
        )
    n = np.where(pose_ok[:, None], n_prior, np.nan)
    pa = estimate_velocity_pose_aided(
        x, xdot, vmask, n=n, d=est.d, focal_px=focal, flow_noise_pxps=flow_noise_pxps,
        pose_cov=pose_cov_c,
    )  # fmt: skip
    out = FrameVelocities(
        omega_c=pa.omega,
        v_c=pa.v,
        code=pa.status.copy(),
        cond=pa.cond,
        choice=np.zeros(F, dtype=np.int64),
        score=np.full(F, np.nan),
        runner_up=np.full(F, np.nan),
        cov_c=pa.cov,
    )
    fb = np.flatnonzero(~pose_ok)
    if fb.size:
        pl = _planar(
            x[fb], xdot[fb], vmask[fb], est.d[fb], n_prior[fb], None, focal, flow_noise_pxps,
            None,
        )  # fmt: skip
        code = pl.code.copy()
        code[(code == Status.NO_POSE) | (code == Status.OK) | (code == Status.NO_TRANSLATION)] = (
            Status.PLANAR_FALLBACK
        )
        out.code[fb] = code
        out.omega_c[fb] = np.nan
        out.v_c[fb] = np.nan
        out.cov_c[fb] = np.nan
        out.cond[fb] = pl.cond
    return out


@_quiet
def _metric_velocity_from_direction(
    x: FloatArray,
    xdot: FloatArray,
    mask: BoolArray,
    omega: FloatArray,
    v_dir: FloatArray,
    pose: discrete.DiscreteEstimate,
) -> FloatArray:
    """Scale a unit translation direction to m/s with the depths known from the pose.

    With ``Z_j = d / (n^T x_j)`` the flow is ``ẋ = -(I - x e3^T)(ω̂ x + s v̂ / Z)``; the scale ``s``
    is its 1-D least-squares solution.
    """
    xh = np.concatenate([x, np.ones_like(x[..., :1])], axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.einsum("fnk,fk->fn", xh, pose.n) / pose.d[:, None]
    rot = cross3(omega[:, None, :], xh)
    rot_img = rot[..., :2] - x * rot[..., 2:3]
    tr = v_dir[:, None, :2] - x * v_dir[:, None, 2:3]
    tr = tr * inv_z[..., None]
    resid = -xdot - rot_img
    m = mask & np.isfinite(resid).all(axis=2) & np.isfinite(tr).all(axis=2)
    num = np.where(m, (resid * tr).sum(axis=2), 0.0).sum(axis=1)
    den = np.where(m, (tr * tr).sum(axis=2), 0.0).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = num / den
    return v_dir * s[:, None]
