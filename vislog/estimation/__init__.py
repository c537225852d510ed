"""Planar pose and velocity estimation from image points of a landing pad (numpy only).

The estimators of Shakernia, Ma, Koo, Sastry, "Vision guided landing of an unmanned air
vehicle" (IEEE CDC 1999), batched over frames: every function takes stacks ``(F, N, 2)`` of
normalized image points (``x = X/Z``, undistorted, in the camera frame of
``docs/conventions.md``) with an optional ``(F, N)`` mask, and returns one result per frame.

The two planar estimators of the paper
    :func:`estimate_pose_linear` (discrete, §3.1/§3.3): the pose ``R_c0_c, p_c0_c`` of the
    current camera relative to the reference camera ``c0`` from point correspondences with the
    reference image, via the planar essential matrix ``A = R + p n^T / d`` (eq. (4)); metric
    through ``d0`` and disambiguated by ``n_c0``, both required. :func:`refine_pose` refines it
    by Gauss-Newton on the reprojection error. Result: :class:`DiscreteEstimate`.

    :func:`estimate_velocity_planar` (differential, §3.2): angular velocity ``ω`` and ``v/d``
    from image velocities, via the continuous homography ``B = ω̂ + v n^T / d`` (eqs. (5)-(10),
    eq. (10) as corrected in :mod:`vislog.estimation.differential`). Result:
    :class:`PlanarVelocityEstimate`.

Pose-aided velocity
    :func:`estimate_velocity_pose_aided`: with the discrete pose known, eq. (6) is linear in
    ``(v, ω)``; least squares for the six unknowns, with covariance
    (:mod:`vislog.estimation.pose_aided`; the pipeline's default). Result:
    :class:`PoseAidedVelocityEstimate`.

The 8-point baseline
    :func:`estimate_velocity_eight_point`: the differential 8-point algorithm (Ma, Košecká,
    Sastry, IJCV 2000) for general scenes, the paper's comparison (§4); ``ω`` and the direction
    of ``v``. Result: :class:`EightPointEstimate`.

The per-log pipeline
    :func:`estimate_tracks` runs the discrete estimator and a differential one (pose-aided by
    default; the paper's planar one or the 8-point baseline on request) over every frame of a :class:`~vislog.data.TrackLog`, matched to a
    :class:`~vislog.data.Reference` by feature id, and expresses pose and velocity for the body
    in the pad frame, with per-frame covariances (:mod:`vislog.estimation.pipeline`,
    :mod:`vislog.estimation.uncertainty`). Result: :class:`FrameEstimates`,
    whose :meth:`~FrameEstimates.columns` is the ``vislog estimate`` output table
    (``docs/cli.md``).

One frame at a time
    :func:`estimate_frame`: the same pipeline for one camera frame's tracks (pixels, ids,
    image velocities) -> a one-frame :class:`FrameEstimates`, written for low per-call
    overhead (tens to hundreds of microseconds, not milliseconds): what an onboard system, a
    ROS node or the closed-loop simulator calls at every frame (:mod:`vislog.estimation.frame`;
    the batched path's numbers to rounding).

Statuses
    Degeneracy is data, not an exception: every result has a ``status`` array of
    :class:`Status` codes (plain ints: ``Status.OK``, ``Status.DEGENERATE``, ...), ``.ok``
    (the frames whose numbers are usable) and ``.reason()`` (why not, in words). Frames that are
    not usable carry NaN. :func:`status_names` gives the table strings.

Examples
--------
>>> import numpy as np
>>> import vislog.estimation as est
>>> x0 = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2], [0.05, 0.1]])
>>> pose = est.estimate_pose_linear(2.0 * x0[None], x0[None], n_c0=np.array([0.0, 0.0, 1.0]), d0=2.0)
>>> pose.ok.tolist(), np.round(pose.d, 6).tolist()
([True], [1.0])
>>> est.status_names(pose.status).tolist()
['ok']
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vislog.estimation.differential import (
        PlanarVelocityEstimate,
        estimate_continuous_homography,
        estimate_velocity_planar,
    )
    from vislog.estimation.discrete import (
        DiscreteEstimate,
        estimate_homography,
        estimate_pose_linear,
        refine_pose,
    )
    from vislog.estimation.eight_point import EightPointEstimate, estimate_velocity_eight_point
    from vislog.estimation.frame import estimate_frame
    from vislog.estimation.pipeline import FrameEstimates, estimate_track_batches, estimate_tracks
    from vislog.estimation.pose_aided import (
        PoseAidedVelocityEstimate,
        estimate_velocity_pose_aided,
    )
    from vislog.estimation.reprojection import reference_points_3d, transfer_rms
    from vislog.estimation.status import USABLE, Status, reason, status_names, usable

#: Where each public name lives; imported on first use, so ``import vislog.estimation`` (and any
#: of its submodules) costs ~1 ms and pulls in only the module asked for.
_WHERE = {
    "PlanarVelocityEstimate": "differential",
    "estimate_continuous_homography": "differential",
    "estimate_velocity_planar": "differential",
    "DiscreteEstimate": "discrete",
    "estimate_homography": "discrete",
    "estimate_pose_linear": "discrete",
    "refine_pose": "discrete",
    "EightPointEstimate": "eight_point",
    "estimate_velocity_eight_point": "eight_point",
    "estimate_frame": "frame",
    "FrameEstimates": "pipeline",
    "estimate_track_batches": "pipeline",
    "estimate_tracks": "pipeline",
    "PoseAidedVelocityEstimate": "pose_aided",
    "estimate_velocity_pose_aided": "pose_aided",
    "reference_points_3d": "reprojection",
    "transfer_rms": "reprojection",
    "USABLE": "status",
    "Status": "status",
    "reason": "status",
    "status_names": "status",
    "usable": "status",
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{where}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "USABLE",
    "DiscreteEstimate",
    "EightPointEstimate",
    "FrameEstimates",
    "PlanarVelocityEstimate",
    "PoseAidedVelocityEstimate",
    "Status",
    "estimate_continuous_homography",
    "estimate_frame",
    "estimate_homography",
    "estimate_pose_linear",
    "estimate_track_batches",
    "estimate_tracks",
    "estimate_velocity_eight_point",
    "estimate_velocity_planar",
    "estimate_velocity_pose_aided",
    "reason",
    "reference_points_3d",
    "refine_pose",
    "status_names",
    "transfer_rms",
    "usable",
]
