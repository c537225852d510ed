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
2. **The precision**: one square fixes its range well (its size) but its tilt only through its
   foreshortening: under weak perspective the angle ``θ`` between the pad normal and the line
   of sight enters as ``cos θ``, so a relative corner noise ``ε`` (noise over the square's
   side) leaves ``δθ ≈ ε / sin θ``, and the camera's lateral position, ``range · δθ``. Where
   ``θ`` is small the two solutions merge into a continuum of poses that fit alike (a square
   18 px wide at 0.25 px: ``θ`` undetermined below about 8°, the lateral position to metres at
   16 m), and neither rule below can make it right. So for each candidate the first-order
   lateral standard deviation of the camera position, ``sqrt(λmax(P R Σ_ε R^T P))`` with
   ``Σ_ε = σ² (J^T J)^{-1}`` of the translation, ``P = I - n_c0 n_c0^T``, is compared with
   :data:`LATERAL_STD_FRACTION` of the range to the square: above it (for either candidate)
   the frame is ``AMBIGUOUS_POSE`` (:data:`RULE_IMPRECISE`). ``σ`` is the known corner noise
   (``noise_px``) or else the residual estimate ``sqrt(cost / 2)`` but no less than
   :data:`NOISE_FLOOR_PX` (four points leave two degrees of freedom: the estimate is below half
   the noise in one frame of five, so a noise above the floor, not given, can let through a
   pose outside the bound below).
3. **The data**: if one candidate's reprojection RMS exceeds the other's by more than
   :data:`DATA_DECIDES_PX`, the better fit is taken (:data:`RULE_DATA`; at close range the
   perspective tells the two apart).
4. **The previous frame**: else, if the frame before (``frame - 1``) has a usable pose, the
   candidate whose attitude is nearer to it is taken, provided it is at most :data:`MARGIN`
   times as far as the other (:data:`RULE_PREVIOUS`); the rotation between frames is small
   against the two candidates' separation (about twice ``θ``).
5. **The reference normal**: else, under the premise that the camera is tilted from the
   reference view (``n = R^T n_c0`` against ``n_c0``) by at most :data:`MAX_TILT_RAD`, a
   candidate whose tilt exceeds it by more than three of its standard deviations is not the
   pose; if exactly one candidate is left, it is taken (:data:`RULE_NORMAL`). (The rule of the
   smaller tilt, which this replaces, is wrong whenever the camera's tilt leans toward the
   square's direction off the optical axis by 4/3 to 4 times that angle: the mirror's normal,
   about ``2 r - n`` in the tangent plane of the line of sight ``r``, is then the nearer.)
6. Else the frame's pose status is ``AMBIGUOUS_POSE`` and its numbers are NaN
   (:data:`RULE_UNRESOLVED`): never a coin toss with status ``ok``.

A pose with status ``ok`` is then within about ``4 · LATERAL_STD_FRACTION`` of the range
laterally where ``σ`` is the corner noise (the premise of rule 5 and the first-order model
holding). Frames are resolved in order, so a frame resolved by rule 4 or 5 is the previous
frame of the next one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from vislog.estimation._linalg import safe_inv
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
    "LATERAL_STD_FRACTION",
    "MARGIN",
    "MAX_TILT_RAD",
    "NOISE_FLOOR_PX",
    "RULE_DATA",
    "RULE_IMPRECISE",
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
#: The previous frame decides when the chosen candidate is at most this fraction as far as the
#: other.
MARGIN = 0.5
#: The premise of the reference-normal rule: the camera's tilt from the reference view, rad.
MAX_TILT_RAD = float(np.radians(30.0))
#: A single square's pose is kept where its lateral standard deviation is at most this
#: fraction of the range (four of them: 3 %).
LATERAL_STD_FRACTION = 0.0075
#: Where the corner noise is not given, the residual estimate (px) is taken no lower than this:
#: four points leave two degrees of freedom, and the estimate is below half the noise in one
#: frame of five.
NOISE_FLOOR_PX = 0.1

#: How each frame's pose was chosen (``FrameEstimates.diagnostics["pose_flip_rule"]``).
RULE_NONE, RULE_DATA, RULE_PREVIOUS, RULE_NORMAL, RULE_UNRESOLVED, RULE_IMPRECISE = range(6)
RULE_NAMES = ("none", "data", "previous_frame", "reference_normal", "unresolved", "imprecise")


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


def spread(
    H: FloatArray, sigma2: FloatArray, R_c0_c: FloatArray, n_c0: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """First-order lateral position and attitude standard deviations of refined poses.

    ``H (K, 6, 6)``: the Gauss-Newton information ``J^T J`` (px², in ``(δ, ε)``,
    :mod:`vislog.estimation.uncertainty`); ``sigma2 (K,)``: the corner noise variance, px²;
    ``R_c0_c (K, 3, 3)``; ``n_c0 (3,)`` the unit pad normal. The camera position in ``c0`` moves
    by ``-R_c0_c ε``, so its covariance is ``R Σ_ε R^T``; the lateral part is that projected on
    the pad plane. Returns ``(K,)`` m (the larger lateral axis) and ``(K,)`` rad (the larger
    attitude axis); NaN where ``H`` is not invertible.
    """
    inv, fine = safe_inv(H)
    fine &= np.isfinite(sigma2) & np.isfinite(R_c0_c).all(axis=(1, 2))
    cov = np.where(fine[:, None, None], sigma2[:, None, None] * inv, 0.0)
    Rs = np.where(fine[:, None, None], R_c0_c, np.eye(3))
    P = np.eye(3) - np.outer(n_c0, n_c0)
    C = P @ Rs @ cov[:, 3:, 3:] @ np.swapaxes(Rs, 1, 2) @ P
    lat = np.sqrt(np.clip(np.linalg.eigvalsh(C)[:, -1], 0.0, None))
    att = np.sqrt(np.clip(np.linalg.eigvalsh(cov[:, :3, :3])[:, -1], 0.0, None))
    return np.where(fine, lat, np.nan), np.where(fine, att, np.nan)


def _decide(
    rms: tuple[float, float], Rs: FloatArray, R_prev: FloatArray | None, n_ref: FloatArray,
    att_std: tuple[float, float],
) -> tuple[int | None, int]:  # fmt: skip
    """Rules 3-5 of the module docstring for one frame: the pick (0, 1 or None) and its rule.

    ``rms``: the two candidates' reprojection RMS, px; ``Rs (2, 3, 3)``: their ``R_c0_c``;
    ``R_prev``: the previous frame's, if usable; ``n_ref``: the unit pad normal in ``c0``;
    ``att_std``: the candidates' attitude standard deviations, rad.
    """
    if abs(rms[0] - rms[1]) > DATA_DECIDES_PX:
        return int(rms[0] > rms[1]), RULE_DATA
    if R_prev is not None:
        da, db = angle_between_rotations(Rs, R_prev[None])
        pick = _pick(float(da), float(db))
        if pick is not None:
            return pick, RULE_PREVIOUS
    tilt = np.arccos(np.clip(np.einsum("kji,j,i->k", Rs, n_ref, n_ref), -1.0, 1.0))
    out = tilt - 3.0 * np.asarray(att_std) > MAX_TILT_RAD  # not the pose, by the premise
    if out[0] != out[1]:
        return int(out[0]), RULE_NORMAL
    return None, RULE_UNRESOLVED


def _precision(
    H: tuple[FloatArray, FloatArray], Rs: tuple[FloatArray, FloatArray], cost: FloatArray,
    range_m: FloatArray, distinct: BoolArray, n_ref: FloatArray, noise_px: float | None,
    sigma_med: FloatArray | None = None,
) -> tuple[BoolArray, FloatArray, FloatArray]:  # fmt: skip
    """Rule 2 of the module docstring for ``K`` frames: which are imprecise, and the two
    candidates' attitude standard deviations (rad, :func:`spread`).

    ``H``: the candidates' information ``(K, 6, 6)`` each; ``Rs``: their ``R_c0_c``; ``cost``:
    the first's final cost (px²); ``range_m``: the distance to the square; ``distinct``: the
    second is another solution (else only the first counts). ``sigma_med (K,)``: with per-corner
    sigmas, the median of each square's (px); ``H`` and ``cost`` are then whitened, and the
    variance factor multiplying ``H^{-1}`` is the larger of 1 (the sigmas), the residuals'
    estimate (or ``noise_px² / sigma_med²`` where the noise is given) and
    ``NOISE_FLOOR_PX² / sigma_med²``: the pixel noise the rule assumes is never below what it
    assumes without sigmas.
    """
    dof = 2 * SQUARE_POINTS - 6
    if sigma_med is not None:
        s2 = sigma_med**2
        seen = cost / dof if noise_px is None else float(noise_px) ** 2 / s2
        sigma2 = np.maximum(np.maximum(seen, NOISE_FLOOR_PX**2 / s2), 1.0)
    elif noise_px is None:
        sigma2 = np.maximum(cost / dof, NOISE_FLOOR_PX**2)
    else:
        sigma2 = np.full(cost.shape, float(noise_px) ** 2)
    lat_a, att_a = spread(H[0], sigma2, Rs[0], n_ref)
    lat_b, att_b = spread(H[1], sigma2, Rs[1], n_ref)
    lat = np.where(distinct, np.fmax(lat_a, lat_b), lat_a)
    return ~(lat <= LATERAL_STD_FRACTION * range_m), att_a, att_b


def _previous(
    f: int, row_of: dict[int, int], status: NDArray[np.int8], R: FloatArray, prior: Prior | None
) -> FloatArray | None:
    """The attitude of frame ``f - 1``: its row's if usable, else the prior's (a batch's first
    frame), else None."""
    r_ = row_of.get(f - 1)
    if r_ is not None:
        return R[r_] if usable(status[r_ : r_ + 1])[0] else None
    if prior is not None and prior.frame == f - 1:
        return prior.R_c0_c
    return None


def _take(
    out: tuple[FloatArray, ...], rows: IntArray, cand: list[FloatArray], n_ref: FloatArray,
    d0: float,
) -> None:  # fmt: skip
    """Set ``rows`` of ``out = (R, p, n, d, info, cost)`` (in place) to the candidates
    ``cand = (R, p, info, cost)``, with their normal ``R^T n_ref`` and distance ``d0 - p·n_ref``."""
    R, p, n, d, info, cost = out
    R[rows], p[rows], info[rows], cost[rows] = cand
    n[rows] = np.einsum("kji,j->ki", cand[0], n_ref)
    d[rows] = d0 - cand[1] @ n_ref


def _square_range(w: FloatArray, X0: FloatArray, p: FloatArray) -> FloatArray:
    """``(K,)`` m: the distance of each camera ``p (K, 3)`` to its square's points' centroid
    (``X0 (K, N, 3)`` weighted by ``w (K, N)``, 1 on the square's corners)."""
    Xbar = np.einsum("kn,kni->ki", w, X0) / w.sum(axis=1)[:, None]
    return np.linalg.norm(Xbar - p, axis=1)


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
    noise_px: float | None = None,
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
    n_c0, d0 : (3,), float
        Pad normal in ``c0``, and the distance of ``c0`` to the pad, m.
    focal_px : (float, float)
        ``(fx, fy)``, px (residuals in pixels).
    prior : Prior, optional
        The usable pose of the frame before the first row, if any.
    noise_px : float, optional
        The corner noise, px; default: the residuals', at least :data:`NOISE_FLOOR_PX`.
    sigma_px : (F, N), optional
        The refinement's per-point sigmas (px): the mirror is refined with the same weights,
        and ``information`` and ``cost`` are then whitened (unitless).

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
    info, cost = information.copy(), cost.copy()
    rms_a = transfer_rms(R[idx], p[idx], x0f[idx], x[idx], m, n_ref, d0, focal_px)
    Rb, pb, H_b, cost_b, rms_b = refined_mirror(R[idx], p[idx])
    # A linear pose far from any minimum (its refinement stuck) is replaced by the mirror of the
    # mirror, refined: then both candidates are minima of the reprojection error.
    Ra, pa, H_a, cost_a, rms_a2 = refined_mirror(Rb, pb)
    better = rms_a2 < rms_a
    _take(
        (R, p, n, d, info, cost), idx[better], [a[better] for a in (Ra, pa, H_a, cost_a)], n_ref, d0
    )
    rms_a = np.where(better, rms_a2, rms_a)
    distinct = (angle_between_rotations(R[idx], Rb) > SAME_RAD) & (d0 - pb @ n_ref > 0)
    distinct &= np.isfinite(rms_b)
    sigma_med = None if sigma_px is None else np.nanmedian(np.where(m, sigma_px[idx], np.nan), 1)
    imprecise, att_a, att_b = _precision(
        (info[idx], H_b), (R[idx], Rb), cost[idx], _square_range(w, X0, p[idx]), distinct, n_ref,
        noise_px, sigma_med,
    )  # fmt: skip
    status = est.status.copy()
    row_of = {int(f): i for i, f in enumerate(frame)}
    for k in range(idx.size):
        i = int(idx[k])
        pick: int | None = 0
        if imprecise[k]:
            pick, rule[i] = None, RULE_IMPRECISE
        elif distinct[k]:
            R_prev = _previous(int(frame[i]), row_of, status, R, prior)
            pick, rule[i] = _decide(
                (float(rms_a[k]), float(rms_b[k])), np.stack([R[i], Rb[k]]), R_prev, n_ref,
                (float(att_a[k]), float(att_b[k])),
            )  # fmt: skip
        if pick is None:
            status[i] = Status.AMBIGUOUS_POSE
            R[i], p[i], n[i], d[i] = np.nan, np.nan, np.nan, np.nan
            info[i], cost[i] = np.nan, np.nan
        elif pick == 1:
            R[i], p[i] = Rb[k], pb[k]
            n[i] = Rb[k].T @ n_ref
            d[i] = d0 - pb[k] @ n_ref
            info[i], cost[i] = H_b[k], cost_b[k]
    return replace(est, status=status, R=R, p=p, n=n, d=d), info, cost, rule
