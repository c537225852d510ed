"""The one-frame path: one camera frame's tracks in, one :class:`FrameEstimates` row out.

:func:`estimate_frame` is what an onboard system, a ROS node or the closed-loop simulator calls
at every camera frame: the whole per-log pipeline of :mod:`vislog.estimation.pipeline` (match
to the reference by id, undistort, the discrete pose of eq. (4) with Proposition 5's scale and
§3.3's disambiguation, its Gauss-Newton refinement, the pose-aided or the paper's planar
velocity of eqs. (5)-(10), first-order covariances, statuses, the body in the pad frame ``w``)
for a single frame, written for low overhead: no stacking into ``(F, N)`` arrays, no thread
pool, no per-frame validation and no masks gathered, ``(n,)`` numpy vectors over the frame's
points and ``(3, 3)`` matrices or Python floats for the rest (:mod:`vislog.estimation._one_pose`,
:mod:`vislog.estimation._one_refine`, :mod:`vislog.estimation._one_velocity`).

It gives the batched path's numbers to rounding (1e-9 and far below on random frames, the same
statuses on degenerate ones: too few points, collinear points, a point at infinity, duplicate
ids; ``tests/estimation/test_frame.py``) and returns the same type, a
:class:`~vislog.estimation.pipeline.FrameEstimates` of one frame, so its ``.columns()`` is one
row of the ``vislog estimate`` table. ``robust=True``, ``velocity_method="eight-point"`` and
a refined frame with exactly four usable points (one square, whose mirror pose
:mod:`vislog.estimation.square_flip` weighs) run the batched
:func:`~vislog.estimation.pipeline.estimate_stack` on the frame (the same result, at the
batched path's cost per call).

Examples
--------
>>> import numpy as np
>>> from vislog.estimation import estimate_frame
>>> from vislog.testing import synthetic_flight
>>> fl = synthetic_flight(2)
>>> first = fl.tracks.frame == 0
>>> uv = np.column_stack([fl.tracks.u_px[first], fl.tracks.v_px[first]])
>>> duv = np.column_stack([fl.tracks.du_pxps[first], fl.tracks.dv_pxps[first]])
>>> est = estimate_frame(uv, fl.tracks.feature_id[first], fl.camera, fl.reference, duv_pxps=duv)
>>> len(est), bool(est.ok[0]), bool(np.abs(est.p_w_b[0] - fl.truth.p_w_b[0]).max() < 1e-9)
(1, True, True)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.data import Reference
from vislog.estimation import _floats as fl
from vislog.estimation import _one_covariance as oc
from vislog.estimation import _one_pose as op
from vislog.estimation import _one_refine as orf
from vislog.estimation import _one_velocity as ov
from vislog.estimation.pipeline import FrameEstimates, FrameStack, estimate_stack, stack_options
from vislog.estimation.square_flip import SQUARE_POINTS
from vislog.estimation.status import USABLE, Status
from vislog.estimation.velocity import VELOCITY_METHODS
from vislog.estimation.weights import effective_sigma
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import hat

__all__ = ["estimate_frame"]

FloatArray = NDArray[np.float64]

_FALLBACK_CODES = (Status.NO_POSE, Status.OK, Status.NO_TRANSLATION)

#: What :func:`_rows` gives: ``xy_ref``, rows, all known, duplicate, ``x0``, all-True mask.
_Rows = tuple[FloatArray, NDArray[np.int64], bool, bool, FloatArray, NDArray[np.bool_]]


def estimate_frame(
    uv_px: ArrayLike,
    feature_id: ArrayLike,
    camera: CameraModel,
    reference: Reference,
    *,
    duv_pxps: ArrayLike | None = None,
    t_ns: int = 0,
    frame: int = 0,
    refine: bool = True,
    robust: bool = False,
    robust_threshold_px: float = 8.0,
    velocity_method: str = "pose-aided",
    noise_px: float | None = None,
    flow_noise_pxps: float | None = None,
    covariances: bool = True,
    rng: np.random.Generator | None = None,
    sigma_px: ArrayLike | None = None,
) -> FrameEstimates:
    """Estimate pose and velocity of one camera frame (the module docstring).

    Parameters
    ----------
    uv_px : (K, 2)
        The frame's observed pixels ``(u, v)`` (``docs/conventions.md``), one row per feature.
    feature_id : (K,) int
        Their feature ids, matched to ``reference.feature_ids`` (ids it lacks are ignored).
    camera : CameraModel
        Intrinsics of the camera (and of the reference image).
    reference : Reference
        Reference points, ``d0``, ``n_c0``, reference pose and camera mount.
    duv_pxps : (K, 2), optional
        Image velocities, px/s; without them the velocity status is ``no_velocities``.
    t_ns, frame : int
        The frame's time stamp (ns) and index, copied to the result.
    refine, robust, robust_threshold_px, velocity_method, noise_px, flow_noise_pxps, \
covariances
        As in :func:`~vislog.estimation.pipeline.estimate_tracks`.
    rng : numpy.random.Generator, optional
        RANSAC sampler with ``robust=True`` (default ``default_rng(0)``).
    sigma_px : (K,), optional
        Each point's pixel standard deviation, px (NaN where unknown): the refinement's and the
        pose covariance's weights ``1 / sigma_px²`` (:mod:`vislog.estimation.weights`).

    Returns
    -------
    FrameEstimates
        One frame (``len == 1``): what :func:`~vislog.estimation.pipeline.estimate_tracks`
        gives for this frame alone, to rounding.
    """
    uv, ids, duv, sig = _inputs(uv_px, feature_id, duv_pxps, sigma_px, velocity_method)
    xy_ref, rows, all_known, duplicate, x0_all, ones = _rows(reference, camera, ids)
    if robust or velocity_method == "eight-point":
        opts = stack_options(
            refine, robust, robust_threshold_px, velocity_method, noise_px, flow_noise_pxps,
            covariances,
        )  # fmt: skip
        return _batched(
            uv, ids, duv, rows, duplicate, camera, reference, t_ns, frame, rng, opts, sig
        )
    pin, focal = _camera(camera)
    x = camera.normalized_from_pixel(uv) if pin is None else (uv - pin[0]) / pin[1]
    x0, matched, mask, count = _match(x, xy_ref, rows, all_known, x0_all, ones)
    if refine and count == SQUARE_POINTS:  # one square: its mirror pose is the batched path's
        opts = stack_options(
            refine, robust, robust_threshold_px, velocity_method, noise_px, flow_noise_pxps,
            covariances,
        )  # fmt: skip
        return _batched(
            uv, ids, duv, rows, duplicate, camera, reference, t_ns, frame, rng, opts, sig
        )
    xs, x0s = (x, x0) if count == mask.shape[0] else (x[mask], x0[mask])
    weights = None if sig is None else effective_sigma(sig[None], mask[None], noise_px)
    scale = None if weights is None else 1.0 / weights[0][0][mask]
    n_ref, d0 = _plane(reference)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        cur = op.current(xs) if count >= 4 else None
        if cur is not None:
            side = _reference_side(reference, camera, x0s, n_ref, d0)
            est = op.pose_linear(cur, side, n_ref, d0)
        else:
            est = op.failed_pose(Status.TOO_FEW_POINTS)
        if refine and est.status in (Status.OK, Status.AT_REFERENCE):
            est = orf.refine(est, xs, side, n_ref, d0, focal, scale=scale)
        pose_code = Status.DUPLICATE_IDS if duplicate else est.status
        pose_ok = pose_code in USABLE
        rms = _rms(est, side, xs, n_ref, d0, focal) if pose_ok else math.nan
        xdot = camera.normalized_velocity_from_pixel(uv, duv) if pin is None else duv / pin[1]
        if count == mask.shape[0] and math.isfinite(float(op._SUM(xdot, axis=None))):
            vmask, n_vel = mask, count
        else:
            vmask = mask & np.isfinite(xdot[:, 0] + xdot[:, 1])
            n_vel = int(vmask.sum())
        n_prior = est.n if refine else est.R.T @ n_ref
        pose_cov = None
        if covariances:
            pose_cov = np.full((6, 6), np.nan)
            if pose_ok:
                pose_cov = oc.pose_covariance(est, xs, x0s, n_ref, d0, focal, noise_px, scale)
        vel = _velocity(
            x, xdot, count, vmask, n_vel, cur, est, n_prior, pose_ok, pose_cov, velocity_method,
            focal, flow_noise_pxps, covariances,
        )  # fmt: skip
        code = vel.status
        if n_vel == 0 and count > 0:
            code = Status.NO_VELOCITIES
        if duplicate:
            code = Status.DUPLICATE_IDS
        if code in USABLE and not pose_ok:
            code = Status.NO_POSE
        return _result(
            est, vel, pose_code, code, pose_cov, reference, t_ns, frame,
            int(matched.sum()) if duplicate else count, count, n_vel, rms,
        )  # fmt: skip


def _inputs(
    uv_px: ArrayLike, feature_id: ArrayLike, duv_pxps: ArrayLike | None,
    sigma_px: ArrayLike | None, velocity_method: str,
) -> tuple[FloatArray, NDArray[np.int64], FloatArray, FloatArray | None]:  # fmt: skip
    """:func:`estimate_frame`'s arrays ``uv (K, 2)``, ``ids (K,)``, ``duv (K, 2)`` (NaN when not
    given) and ``sigma (K,)`` or None, checked against each other (``ValueError``)."""
    if velocity_method not in VELOCITY_METHODS:
        raise ValueError(
            f"velocity_method must be one of {VELOCITY_METHODS}, got {velocity_method!r}"
        )
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    ids = np.asarray(feature_id, dtype=np.int64).reshape(-1)
    if ids.shape[0] != uv.shape[0]:
        raise ValueError(f"feature_id has {ids.shape[0]} entries for {uv.shape[0]} points")
    duv = (
        np.full(uv.shape, np.nan)
        if duv_pxps is None
        else np.asarray(duv_pxps, dtype=np.float64).reshape(uv.shape)
    )
    sig = None if sigma_px is None else np.asarray(sigma_px, dtype=np.float64).reshape(-1)
    if sig is not None and sig.shape[0] != uv.shape[0]:
        raise ValueError(f"sigma_px has {sig.shape[0]} entries for {uv.shape[0]} points")
    return uv, ids, duv, sig


def _rms(
    est: op.OnePose,
    side: op.ReferenceSide,
    xs: FloatArray,
    n_ref: FloatArray,
    d0: float,
    focal: tuple[float, float],
) -> float:
    """The ``reproj_rms_px`` of a usable pose: a refined pose's reprojection RMS is its transfer
    RMS (the points lie on the plane the transfer maps); else the transfer is computed."""
    fast = est.rms_px
    if fast is not None and math.isfinite(fast):
        return fast
    return op.transfer_rms(est.R, est.p, side, xs, n_ref, d0, focal)


def _match(
    x: FloatArray,
    xy_ref: FloatArray,
    rows: NDArray[np.int64],
    all_known: bool,
    x0: FloatArray,
    ones: NDArray[np.bool_],
) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_], int]:
    """The reference point of each of the frame's ``(K, 2)`` points (``rows``: its row, -1 for
    an unknown id; ``all_known``: K > 0 and no -1; ``x0`` ``(K, 2)`` those rows of ``xy_ref``,
    row 0 for an unknown id; ``ones`` ``(K,)`` True): ``x0``, the matched ones, the usable ones
    (matched, both points finite) and their count."""
    if all_known and math.isfinite(float(op._SUM(x, axis=None))) and _finite_ref(xy_ref):
        # Every id known and every point finite (the common frame): no masks to gather.
        return x0, ones, ones, ones.shape[0]
    matched = rows >= 0
    mask = matched & np.isfinite(x[:, 0] + x[:, 1]) & np.isfinite(x0[:, 0] + x0[:, 1])
    return x0, matched, mask, int(mask.sum())


#: id of a reference's normalized points -> (those points, whether all are finite).
_FINITE: dict[int, tuple[FloatArray, bool]] = {}


def _finite_ref(xy_ref: FloatArray) -> bool:
    """Whether every reference point (the cached array of :func:`_lookup`) is finite."""
    hit = _FINITE.get(id(xy_ref))
    if hit is not None and hit[0] is xy_ref:
        return hit[1]
    if len(_FINITE) >= 16:
        _FINITE.clear()
    ok = bool(np.isfinite(xy_ref).all())
    _FINITE[id(xy_ref)] = (xy_ref, ok)
    return ok


#: ``reference`` -> its ``R_w_c0``, ``p_w_c0``, ``R_b_c``, ``p_b_c``, ``R_b_c^T`` as floats.
_MOUNTS: dict[int, tuple[Reference, tuple[fl.Mat, fl.Vec, fl.Mat, fl.Vec, fl.Mat]]] = {}


def _mount(reference: Reference) -> tuple[fl.Mat, fl.Vec, fl.Mat, fl.Vec, fl.Mat]:
    """The reference pose in ``w``, the camera mount on the body and its transpose, as lists
    of floats."""
    hit = _MOUNTS.get(id(reference))
    if hit is not None and hit[0] is reference:
        return hit[1]
    R_w_c0, p_w_c0 = reference.R_w_c0, reference.p_w_c0
    assert R_w_c0 is not None and p_w_c0 is not None
    out = (
        np.asarray(R_w_c0, dtype=np.float64).tolist(),
        np.asarray(p_w_c0, dtype=np.float64).tolist(),
        np.asarray(reference.R_b_c, dtype=np.float64).tolist(),
        np.asarray(reference.p_b_c, dtype=np.float64).tolist(),
        np.asarray(reference.R_b_c, dtype=np.float64).T.tolist(),
    )
    if len(_MOUNTS) >= 16:
        _MOUNTS.clear()
    _MOUNTS[id(reference)] = (reference, out)
    return out


#: ``reference`` -> (its unit pad normal ``(3,)`` in ``c0``, its distance ``d0`` m).
_PLANES: dict[int, tuple[Reference, FloatArray, float]] = {}


def _plane(reference: Reference) -> tuple[FloatArray, float]:
    """The reference's unit normal and distance (computed once per reference)."""
    hit = _PLANES.get(id(reference))
    if hit is not None and hit[0] is reference:
        return hit[1], hit[2]
    n_ref = np.asarray(reference.normal_c0, dtype=np.float64)
    n_ref = n_ref / math.sqrt(float(n_ref @ n_ref))
    if len(_PLANES) >= 16:
        _PLANES.clear()
    _PLANES[id(reference)] = (reference, n_ref, float(reference.distance_m))
    return n_ref, float(reference.distance_m)


#: ``(reference, camera)`` -> (the reference's normalized points ``(M, 2)``, row of each id):
#: computed once per pair, not per frame. Holding both objects keeps their ids valid.
_LOOKUPS: dict[tuple[int, int], tuple[Reference, CameraModel, FloatArray, dict[int, int]]] = {}


def _lookup(reference: Reference, camera: CameraModel) -> tuple[FloatArray, dict[int, int]]:
    """The reference's normalized points and the row of each of its ids (first occurrence)."""
    key = (id(reference), id(camera))
    hit = _LOOKUPS.get(key)
    if hit is not None and hit[0] is reference and hit[1] is camera:
        return hit[2], hit[3]
    xy_ref = reference.xy_c0
    if xy_ref is None:
        xy_ref = camera.normalized_from_pixel(reference.uv_px)
    table: dict[int, int] = {}
    for row, i in enumerate(np.asarray(reference.feature_ids, dtype=np.int64).tolist()):
        table.setdefault(i, row)
    if len(_LOOKUPS) >= 16:
        _LOOKUPS.clear()
    _LOOKUPS[key] = (reference, camera, np.asarray(xy_ref, dtype=np.float64), table)
    return _LOOKUPS[key][2], table


#: ``camera`` -> (its principal point ``(2,)`` and focal lengths ``(2,)`` px where it has no
#: skew and no distortion, else None; ``(fx, fy)``).
_CAMERAS: dict[
    int, tuple[CameraModel, tuple[tuple[FloatArray, FloatArray] | None, tuple[float, float]]]
] = {}


def _camera(
    camera: CameraModel,
) -> tuple[tuple[FloatArray, FloatArray] | None, tuple[float, float]]:
    """What :meth:`CameraModel.normalized_from_pixel` and ``normalized_velocity_from_pixel``
    compute with on a pinhole (``(uv - c) / f`` and ``duv / f``, the same operations), and the
    focal lengths as floats: once per camera."""
    hit = _CAMERAS.get(id(camera))
    if hit is not None and hit[0] is camera:
        return hit[1]
    K = camera.K
    pin = None
    if K[0, 1] == 0.0 and not camera.has_distortion:
        pin = (K[:2, 2].copy(), np.array([K[0, 0], K[1, 1]]))
    if len(_CAMERAS) >= 16:
        _CAMERAS.clear()
    out = (pin, (float(camera.fx), float(camera.fy)))
    _CAMERAS[id(camera)] = (camera, out)
    return out


#: ``(reference, camera, the frame's ids)`` -> :func:`_rows` (a pad seen whole gives the same
#: ids in every frame). Holding both objects keeps their ids valid.
_ROWS: dict[tuple[int, int, bytes], tuple[Reference, CameraModel, _Rows]] = {}


def _rows(reference: Reference, camera: CameraModel, ids: NDArray[np.int64]) -> _Rows:
    """The reference's normalized points ``xy_ref`` ``(M, 2)`` (:func:`_lookup`) and, for the
    frame's ``(K,)`` ids, the row of each (-1 for an unknown id), whether ``K > 0`` and every id
    is known, whether an id repeats, ``x0`` ``(K, 2)`` the rows' reference points (row 0 for an
    unknown id) and a ``(K,)`` all-True mask; the arrays read-only (the same arrays for every
    frame with these ids)."""
    key = (id(reference), id(camera), ids.tobytes())
    hit = _ROWS.get(key)
    if hit is not None and hit[0] is reference and hit[1] is camera:
        return hit[2]
    xy_ref, table = _lookup(reference, camera)
    id_list = ids.tolist()
    row_list = [table.get(i, -1) for i in id_list]
    rows = np.array(row_list, dtype=np.int64)
    rows.flags.writeable = False
    duplicate = len(set(id_list)) != len(id_list)
    x0 = xy_ref[np.where(rows >= 0, rows, 0)]
    ones = np.ones(len(row_list), dtype=bool)
    x0.flags.writeable = ones.flags.writeable = False
    if len(_ROWS) >= 64:
        _ROWS.clear()
    out = (xy_ref, rows, bool(row_list) and min(row_list) >= 0, duplicate, x0, ones)
    _ROWS[key] = (reference, camera, out)
    return out


#: The reference side of the DLT per set of reference points seen (a pad seen whole gives
#: the same set in every frame).
_SIDES: dict[tuple[int, int, bytes], tuple[Reference, CameraModel, op.ReferenceSide]] = {}


def _reference_side(
    reference: Reference, camera: CameraModel, x0: FloatArray, n_ref: FloatArray, d0: float
) -> op.ReferenceSide:
    key = (id(reference), id(camera), x0.tobytes())
    hit = _SIDES.get(key)
    if hit is not None and hit[0] is reference and hit[1] is camera:
        return hit[2]
    side = op.reference_side(x0, n_ref, d0)
    if len(_SIDES) >= 64:
        _SIDES.clear()
    _SIDES[key] = (reference, camera, side)
    return side


def _velocity(
    x: FloatArray,
    xdot: FloatArray,
    count: int,
    vmask: NDArray[np.bool_],
    n_vel: int,
    cur: op.Current | None,
    est: op.OnePose,
    n_prior: FloatArray,
    pose_ok: bool,
    pose_cov: FloatArray | None,
    method: str,
    focal: tuple[float, float],
    flow_noise_pxps: float | None,
    covariances: bool,
) -> ov.OneVelocity:
    """The velocity step (:func:`~vislog.estimation.velocity.frame_velocities`) of one frame
    (``count`` points usable for the pose, ``n_vel`` of them, ``vmask``, with velocities)."""
    if n_vel < 4:
        nan3 = np.full(3, np.nan)
        return ov.OneVelocity(Status.TOO_FEW_POINTS, nan3, nan3, math.nan)
    xv, xdv = (x, xdot) if n_vel == x.shape[0] else (x[vmask], xdot[vmask])
    cur_v = cur if (cur is not None and n_vel == count) else op.current(xv)
    if method == "pose-aided":
        if pose_ok:
            if not (np.isfinite(n_prior).all() and est.d > 0):
                nan3 = np.full(3, np.nan)
                return ov.OneVelocity(Status.NO_POSE, nan3, nan3, math.nan)
            return ov.pose_aided(
                xv, xdv, n_prior, est.d, focal, flow_noise_pxps, pose_cov, covariances
            )
        pl, _, _ = ov.planar(cur_v, xdv, n_prior, est.d)
        code = Status.PLANAR_FALLBACK if pl.status in _FALLBACK_CODES else pl.status
        nan3 = np.full(3, np.nan)
        return ov.OneVelocity(code, nan3, nan3, pl.cond)
    vel, vd, n_vel_c = ov.planar(cur_v, xdv, n_prior, est.d)
    if covariances and vel.status in USABLE:
        from vislog.estimation.uncertainty import planar_velocity_cov

        pc = None if pose_cov is None else pose_cov[None]
        vel.cov = planar_velocity_cov(
            xv[None], xdv[None], np.ones((1, n_vel), dtype=bool), omega=vel.omega[None],
            v_over_d=vd[None], n=n_vel_c[None], d=np.array([est.d]), focal_px=focal,
            flow_noise_pxps=flow_noise_pxps, pose_cov=pc,
        )[0]  # fmt: skip
    return vel


def _result(
    est: op.OnePose,
    vel: ov.OneVelocity,
    pose_code: int,
    vel_code: int,
    pose_cov_c: FloatArray | None,
    reference: Reference,
    t_ns: int,
    frame: int,
    n_features: int,
    n_inliers: int,
    n_vel: int,
    rms: float,
) -> FrameEstimates:
    """The :class:`FrameEstimates` of one frame (:func:`~vislog.estimation.body.body_frame`)."""
    R_w_c0, p_w_c0 = reference.R_w_c0, reference.p_w_c0
    R_b_c, p_b_c = reference.R_b_c, reference.p_b_c
    assert R_w_c0 is not None and p_w_c0 is not None
    Rw, pw, Rbc, pbc, Rcb = _mount(reference)
    pose_ok, vel_ok = pose_code in USABLE, vel_code in USABLE
    R_w_c_l = fl.mm(Rw, est.R.tolist())
    nan = math.nan
    # Every float of the row in one array, every integer in another; the fields are views.
    if pose_ok:
        R_w_b_l = fl.mm(R_w_c_l, Rcb)
        a, c = fl.mv(Rw, est.p.tolist()), fl.mv(R_w_b_l, pbc)
        pose = [a[0] + pw[0] - c[0], a[1] + pw[1] - c[1], a[2] + pw[2] - c[2]]
        pose += R_w_b_l[0] + R_w_b_l[1] + R_w_b_l[2] + _quat(R_w_b_l) + _euler(R_w_b_l)
        pose += [est.d, *est.n.tolist()]
    else:
        pose = [nan] * 23
    if vel_ok:
        om = fl.mv(Rbc, vel.omega.tolist())
        vc, cr = fl.mv(Rbc, vel.v.tolist()), fl.cross(om, pbc)
        velo = [vc[0] - cr[0], vc[1] - cr[1], vc[2] - cr[2], *om]
    else:
        velo = [nan] * 6
    diag = [est.eig_ratio, vel.cond, rms, est.score, est.runner_up, vel.score, vel.runner_up]
    fv = np.array(pose + velo + diag, dtype=np.float64)
    iv = np.array(
        [frame, t_ns, n_features, n_inliers, n_vel, est.choice, vel.choice, est.iterations],
        dtype=np.int64,
    )
    codes = np.array([pose_code, vel_code], dtype=np.int8)
    R_w_b = fv[3:12].reshape(1, 3, 3)
    pose_cov = velocity_cov = None
    if pose_cov_c is not None:
        R_w_c = np.array(R_w_c_l)
        pose_cov = np.full((1, 6, 6), np.nan)
        velocity_cov = np.full((1, 6, 6), np.nan)
        P_R = hat(p_b_c) @ R_b_c  # hat(p_b_c) R_b_c: the lever arm's part of both Jacobians
        if pose_ok:
            M = np.zeros((6, 6))
            M[:3, :3] = -R_b_c
            M[3:, :3] = -R_w_b[0] @ P_R
            M[3:, 3:] = -R_w_c
            pose_cov[0] = M @ pose_cov_c @ M.T
        if vel_ok and vel.cov is not None:
            T = np.zeros((6, 6))
            T[:3, :3] = R_b_c
            T[:3, 3:] = P_R
            T[3:, 3:] = R_b_c
            velocity_cov[0] = T @ vel.cov @ T.T
    diagnostics: dict[str, NDArray[np.generic]] = {
        "pose_cond": fv[29:30],
        "velocity_cond": fv[30:31],
        "reproj_rms_px": fv[31:32],
        "n_inliers": iv[3:4],
        "n_velocities": iv[4:5],
        "pose_solution": iv[5:6],
        "pose_score": fv[32:33],
        "pose_runner_up_score": fv[33:34],
        "velocity_solution": iv[6:7],
        "velocity_score": fv[34:35],
        "velocity_runner_up_score": fv[35:36],
        "refine_iterations": iv[7:8],
    }
    return FrameEstimates(
        frame=iv[0:1],
        t_ns=iv[1:2],
        n_features=iv[2:3],
        pose_code=codes[0:1],
        velocity_code=codes[1:2],
        p_w_b=fv[0:3].reshape(1, 3),
        R_w_b=R_w_b,
        q_w_b=fv[12:16].reshape(1, 4),
        euler_zyx=fv[16:19].reshape(1, 3),
        v_b=fv[23:26].reshape(1, 3),
        omega_b=fv[26:29].reshape(1, 3),
        d_m=fv[19:20],
        n_c=fv[20:23].reshape(1, 3),
        diagnostics=diagnostics,
        pose_cov=pose_cov,
        velocity_cov=velocity_cov,
    )


def _quat(R: fl.Mat) -> list[float]:
    """:func:`~vislog.geometry.so3.quat_wxyz_from_matrix` of one matrix (Shepperd's method)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R
    tr = m00 + m11 + m22
    cands = (
        (1 + tr, m21 - m12, m02 - m20, m10 - m01),
        (m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20),
        (m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21),
        (m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22),
    )
    # The first largest of (tr, m00, m11, m22): max(range(4), key=lambda i: (diag[i], -i)).
    i, top = 0, tr
    if m00 > top:
        i, top = 1, m00
    if m11 > top:
        i, top = 2, m11
    if m22 > top:
        i = 3
    q0, q1, q2, q3 = cands[i]
    s = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / s, q1 / s, q2 / s, q3 / s
    return [-w, -x, -y, -z] if w < 0 else [w, x, y, z]


def _euler(R: fl.Mat) -> list[float]:
    """:func:`~vislog.geometry.so3.euler_zyx_from_matrix` of one matrix: roll, pitch, yaw (rad)."""
    r20 = R[2][0]
    pitch = math.asin(min(max(-r20, -1.0), 1.0))
    if abs(r20) > 1.0 - 1e-12:
        return [0.0, pitch, math.atan2(-R[0][1], R[1][1])]
    return [math.atan2(R[2][1], R[2][2]), pitch, math.atan2(R[1][0], R[0][0])]


def _batched(
    uv: FloatArray,
    ids: NDArray[np.int64],
    duv: FloatArray,
    rows: NDArray[np.int64],
    duplicate: bool,
    camera: CameraModel,
    reference: Reference,
    t_ns: int,
    frame: int,
    rng: np.random.Generator | None,
    kw: dict[str, Any],
    sigma_px: FloatArray | None = None,
) -> FrameEstimates:
    """The batched :func:`estimate_stack` on this one frame (robust, eight-point, a square)."""
    order = np.argsort(ids, kind="stable")
    stack = FrameStack(
        frame=np.array([frame], dtype=np.int64),
        t_ns=np.array([t_ns], dtype=np.int64),
        uv_px=uv[order][None],
        ref_index=rows[order][None],
        duv_pxps=duv[order][None],
        mask=(rows[order] >= 0)[None],
        duplicate=np.array([duplicate]),
        sigma_px=None if sigma_px is None else sigma_px[order][None],
    )
    return estimate_stack(stack, camera, reference, rng=rng, **kw)
