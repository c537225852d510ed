"""The interactive report page, ``DIR/index.html`` of ``vislog report``: one flight or several.

A single-flight page (:func:`write_flight_page`) holds, top to bottom: what was compared
(files, association, valid frames, statuses); the metrics table and each ``--fail-above`` gate
with whether it passed; the time-offset search (:mod:`vislog.evaluation.time_offset`) where it
ran; the touchdown error; the trajectory in 3-D and as top and side views, estimates over
truth; one figure with a shared time axis (position, attitude, body velocities with 1σ bands
where the table has ``*_std_*`` columns, the error magnitudes, and the status timeline whose
hover gives frame, time and status); errors against height; and how many points each trace
draws (:mod:`vislog.viz.decimate`). A smoothed table's per-frame (``raw_*``) values are a
second track beside the smoothed ones. A table with no valid frame gives a page that says so
in words, without plots. A comparison page (:func:`write_comparison_page`) overlays several
tables on the same axes, a legend entry per table toggling all of its traces.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vislog.evaluation.metrics import STAT_NAMES, gate_value, summary_metrics
from vislog.evaluation.series import PoseSeries
from vislog.viz.decimate import DEFAULT_POINTS
from vislog.viz.html_figures import (
    COLORS,
    Counts,
    Track,
    height_figure,
    time_figure,
    trajectory_figure,
)
from vislog.viz.html_page import esc, figure_div, table_html, write_page
from vislog.viz.html_thumbs import FrameThumb, thumbnails_html

__all__ = ["FrameThumb", "OffsetResult", "Track", "write_comparison_page", "write_flight_page"]


@dataclass(frozen=True, slots=True)
class OffsetResult:
    """The time-offset search of a report (``vislog.evaluation.time_offset``), for the page."""

    t_offset_given_s: float
    t_offset_best_s: float
    residual_best_m: float
    residual_given_m: float
    better: bool


def _p(text: str, cls: str | None = None) -> str:
    c = f' class="{cls}"' if cls else ""
    return f"<p{c}>{esc(text)}</p>"


def _h2(text: str, anchor: str) -> str:
    return f'<h2 id="{esc(anchor)}">{esc(text)}</h2>'


def metrics_table(summary: Mapping[str, Any]) -> str:
    """Every metric with data: ``n`` and the statistics (evo's names and ``p95``)."""
    rows, empty = [], []
    for m in summary_metrics(summary):
        st = summary[m.key]
        if st["n"] == 0:
            empty.append(m.key)
            continue
        rows.append([m.key, m.unit, st["n"], *(float(st[s]) for s in STAT_NAMES), m.description])
    out = table_html(["metric", "unit", "n", *STAT_NAMES, "description"], rows)
    if empty:
        out += _p(f"no data: {', '.join(empty)}", "note")
    return out


def gates_table(summary: Mapping[str, Any]) -> str:
    """Each ``--fail-above`` gate: threshold, value and whether it passed."""
    gates = summary.get("gates")
    if not gates or not gates["checked"]:
        return _p("No gates were checked (vislog report --fail-above METRIC=VALUE).", "note")
    breached = {b.split(" ")[0].rstrip(":") for b in gates["breached"]}
    rows, classes = [], []
    for g in gates["checked"]:
        name, thr = g["metric"], float(g["threshold"])
        try:
            val = float(gate_value(summary, name))
        except (KeyError, TypeError, ValueError):
            val = math.nan
        failed = name in breached
        rows.append([name, thr, val, "BREACHED" if failed else "passed"])
        classes.append(["", "", "", "fail" if failed else "pass"])
    return table_html(["gate", "threshold", "value", "result"], rows, classes=classes)


def _offset_html(res: OffsetResult | None) -> str:
    if res is None:
        return _p(
            "The time-offset search did not run (too few matched frames with a pose).", "note"
        )
    text = (
        f"The estimates match the truth best at t_offset = {res.t_offset_best_s:.4f} s (median "
        f"position residual {res.residual_best_m:.3g} m), against {res.residual_given_m:.3g} m "
        f"at the --t-offset used, {res.t_offset_given_s:g} s."
    )
    if res.better:
        return _p(text + " Check the time bases: try --t-offset "
                  f"{res.t_offset_best_s:.3f}.", "warning")  # fmt: skip
    return _p(text + " The offset used is as good as the best one (within one frame period or "
              "half the residual).")  # fmt: skip


def _touchdown_html(summary: Mapping[str, Any]) -> str:
    td = summary.get("touchdown")
    if td is None:
        return ""
    where = "first contact" if td["kind"] == "first_contact" else "last truth sample"
    e = td.get("err_horiz_m")
    if e is None or not math.isfinite(e):
        return _p(f"Touchdown ({where}, t = {td['t_truth_s']:.4g} s): no valid estimate.")
    return _p(
        f"Touchdown ({where}, t = {td['t_truth_s']:.4g} s): horizontal error {e:.4g} m "
        f"(x {td['err_x_m']:+.4g} m, y {td['err_y_m']:+.4g} m) from the estimate at "
        f"t = {td['t_est_s']:.4g} s."
    )


def _overview(summary: Mapping[str, Any]) -> str:
    a, fr = summary["association"], summary["frames"]
    lines = [
        f"Estimates: {summary.get('estimates', '?')}; truth: {summary.get('truth', '?')}.",
        f"Association: {a['method']}, t_offset {a['t_offset_s']:g} s: {a['n_matched']} of "
        f"{a['n_estimates']} estimate frames matched, {a['n_truth']} truth samples.",
        f"Valid frames: pose {fr['pose_valid']} of {fr['n']}"
        + (
            ""
            if fr["velocity_valid"] is None
            else f", velocity {fr['velocity_valid']} of {fr['n']}"
        )
        + ".",
    ]
    for key, counts in summary.get("statuses", {}).items():
        if counts:
            lines.append(f"{key}: " + ", ".join(f"{k or '(empty)'} {v}" for k, v in counts.items()))
    return "".join(_p(x) for x in lines)


def has_valid_frame(est: PoseSeries) -> bool:
    """Whether any frame has a valid pose or velocity."""
    return bool(est.pose_valid.any() or est.velocity_valid.any())


def _no_valid_html(label: str, est: PoseSeries, summary: Mapping[str, Any]) -> str:
    counts = summary.get("statuses", {}).get("pose_status") or {}
    why = ", ".join(f"{k or '(empty)'} {v}" for k, v in counts.items())
    return _p(
        f"No valid frame: none of the {len(est)} frames of {label} has a valid pose or "
        "velocity, so there is nothing to plot against the truth"
        + (f" (pose statuses: {why})." if why else ".")
        + " Check the estimator's input (calibration, reference, tracks): docs/cli.md lists "
        "what each status means.",
        "warning",
    )


def _figures(truth: PoseSeries, tracks: list[Track], frame: str, n_out: int) -> tuple[str, Counts]:
    """The trajectory, time and height figures of ``tracks`` (HTML), with their point counts."""
    counts = Counts()
    traj = trajectory_figure(truth, tracks, counts, n_out=n_out)
    tfig, status_sub, tcounts = time_figure(truth, tracks, frame=frame, n_out=n_out)
    counts.items.extend(tcounts.items)
    hfig = height_figure(tracks, counts, n_out=n_out)
    body = _h2("Trajectory", "trajectory")
    body += _p("Estimates over truth; drag to rotate the 3-D view, double-click to reset.", "note")
    body += figure_div(traj, "fig-trajectory")
    body += _h2("Against time", "time")
    body += _p(
        "One shared time axis (truth time base, s): zooming or panning one panel moves them all. "
        f"Frame {frame.upper()}; shaded: ±1σ from the table's *_std_* columns where it has them. "
        "Bottom: the status timeline, one colour per status; hover a mark for its frame, time "
        "and status. Click a legend entry to hide or show it.",
        "note",
    )
    body += figure_div(tfig, "fig-time", attrs={"status-subplot": status_sub})
    body += _h2("Errors against height", "height")
    body += figure_div(hfig, "fig-height")
    return body, counts


def _counts_html(counts: Counts, n_out: int) -> str:
    rows = [[c.figure, c.trace, c.shown, c.total] for c in counts.items]
    return (
        _h2("Points per trace", "points")
        + _p(
            f"Each trace draws at most about {n_out} points: long series are reduced by min/max "
            "per bucket (the extremes of every stretch, so spikes stay visible; statuses keep "
            "every change). The CSV files keep every frame.",
            "note",
        )
        + table_html(["figure", "trace", "points drawn", "points in the table"], rows)
    )


def write_flight_page(
    path: str | Path,
    summary: Mapping[str, Any],
    truth: PoseSeries,
    est: PoseSeries,
    *,
    label: str,
    t_offset_s: float,
    errors: Mapping[str, Any],
    std: Mapping[str, Any] | None = None,
    raw: PoseSeries | None = None,
    offset: OffsetResult | None = None,
    frame: str = "ned",
    n_out: int = DEFAULT_POINTS,
    thumbs: tuple[Sequence[FrameThumb], str] | None = None,
) -> int:
    """Write one flight's page to ``path`` (atomically); returns its size in bytes.

    Parameters
    ----------
    summary : mapping
        ``vislog report``'s summary (``summary.json``), with ``gates`` when checked.
    truth, est : PoseSeries
        The truth and every estimate frame (``frame="enu"``: both converted by
        :func:`vislog.viz.enu.to_enu`, as ``errors`` by ``enu_errors``).
    label : str
        The estimator's name.
    t_offset_s : float
        Seconds added to the estimate times (``--t-offset``).
    errors : mapping
        The report's per-frame columns (``errors.csv``).
    std : mapping, optional
        The table's ``*_std_*`` columns (:func:`vislog.io.poses.uncertainty.read_std_columns`).
    raw : PoseSeries, optional
        A smoothed table's per-frame values: drawn as a second track.
    offset : OffsetResult, optional
        The time-offset search.
    thumbs : (sequence of FrameThumb, str), optional
        Thumbnails of the source's worst and failed frames and the section's note
        (``vislog report --source``).
    """
    body = _h2("Summary", "summary") + _overview(summary)
    body += _h2("Metrics", "metrics") + metrics_table(summary)
    body += _h2("Gates", "gates") + gates_table(summary)
    body += _h2("Time offset", "offset") + _offset_html(offset) + _touchdown_html(summary)
    if not has_valid_frame(est):
        body = _no_valid_html(label, est, summary) + body
    else:
        if raw is not None:
            tracks = [
                Track(label=f"{label} (smoothed)", est=est, t_offset_s=t_offset_s, errors=errors, std=std, color=COLORS[0]),
                Track(label=f"{label} (per-frame raw)", est=raw, t_offset_s=t_offset_s, color=COLORS[1], dash="dot"),
            ]  # fmt: skip
            body += _p(
                "Raw and smoothed: the table is smoothed (vislog estimate --smooth); its per-frame "
                "(raw_*) values are drawn beside the smoothed ones on the same axes.",
                "note",
            )
        else:
            tracks = [Track(label=label, est=est, t_offset_s=t_offset_s, errors=errors, std=std)]
        figs, counts = _figures(truth, tracks, frame, n_out)
        body += figs
        if thumbs is not None:
            body += _h2("Frames", "frames") + thumbnails_html(*thumbs)
        body += _counts_html(counts, n_out)
    if thumbs is not None and not has_valid_frame(est):
        body += _h2("Frames", "frames") + thumbnails_html(*thumbs)
    return write_page(path, f"vislog report: {label}", body)


def write_comparison_page(
    path: str | Path,
    truth_name: str,
    truth: PoseSeries,
    tracks: Sequence[Track],
    summaries: Sequence[Mapping[str, Any]],
    table: tuple[list[str], list[list[Any]]],
    *,
    frame: str = "ned",
    n_out: int = DEFAULT_POINTS,
) -> int:
    """Write the page of several estimate tables against one truth; returns its size in bytes.

    ``table`` is the header and rows of ``comparison.csv``; ``tracks`` one per table (colours
    assigned here, in order); ``summaries`` their summaries (for the gates).
    """
    tracks = [
        Track(label=t.label, est=t.est, t_offset_s=t.t_offset_s, errors=t.errors, std=t.std,
              color=COLORS[i % len(COLORS)])
        for i, t in enumerate(tracks)
    ]  # fmt: skip
    body = _h2("Summary", "summary")
    body += _p(f"{len(tracks)} estimate tables against {truth_name}; one row per table.")
    body += table_html(*table, sortable=True)
    for tr, s in zip(tracks, summaries, strict=True):
        body += f"<h3>{esc(tr.label)}</h3>" + _overview(s) + gates_table(s)
    valid = [t for t in tracks if has_valid_frame(t.est)]
    for t in tracks:
        if t not in valid:
            body += _no_valid_html(t.label, t.est, next(
                s for tt, s in zip(tracks, summaries, strict=True) if tt is t))  # fmt: skip
    if valid:
        figs, counts = _figures(truth, valid, frame, n_out)
        body += figs + _counts_html(counts, n_out)
    return write_page(path, f"vislog report: {len(tracks)} estimates against {truth_name}", body)
