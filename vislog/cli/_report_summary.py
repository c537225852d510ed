"""The renderings of a report's summary (text, JSON, CSV) and its output folders' check.

Shared by ``vislog report`` (:mod:`vislog.cli.report`) and its many-table comparison
(:mod:`vislog.cli.report_multi`), which both import it from here. Only the standard library at
module level: numpy and the evaluation core are imported inside the functions that use them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

__all__ = ["ensure_dir", "summary_csv", "summary_json", "summary_text"]


def _jsonable(obj: Any) -> Any:
    """Replace NaN/inf by None (JSON null), recursively; numpy scalars become Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def summary_json(summary: dict[str, Any]) -> str:
    """The summary as one JSON object (NaN as null), 2-space indented, keys in report order."""
    import json

    return json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n"


def _num(v: Any, width: int = 10) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-".rjust(width)
    return f" {v:>{width - 1}.4g}"


def summary_text(summary: dict[str, Any]) -> str:
    """A readable report: association, valid frames, statuses, a metric table, touchdown."""
    from vislog.evaluation.metrics import STAT_NAMES, summary_metrics

    a = summary["association"]
    fr = summary["frames"]
    lines = [f"vislog report: {summary.get('estimates', '?')} against {summary.get('truth', '?')}"]
    how = (
        f"nearest truth sample within {a['t_max_diff_s']:g} s"
        if a["method"] == "nearest"
        else "truth interpolated (linear; SLERP for attitude)"
    )
    lines.append(
        f"association: {how}, t_offset {a['t_offset_s']:g} s: {a['n_matched']} of "
        f"{a['n_estimates']} estimate frames matched ({100 * a['matched_ratio']:.1f}%), "
        f"{a['n_truth']} truth samples, max |dt| {a['dt_max_s']:.3g} s"
    )
    vel = (
        f", velocity {fr['velocity_valid']}/{fr['n']} ({100 * fr['velocity_valid_ratio']:.1f}%)"
        if fr["velocity_valid"] is not None
        else ""
    )
    lines.append(
        f"valid frames: pose {fr['pose_valid']}/{fr['n']} ({100 * fr['pose_valid_ratio']:.1f}%)"
        + vel
    )
    for key, counts in summary["statuses"].items():
        if counts:
            lines.append(f"{key}: " + ", ".join(f"{k or '(empty)'} {v}" for k, v in counts.items()))
    if "mount" in summary:
        lines.append(f"camera mount: {summary['mount']}")
    lines.append("")
    header = f"{'metric':<18}{'n':>7}" + "".join(f"{s:>10}" for s in STAT_NAMES)
    lines.append(header)
    lines.append("-" * len(header))
    empty: list[str] = []
    for m in summary_metrics(summary):
        st = summary[m.key]
        if st["n"] == 0:
            empty.append(m.key)
            continue
        lines.append(f"{m.key:<18}{st['n']:>7}" + "".join(_num(st[s]) for s in STAT_NAMES))
    if empty:
        lines.append(f"no data: {', '.join(empty)}")
    lines += _odometry_lines(summary)
    td = summary.get("touchdown")
    if td is not None:
        where = "first contact" if td["kind"] == "first_contact" else "last truth sample"
        lines.append("")
        if td["err_horiz_m"] is None or not math.isfinite(td["err_horiz_m"]):
            lines.append(f"touchdown ({where}, t = {td['t_truth_s']:.4g} s): no valid estimate")
        else:
            lines.append(
                f"touchdown ({where}, t = {td['t_truth_s']:.4g} s): horizontal error "
                f"{td['err_horiz_m']:.4g} m (x {td['err_x_m']:+.4g}, y {td['err_y_m']:+.4g}) "
                f"from the estimate at t = {td['t_est_s']:.4g} s (|dt| {td['dt_s']:.3g} s)"
            )
    return "\n".join(lines) + "\n"


def _odometry_lines(summary: dict[str, Any]) -> list[str]:
    """The ``--align`` numbers side by side with the unaligned ones, and the RPE settings."""
    lines: list[str] = []
    al = summary.get("alignment")
    if al is not None:
        meth = al["method"]
        how = "first pose on the first true pose" if meth == "origin" else "Umeyama, positions"
        lines += [
            "",
            f"alignment {meth} ({how}; {al['n']} poses): scale {al['scale']:.6g}, rotation "
            f"{al['rotation_deg']:.4g} deg, translation {al['translation_m']:.4g} m",
        ]
        head = f"{'metric':<18}{'rmse':>12}{meth + ' rmse':>12}{'max':>12}{meth + ' max':>12}"
        lines += [head, "-" * len(head)]
        for name, unit in (("pos", "m"), ("horiz", "m"), ("vert", "m"), ("att", "deg")):
            u, a = summary[f"{name}_err_{unit}"], summary[f"{name}_{meth}_err_{unit}"]
            lines.append(
                f"{name + '_err_' + unit:<18}"
                + "".join(_num(v, 12) for v in (u["rmse"], a["rmse"], u["max"], a["max"]))
            )
    rpe = summary.get("rpe")
    if rpe is not None:
        pairs = "all pairs" if rpe["all_pairs"] else "consecutive pairs"
        lines.append(
            f"rpe: delta {rpe['delta']:g} {rpe['unit']}, {rpe['n_pairs']} {pairs} of "
            f"{rpe['n_poses']} poses (rows rpe_trans_err_m, rpe_rot_err_deg)"
        )
    return lines


def summary_csv(summary: dict[str, Any]) -> str:
    """One CSV row per metric: ``metric,unit,n,rmse,mean,median,std,min,max,p95,description``."""
    import csv
    import io

    from vislog.evaluation.metrics import STAT_NAMES, summary_metrics

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "unit", "n", *STAT_NAMES, "description"])
    for m in summary_metrics(summary):
        st = summary[m.key]
        vals = ["" if not math.isfinite(st[s]) else repr(float(st[s])) for s in STAT_NAMES]
        w.writerow([m.key, m.unit, st["n"], *vals, m.description])
    return buf.getvalue()


def ensure_dir(path: Path | None, option: str, *, create: bool = True) -> None:
    """Create the output directory (or, ``create=False``, only check it could be: before the
    work, so that a bad ``--tum`` does not leave ``--out`` written)."""
    from vislog.errors import InputError
    from vislog.io.atomic import ensure_directory

    if path is None:
        return
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path} exists and is not a directory")
    ensure_directory(path, option=option, create=create)
