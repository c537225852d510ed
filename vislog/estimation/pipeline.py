"""The per-log pipeline: frame-by-frame planar estimation of a track log, batched.

For every camera frame: match the observed features to the reference image by id
(:mod:`vislog.estimation.stacking`), normalize (undistort) points and image velocities, run the
discrete estimator (pose from the homography to the reference image,
:func:`~vislog.estimation.discrete.estimate_pose_linear`; refined on the reprojection error
unless ``refine=False``), then a differential one for the linear and angular velocity
(:mod:`vislog.estimation.velocity`: by default pose-aided,
:func:`~vislog.estimation.pose_aided.estimate_velocity_pose_aided`, eq. (6) solved for
``(v, ω)`` at the discrete pose's normal and distance; or the paper's
:func:`~vislog.estimation.differential.estimate_velocity_planar`, disambiguated with the
discrete pose's normal; or the 8-point baseline), with per-frame covariances
(:mod:`vislog.estimation.uncertainty`), and express everything for the body in the pad
frame ``w`` (``docs/conventions.md``):

- ``R_w_c = R_w_c0 R_c0_c``, ``p_w_c = R_w_c0 p_c0_c + p_w_c0``;
- ``R_w_b = R_w_c R_b_c^T``, ``p_w_b = p_w_c - R_w_b p_b_c``;
- ``ω_b = R_b_c ω_c``, ``v_b = R_b_c v_c - ω_b × p_b_c`` with ``v_c = d (v/d)``.

Each frame has a pose status and a velocity status (:mod:`vislog.estimation.status`); on top
of the estimators' own, the pipeline sets ``DUPLICATE_IDS`` (both), ``NO_VELOCITIES`` (no point
with a finite image velocity) and ``NO_POSE`` (a velocity needs the pose's ``d`` and normal).
Frames are processed in chunks (``chunk_frames``) so memory stays bounded for long logs.
:func:`estimate_tracks` is the entry point; :meth:`FrameEstimates.columns` is the output table
(its columns: ``docs/cli.md``).

This module was ``vislog.estimation.planar``; that name stays as an alias.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.estimation import discrete
from vislog.estimation._linalg import current_points
from vislog.estimation._linalg import quiet as _quiet
from vislog.estimation.body import body_covariances, body_frame
from vislog.estimation.estimates import (
    COLUMNS,
    DIAGNOSTICS,
    STD_COLUMNS,
    FrameEstimates,
    concat_estimates,
)
from vislog.estimation.refine import refine_pose_information
from vislog.estimation.rolling_shutter import rolling_shutter_corrected
from vislog.estimation.square_flip import (
    RULE_NORMAL,
    RULE_UNRESOLVED,
    Prior,
    resolve_single_squares,
)
from vislog.estimation.stacking import (
    FrameStack,
    concat_tracks,
    frame_starts,
    reference_rows,
    slice_tracks,
    sort_tracks,
    stack_tracks,
    with_velocities,
)
from vislog.estimation.status import Status, usable
from vislog.estimation.uncertainty import pose_covariance
from vislog.estimation.velocity import VELOCITY_METHODS, FrameVelocities, frame_velocities
from vislog.estimation.weights import effective_sigma
from vislog.geometry.camera import CameraModel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "COLUMNS",
    "DIAGNOSTICS",
    "STD_COLUMNS",
    "VELOCITY_METHODS",
    "FrameEstimates",
    "FrameStack",
    "chunk_rng",
    "concat_estimates",
    "concat_tracks",
    "default_workers",
    "estimate_stack",
    "estimate_track_batches",
    "estimate_tracks",
    "frame_starts",
    "reference_rows",
    "slice_tracks",
    "sort_tracks",
    "stack_options",
    "stack_tracks",
    "with_velocities",
]


@_quiet
def estimate_stack(
    stack: FrameStack,
    camera: CameraModel,
    reference: Reference,
    *,
    refine: bool = True,
    robust: bool = False,
    robust_threshold_px: float = 8.0,
    velocity_method: str = "pose-aided",
    noise_px: float | None = None,
    flow_noise_pxps: float | None = None,
    covariances: bool = True,
    rng: np.random.Generator | None = None,
    prior: Prior | None = None,
) -> FrameEstimates:
    """Estimate pose and velocity for stacked frames (see the module docstring).

    Parameters
    ----------
    stack : FrameStack
        Frames matched to the reference (:func:`~vislog.estimation.stacking.stack_tracks`).
    camera, reference, refine, robust, robust_threshold_px, velocity_method, noise_px, \
flow_noise_pxps, covariances
        As in :func:`estimate_tracks`.
    rng : numpy.random.Generator, optional
        RANSAC sampler (``robust=True``); default ``default_rng(0)``.
    prior : Prior, optional
        The usable pose of the frame before the first (:mod:`vislog.estimation.square_flip`).

    Returns
    -------
    FrameEstimates
        One row per frame of ``stack``.
    """
    if velocity_method not in VELOCITY_METHODS:
        raise ValueError(
            f"velocity_method must be one of {VELOCITY_METHODS}, got {velocity_method!r}"
        )
    stack = rolling_shutter_corrected(stack, camera.line_delay_s)  # corners to row 0's time
    F = len(stack)
    x = camera.normalized_from_pixel(stack.uv_px)
    x0 = _stack_reference_points(stack, camera, reference)
    # (a + b) is finite exactly when both are: one pass instead of isfinite(...).all(axis=2).
    mask = stack.mask & np.isfinite(x[..., 0] + x[..., 1]) & np.isfinite(x0[..., 0] + x0[..., 1])
    x0_frames = np.broadcast_to(x0, x.shape)  # for the consumers that want (F, N, 2)
    n_features = mask.sum(axis=1).astype(np.int64)
    n_c0 = reference.normal_c0
    d0 = reference.distance_m
    focal = (camera.fx, camera.fy)
    if robust:
        mask = mask & _ransac_inliers(x, x0_frames, mask, camera, robust_threshold_px, rng)
    # Normalized current points and their moments: computed once, used by both estimators
    # (the differential one recomputes them if some points lack velocities).
    cur = current_points(x, mask)
    est = discrete._pose_linear(x, x0, mask, n_c0=n_c0, d0=d0, current=cur)
    info = cost = None  # the refinement's Gauss-Newton information (the pose covariance's)
    # Per-corner sigmas (the front ends'): the refinement's and the covariance's weights.
    weights = effective_sigma(stack.sigma_px, mask, noise_px)
    sigma, whitened = (None, None) if weights is None else weights
    flip_rule = np.zeros(F, dtype=np.int64)
    if refine:
        est, info, cost, flip_rule = _refined(
            est, x, x0, mask, stack.frame, reference, focal, prior, noise_px, sigma
        )
    pose_code = est.status.copy()
    pose_code[stack.duplicate] = Status.DUPLICATE_IDS
    pose_ok = usable(pose_code)
    rms = discrete.transfer_rms(est.R, est.p, x0, x, mask, n_c0, d0, focal)
    rms[~pose_ok] = np.nan
    # Differential: velocities at the same points (those with finite velocities).
    xdot = camera.normalized_velocity_from_pixel(stack.uv_px, stack.duv_pxps)
    vmask = mask & np.isfinite(xdot[..., 0] + xdot[..., 1])
    n_vel = vmask.sum(axis=1).astype(np.int64)
    n_prior = est.n if refine else np.einsum("fji,j->fi", est.R, n_c0)
    pose_cov_c = None
    if covariances:
        pose_cov_c = pose_covariance(
            est.R, est.p, x, x0, mask, pose_ok, n_c0=n_c0, d0=d0, focal_px=focal,
            noise_px=noise_px, information=info, cost=cost, sigma_px=sigma, whitened=whitened,
        )  # fmt: skip
    vel = frame_velocities(
        x, xdot, vmask, est, n_prior, cur, velocity_method, pose_ok=pose_ok,
        pose_cov_c=pose_cov_c, focal=focal, flow_noise_pxps=flow_noise_pxps,
    )  # fmt: skip
    vel_code = _velocity_codes(vel.code, n_vel, n_features, stack.duplicate, pose_ok)
    vel_ok = usable(vel_code)
    p_w_b, R_w_b, q, eul, omega_b, v_b = body_frame(
        est, vel.omega_c, vel.v_c, pose_ok, vel_ok, reference
    )
    pose_cov, velocity_cov = body_covariances(
        pose_cov_c, vel.cov_c, est, R_w_b, pose_ok, vel_ok, reference
    )
    diagnostics = _diagnostics(est, vel, rms, mask, n_vel)
    diagnostics["pose_flip_rule"] = flip_rule
    return FrameEstimates(
        frame=stack.frame,
        t_ns=stack.t_ns,
        n_features=np.where(stack.duplicate, stack.mask.sum(axis=1), n_features).astype(np.int64),
        pose_code=pose_code.astype(np.int8),
        velocity_code=vel_code.astype(np.int8),
        p_w_b=p_w_b,
        R_w_b=R_w_b,
        q_w_b=q,
        euler_zyx=eul,
        v_b=v_b,
        omega_b=omega_b,
        d_m=np.where(pose_ok, est.d, np.nan),
        n_c=np.where(pose_ok[:, None], est.n, np.nan),
        diagnostics=diagnostics,
        pose_cov=pose_cov,
        velocity_cov=velocity_cov,
    )


def _stack_reference_points(
    stack: FrameStack, camera: CameraModel, reference: Reference
) -> FloatArray:
    """The normalized reference point of each stacked observation: ``(F, N, 2)``, or ``(N, 2)``
    when every frame has the same features in the same columns (a pad seen whole: one row then
    serves all frames, and the estimators normalize it once).

    The reference points are the same in every frame: undistorted once (or taken as synthesized
    from pad geometry), then gathered; the appended NaN row is what index -1 (unmatched) picks.
    """
    xy_ref = reference.xy_c0
    if xy_ref is None:
        xy_ref = camera.normalized_from_pixel(reference.uv_px)
    x0_ref = np.concatenate([xy_ref, np.full((1, 2), np.nan)])
    ref_index = stack.ref_index
    uniform = len(stack) > 0 and bool((ref_index[1:] == ref_index[0]).all())
    return x0_ref[ref_index[0]] if uniform else x0_ref[ref_index]


def _ransac_inliers(
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    camera: CameraModel,
    threshold_px: float,
    rng: np.random.Generator | None,
) -> BoolArray:
    """RANSAC homography inliers ``(F, N)`` (``robust=True`` of :func:`estimate_stack`)."""
    from vislog.estimation.robust import ransac_homography_inliers

    gen = rng if rng is not None else np.random.default_rng(0)
    thr = threshold_px / np.sqrt(camera.fx * camera.fy)
    return ransac_homography_inliers(x, x0, mask, threshold=thr, rng=gen)


def _refined(
    est: discrete.DiscreteEstimate,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    frame: IntArray,
    reference: Reference,
    focal: tuple[float, float],
    prior: Prior | None,
    noise_px: float | None = None,
    sigma: FloatArray | None = None,
) -> tuple[discrete.DiscreteEstimate, FloatArray, FloatArray, IntArray]:
    """The refined pose (:func:`refine_pose_information`, residuals divided by ``sigma (F, N)``
    px where given), its information and cost, and where one square alone is seen, the choice
    between its two poses (:func:`~vislog.estimation.square_flip.resolve_single_squares`, with
    the corner noise ``noise_px`` if known; its rule per frame)."""
    n_c0, d0 = reference.normal_c0, reference.distance_m
    est, info, cost = refine_pose_information(
        est, x, x0, mask, n_c0=n_c0, d0=d0, focal_px=focal, sigma_px=sigma
    )
    return resolve_single_squares(
        est, info, cost, x, x0, mask, frame, n_c0=n_c0, d0=d0, focal_px=focal, prior=prior,
        noise_px=noise_px, sigma_px=sigma,
    )  # fmt: skip


def _velocity_codes(
    code: NDArray[np.int8],
    n_vel: IntArray,
    n_features: IntArray,
    duplicate: BoolArray,
    pose_ok: BoolArray,
) -> NDArray[np.int8]:
    """The pipeline's own velocity statuses on top of the estimator's (module docstring)."""
    code[(n_vel == 0) & (n_features > 0)] = Status.NO_VELOCITIES
    code[duplicate] = Status.DUPLICATE_IDS
    code[usable(code) & ~pose_ok] = Status.NO_POSE  # a velocity needs the pose's d
    return code


def _diagnostics(
    est: discrete.DiscreteEstimate,
    vel: FrameVelocities,
    rms: FloatArray,
    mask: BoolArray,
    n_vel: IntArray,
) -> dict[str, NDArray[np.generic]]:
    """The :data:`DIAGNOSTICS` columns (but ``t_ns``) of :func:`estimate_stack`."""
    pose_cond = np.asarray(est.eig_ratio, dtype=np.float64).copy()
    return {
        "pose_cond": pose_cond,
        "velocity_cond": np.asarray(vel.cond, dtype=np.float64),
        "reproj_rms_px": rms,
        "n_inliers": mask.sum(axis=1).astype(np.int64),
        "n_velocities": n_vel,
        "pose_solution": est.choice,
        "pose_score": est.score,
        "pose_runner_up_score": est.runner_up_score,
        "velocity_solution": vel.choice,
        "velocity_score": vel.score,
        "velocity_runner_up_score": vel.runner_up,
        "refine_iterations": est.iterations,
    }


def chunk_rng(seed: int, index: int) -> np.random.Generator:
    """The RANSAC sampler of chunk ``index`` (frames ``index * chunk_frames`` onward)."""
    return np.random.default_rng([int(seed), int(index)])


def default_workers() -> int:
    """Threads for chunked estimation: the cores this process may use (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def stack_options(
    refine: bool, robust: bool, robust_threshold_px: float, velocity_method: str,
    noise_px: float | None, flow_noise_pxps: float | None, covariances: bool,
) -> dict[str, Any]:  # fmt: skip
    """The keyword arguments of :func:`estimate_stack` that :func:`estimate_tracks`,
    :func:`estimate_track_batches` and :func:`~vislog.estimation.frame.estimate_frame` pass on
    (their meaning is :func:`estimate_tracks`'s)."""
    return {
        "refine": refine, "robust": robust, "robust_threshold_px": robust_threshold_px,
        "velocity_method": velocity_method, "noise_px": noise_px,
        "flow_noise_pxps": flow_noise_pxps, "covariances": covariances,
    }  # fmt: skip


def estimate_tracks(
    tracks: TrackLog,
    camera: CameraModel,
    reference: Reference,
    *,
    refine: bool = True,
    robust: bool = False,
    robust_threshold_px: float = 8.0,
    velocity_method: str = "pose-aided",
    noise_px: float | None = None,
    flow_noise_pxps: float | None = None,
    covariances: bool = True,
    chunk_frames: int = 4096,
    seed: int = 0,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> FrameEstimates:
    """Run the planar estimators over every frame of a track log.

    Parameters
    ----------
    tracks : TrackLog
        Feature observations (pixels, optional image velocities in px/s).
    camera : CameraModel
        Intrinsics of the camera that took both the log and the reference image.
    reference : Reference
        Reference image points by id, ``d0``, ``n_c0``, reference pose and camera mount.
    refine : bool
        Refine the linear pose on the reprojection error (default); ``False`` is the paper's
        linear algorithm.
    robust : bool
        Reject outlier tracks by RANSAC on the homography before estimating.
    velocity_method : {"pose-aided", "planar", "eight-point"}
        Default ``"pose-aided"``: eq. (6) solved for ``(v, ω)`` at the frame's pose
        (:mod:`vislog.estimation.velocity`; no pose: status ``planar_fallback``). ``"planar"``:
        the paper's algorithm exactly. ``"eight-point"``: the 8-point baseline (scaled to m/s
        with the pose's depths; no velocity covariance).
    noise_px, flow_noise_pxps : float, optional
        Known pixel (px) and image-velocity (px/s) noise for ``pose_cov`` and ``velocity_cov``;
        default: estimated per frame from the residuals (:mod:`vislog.estimation.uncertainty`).
        Observations with a ``sigma_px`` (the log's column) are weighted by ``1 / sigma_px²``
        in the refinement and the pose covariance instead; ``noise_px`` is then the sigma of a
        frame's corners without one (:mod:`vislog.estimation.weights`).
    covariances : bool
        ``False``: no ``pose_cov``/``velocity_cov`` (None; ``*_std_*`` columns NaN), saving
        their time; the estimates do not depend on it.
    chunk_frames : int
        Frames per batch (bounds memory; 4,096 keeps the temporaries in cache).
    seed : int
        Seed of the RANSAC sampler; chunk ``i`` draws from ``chunk_rng(seed, i)``, so the result
        does not depend on ``workers``.
    workers : int, optional
        Threads that estimate chunks concurrently (numpy releases the GIL in its kernels, so
        they scale with the cores); default :func:`default_workers`. The result is identical
        for any value.
    progress : callable, optional
        Called as ``progress(done_frames, total_frames)`` after each chunk, in order.

    Returns
    -------
    FrameEstimates
        One row per frame of the log, in frame order: pose and velocity of the body in the pad
        frame, statuses (``.ok``, ``.reason()``) and diagnostics.

    Examples
    --------
    A synthetic descent over a pad with exact tracks (:func:`vislog.testing.synthetic_flight`):

    >>> import numpy as np
    >>> from vislog.estimation.pipeline import estimate_tracks
    >>> from vislog.testing import synthetic_flight
    >>> fl = synthetic_flight(30)
    >>> est = estimate_tracks(fl.tracks, fl.camera, fl.reference)
    >>> len(est), bool(est.ok.all()), str(est.reason()[0])
    (30, True, 'ok')
    >>> bool(np.abs(est.p_w_b - fl.truth.p_w_b).max() < 1e-6)
    True
    >>> list(est.columns())[:5]
    ['t_s', 'frame', 'n_features', 'pose_status', 'velocity_status']
    """
    # Velocities (from the whole log's tracks when it has none) and frame order first; each
    # worker then stacks its own chunk of frames (a slice of the observations), padded to the
    # whole log's width: the chunks are exactly slices of the whole log's stack.
    tracks = sort_tracks(with_velocities(tracks))
    bounds = frame_starts(tracks.frame)
    F = bounds.size - 1
    width = int(np.diff(bounds).max()) if F else 0
    starts = list(range(0, max(F, 1), chunk_frames))
    kw = stack_options(
        refine, robust, robust_threshold_px, velocity_method, noise_px, flow_noise_pxps,
        covariances,
    )  # fmt: skip

    def run(i: int) -> tuple[FrameEstimates, FrameStack | None]:
        f0, f1 = starts[i], min(starts[i] + chunk_frames, F)
        part = slice_tracks(tracks, int(bounds[f0]), int(bounds[f1])) if F else tracks
        chunk = stack_tracks(part, reference, width=width)
        return _estimate_chunk(chunk, camera, reference, seed if robust else None, i, kw)

    n_workers = default_workers() if workers is None else max(1, int(workers))
    parts: list[tuple[FrameEstimates, FrameStack | None]] = []
    if n_workers > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor  # here: the one-frame path needs none

        with ThreadPoolExecutor(max_workers=min(n_workers, len(starts))) as pool:
            futures = [pool.submit(run, i) for i in range(len(starts))]
            for i, fut in enumerate(futures):
                parts.append(fut.result())
                if progress is not None:
                    progress(min(starts[i] + chunk_frames, F), F)
    else:
        for i in range(len(starts)):
            parts.append(run(i))
            if progress is not None:
                progress(min(starts[i] + chunk_frames, F), F)
    return _joined(parts, camera, reference, seed if robust else None, kw)


def _estimate_chunk(
    stack: FrameStack,
    camera: CameraModel,
    reference: Reference,
    seed: int | None,
    index: int,
    kw: dict[str, Any],
    prior: Prior | None = None,
) -> tuple[FrameEstimates, FrameStack | None]:
    """:func:`estimate_stack` of chunk ``index`` (RANSAC from ``chunk_rng(seed, index)`` when
    ``seed`` is given), and the stack itself when its first frame's single-square choice could
    depend on the frame before the chunk (:func:`_joined`), else None."""
    rng = chunk_rng(seed, index) if seed is not None else None
    est = estimate_stack(stack, camera, reference, rng=rng, prior=prior, **kw)
    wants = len(est) > 0 and int(est.diagnostics["pose_flip_rule"][0]) in (
        RULE_NORMAL,
        RULE_UNRESOLVED,
    )
    return est, (stack if wants and prior is None else None)


def _joined(
    parts: list[tuple[FrameEstimates, FrameStack | None]],
    camera: CameraModel,
    reference: Reference,
    seed: int | None,
    kw: dict[str, Any],
    indices: list[int] | None = None,
) -> FrameEstimates:
    """The chunks' estimates joined; a chunk whose first frame sees one square alone and was
    chosen without its previous frame (:mod:`vislog.estimation.square_flip`) is estimated again
    with the previous chunk's last pose, so the result does not depend on the chunk size.
    ``indices``: each part's chunk index (its RANSAC stream), default its position."""
    out: list[FrameEstimates] = []
    for k, (est, stack) in enumerate(parts):
        i = k if indices is None else indices[k]
        if stack is not None and out and len(out[-1]):
            prev = out[-1]
            prior = _last_pose(prev, reference)
            if prior is not None and prior.frame == int(est.frame[0]) - 1:
                est = _estimate_chunk(stack, camera, reference, seed, i, kw, prior)[0]
        out.append(est)
    return concat_estimates(out)


def _last_pose(est: FrameEstimates, reference: Reference) -> Prior | None:
    """The last frame's attitude ``R_c0_c = R_w_c0^T R_w_b R_b_c``, if its pose is usable."""
    if not est.pose_ok[-1] or reference.R_w_c0 is None:
        return None
    R_c0_c = reference.R_w_c0.T @ est.R_w_b[-1] @ reference.R_b_c
    return Prior(frame=int(est.frame[-1]), R_c0_c=R_c0_c)


def estimate_track_batches(
    batches: Iterable[TrackLog],
    camera: CameraModel,
    reference: Reference,
    *,
    refine: bool = True,
    robust: bool = False,
    robust_threshold_px: float = 8.0,
    velocity_method: str = "pose-aided",
    noise_px: float | None = None,
    flow_noise_pxps: float | None = None,
    covariances: bool = True,
    seed: int = 0,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    independent_batches: bool = False,
) -> FrameEstimates:
    """:func:`estimate_tracks` over a log that arrives in batches of whole frames.

    Each batch is estimated on the thread pool while the caller's iterator produces the next
    one (decoding a log holds the GIL, the estimators mostly release it, so the two overlap).
    Batches must hold whole frames in increasing frame order and carry image velocities (each
    batch is then independent); otherwise the batches are joined and estimated as one log, so the
    result is always that of :func:`estimate_tracks` on the whole log. Batch ``i`` draws its
    RANSAC samples from ``chunk_rng(seed, i)``: with batches of 4,096 frames the result equals
    :func:`estimate_tracks` with its default ``chunk_frames``.

    ``progress`` is called as ``progress(done_frames, 0)`` (the total is not known in advance).
    The keyword arguments and their defaults are :func:`estimate_tracks`'s (``velocity_method``
    ``"pose-aided"``; ``noise_px``, ``flow_noise_pxps`` None: estimated from the residuals;
    ``covariances`` True).

    ``independent_batches=True`` is the producer's promise that every batch holds whole frames
    in increasing frame order with image velocities (the video and recording front ends'
    batches): the batches are then not kept for the fallback, so memory does not grow with the
    log's tracks, and a batch that breaks the promise raises ``ValueError``.
    """
    n_workers = default_workers() if workers is None else max(1, int(workers))
    kept: list[TrackLog] = []
    futures = []
    independent = True
    last_frame: int | None = None
    kw = stack_options(
        refine, robust, robust_threshold_px, velocity_method, noise_px, flow_noise_pxps,
        covariances,
    )  # fmt: skip
    from concurrent.futures import ThreadPoolExecutor  # here: the one-frame path needs none

    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        for i, batch in enumerate(batches):
            if not independent_batches:
                kept.append(batch)
            if batch.n_observations == 0:
                continue
            if not batch.has_velocities or (
                last_frame is not None and batch.frame[0] <= last_frame
            ):
                if independent_batches:
                    raise ValueError(
                        f"batch {i} is not independent (no image velocities, or frames not after "
                        "the previous batch's) though independent_batches was promised"
                    )
                independent = False
            last_frame = int(batch.frame[-1])
            if independent:
                stack = stack_tracks(batch, reference)
                s_ = seed if robust else None
                futures.append(
                    (i, pool.submit(_estimate_chunk, stack, camera, reference, s_, i, kw))
                )
        if independent:
            parts = []
            done = 0
            for _i, fut in futures:
                parts.append(fut.result())
                done += len(parts[-1][0])
                if progress is not None:
                    progress(done, 0)
            if parts:
                idx = [i for i, _ in futures]
                return _joined(parts, camera, reference, seed if robust else None, kw, idx)
    tracks = concat_tracks(kept)
    return estimate_tracks(
        tracks, camera, reference, seed=seed, workers=workers, progress=progress, **kw
    )
