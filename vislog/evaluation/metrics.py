"""Per-frame errors of estimates against ground truth, their summaries, and CI gates.

All errors are *estimate − truth*, without any alignment (a landing estimator is judged relative
to the pad, so aligning would hide its bias). Frames and units follow ``docs/conventions.md``.
For associated pairs ``(p̂, R̂)`` and ``(p, R)`` (``R = R_w_b``):

- position: ``e = p̂ − p`` (``w``, NED, m); horizontal ``‖e_xy‖``, vertical ``|e_z|``, 3-D ``‖e‖``;
  also ``100 ‖e‖ / h`` with the height above the pad ``h = −z``;
- attitude: geodesic angle ``∠(Rᵀ R̂) = arccos((tr(Rᵀ R̂) − 1) / 2)`` (``docs/report.md``), and the
  ZYX Euler differences ``roll̂ − roll`` … wrapped to ``(−180°, 180°]``;
- body linear velocity: ``‖v̂ − v‖``, speed ``‖v̂‖ − ‖v‖`` and direction
  ``∠(v, v̂) = arccos(vᵀ v̂ / ‖v‖‖v̂‖)`` (where ``‖v‖ ≥ 0.1 m/s``); angular velocity ``‖ω̂ − ω‖`` (body frame);
- plane normal: ``∠(n̂, n)`` with the true normal in the camera frame
  ``n = R_c_w n_w = R_b_cᵀ Rᵀ n_w``, ``n_w = (0, 0, 1)``;
- distance: ``d̂ − d`` with the true distance of the camera to the pad plane ``z = 0``,
  ``d = −n_wᵀ p_w_c = −z_c``, ``p_w_c = p + R p_b_c``.

Summaries use evo's statistic names (``rmse, mean, median, std, min, max``; ``std`` with
``ddof = 0``) plus ``p95`` (linear interpolation, ``numpy.percentile``) and ``n`` (finite values).
Failed frames (NaN numbers) are excluded from the statistics and counted in the valid ratio.

numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.errors import InputError, UsageError
from vislog.evaluation.association import Association, associate, truth_at
from vislog.evaluation.series import PoseSeries
from vislog.geometry.frames import N_W_LEVEL, R_B_C_DOWN
from vislog.geometry.so3 import (
    angle_between_rotations,
    euler_zyx_from_matrix,
    matrix_from_quat_wxyz,
)

FloatArray = NDArray[np.float64]

#: Below this true speed (m/s) the velocity direction error is not computed (NaN).
MIN_SPEED_MPS = 0.1

#: Statistic names of a summary, in output order (evo's names plus ``p95``).
STAT_NAMES: tuple[str, ...] = ("rmse", "mean", "median", "std", "min", "max", "p95")


@dataclass(frozen=True, slots=True)
class Metric:
    """A summarised error: summary key ``<name>_err_<unit>``, from the column ``column``."""

    name: str
    unit: str
    column: str
    description: str

    @property
    def key(self) -> str:
        return f"{self.name}_err_{self.unit}"

    def gate(self, stat: str) -> str:
        """CI gate name ``<name>_<stat>_<unit>``, e.g. ``pos_rmse_m``."""
        return f"{self.name}_{stat}_{self.unit}"


#: Every summarised metric, in output order.
METRICS: tuple[Metric, ...] = (
    Metric("pos", "m", "err_3d_m", "3-D position error ||p_est - p_true||"),
    Metric("horiz", "m", "err_horiz_m", "horizontal position error ||(dx, dy)||"),
    Metric("vert", "m", "err_vert_m", "vertical position error |dz|"),
    Metric("x", "m", "err_x_m", "north error x_est - x_true (signed)"),
    Metric("y", "m", "err_y_m", "east error y_est - y_true (signed)"),
    Metric("z", "m", "err_z_m", "down error z_est - z_true (signed)"),
    Metric(
        "relpos", "pct", "err_pct_height", "3-D position error in % of the height above the pad"
    ),
    Metric("att", "deg", "err_att_deg", "attitude error, geodesic angle of R_true^T R_est"),
    Metric("roll", "deg", "err_roll_deg", "roll difference, wrapped (signed)"),
    Metric("pitch", "deg", "err_pitch_deg", "pitch difference, wrapped (signed)"),
    Metric("yaw", "deg", "err_yaw_deg", "yaw difference, wrapped (signed)"),
    Metric("vel", "mps", "err_v_mps", "body linear velocity error ||v_est - v_true||"),
    Metric("vx", "mps", "err_vx_mps", "body forward velocity error (signed)"),
    Metric("vy", "mps", "err_vy_mps", "body right velocity error (signed)"),
    Metric("vz", "mps", "err_vz_mps", "body down velocity error (signed)"),
    Metric("speed", "mps", "err_speed_mps", "speed error ||v_est|| - ||v_true|| (signed)"),
    Metric("vel_dir", "deg", "err_vdir_deg", "velocity direction error, angle(v_true, v_est)"),
    Metric("angvel", "radps", "err_w_radps", "body angular velocity error ||w_est - w_true||"),
    Metric("wx", "radps", "err_wx_radps", "body roll-rate error (signed)"),
    Metric("wy", "radps", "err_wy_radps", "body pitch-rate error (signed)"),
    Metric("wz", "radps", "err_wz_radps", "body yaw-rate error (signed)"),
    Metric("normal", "deg", "err_normal_deg", "pad normal error in the camera frame, angle"),
    Metric("dist", "m", "err_d_m", "camera-to-pad-plane distance error d_est - d_true (signed)"),
)

#: Alignments of ``vislog report --align`` other than ``none`` (vislog.evaluation.alignment).
ALIGN_METHODS: tuple[str, ...] = ("origin", "se3", "sim3")


def _aligned(m: Metric, method: str) -> Metric:
    base, unit = m.column.rsplit("_", 1)
    return Metric(
        f"{m.name}_{method}",
        m.unit,
        f"{base}_{method}_{unit}",
        f"{m.description}, {method}-aligned",
    )


#: Errors after ``--align METHOD``: ``pos_se3_err_m`` … (columns ``err_3d_se3_m`` …).
ALIGNED_METRICS: tuple[Metric, ...] = tuple(
    _aligned(m, method)
    for method in ALIGN_METHODS
    for m in METRICS
    if m.name in ("pos", "horiz", "vert", "att")
)

#: Relative pose errors of ``vislog report --rpe`` (vislog.evaluation.rpe), per pose pair.
RPE_METRICS: tuple[Metric, ...] = (
    Metric("rpe_trans", "m", "rpe_trans_m", "relative pose error, translation part (evo_rpe)"),
    Metric(
        "rpe_rot",
        "deg",
        "rpe_rot_deg",
        "relative pose error, rotation angle (evo_rpe -r angle_deg)",
    ),
)

#: Every metric a summary may hold: :data:`METRICS` always, the others when asked for.
ALL_METRICS: tuple[Metric, ...] = METRICS + ALIGNED_METRICS + RPE_METRICS


def summary_metrics(summary: Mapping[str, Any]) -> list[Metric]:
    """The metrics of ``summary`` in output order (:data:`METRICS` and those it holds)."""
    return [*METRICS, *(m for m in ALIGNED_METRICS + RPE_METRICS if m.key in summary)]


#: Gates that are not ``<metric>_<stat>_<unit>``: name -> description.
EXTRA_GATES: dict[str, str] = {
    "pose_fail_ratio": "fraction of estimate frames without a valid pose (0..1)",
    "vel_fail_ratio": "fraction of estimate frames without a valid velocity (0..1)",
    "unmatched_ratio": "fraction of estimate frames without a truth match (0..1)",
    "touchdown_horiz_m": "horizontal position error of the estimate at touchdown, m",
}


def gate_names() -> list[str]:
    """Every valid ``--fail-above`` metric name, in documentation order."""
    names = [m.gate(s) for m in METRICS for s in STAT_NAMES]
    extra = [m.gate(s) for m in ALIGNED_METRICS + RPE_METRICS for s in STAT_NAMES]
    return [*names, *EXTRA_GATES, *extra]


def gate_aliases() -> dict[str, str]:
    """The names the report prints, ``<metric key>.<stat>`` (``pos_err_m.rmse``), -> gate name
    (``pos_rmse_m``): ``--fail-above`` accepts both."""
    return {f"{m.key}.{s}": m.gate(s) for m in ALL_METRICS for s in STAT_NAMES}


def canonical_gate(name: str) -> str | None:
    """The gate name of ``name`` (a gate name or a printed ``<metric key>.<stat>``), or None."""
    if name in gate_names():
        return name
    return gate_aliases().get(name)


def _did_you_mean(name: str) -> str:
    import difflib

    pool = [*gate_names(), *gate_aliases()]
    close = difflib.get_close_matches(name, pool, n=4, cutoff=0.5)
    if not close:  # e.g. a bare metric key: the gates that start with it
        close = [g for g in pool if g.startswith(name.split(".")[0].split("_")[0] + "_")][:4]
    hint = f"did you mean {', '.join(close)}? " if close else ""
    return f"{hint}names: <metric>_<stat>_<unit> (pos_rmse_m) or <metric>_err_<unit>.<stat> (pos_err_m.rmse), listed in docs/report.md"


def summarize(values: ArrayLike) -> dict[str, float | int]:
    """Statistics of the finite entries of ``values``.

    Returns ``{"n", "rmse", "mean", "median", "std", "min", "max", "p95"}``; ``rmse`` is
    ``sqrt(mean(x²))``, ``std`` the population standard deviation (``ddof = 0``, as evo),
    ``p95`` ``numpy.percentile(x, 95)``. With no finite entry ``n = 0`` and the others are NaN.
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        out: dict[str, float | int] = {"n": 0}
        out.update(dict.fromkeys(STAT_NAMES, math.nan))
        return out
    return {
        "n": int(x.size),
        "rmse": float(np.sqrt(np.mean(x * x))),
        "mean": float(np.mean(x)),
        "median": float(np.median(x)),
        "std": float(np.std(x)),
        "min": float(np.min(x)),
        "max": float(np.max(x)),
        "p95": float(np.percentile(x, 95.0)),
    }


def wrap_angle_rad(a: ArrayLike) -> FloatArray:
    """Wrap angles (rad) to ``(−π, π]``."""
    a = np.asarray(a, dtype=np.float64)
    w: FloatArray = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return w


def _angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle (rad) between ``(M, 3)`` vectors, NaN where either is (near) zero or non-finite."""
    na = np.linalg.norm(a, axis=-1)
    nb = np.linalg.norm(b, axis=-1)
    ok = (na > 1e-12) & (nb > 1e-12)
    out = np.full(a.shape[0], np.nan)
    if np.any(ok):
        cross = np.linalg.norm(np.cross(a[ok], b[ok]), axis=-1)
        dot = np.sum(a[ok] * b[ok], axis=-1)
        out[ok] = np.arctan2(cross, dot)
    return out


def frame_errors(
    est: PoseSeries,
    truth: PoseSeries,
    *,
    R_b_c: ArrayLike = R_B_C_DOWN,
    p_b_c: ArrayLike = (0.0, 0.0, 0.0),
    n_w: ArrayLike = N_W_LEVEL,
    min_speed_mps: float = MIN_SPEED_MPS,
) -> dict[str, FloatArray]:
    """Per-frame errors of paired rows (row ``k`` of ``est`` with row ``k`` of ``truth``).

    Parameters
    ----------
    est, truth : PoseSeries
        ``(M,)`` paired rows (see :func:`vislog.evaluation.association.truth_at`). Estimate rows
        with a non-finite pose give NaN pose errors; likewise for velocities, ``d`` and ``n``.
    R_b_c : (3, 3)
        Camera mount (camera axes in the body frame), for the true normal ``R_b_cᵀ R_w_bᵀ n_w``.
    p_b_c : (3,)
        Camera position in the body frame, m, for the true distance ``−z`` of the camera.
    n_w : (3,)
        Pad normal in ``w`` (level pad: ``(0, 0, 1)``); the pad plane passes through the origin.
    min_speed_mps : float
        The velocity direction error is NaN where the true speed is below this (the direction of
        a hovering vehicle's velocity is noise).

    Returns
    -------
    dict of (M,) float64
        ``height_m`` (truth ``−z``), ``err_x_m, err_y_m, err_z_m, err_horiz_m, err_vert_m,
        err_3d_m, err_pct_height, err_att_deg, err_roll_deg, err_pitch_deg, err_yaw_deg``, and,
        where both sides have them, ``err_vx_mps, err_vy_mps, err_vz_mps, err_v_mps,
        err_speed_mps, err_vdir_deg`` (velocity), ``err_wx_radps, err_wy_radps, err_wz_radps,
        err_w_radps`` (angular velocity), ``err_normal_deg`` and ``err_d_m``; missing inputs give
        all-NaN columns so that every key is always present.
    """
    m = len(est)
    if len(truth) != m:
        raise ValueError(f"est has {m} rows, truth {len(truth)}; pass paired rows")
    R_b_c = np.asarray(R_b_c, dtype=np.float64)
    p_b_c = np.asarray(p_b_c, dtype=np.float64)
    n_w = np.asarray(n_w, dtype=np.float64)
    valid = est.pose_valid
    nan_col = np.full(m, np.nan)

    p_e = np.where(valid[:, None], est.p_w_b, np.nan)
    q_e = np.where(valid[:, None], est.q_w_b, np.nan)
    p_t = truth.p_w_b
    R_t = matrix_from_quat_wxyz(truth.q_w_b)
    R_e = np.full((m, 3, 3), np.nan)
    if np.any(valid):
        R_e[valid] = matrix_from_quat_wxyz(q_e[valid])

    e = p_e - p_t
    height = -p_t[:, 2]
    err_3d = np.linalg.norm(e, axis=-1)
    safe_h = np.where(height > 1e-6, height, 1.0)
    out: dict[str, FloatArray] = {
        "height_m": height,
        "err_x_m": e[:, 0],
        "err_y_m": e[:, 1],
        "err_z_m": e[:, 2],
        "err_horiz_m": np.hypot(e[:, 0], e[:, 1]),
        "err_vert_m": np.abs(e[:, 2]),
        "err_3d_m": err_3d,
        "err_pct_height": np.where(height > 1e-6, 100.0 * err_3d / safe_h, np.nan),
    }

    att = nan_col.copy()
    d_eul = np.full((m, 3), np.nan)
    if np.any(valid):
        att[valid] = angle_between_rotations(R_t[valid], R_e[valid])
        d_eul[valid] = wrap_angle_rad(
            euler_zyx_from_matrix(R_e[valid]) - euler_zyx_from_matrix(R_t[valid])
        )
    out["err_att_deg"] = np.degrees(att)
    out["err_roll_deg"] = np.degrees(d_eul[:, 0])
    out["err_pitch_deg"] = np.degrees(d_eul[:, 1])
    out["err_yaw_deg"] = np.degrees(d_eul[:, 2])

    if est.v_b is not None and truth.v_b is not None:
        dv = est.v_b - truth.v_b
        out["err_vx_mps"], out["err_vy_mps"], out["err_vz_mps"] = dv[:, 0], dv[:, 1], dv[:, 2]
        out["err_v_mps"] = np.linalg.norm(dv, axis=-1)
        out["err_speed_mps"] = np.linalg.norm(est.v_b, axis=-1) - np.linalg.norm(truth.v_b, axis=-1)
        vdir = np.degrees(_angle_between(truth.v_b, est.v_b))
        slow = ~(np.linalg.norm(truth.v_b, axis=-1) >= min_speed_mps)
        out["err_vdir_deg"] = np.where(slow, np.nan, vdir)
    else:
        for k in ("err_vx_mps", "err_vy_mps", "err_vz_mps", "err_v_mps"):
            out[k] = nan_col.copy()
        out["err_speed_mps"] = nan_col.copy()
        out["err_vdir_deg"] = nan_col.copy()

    if est.omega_b is not None and truth.omega_b is not None:
        dw = est.omega_b - truth.omega_b
        out["err_wx_radps"], out["err_wy_radps"], out["err_wz_radps"] = dw[:, 0], dw[:, 1], dw[:, 2]
        out["err_w_radps"] = np.linalg.norm(dw, axis=-1)
    else:
        for k in ("err_wx_radps", "err_wy_radps", "err_wz_radps", "err_w_radps"):
            out[k] = nan_col.copy()

    # True plane in the camera frame: n_c = R_b_c^T R_w_b^T n_w, d = -n_w . p_w_c.
    R_w_c = R_t @ R_b_c
    n_true = np.einsum("mji,j->mi", R_w_c, n_w)
    p_w_c = p_t + R_t @ p_b_c
    d_true = -(p_w_c @ n_w)
    out["err_normal_deg"] = (
        np.degrees(_angle_between(est.n_c, n_true)) if est.n_c is not None else nan_col.copy()
    )
    out["err_d_m"] = est.d_m - d_true if est.d_m is not None else nan_col.copy()
    out["d_true_m"] = d_true
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Report:
    """Everything ``vislog report`` shows.

    Attributes
    ----------
    association : Association
    estimate : PoseSeries
        The matched estimate rows, ``(M,)``, in the order of ``association.idx_est``.
    truth : PoseSeries
        The truth at those rows (interpolated or nearest), ``(M,)``.
    errors : dict of (M,) arrays
        Per-frame columns (``t_s``, ``t_truth_s``, ``dt_s``, ``frame``, statuses, truth
        ``gt_x_m``…, and the ``err_*`` columns of :func:`frame_errors`); ``errors.csv``.
    summary : dict
        JSON-ready summary (``summary.json``); NaN where a metric has no data.
    """

    association: Association
    estimate: PoseSeries
    truth: PoseSeries
    errors: dict[str, NDArray[Any]]
    summary: dict[str, Any]


def _range(t: FloatArray) -> list[float]:
    t = t[np.isfinite(t)]
    return [float(np.min(t)), float(np.max(t))] if t.size else [math.nan, math.nan]


def _counts(status: NDArray[np.str_] | None) -> dict[str, int] | None:
    if status is None:
        return None
    names, counts = np.unique(status, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return {str(names[i]): int(counts[i]) for i in order}


def touchdown(
    truth: PoseSeries, report_errors: Mapping[str, NDArray[Any]], t_est_shifted: FloatArray
) -> dict[str, Any] | None:
    """Horizontal estimate error at touchdown.

    Touchdown is the first truth sample with ``z >= 0`` (first contact with the pad plane), or
    the truth's last sample if it never reaches the plane. The estimate there is the matched
    frame with a valid pose whose (offset) time is nearest to it; ``dt_s`` says how far.

    Parameters
    ----------
    truth : PoseSeries
        The full truth (valid rows), any order.
    report_errors : mapping
        Per-frame columns of the matched frames (``err_x_m``, ``err_y_m``, ``err_horiz_m``).
    t_est_shifted : (M,) float
        Times of the matched frames plus the offset, s.
    """
    if len(truth) == 0:
        return None
    order = np.argsort(truth.t_s, kind="stable")
    z = truth.p_w_b[order, 2]
    contact = np.flatnonzero(z >= 0.0)
    i = int(order[contact[0]]) if contact.size else int(order[-1])
    kind = "first_contact" if contact.size else "last_sample"
    t_td = float(truth.t_s[i])
    ok = np.isfinite(np.asarray(report_errors["err_horiz_m"], dtype=np.float64))
    out: dict[str, Any] = {
        "kind": kind,
        "t_truth_s": t_td,
        "truth_x_m": float(truth.p_w_b[i, 0]),
        "truth_y_m": float(truth.p_w_b[i, 1]),
        "t_est_s": math.nan,
        "dt_s": math.nan,
        "err_x_m": math.nan,
        "err_y_m": math.nan,
        "err_horiz_m": math.nan,
    }
    if not np.any(ok):
        return out
    cand = np.flatnonzero(ok)
    k = int(cand[np.argmin(np.abs(t_est_shifted[cand] - t_td))])
    out["t_est_s"] = float(np.asarray(report_errors["t_s"], dtype=np.float64)[k])
    out["dt_s"] = float(abs(t_est_shifted[k] - t_td))
    for key in ("err_x_m", "err_y_m", "err_horiz_m"):
        out[key] = float(np.asarray(report_errors[key], dtype=np.float64)[k])
    return out


def errors_by_height(
    height_m: ArrayLike, errors: Mapping[str, NDArray[Any]], n_bins: int = 5
) -> list[dict[str, float | int]]:
    """RMSE of the position errors in equal-width bins of the height above the pad.

    Returns one dict per bin: ``height_lo_m, height_hi_m, n, pos_rmse_m, horiz_rmse_m,
    vert_rmse_m`` (frames with a valid pose only; empty bins have ``n = 0`` and NaN).
    """
    h = np.asarray(height_m, dtype=np.float64)
    e3 = np.asarray(errors["err_3d_m"], dtype=np.float64)
    ok = np.isfinite(h) & np.isfinite(e3)
    if not np.any(ok):
        return []
    lo, hi = float(np.min(h[ok])), float(np.max(h[ok]))
    nb = n_bins if hi > lo else 1
    edges = np.linspace(lo, hi, nb + 1) if hi > lo else np.array([lo, hi])
    which = np.clip(np.searchsorted(edges, h, side="right") - 1, 0, nb - 1)
    bins: list[dict[str, float | int]] = []
    for b in range(nb):
        sel = ok & (which == b)
        row: dict[str, float | int] = {
            "height_lo_m": float(edges[b]),
            "height_hi_m": float(edges[b + 1]),
            "n": int(np.count_nonzero(sel)),
        }
        for name, col in (("pos", "err_3d_m"), ("horiz", "err_horiz_m"), ("vert", "err_vert_m")):
            v = np.asarray(errors[col], dtype=np.float64)[sel]
            row[f"{name}_rmse_m"] = float(np.sqrt(np.mean(v * v))) if v.size else math.nan
        bins.append(row)
    return bins


def no_match_message(est: PoseSeries, truth: PoseSeries, assoc: Association) -> str:
    """One line explaining an empty association, with the two time ranges and what to try."""
    te = _range(est.t_s + assoc.t_offset_s)
    tt = _range(truth.t_s)
    how = (
        f"nearest within --t-max-diff {assoc.t_max_diff_s:g} s"
        if assoc.method == "nearest"
        else "interpolation inside the truth's time span"
    )
    return (
        f"no estimate frame matches the truth ({how}): estimates span {te[0]:.6g}..{te[1]:.6g} s "
        f"(with --t-offset {assoc.t_offset_s:g} s), truth spans {tt[0]:.6g}..{tt[1]:.6g} s; "
        "shift the estimate times with --t-offset or widen --t-max-diff"
    )


def compare_to_truth(
    est: PoseSeries,
    truth: PoseSeries,
    *,
    method: str = "nearest",
    t_max_diff_s: float = 0.01,
    t_offset_s: float = 0.0,
    R_b_c: ArrayLike = R_B_C_DOWN,
    p_b_c: ArrayLike = (0.0, 0.0, 0.0),
) -> Report:
    """Compare an estimate series with the ground truth: associate, per-frame errors, summary.

    The metrics of ``vislog report`` (not the Monte Carlo evaluation of ``vislog evaluate``,
    :mod:`vislog.evaluation.montecarlo`). Also importable under its old name ``evaluate``.

    Truth rows with a non-finite time or pose are dropped first. When both series carry integer
    stamps (``t_ns``), association uses them (exact at epoch magnitudes; see
    :mod:`vislog.evaluation.association`). Raises
    :class:`vislog.errors.InputError` when no estimate frame matches (message from
    :func:`no_match_message`).

    Returns
    -------
    Report
        ``summary`` holds ``association``, ``frames`` (counts and valid ratios over *all*
        estimate frames), ``valid_ratio``, ``statuses`` (counts per status string), one entry
        per :data:`METRICS` key (``pos_err_m``, ``att_err_deg``, ``vel_err_mps``,
        ``angvel_err_radps``, …; each from :func:`summarize`), ``touchdown`` and ``by_height``.
    """
    keep = np.isfinite(truth.t_s) & truth.pose_valid
    truth_v = truth.take(np.flatnonzero(keep))
    assoc = associate(
        est.t_s,
        truth_v.t_s,
        method=method,
        t_max_diff_s=t_max_diff_s,
        t_offset_s=t_offset_s,
        t_est_ns=est.t_ns,
        t_truth_ns=truth_v.t_ns,
    )
    if assoc.n_matched == 0:
        raise InputError(no_match_message(est, truth_v, assoc))
    est_m = est.take(assoc.idx_est)
    tru_m = truth_at(truth_v, assoc)
    errs = frame_errors(est_m, tru_m, R_b_c=R_b_c, p_b_c=p_b_c)

    columns: dict[str, NDArray[Any]] = {
        "t_s": est_m.t_s,
        "t_truth_s": assoc.t_match_s,
        "dt_s": assoc.dt_s,
    }
    if est_m.frame is not None:
        columns["frame"] = est_m.frame
    if est_m.pose_status is not None:
        columns["pose_status"] = est_m.pose_status
    if est_m.velocity_status is not None:
        columns["velocity_status"] = est_m.velocity_status
    columns["height_m"] = errs.pop("height_m")
    columns["gt_x_m"], columns["gt_y_m"], columns["gt_z_m"] = tru_m.p_w_b.T
    columns["gt_d_m"] = errs.pop("d_true_m")
    columns.update(errs)

    n = len(est)
    pose_ok = int(np.count_nonzero(est.pose_valid))
    has_vel = est.v_b is not None or est.omega_b is not None
    vel_ok = int(np.count_nonzero(est.velocity_valid)) if has_vel else 0
    summary: dict[str, Any] = {
        "association": {
            "method": assoc.method,
            "t_offset_s": assoc.t_offset_s,
            "t_max_diff_s": assoc.t_max_diff_s if assoc.method == "nearest" else None,
            "n_estimates": assoc.n_est,
            "n_truth": assoc.n_truth,
            "n_truth_dropped": int(len(truth) - len(truth_v)),
            "n_matched": assoc.n_matched,
            "matched_ratio": assoc.n_matched / n if n else math.nan,
            "dt_max_s": float(np.max(assoc.dt_s)),
            "t_estimates_s": _range(est.t_s),
            "t_truth_s": _range(truth_v.t_s),
        },
        "frames": {
            "n": n,
            "pose_valid": pose_ok,
            "pose_valid_ratio": pose_ok / n if n else math.nan,
            "velocity_valid": vel_ok if has_vel else None,
            "velocity_valid_ratio": (vel_ok / n if n else math.nan) if has_vel else None,
            "matched_pose_valid": int(np.count_nonzero(est_m.pose_valid)),
        },
        "valid_ratio": pose_ok / n if n else math.nan,
        "statuses": {
            "pose_status": _counts(est.pose_status),
            "velocity_status": _counts(est.velocity_status),
        },
    }
    for metric in METRICS:
        summary[metric.key] = summarize(columns[metric.column])
    summary["touchdown"] = touchdown(truth_v, columns, est_m.t_s + assoc.t_offset_s)
    summary["by_height"] = errors_by_height(columns["height_m"], columns)
    return Report(association=assoc, estimate=est_m, truth=tru_m, errors=columns, summary=summary)


#: Old name of :func:`compare_to_truth`, kept for existing callers.
evaluate = compare_to_truth


def gate_value(summary: Mapping[str, Any], name: str) -> float:
    """The summary value a gate name (or printed ``<metric key>.<stat>`` name) refers to (NaN
    when the metric has no data)."""
    name = canonical_gate(name) or name
    if name in EXTRA_GATES:
        if name == "touchdown_horiz_m":
            td = summary.get("touchdown")
            return math.nan if td is None else float(td["err_horiz_m"])
        if name == "unmatched_ratio":
            return 1.0 - float(summary["association"]["matched_ratio"])
        frames = summary["frames"]
        ratio = (
            frames["pose_valid_ratio"]
            if name == "pose_fail_ratio"
            else frames["velocity_valid_ratio"]
        )
        return math.nan if ratio is None else 1.0 - float(ratio)
    for metric in ALL_METRICS:
        for stat in STAT_NAMES:
            if metric.gate(stat) == name:
                if metric.key not in summary:  # an --align / --rpe metric not computed
                    return math.nan
                return float(summary[metric.key][stat])
    raise ValueError(f"unknown gate {name!r}")


def parse_gates(specs: Sequence[str]) -> list[tuple[str, float]]:
    """Parse ``METRIC=VALUE`` specs; raises :class:`vislog.errors.UsageError` (exit 2)."""
    valid = gate_names()
    out: list[tuple[str, float]] = []
    for spec in specs:
        name, sep, value = spec.partition("=")
        name = name.strip()
        if not sep:
            raise UsageError(f"--fail-above {spec!r}: expected METRIC=VALUE, e.g. pos_rmse_m=0.1")
        if name not in valid and canonical_gate(name) is None:
            raise UsageError(f"--fail-above: unknown metric {name!r}; {_did_you_mean(name)}")
        try:
            threshold = float(value)
        except ValueError:
            raise UsageError(f"--fail-above {spec!r}: {value!r} is not a number") from None
        if not math.isfinite(threshold):
            raise UsageError(f"--fail-above {spec!r}: the threshold must be finite")
        out.append((name, threshold))
    return out


def check_gates(summary: Mapping[str, Any], gates: Sequence[tuple[str, float]]) -> list[str]:
    """One message per breached gate (value above its threshold, or no data to check)."""
    breaches: list[str] = []
    for name, threshold in gates:
        value = gate_value(summary, name)
        if not math.isfinite(value):
            breaches.append(f"{name}: no data to check against {threshold:g} (n = 0)")
        elif value > threshold:
            breaches.append(f"{name} = {value:.6g} > {threshold:g}")
    return breaches
