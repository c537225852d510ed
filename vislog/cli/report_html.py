"""``vislog report``'s interactive page, ``DIR/index.html`` (:mod:`vislog.viz.html_report`).

Glue between the report's results and the page: the ENU view (``--frame enu``), the table's
1σ columns and a smoothed table's per-frame values are read and converted here; the page is
built and written (atomically) by :mod:`vislog.viz`. Only the standard library at module level.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: The page's file name in ``--out``.
PAGE_NAME = "index.html"


def offset_result(suggestion: Any, t_offset_s: float) -> Any:
    """The page's :class:`~vislog.viz.html_report.OffsetResult` of a time-offset suggestion
    (:func:`vislog.evaluation.time_offset.suggest_time_offset`), None when it did not run."""
    from vislog.viz.html_report import OffsetResult

    if suggestion is None:
        return None
    return OffsetResult(
        t_offset_given_s=t_offset_s,
        t_offset_best_s=suggestion.t_offset_s,
        residual_best_m=suggestion.residual_m,
        residual_given_m=suggestion.residual_given_m,
        better=bool(suggestion.is_better(t_offset_s)),
    )


def _enu_std(std: dict[str, Any] | None) -> dict[str, Any] | None:
    """1σ columns in ENU/FLU: east/north swap the position's x and y; FLU flips only signs."""
    if std is None:
        return None
    out = dict(std)
    if "x_std_m" in std and "y_std_m" in std:
        out["x_std_m"], out["y_std_m"] = std["y_std_m"], std["x_std_m"]
    return out


def _aligned(std: dict[str, Any] | None, n: int) -> dict[str, Any] | None:
    """The 1σ columns when they have one entry per estimate row (else None: no bands)."""
    if std is None or any(len(v) != n for v in std.values()):
        return None
    return std


def _views(frame: str, tru: Any, est: Any, errors: Any, std: Any, raw: Any) -> tuple[Any, ...]:
    if frame != "enu":
        return tru, est, errors, std, raw
    from vislog.viz.enu import enu_errors, to_enu

    return (to_enu(tru), to_enu(est), enu_errors(errors), _enu_std(std),
            None if raw is None else to_enu(raw))  # fmt: skip


def write_flight_html(
    out: Path,
    one: tuple[Any, ...],
    tru: Any,
    *,
    label: str,
    frame: str,
    source: Path | None,
    thumbs: tuple[list[Any], str] | None = None,
) -> int:
    """``out/index.html`` of one estimate table (``one`` from ``vislog.cli.report``'s
    ``_evaluate_one``: summary, report, estimates, odometry, time-offset suggestion; ``thumbs``
    from :func:`vislog.cli.report_thumbs.frame_thumbs`); returns the page's size in bytes."""
    from vislog.io.poses.smoothed import read_raw_estimates
    from vislog.io.poses.uncertainty import read_std_columns
    from vislog.viz.html_report import write_flight_page

    summary, rep, est, _odo, suggestion = one
    raw = read_raw_estimates(source) if source is not None else None
    std = _aligned(read_std_columns(source) if source is not None else None, len(est))
    t_off = rep.association.t_offset_s
    tru_v, est_v, err_v, std_v, raw_v = _views(frame, tru, est, rep.errors, std, raw)
    return write_flight_page(
        out / PAGE_NAME, summary, tru_v, est_v, label=label, t_offset_s=t_off, errors=err_v,
        std=std_v, raw=raw_v, offset=offset_result(suggestion, t_off), frame=frame, thumbs=thumbs,
    )  # fmt: skip


def write_comparison_html(
    out: Path,
    truth_name: str,
    tru: Any,
    labels: list[str],
    paths: list[Path],
    runs: list[tuple[Any, ...]],
    table: tuple[list[str], list[list[Any]]],
    *,
    frame: str,
) -> int:
    """``out/index.html`` of several estimate tables overlaid; returns its size in bytes."""
    from vislog.io.poses.uncertainty import read_std_columns
    from vislog.viz.html_report import Track, write_comparison_page

    tracks = []
    tru_v = tru
    for lab, path, (_s, rep, est, _o, _sug) in zip(labels, paths, runs, strict=True):
        std = _aligned(read_std_columns(path), len(est))
        tru_v, est_v, err_v, std_v, _ = _views(frame, tru, est, rep.errors, std, None)
        tracks.append(Track(label=lab, est=est_v, t_offset_s=rep.association.t_offset_s,
                            errors=err_v, std=std_v))  # fmt: skip
    return write_comparison_page(
        out / PAGE_NAME, truth_name, tru_v, tracks, [r[0] for r in runs], table, frame=frame
    )
