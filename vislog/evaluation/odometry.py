"""Odometry-style metrics of a :class:`~vislog.evaluation.metrics.Report`: aligned APE and RPE.

What ``vislog report --align`` and ``--rpe`` add to the unaligned errors of
:func:`vislog.evaluation.metrics.compare_to_truth`, on the matched frames with a valid pose in
time order (exactly the rows of the TUM pair that ``vislog report --tum`` writes, so evo run on
that pair sees the same poses):

- ``--align METHOD``: the transform of :func:`vislog.evaluation.alignment.align`, and the
  position (3-D, horizontal, vertical) and attitude errors after it, summarised as
  ``pos_<METHOD>_err_m``, ``horiz_<METHOD>_err_m``, ``vert_<METHOD>_err_m`` and
  ``att_<METHOD>_err_deg`` (``pos_se3_err_m.rmse`` is ``evo_ape -a``'s translation RMSE,
  ``att_se3_err_deg`` its ``-r angle_deg``); per-frame columns ``err_3d_<METHOD>_m`` …;
- ``--rpe``: :func:`vislog.evaluation.rpe.relative_pose_errors`, summarised as
  ``rpe_trans_err_m`` and ``rpe_rot_err_deg``.

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.evaluation.alignment import align
from vislog.evaluation.metrics import ALIGNED_METRICS, RPE_METRICS, Report, summarize
from vislog.evaluation.rpe import relative_pose_errors, rpe_pairs
from vislog.geometry.so3 import angle_between_rotations, matrix_from_quat_wxyz

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class OdometryMetrics:
    """What :func:`odometry_metrics` adds.

    Attributes
    ----------
    summary : dict
        Summary entries: ``alignment`` (transform) and the aligned metric keys; ``rpe``
        (settings, pair count) and ``rpe_trans_err_m``, ``rpe_rot_err_deg``.
    columns : dict of (M,) float64
        Per-frame aligned errors for ``errors.csv`` (NaN where the pose is invalid).
    rpe_table : dict of (K,) arrays or None
        One row per pose pair: ``t_s, t_end_s, rpe_trans_m, rpe_rot_deg`` (``rpe.csv``).
    """

    summary: dict[str, Any]
    columns: dict[str, FloatArray]
    rpe_table: dict[str, NDArray[Any]] | None


def odometry_metrics(
    report: Report,
    *,
    align_method: str = "none",
    rpe_delta: float | None = None,
    rpe_unit: str = "frames",
    rpe_all_pairs: bool = False,
) -> OdometryMetrics:
    """Aligned absolute and relative pose errors of ``report`` (module docstring).

    Parameters
    ----------
    report : Report
        From :func:`~vislog.evaluation.metrics.compare_to_truth`.
    align_method : str
        ``none`` (nothing added), ``origin``, ``se3`` or ``sim3``.
    rpe_delta, rpe_unit, rpe_all_pairs
        RPE delta (None: no RPE) in ``frames`` or ``s``, and evo's ``--all_pairs``.
    """
    est, tru = report.estimate, report.truth
    m = len(est)
    ok = np.flatnonzero(est.pose_valid)
    ok = ok[np.argsort(est.t_s[ok], kind="stable")]
    p_e, p_t = est.p_w_b[ok], tru.p_w_b[ok]
    R_e, R_t = matrix_from_quat_wxyz(est.q_w_b[ok]), matrix_from_quat_wxyz(tru.q_w_b[ok])
    summary: dict[str, Any] = {}
    columns: dict[str, FloatArray] = {}
    if align_method != "none":
        al = align(align_method, p_e, R_e, p_t, R_t)
        pa, Ra = al.apply(p_e, R_e)
        e = pa - p_t
        per = {
            "pos": np.linalg.norm(e, axis=-1),
            "horiz": np.hypot(e[:, 0], e[:, 1]),
            "vert": np.abs(e[:, 2]),
            "att": np.degrees(angle_between_rotations(R_t, Ra)),
        }
        summary["alignment"] = al.summary()
        for metric in ALIGNED_METRICS:
            name, _, method = metric.name.rpartition("_")
            if method != align_method:
                continue
            col = np.full(m, np.nan)
            col[ok] = per[name]
            columns[metric.column] = col
            summary[metric.key] = summarize(per[name])
    rpe_table = None
    if rpe_delta is not None:
        t = est.t_s[ok]
        pairs = rpe_pairs(t, rpe_delta, rpe_unit, all_pairs=rpe_all_pairs)
        rel = relative_pose_errors(p_e, R_e, p_t, R_t, pairs)
        summary["rpe"] = {
            "delta": rpe_delta,
            "unit": rpe_unit,
            "all_pairs": rpe_all_pairs,
            "n_pairs": int(pairs.shape[0]),
            "n_poses": int(ok.size),
        }
        trans, rot = RPE_METRICS
        summary[trans.key] = summarize(rel.trans_m)
        summary[rot.key] = summarize(rel.rot_deg)
        rpe_table = {
            "t_s": t[rel.i],
            "t_end_s": t[rel.j],
            trans.column: rel.trans_m,
            rot.column: rel.rot_deg,
        }
    return OdometryMetrics(summary=summary, columns=columns, rpe_table=rpe_table)


def check_rpe_delta(delta: float, unit: str) -> str | None:
    """Why ``delta`` in ``unit`` is not a valid RPE delta (None when it is)."""
    if not math.isfinite(delta) or delta <= 0:
        return f"expected a number > 0, got {delta:g}"
    if unit == "frames" and delta != int(delta):
        return f"with --rpe-unit frames the delta is a whole number of frames, got {delta:g}"
    return None
