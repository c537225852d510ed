"""The two-fold ambiguity of one square: both poses that fit four coplanar points, and the choice.

Four coplanar points that subtend a small angle (one marker seen from afar, the common case at
altitude over a fiducial pad) fit two poses almost equally well: the true one and its mirror
through the plane perpendicular to the line of sight at the points' centroid (under weak
perspective the two project identically; Collins & Bartoli, "Infinitesimal Plane-Based Pose
Estimation", IJCV 2014, the two IPPE solutions; Schweighofer & Pinz, PAMI 2006). With exactly
four points the homography fits them exactly whatever their noise, so the linear pose (eq. (4)
and its decomposition, §3.3) takes whichever of the two the noise favours, and the Gauss-Newton
refinement stays in that one's basin. The paper's disambiguation by the reference normal
(``||n - R^T n_c0||``, §3.3) separates the decomposition's candidates, not these two: both are
poses of the known plane.

:func:`resolve_single_squares`, for every usable refined frame with exactly
:data:`SQUARE_POINTS` valid points:

1. **The mirror**: the refined pose reflected (:func:`mirrored_pose`), refined by the same
   Gauss-Newton; and the mirror of that, refined, which replaces the first pose where it fits
   better (a linear pose far from any minimum, whose refinement stopped short: noisy corners
   of a marker a few cells wide). If the two converge to the same pose (attitudes within
   :data:`SAME_RAD`) or the mirror puts the camera behind the pad, there is one solution
   (rule :data:`RULE_NONE`).
2. **The data**: if one candidate's reprojection RMS exceeds the other's by more than
   :data:`DATA_DECIDES_PX`, the better fit is taken (:data:`RULE_DATA`; at close range the
   perspective tells the two apart).
3. **The previous frame**: else, if the frame before (``frame - 1``) has a usable pose, the
   candidate whose attitude is nearer to it is taken, provided it is at most :data:`MARGIN`
   times as far as the other (:data:`RULE_PREVIOUS`); the rotation between frames is small
   against the two candidates' separation (twice the angle between the pad's normal and the
   line of sight).
4. **The reference normal**: else, the candidate whose pad normal in the camera frame
   (``n = R^T n_c0``) is nearer to the reference view's, ``n_c0``, provided it is at most
   :data:`MARGIN` times as far as the other's (:data:`RULE_NORMAL`): the premise that the camera
   sees the pad about as the reference camera does (a downward camera over a pad, the
   reference looking straight down), which holds while the camera's tilt from the reference
   view is small against the marker's angle off the optical axis.
5. Else the frame's pose status is ``AMBIGUOUS_POSE`` and its numbers are NaN
   (:data:`RULE_UNRESOLVED`): never a coin toss with status ``ok``.

Frames are resolved in order, so a frame resolved by rule 3 or 4 is the previous frame of the
next one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from vislog.estimation.discrete_result import DiscreteEstimate
from vislog.estimation.refine import _gauss_newton
from vislog.estimation.reprojection import reference_points_3d, transfer_rms
from vislog.estimation.status import Status, usable
from vislog.geometry.so3 import angle_between_rotations

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "DATA_DECIDES_PX",
    "MARGIN",
    "RULE_DATA",
    "RULE_NAMES",
    "RULE_NONE",
    "RULE_NORMAL",
    "RULE_PREVIOUS",
    "RULE_UNRESOLVED",
    "SAME_RAD",
    "SQUARE_POINTS",
    "Prior",
    "mirrored_pose",
    "resolve_single_squares",
]

#: Frames with exactly this many valid points (one square) are checked for the mirror pose.
SQUARE_POINTS = 4
#: Two refined candidates whose attitudes differ by less than this are one solution, rad.
SAME_RAD = float(np.radians(0.1))
#: The data decide when one candidate's reprojection RMS exceeds the other's by more, px.
DATA_DECIDES_PX = 1.0
#: A prior decides when the chosen candidate is at most this fraction as far as the other.
MARGIN = 0.5

#: How each frame's pose was chosen (``FrameEstimates.diagnostics["pose_flip_rule"]``).
RULE_NONE, RULE_DATA, RULE_PREVIOUS, RULE_NORMAL, RULE_UNRESOLVED = 0, 1, 2, 3, 4
RULE_NAMES = ("none", "data", "previous_frame", "reference_normal", "unresolved")


@dataclass(frozen=True, slots=True)
class Prior:
    """The usable pose of the frame just before a batch (the previous chunk's last row).

    Attributes
    ----------
    frame : int
        Its frame index.
    R_c0_c : (3, 3)
        Its attitude in the reference camera frame ``c0``.
    """

    frame: int
    R_c0_c: FloatArray


def mirrored_pose(
    R_c0_c: FloatArray, p_c0_c: FloatArray, X0: FloatArray, w: FloatArray, n_c0: FloatArray,
    d0: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """The pose that sees the pad mirrored through the plane across the line of sight.

    With ``X = R_c_c0 X0 + t`` (current camera frame, ``R_c_c0 = R_c0_c^T``,
    ``t = -R_c_c0 p_c0_c``), ``Xc`` the weighted centroid of the points in ``c``,
    ``r = Xc / |Xc|``, ``M = I - 2 r r^T`` and ``S = I - 2 n_c0 n_c0^T`` (the pad plane
    ``n_c0^T X0 = d0`` maps to itself by ``X0 -> S X0 + 2 d0 n_c0``): the pad points of the
    mirror pose are ``M (X - Xc) + Xc``, i.e. ``R' = M R_c_c0 S`` (a rotation: two
    reflections) and ``t' = 2 d0 M R_c_c0 n_c0 + M t + (I - M) Xc``. Under weak perspective
    the mirror projects the points exactly as the pose does.

    Parameters
    ----------
    R_c0_c : (K, 3, 3)
    p_c0_c : (K, 3)
        The poses, m.
    X0 : (K, N, 3)
        Reference points in ``c0`` (:func:`~vislog.estimation.reprojection.reference_points_3d`),
        m; rows with ``w = 0`` are ignored.
    w : (K, N)
        Point weights (0/1).
    n_c0 : (3,)
        Unit pad normal in ``c0``.
    d0 : float
        Distance of ``c0`` to the pad plane, m.

    Returns
    -------
    R_c0_c, p_c0_c : (K, 3, 3), (K, 3)
        The mirror poses.
    """
    Rcc0 = np.swapaxes(R_c0_c, 1, 2)
    t = -np.einsum("kij,kj->ki", Rcc0, p_c0_c)
    X0bar = np.einsum("kn,kni->ki", w, np.where(w[..., None] > 0, X0, 0.0)) / w.sum(axis=1)[:, None]
    Xc = np.einsum("kij,kj->ki", Rcc0, X0bar) + t
    r = Xc / np.linalg.norm(Xc, axis=1, keepdims=True)
    eye = np.eye(3)
    M = eye - 2.0 * r[:, :, None] * r[:, None, :]
    S = eye - 2.0 * np.outer(n_c0, n_c0)
    Rm = M @ Rcc0 @ S
    tm = (
        2.0 * d0 * np.einsum("kij,kj->ki", M @ Rcc0, np.broadcast_to(n_c0, t.shape))
        + np.einsum("kij,kj->ki", M, t)
        + np.einsum("kij,kj->ki", eye - M, Xc)
    )
    R_out = np.swapaxes(Rm, 1, 2)
    return R_out, -np.einsum("kij,kj->ki", R_out, tm)


def _pick(a: float, b: float) -> int | None:
    """0 or 1 where one distance is at most ``MARGIN`` times the other, else None."""
    if a <= MARGIN * b:
        return 0
    if b <= MARGIN * a:
        return 1
    return None


def _decide(
    rms: tuple[float, float], Rs: FloatArray, R_prev: FloatArray | None, n_ref: FloatArray
) -> tuple[int | None, int]:
    """Rules 2-4 of the module docstring for one frame: the pick (0, 1 or None) and its rule.

    ``rms``: the two candidates' reprojection RMS, px; ``Rs (2, 3, 3)``: their ``R_c0_c``;
    ``R_prev``: the previous frame's, if usable; ``n_ref``: the unit pad normal in ``c0``.
    """
    if abs(rms[0] - rms[1]) > DATA_DECIDES_PX:
        return int(rms[0] > rms[1]), RULE_DATA
    if R_prev is not None:
        da, db = angle_between_rotations(Rs, R_prev[None])
        pick = _pick(float(da), float(db))
        if pick is not None:
            return pick, RULE_PREVIOUS
    tilt = np.arccos(np.clip(np.einsum("kji,j,i->k", Rs, n_ref, n_ref), -1.0, 1.0))
    pick = _pick(float(tilt[0]), float(tilt[1]))
    return pick, (RULE_NORMAL if pick is not None else RULE_UNRESOLVED)


def resolve_single_squares(
    est: DiscreteEstimate,
    information: FloatArray,
    cost: FloatArray,
    x: FloatArray,
    x0: FloatArray,
    mask: BoolArray,
    frame: IntArray,
    *,
    n_c0: FloatArray,
    d0: float,
    focal_px: tuple[float, float],
    prior: Prior | None = None,
    sigma_px: FloatArray | None = None,
) -> tuple[DiscreteEstimate, FloatArray, FloatArray, IntArray]:
    """Choose between a single square's two poses, or mark the frame ambiguous (module docstring).

    Parameters
    ----------
    est : DiscreteEstimate
        The refined estimate (:func:`~vislog.estimation.refine.refine_pose_information`).
    information, cost : (F, 6, 6), (F,)
        Its Gauss-Newton information and final cost (px², NaN where not refined); replaced by
        the mirror's where that is taken.
    x, x0 : (F, N, 2)
        Normalized current and reference points as given to the refinement (``x0`` may be
        ``(N, 2)``).
    mask : (F, N) bool
        Valid correspondences.
    frame : (F,) int
        Frame indices (the previous frame of row ``i`` is the row with ``frame[i] - 1``).
    n_c0 : (3,)
        Pad normal in ``c0``.
    d0 : float
        Distance of ``c0`` to the pad, m.
    focal_px : (float, float)
        ``(fx, fy)``, px (residuals in pixels).
    prior : Prior, optional
        The usable pose of the frame before the first row, if any.
    sigma_px : (F, N), optional
        The refinement's per-point sigmas (px): the mirror is refined with the same weights.

    Returns
    -------
    est : DiscreteEstimate
        With the chosen candidates; frames left ambiguous have status ``AMBIGUOUS_POSE`` and
        NaN pose.
    information, cost : (F, 6, 6), (F,)
    rule : (F,) int64
        ``RULE_*`` of each frame (:data:`RULE_NAMES`).
    """
    F = est.R.shape[0]
    rule = np.zeros(F, dtype=np.int64)
    n_ref = np.asarray(n_c0, dtype=np.float64)
    n_ref = n_ref / np.linalg.norm(n_ref)
    x0f = np.broadcast_to(x0, x.shape) if x0.ndim == 2 else x0
    idx = np.flatnonzero(usable(est.status) & (mask.sum(axis=1) == SQUARE_POINTS))
    if idx.size == 0:
        return est, information, cost, rule
    m = mask[idx]
    X0 = reference_points_3d(np.where(m[..., None], x0f[idx], 0.0), n_ref, d0)
    w = m.astype(np.float64)
    wr = w if sigma_px is None else np.where(m, 1.0 / sigma_px[idx], 0.0)
    xs = np.where(m[..., None], x[idx], 0.0)

    def refined_mirror(
        Rk: FloatArray, pk: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        Rm, pm = mirrored_pose(Rk, pk, X0, w, n_ref, d0)
        Rcc0 = np.swapaxes(Rm, 1, 2).copy()
        t = -np.einsum("kij,kj->ki", Rcc0, pm)
        Rcc0, t, _, H, c = _gauss_newton(X0, xs, wr, focal_px, Rcc0, t, 10)
        Rm = np.swapaxes(Rcc0, 1, 2)
        pm = -np.einsum("kij,kj->ki", Rm, t)
        return Rm, pm, H, c, transfer_rms(Rm, pm, x0f[idx], x[idx], m, n_ref, d0, focal_px)

    R, p, n, d = est.R.copy(), est.p.copy(), est.n.copy(), est.d.copy()
    info = information.copy()
    cost = cost.copy()
    rms_a = transfer_rms(R[idx], p[idx], x0f[idx], x[idx], m, n_ref, d0, focal_px)
    Rb, pb, H_b, cost_b, rms_b = refined_mirror(R[idx], p[idx])
    # A linear pose far from any minimum (its refinement stuck) is replaced by the mirror of the
    # mirror, refined: then both candidates are minima of the reprojection error.
    Ra, pa, H_a, cost_a, rms_a2 = refined_mirror(Rb, pb)
    better = rms_a2 < rms_a
    j = idx[better]
    R[j], p[j], info[j], cost[j] = Ra[better], pa[better], H_a[better], cost_a[better]
    n[j] = np.einsum("kji,j->ki", Ra[better], n_ref)
    d[j] = d0 - pa[better] @ n_ref
    rms_a = np.where(better, rms_a2, rms_a)
    distinct = (angle_between_rotations(R[idx], Rb) > SAME_RAD) & (d0 - pb @ n_ref > 0)
    distinct &= np.isfinite(rms_b)
    status = est.status.copy()
    row_of = {int(f): i for i, f in enumerate(frame)}
    for k in np.flatnonzero(distinct):
        i = int(idx[k])
        r_ = row_of.get(int(frame[i]) - 1)
        R_prev = None
        if r_ is not None and usable(status[r_ : r_ + 1])[0]:
            R_prev = R[r_]
        elif r_ is None and prior is not None and prior.frame == int(frame[i]) - 1:
            R_prev = prior.R_c0_c
        pick, rule[i] = _decide(
            (float(rms_a[k]), float(rms_b[k])), np.stack([R[i], Rb[k]]), R_prev, n_ref
        )
        if pick is None:
            rule[i] = RULE_UNRESOLVED
            status[i] = Status.AMBIGUOUS_POSE
            R[i], p[i], n[i], d[i] = np.nan, np.nan, np.nan, np.nan
            info[i], cost[i] = np.nan, np.nan
        elif pick == 1:
            R[i], p[i] = Rb[k], pb[k]
            n[i] = Rb[k].T @ n_ref
            d[i] = d0 - pb[k] @ n_ref
            info[i], cost[i] = H_b[k], cost_b[k]
    return replace(est, status=status, R=R, p=p, n=n, d=d), info, cost, rule
