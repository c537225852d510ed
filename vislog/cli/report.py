"""``vislog report``: estimates against ground truth: errors, summaries, plots, TUM, CI gates.

Only typer is imported at module level; numpy, matplotlib and the evaluation core are imported
inside the command so that ``vislog --help`` stays fast.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import (
    TruthFrameOption,
    TruthTopicOption,
    echo_err,
    error_gate,
    warn,
)

if TYPE_CHECKING:
    from vislog.evaluation.metrics import Report

FORMATS = ("text", "json", "csv")
MOUNTS = ("down", "paper")
#: Below this fraction of matched estimate frames a warning goes to stderr.
LOW_MATCH_RATIO = 0.9


def _choice(option: str, value: str, choices: tuple[str, ...]) -> str:
    from vislog.errors import UsageError

    if value not in choices:
        raise UsageError(f"{option} {value!r}: expected one of {', '.join(choices)}")
    return value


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
    from vislog.evaluation.metrics import METRICS, STAT_NAMES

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
    for m in METRICS:
        st = summary[m.key]
        if st["n"] == 0:
            empty.append(m.key)
            continue
        lines.append(f"{m.key:<18}{st['n']:>7}" + "".join(_num(st[s]) for s in STAT_NAMES))
    if empty:
        lines.append(f"no data: {', '.join(empty)}")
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


def summary_csv(summary: dict[str, Any]) -> str:
    """One CSV row per metric: ``metric,unit,n,rmse,mean,median,std,min,max,p95,description``."""
    import csv
    import io

    from vislog.evaluation.metrics import METRICS, STAT_NAMES

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "unit", "n", *STAT_NAMES, "description"])
    for m in METRICS:
        st = summary[m.key]
        vals = ["" if not math.isfinite(st[s]) else repr(float(st[s])) for s in STAT_NAMES]
        w.writerow([m.key, m.unit, st["n"], *vals, m.description])
    return buf.getvalue()


def _ensure_dir(path: Path | None, option: str, *, create: bool = True) -> None:
    """Create the output directory (or, ``create=False``, only check it could be: before the
    work, so that a bad ``--tum`` does not leave ``--out`` written)."""
    from vislog.errors import InputError
    from vislog.io.atomic import ensure_directory

    if path is None:
        return
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path} exists and is not a directory")
    ensure_directory(path, option=option, create=create)


def write_tum_pair(out_dir: Path, report: Report) -> tuple[int, int]:
    """``estimate.tum`` and ``truth.tum`` of the matched frames with a valid pose.

    Both files carry the same stamps (estimate time + offset), so evo's association pairs the
    rows exactly as vislog did; the truth rows are the associated (nearest or interpolated)
    truth poses.
    """
    from vislog.io.pose_files import write_tum

    ok = report.estimate.pose_valid
    t = report.estimate.t_s[ok] + report.association.t_offset_s
    n_e = write_tum(
        out_dir / "estimate.tum", t, report.estimate.p_w_b[ok], report.estimate.q_w_b[ok]
    )
    n_t = write_tum(out_dir / "truth.tum", t, report.truth.p_w_b[ok], report.truth.q_w_b[ok])
    return n_e, n_t


def run_report(
    estimates: Path,
    truth: Path,
    *,
    out: Path | None = None,
    fmt: str = "text",
    tum: Path | None = None,
    fail_above: list[str] | None = None,
    sync: str = "nearest",
    t_max_diff: float = 0.01,
    t_offset: float = 0.0,
    mount: str = "down",
    plot_format: str = "png",
    label: str | None = None,
    plots: bool = True,
    truth_topic: str | None = None,
    truth_frame: str | None = None,
) -> int:
    """Compare an estimate table with ground truth (the body of ``vislog report``).

    Writes the summary to stdout in ``fmt``; with ``out`` also ``errors.csv``, ``summary.json``
    and (``plots``) the plots; with ``tum`` the TUM pair for evo.

    Parameters
    ----------
    estimates, truth : Path
        vislog's estimate table; the truth (same columns, TUM, an MCAP with truth, or a flight
        recording whose truth topic is read at its ``header.stamp``).
    out, fmt, tum, fail_above, sync, t_max_diff, t_offset, mount, plot_format, label, plots :
        The command's options (``vislog report --help``, ``docs/cli.md``); times in s.
    truth_topic, truth_frame : str, optional
        A recording's truth topic and transform child frame (``--truth-topic``,
        ``--truth-frame``).

    Returns
    -------
    int
        The exit code: 0, :data:`vislog.errors.EXIT_THRESHOLD` when a ``fail_above`` gate
        was breached, else :data:`vislog.errors.EXIT_TRUNCATED` when the truth recording was
        truncated or damaged (the report covers its complete messages). Bad options raise :class:`vislog.errors.UsageError`, bad files
        :class:`vislog.errors.InputError`.
    """
    from vislog.errors import EXIT_THRESHOLD, EXIT_TRUNCATED, UsageError
    from vislog.evaluation.metrics import check_gates, compare_to_truth, parse_gates
    from vislog.geometry.frames import R_B_C_DOWN, R_B_C_PAPER
    from vislog.io.atomic import write_bytes_atomic
    from vislog.io.pose_files import ReadNotes, read_estimates, read_truth

    _choice("--format", fmt, FORMATS)
    _choice("--sync", sync, ("nearest", "interp"))
    _choice("--mount", mount, MOUNTS)
    if plot_format not in ("png", "svg", "pdf"):
        raise UsageError(f"--plot-format {plot_format!r}: expected one of png, svg, pdf")
    if not math.isfinite(t_max_diff) or t_max_diff < 0:
        raise UsageError(f"--t-max-diff {t_max_diff}: expected a number of seconds >= 0")
    for folder, option in ((out, "--out"), (tum, "--tum")):
        _ensure_dir(folder, option, create=False)  # before the work: nothing half written
    if not math.isfinite(t_offset):
        raise UsageError(f"--t-offset {t_offset}: expected a finite number of seconds")
    gates = parse_gates(fail_above or [])

    est = read_estimates(estimates)
    notes = ReadNotes()
    tru = read_truth(truth, truth_topic=truth_topic, truth_frame=truth_frame, notes=notes)
    for n in notes.messages:
        warn(n)
    rep = compare_to_truth(
        est,
        tru,
        method=sync,
        t_max_diff_s=t_max_diff,
        t_offset_s=t_offset,
        R_b_c=R_B_C_DOWN if mount == "down" else R_B_C_PAPER,
    )
    a = rep.summary["association"]
    if a["matched_ratio"] < LOW_MATCH_RATIO:
        warn(
            f"only {a['n_matched']} of {a['n_estimates']} estimate frames have a truth match; "
            f"estimates span {a['t_estimates_s'][0]:.6g}..{a['t_estimates_s'][1]:.6g} s, "
            f"truth {a['t_truth_s'][0]:.6g}..{a['t_truth_s'][1]:.6g} s: check --t-offset"
        )
    summary: dict[str, Any] = {"estimates": str(estimates), "truth": str(truth), "mount": mount}
    summary.update(rep.summary)
    if gates:
        breaches = check_gates(summary, gates)
        summary["gates"] = {
            "checked": [{"metric": n, "threshold": v} for n, v in gates],
            "breached": breaches,
        }
    else:
        breaches = []

    if out is not None:
        from vislog.io.pose_files import write_columns_csv

        _ensure_dir(out, "--out")
        write_columns_csv(out / "errors.csv", rep.errors)
        write_bytes_atomic(out / "summary.json", summary_json(summary).encode("utf-8"))
        if plots:
            from vislog.viz.plots import write_report_plots

            write_report_plots(out, rep, est, tru, fmt=plot_format, label=label or estimates.stem)
    if tum is not None:
        _ensure_dir(tum, "--tum")
        write_tum_pair(tum, rep)

    text = {"text": summary_text, "json": summary_json, "csv": summary_csv}[fmt](summary)
    sys.stdout.write(text)
    sys.stdout.flush()
    for b in breaches:
        echo_err(f"vislog: threshold breached: {b}")
    if breaches:
        return EXIT_THRESHOLD
    return EXIT_TRUNCATED if notes.truncated else 0


def report(
    estimates: Annotated[
        Path,
        typer.Argument(
            metavar="ESTIMATES",
            help="Estimate table (CSV/Parquet) or TUM file.",
            show_default=False,
        ),
    ],
    truth: Annotated[
        Path,
        typer.Option(
            "--truth",
            "-t",
            help="Ground truth: CSV with the estimate table's names, TUM, or MCAP with truth.",
            show_default=False,
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Directory for plots, errors.csv and summary.json (created)."
        ),
    ] = None,
    fmt: Annotated[
        str, typer.Option("--format", "-f", help="Stdout format: text, json or csv.")
    ] = "text",
    tum: Annotated[
        Path | None,
        typer.Option("--tum", help="Directory for estimate.tum and truth.tum (for evo)."),
    ] = None,
    fail_above: Annotated[
        list[str] | None,
        typer.Option(
            "--fail-above",
            metavar="METRIC=VALUE",
            help="Exit 4 if METRIC exceeds VALUE (repeatable), e.g. pos_rmse_m=0.1; "
            "names in docs/report.md.",
        ),
    ] = None,
    sync: Annotated[
        str,
        typer.Option("--sync", help="Time association: nearest (within --t-max-diff) or interp."),
    ] = "nearest",
    t_max_diff: Annotated[
        float, typer.Option("--t-max-diff", help="Largest time difference for --sync nearest, s.")
    ] = 0.01,
    t_offset: Annotated[
        float,
        typer.Option("--t-offset", help="Seconds added to the estimate times before matching."),
    ] = 0.0,
    mount: Annotated[
        str,
        typer.Option("--mount", help="Camera mount for the normal/distance truth: down or paper."),
    ] = "down",
    plot_format: Annotated[
        str, typer.Option("--plot-format", help="Plot files: png, svg or pdf.")
    ] = "png",
    label: Annotated[
        str | None,
        typer.Option("--label", help="Estimator name in the plots (default: the file's stem)."),
    ] = None,
    plots: Annotated[
        bool, typer.Option("--plots/--no-plots", help="Write plots into --out.")
    ] = True,
    truth_topic: TruthTopicOption = None,
    truth_frame: TruthFrameOption = None,
) -> None:
    """Compare estimates with ground truth: errors, summaries, plots, TUM export, CI gates.

    Errors are estimate - truth without alignment. ESTIMATES is vislog's estimate table; the
    truth has the same column names (t_s, x_m, y_m, z_m, qw, qx, qy, qz, optional velocities),
    or is TUM ("t x y z qx qy qz qw"), an MCAP with truth, or a flight recording (rosbag2
    directory, .bag, .db3, MCAP of images): its truth topic (PoseStamped, Odometry, /tf with
    --truth-frame, PoseInFrame) in ENU/FLU becomes NED/FRD, matched by header.stamp. Stdout
    gets the summary; with -o DIR also DIR/errors.csv (per frame), DIR/summary.json and
    plots. Exit codes: 0 ok, 1 bad input, 2 usage (e.g. an unknown --fail-above metric),
    3 the truth recording was truncated, 4 a threshold was breached.

    Examples:

    \b
      vislog report run/estimates.csv --truth run/truth.csv
      vislog report est.csv -t truth.csv -o report/ --format json > summary.json
      vislog report est.csv -t truth.tum --sync interp --t-offset 0.05
      vislog report est.csv -t truth.csv --tum evo/
      evo_ape tum evo/truth.tum evo/estimate.tum
      vislog report est.csv -t truth.csv --fail-above pos_rmse_m=0.1 --fail-above att_p95_deg=2
      vislog report est.csv --truth flight_bag/ --truth-topic /mocap/pose
      vislog report est.csv --truth flight.bag --truth-frame base_link
    """
    with error_gate():
        code = run_report(
            estimates, truth, out=out, fmt=fmt, tum=tum, fail_above=fail_above, sync=sync,
            t_max_diff=t_max_diff, t_offset=t_offset, mount=mount, plot_format=plot_format,
            label=label, plots=plots, truth_topic=truth_topic, truth_frame=truth_frame,
        )  # fmt: skip
    if code:
        raise typer.Exit(code=code)


def register(app: typer.Typer) -> None:
    """Add ``report`` to the ``vislog`` app."""
    app.command("report")(report)
