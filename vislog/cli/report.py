"""``vislog report``: estimates against ground truth: errors, summaries, plots, TUM, CI gates.

Only typer is imported at module level; numpy, matplotlib and the evaluation core are imported
inside the command so that ``vislog --help`` stays fast.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import (
    TruthFrameOption,
    TruthTopicOption,
    echo_err,
    error_gate,
    format_option,
    output_option,
    warn,
)
from vislog.cli._report_summary import (
    ensure_dir as _ensure_dir,
)
from vislog.cli._report_summary import (
    summary_csv,
    summary_json,
    summary_text,
)

if TYPE_CHECKING:
    from vislog.evaluation.metrics import Report

FORMATS = ("text", "json", "csv")
MOUNTS = ("down", "paper")
#: Plot frames of ``--frame``: pad NED (default) or ENU for ROS users.
PLOT_FRAMES = ("ned", "enu")
#: Below this fraction of matched estimate frames a warning goes to stderr.
LOW_MATCH_RATIO = 0.9


def _choice(option: str, value: str, choices: tuple[str, ...]) -> str:
    from vislog.errors import UsageError

    if value not in choices:
        raise UsageError(f"{option} {value!r}: expected one of {', '.join(choices)}")
    return value


def _warn_time_offset(est: Any, tru: Any, t_offset: float) -> Any:
    """Warn when the truth matches far better after a time shift (another clock, a delay);
    returns the search's :class:`~vislog.evaluation.time_offset.OffsetSuggestion` (or None)."""
    from vislog.evaluation.time_offset import suggest_time_offset

    sug = suggest_time_offset(est.t_s, est.p_w_b, tru.t_s, tru.p_w_b, t_offset_s=t_offset)
    if sug is not None and sug.is_better(t_offset):
        warn(
            f"the estimates match the truth best after a time shift: try --t-offset "
            f"{sug.t_offset_s:.3f} (median position error {sug.residual_m:.3g} m there, "
            f"{sug.residual_given_m:.3g} m at --t-offset {t_offset:g}); check the time bases"
        )
    return sug


def write_tum_pair(out_dir: Path, report: Report) -> tuple[int, int]:
    """``estimate.tum`` and ``truth.tum`` of the matched frames with a valid pose.

    Both files carry the same stamps (estimate time + offset), so evo's association pairs the
    rows exactly as vislog did; the truth rows are the associated (nearest or interpolated)
    truth poses.
    """
    from vislog.io.poses.files import write_tum

    ok = report.estimate.pose_valid
    t = report.estimate.t_s[ok] + report.association.t_offset_s
    n_e = write_tum(
        out_dir / "estimate.tum", t, report.estimate.p_w_b[ok], report.estimate.q_w_b[ok]
    )
    n_t = write_tum(out_dir / "truth.tum", t, report.truth.p_w_b[ok], report.truth.q_w_b[ok])
    return n_e, n_t


@dataclass(frozen=True, slots=True)
class _Options:
    """The evaluation options of one ``vislog report`` run (validated)."""

    sync: str
    t_max_diff: float
    t_offset: float
    mount: str
    align: str
    rpe_delta: float | None
    rpe_unit: str
    rpe_all_pairs: bool


def _check_gates_options(gates: list[tuple[str, float]], opts: _Options) -> None:
    """Gates on ``--align``/``--rpe`` metrics need those options (usage error otherwise)."""
    from vislog.errors import UsageError
    from vislog.evaluation.metrics import ALIGNED_METRICS, RPE_METRICS, STAT_NAMES

    for name, _ in gates:
        for m in ALIGNED_METRICS:
            method = m.name.rpartition("_")[2]
            if name in {m.gate(st) for st in STAT_NAMES} and method != opts.align:
                raise UsageError(f"--fail-above {name}: needs --align {method}")
        for m in RPE_METRICS:
            if name in {m.gate(st) for st in STAT_NAMES} and opts.rpe_delta is None:
                raise UsageError(f"--fail-above {name}: needs --rpe")


def _evaluate_one(
    estimates: Path, truth: Path, tru: Any, opts: _Options, *, name_file: bool = False
) -> tuple[dict[str, Any], Report, Any, Any, Any]:
    """Summary, report, estimate series, odometry metrics and time-offset suggestion of one
    estimate table."""
    from vislog.evaluation.metrics import compare_to_truth
    from vislog.evaluation.odometry import odometry_metrics
    from vislog.geometry.frames import R_B_C_DOWN, R_B_C_PAPER
    from vislog.io.poses.files import read_estimates

    est = read_estimates(estimates)
    rep = compare_to_truth(
        est,
        tru,
        method=opts.sync,
        t_max_diff_s=opts.t_max_diff,
        t_offset_s=opts.t_offset,
        R_b_c=R_B_C_DOWN if opts.mount == "down" else R_B_C_PAPER,
    )
    suggestion = _warn_time_offset(est, tru, opts.t_offset)
    a = rep.summary["association"]
    if a["matched_ratio"] < LOW_MATCH_RATIO:
        warn(
            (f"{estimates}: " if name_file else "")
            + f"only {a['n_matched']} of {a['n_estimates']} estimate frames have a "
            f"truth match; estimates span {a['t_estimates_s'][0]:.6g}..{a['t_estimates_s'][1]:.6g}"
            f" s, truth {a['t_truth_s'][0]:.6g}..{a['t_truth_s'][1]:.6g} s: check --t-offset"
        )
    odo = odometry_metrics(
        rep,
        align_method=opts.align,
        rpe_delta=opts.rpe_delta,
        rpe_unit=opts.rpe_unit,
        rpe_all_pairs=opts.rpe_all_pairs,
    )
    rep.errors.update(odo.columns)
    al = odo.summary.get("alignment")
    if al is not None and not al["well_posed"]:
        warn(
            (f"{estimates}: " if name_file else "") + f"--align {opts.align}: the true "
            "positions are (nearly) on a line, so the rotation about it is not determined; "
            "the aligned errors are a lower bound (use --align origin, or none)"
        )
    summary: dict[str, Any] = {"estimates": str(estimates), "truth": str(truth)}
    summary["mount"] = opts.mount
    summary.update(rep.summary)
    summary.update(odo.summary)
    return summary, rep, est, odo, suggestion


def _apply_gates(summary: dict[str, Any], gates: list[tuple[str, float]]) -> list[str]:
    from vislog.evaluation.metrics import check_gates

    if not gates:
        return []
    breaches = check_gates(summary, gates)
    summary["gates"] = {
        "checked": [{"metric": n, "threshold": v} for n, v in gates],
        "breached": breaches,
    }
    return breaches


def _write_outputs(
    out: Path | None,
    tum: Path | None,
    one: tuple[dict[str, Any], Report, Any, Any, Any],
    tru: Any,
    *,
    plots: bool,
    plot_format: str,
    label: str,
    frame: str,
    source: Path | None = None,
    html: bool = False,
    thumbs: tuple[list[Any], str] | None = None,
) -> None:
    """``errors.csv``, ``summary.json``, ``rpe.csv``, the plots and (``html``) ``index.html``
    into ``out``; TUM into ``tum``.

    ``source`` is the estimate table: a ``--smooth`` table's per-frame (``raw_``) values are
    plotted beside the smoothed ones. ``thumbs``: the page's frame thumbnails (``--source``).
    """
    from vislog.io.atomic import write_bytes_atomic

    summary, rep, est, odo, _ = one
    if out is not None:
        from vislog.io.poses.files import write_columns_csv

        _ensure_dir(out, "--out")
        write_columns_csv(out / "errors.csv", rep.errors)
        write_bytes_atomic(out / "summary.json", summary_json(summary).encode("utf-8"))
        if odo.rpe_table is not None:
            write_columns_csv(out / "rpe.csv", odo.rpe_table)
        if plots:
            from vislog.io.poses.smoothed import read_raw_estimates
            from vislog.viz.plots import write_report_plots

            raw = read_raw_estimates(source) if source is not None else None
            write_report_plots(
                out, rep, est, tru, fmt=plot_format, label=label, frame=frame, raw=raw
            )
        if html:
            from vislog.cli.report_html import write_flight_html

            write_flight_html(out, one, tru, label=label, frame=frame, source=source, thumbs=thumbs)
    if tum is not None:
        _ensure_dir(tum, "--tum")
        write_tum_pair(tum, rep)


def _run_many(
    paths: list[Path],
    truth: Path,
    tru: Any,
    opts: _Options,
    gates: list[tuple[str, float]],
    out: Path | None,
    tum: Path | None,
    fmt: str,
    **kw: Any,
) -> tuple[str, list[str]]:
    """Several estimate files: each file's tables in ``out/<label>`` (no plots there), the
    comparison (one figure) in ``out``; returns the stdout text and the breached gates (prefixed by the label)."""
    from vislog.cli import report_multi as rm

    labels = rm.unique_labels(paths)
    runs = [_evaluate_one(p, truth, tru, opts, name_file=True) for p in paths]
    breaches: list[str] = []
    for lab, one in zip(labels, runs, strict=True):
        one[0]["label"] = lab
        breaches += [f"{lab}: {b}" for b in _apply_gates(one[0], gates)]
        sub_out = None if out is None else out / lab
        sub_tum = None if tum is None else tum / lab
        _write_outputs(
            sub_out, sub_tum, one, tru, label=lab, **{**kw, "plots": False, "html": False}
        )
    if out is not None:
        rm.write_comparison(out, str(truth), labels, runs, plots=kw["plots"], fmt=kw["plot_format"])
        if kw["html"]:
            from vislog.cli.report_html import write_comparison_html

            table = rm.comparison_rows(labels, [r[0] for r in runs])
            write_comparison_html(
                out, str(truth), tru, labels, paths, runs, table, frame=kw["frame"]
            )
    return rm.render(fmt, str(truth), labels, [r[0] for r in runs]), breaches


def _html_flags(html: bool, html_only: bool, plots: bool) -> bool:
    """Whether the plot files are written: not with ``--html-only`` (which needs the page)."""
    from vislog.errors import UsageError

    if html_only and not html:
        raise UsageError("--html-only writes only the page: it cannot go with --no-html")
    return plots and not html_only


def _check_source_flags(
    source: Path | None, tracks: Path | None, topic: str | None, *, html: bool, many: bool
) -> None:
    """Usage errors of ``--source``, ``--tracks`` and ``--image-topic`` (page thumbnails)."""
    from vislog.errors import UsageError

    if source is None:
        if tracks is not None or topic is not None:
            raise UsageError("--tracks and --image-topic go with --source VIDEO|IMAGES|RECORDING")
        return
    if many:
        raise UsageError("--source gives one estimate table's frames; give one ESTIMATES file")
    if not html:
        raise UsageError("--source puts thumbnails on the page: it needs -o DIR and the page "
                         "(not --no-html)")  # fmt: skip


def _check_values(**v: Any) -> None:
    """Usage errors of the choice options and the two times (``run_report``'s arguments)."""
    from vislog.errors import UsageError
    from vislog.evaluation.alignment import ALIGN_CHOICES
    from vislog.evaluation.rpe import RPE_UNITS

    for option, value, choices in (
        ("--format", v["fmt"], FORMATS), ("--sync", v["sync"], ("nearest", "interp")),
        ("--mount", v["mount"], MOUNTS), ("--align", v["align"], ALIGN_CHOICES),
        ("--rpe-unit", v["rpe_unit"], RPE_UNITS), ("--frame", v["frame"], PLOT_FRAMES),
        ("--plot-format", v["plot_format"], ("png", "svg", "pdf")),
    ):  # fmt: skip
        _choice(option, value, choices)
    if not math.isfinite(v["t_max_diff"]) or v["t_max_diff"] < 0:
        raise UsageError(f"--t-max-diff {v['t_max_diff']}: expected a number of seconds >= 0")
    if not math.isfinite(v["t_offset"]):
        raise UsageError(f"--t-offset {v['t_offset']}: expected a finite number of seconds")


def _thumbs(
    table: Path, one: tuple[Any, ...], source: Path, tracks: Path | None, topic: str | None
) -> tuple[list[Any], str]:
    """The page's thumbnails of ``--source`` (:func:`vislog.cli.report_thumbs.frame_thumbs`)."""
    from vislog.cli.report_thumbs import frame_thumbs

    return frame_thumbs(table, one[2], one[1].errors, source=source, tracks=tracks,
                        image_topic=topic)  # fmt: skip


def run_report(
    estimates: Path | Sequence[Path],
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
    align: str = "none",
    rpe: bool = False,
    rpe_delta: float | None = None,
    rpe_unit: str = "frames",
    rpe_all_pairs: bool = False,
    frame: str = "ned",
    html: bool = True,
    html_only: bool = False,
    frames_source: Path | None = None,
    tracks: Path | None = None,
    image_topic: str | None = None,
) -> int:
    """Compare estimate tables with ground truth (the body of ``vislog report``).

    Writes the summary to stdout in ``fmt``; with ``out`` also ``errors.csv``, ``summary.json``,
    ``rpe.csv`` (``rpe``), the plots and ``index.html``; with ``tum`` the TUM pair for evo. With
    several ``estimates``, one comparison table (one row per file) and figure, and each file's
    tables in ``out/<label>/`` (:mod:`vislog.cli.report_multi`).

    Parameters
    ----------
    estimates : Path or sequence of Path
        vislog's estimate tables (one or more).
    truth : Path
        The truth (same columns, TUM, an MCAP with truth, or a flight recording whose truth
        topic is read at its ``header.stamp``).
    out, fmt, tum, fail_above, sync, t_max_diff, t_offset, mount, plot_format, label, plots :
        The command's options (``vislog report --help``, ``docs/cli.md``); times in s.
    truth_topic, truth_frame : str, optional
        A recording's truth topic and transform child frame (``--truth-topic``,
        ``--truth-frame``).
    align, rpe, rpe_delta, rpe_unit, rpe_all_pairs : optional
        ``--align`` (none, origin, se3, sim3) and the RPE (``--rpe``, delta default 1 frame;
        a ``rpe_delta`` implies ``rpe``), :mod:`vislog.evaluation.odometry`.
    frame : str
        Plot frame: ``ned`` (default) or ``enu`` (ROS: x east, y north, z up).
    html, html_only : bool
        ``--html/--no-html`` and ``--html-only`` (:mod:`vislog.cli.report_html`).
    frames_source, tracks, image_topic : optional
        ``--source`` (the video, images or recording of the estimates), ``--tracks`` (the
        track log whose features are drawn) and ``--image-topic``: thumbnails of the worst and
        failed frames on the page (:mod:`vislog.cli.report_thumbs`).

    Returns
    -------
    int
        The exit code: 0, :data:`vislog.errors.EXIT_THRESHOLD` when a ``fail_above`` gate
        was breached, else :data:`vislog.errors.EXIT_TRUNCATED` when the truth recording was
        truncated or damaged (the report covers its complete messages). Bad options raise
        :class:`vislog.errors.UsageError`, bad files :class:`vislog.errors.InputError`.
    """
    from vislog.errors import EXIT_THRESHOLD, EXIT_TRUNCATED, UsageError
    from vislog.evaluation.metrics import parse_gates
    from vislog.evaluation.odometry import check_rpe_delta
    from vislog.io.poses.files import ReadNotes, read_truth

    paths = [estimates] if isinstance(estimates, Path | str) else list(estimates)
    paths = [Path(p) for p in paths]
    if not paths:
        raise UsageError("ESTIMATES: give at least one estimate table")
    _check_values(fmt=fmt, sync=sync, mount=mount, align=align, rpe_unit=rpe_unit, frame=frame,
                  plot_format=plot_format, t_max_diff=t_max_diff, t_offset=t_offset)  # fmt: skip
    for folder, option in ((out, "--out"), (tum, "--tum")):
        _ensure_dir(folder, option, create=False)  # before the work: nothing half written
    if rpe_delta is not None or rpe:
        rpe_delta = 1.0 if rpe_delta is None else rpe_delta
        why = check_rpe_delta(rpe_delta, rpe_unit)
        if why is not None:
            raise UsageError(f"--rpe-delta {rpe_delta:g}: {why}")
    if len(paths) > 1 and label is not None:
        raise UsageError("--label names one estimate; with several ESTIMATES the labels are "
                         "the file stems")  # fmt: skip
    plots = _html_flags(html, html_only, plots)
    _check_source_flags(frames_source, tracks, image_topic, html=html and out is not None,
                        many=len(paths) > 1)  # fmt: skip
    opts = _Options(sync, t_max_diff, t_offset, mount, align, rpe_delta, rpe_unit, rpe_all_pairs)
    gates = parse_gates(fail_above or [])
    _check_gates_options(gates, opts)

    notes = ReadNotes()
    tru = read_truth(truth, truth_topic=truth_topic, truth_frame=truth_frame, notes=notes)
    for n in notes.messages:
        warn(n)
    kw: dict[str, Any] = {"plots": plots, "plot_format": plot_format, "frame": frame, "html": html}
    if len(paths) == 1:
        one = _evaluate_one(paths[0], truth, tru, opts)
        breaches = _apply_gates(one[0], gates)
        if frames_source is not None:  # read before anything is written
            kw["thumbs"] = _thumbs(paths[0], one, frames_source, tracks, image_topic)
        _write_outputs(out, tum, one, tru, label=label or paths[0].stem, source=paths[0], **kw)
        text = {"text": summary_text, "json": summary_json, "csv": summary_csv}[fmt](one[0])
    else:
        text, breaches = _run_many(paths, truth, tru, opts, gates, out, tum, fmt, **kw)

    sys.stdout.write(text)
    sys.stdout.flush()
    for b in breaches:
        echo_err(f"vislog: threshold breached: {b}")
    if breaches:
        return EXIT_THRESHOLD
    return EXIT_TRUNCATED if notes.truncated else 0


SyncOption = Annotated[
    str,
    typer.Option(
        "--sync",
        metavar="nearest|interp",
        help="Time association: nearest (within --t-max-diff) or interp.",
    ),
]

TMaxDiffOption = Annotated[
    float,
    typer.Option(
        "--t-max-diff", metavar="S", help="Largest time difference for --sync nearest, s."
    ),
]

TOffsetOption = Annotated[
    float,
    typer.Option(
        "--t-offset", metavar="S", help="Seconds added to the estimate times before matching."
    ),
]

MountOption = Annotated[
    str,
    typer.Option(
        "--mount",
        metavar="down|paper",
        help="Camera mount for the normal/distance truth: down or paper.",
    ),
]

AlignOption = Annotated[
    str,
    typer.Option(
        "--align",
        metavar="none|origin|se3|sim3",
        help="Also report errors after aligning the estimate to the truth: origin (first "
        "pose), se3 or sim3 (Umeyama, like evo_ape -a / -as), beside the unaligned ones.",
    ),
]

RpeOption = Annotated[
    bool, typer.Option("--rpe", help="Also report the relative pose error (like evo_rpe).")
]

RpeDeltaOption = Annotated[
    float | None,
    typer.Option(
        "--rpe-delta", metavar="N", help="RPE delta in --rpe-unit (default 1; implies --rpe)."
    ),
]

RpeUnitOption = Annotated[
    str,
    typer.Option("--rpe-unit", metavar="frames|s", help="Unit of --rpe-delta: frames or s."),
]

RpeAllPairsOption = Annotated[
    bool,
    typer.Option("--rpe-all-pairs", help="RPE over every pair at the delta (evo --all_pairs)."),
]

FrameOption = Annotated[
    str,
    typer.Option(
        "--frame",
        metavar="ned|enu",
        help="Plot frame: ned (pad frame, default) or enu (ROS: x east, y north, z up).",
    ),
]

HtmlOption = Annotated[
    bool,
    typer.Option(
        "--html/--no-html",
        help="Write DIR/index.html, one self-contained interactive page (opens offline).",
    ),
]

HtmlOnlyOption = Annotated[
    bool,
    typer.Option("--html-only", help="Write DIR/index.html and the tables, but no plot files."),
]

SourceOption = Annotated[
    Path | None,
    typer.Option(
        "--source", metavar="VIDEO|IMAGES|RECORDING",
        help="The estimates' camera frames: the page shows the worst and failed ones "
        "(e.g. --source flight.mp4).",
    ),
]  # fmt: skip

TracksOption = Annotated[
    Path | None,
    typer.Option(
        "--tracks", metavar="LOG",
        help="Track log (vislog track's MCAP/CSV) whose features are drawn on the thumbnails.",
    ),
]  # fmt: skip

ImageTopicOption = Annotated[
    str | None,
    typer.Option("--image-topic", metavar="TOPIC", help="--source recording's image topic."),
]


def report(
    estimates: Annotated[
        list[Path],
        typer.Argument(
            metavar="ESTIMATES",
            help="Estimate table (CSV/Parquet) or TUM file; several compare them in one table.",
            show_default=False,
        ),
    ],
    truth: Annotated[
        Path,
        typer.Option(
            "--truth",
            "-t",
            metavar="TRUTH",
            help="Ground truth: CSV with the estimate table's names, TUM, or MCAP with truth.",
            show_default=False,
        ),
    ],
    out: Annotated[
        Path | None,
        output_option("Directory for plots, errors.csv and summary.json (created).", metavar="DIR"),
    ] = None,
    fmt: Annotated[str, format_option(FORMATS, "Stdout format: text, json or csv.")] = "text",
    tum: Annotated[
        Path | None,
        typer.Option(
            "--tum", metavar="DIR", help="Directory for estimate.tum and truth.tum (for evo)."
        ),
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
    sync: SyncOption = "nearest",
    t_max_diff: TMaxDiffOption = 0.01,
    t_offset: TOffsetOption = 0.0,
    mount: MountOption = "down",
    plot_format: Annotated[
        str,
        typer.Option("--plot-format", metavar="png|svg|pdf", help="Plot files: png, svg or pdf."),
    ] = "png",
    label: Annotated[
        str | None,
        typer.Option(
            "--label",
            metavar="NAME",
            help="Estimator name in the plots (default: the file's stem).",
        ),
    ] = None,
    plots: Annotated[
        bool, typer.Option("--plots/--no-plots", help="Write plots into --out.")
    ] = True,
    truth_topic: TruthTopicOption = None,
    truth_frame: TruthFrameOption = None,
    align: AlignOption = "none",
    rpe: RpeOption = False,
    rpe_delta: RpeDeltaOption = None,
    rpe_unit: RpeUnitOption = "frames",
    rpe_all_pairs: RpeAllPairsOption = False,
    frame: FrameOption = "ned",
    html: HtmlOption = True,
    html_only: HtmlOnlyOption = False,
    frames_source: SourceOption = None,
    tracks: TracksOption = None,
    image_topic: ImageTopicOption = None,
) -> None:
    """Compare estimates with ground truth: errors, summaries, plots, TUM export, CI gates.

    Errors are estimate - truth without alignment. ESTIMATES is vislog's estimate table; the
    truth has the same column names (t_s, x_m, y_m, z_m, qw, qx, qy, qz, optional velocities),
    or is TUM ("t x y z qx qy qz qw"), an MCAP with truth, or a flight recording (rosbag2
    directory, .bag, .db3, MCAP of images): its truth topic (PoseStamped, Odometry, /tf with
    --truth-frame, PoseInFrame) in ENU/FLU becomes NED/FRD, matched by header.stamp. Stdout
    gets the summary; with -o DIR also DIR/errors.csv (per frame), DIR/summary.json,
    plots and DIR/index.html: one interactive page with everything (plotly.js inlined: it
    opens offline, from a USB stick or a CI artifact; --no-html skips it, --html-only skips
    the plot files). --align adds aligned errors beside the unaligned ones, --rpe the relative pose
    error (docs/report.md); several ESTIMATES give one table with a row per file (and with -o
    DIR, DIR/comparison.csv, DIR/comparison.png, DIR/index.html with the files overlaid and
    each file's tables in DIR/LABEL/). --source VIDEO|IMAGES|RECORDING puts the worst and the
    failed frames on the page, with the features of --tracks drawn over them.
    Exit codes: 0 ok, 1 bad input, 2 usage (e.g. an unknown --fail-above metric),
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
      vislog report est.csv -t truth.csv --align se3 --rpe --rpe-delta 1 --rpe-unit s
      vislog report a.csv b.csv c.csv -t truth.csv -o compare/
      vislog report est.csv -t truth.csv -o report/ --frame enu
      vislog report est.csv -t truth.csv -o report/ --html-only   # then open report/index.html
      vislog report est.csv -t truth.csv -o report/ --no-html
      vislog report est.csv -t truth.csv -o report/ --source flight.mp4 --tracks tracks.mcap
      vislog report est.csv -t flight_bag/ -o report/ --source flight_bag/
    """
    with error_gate():
        code = run_report(
            estimates, truth, out=out, fmt=fmt, tum=tum, fail_above=fail_above, sync=sync,
            t_max_diff=t_max_diff, t_offset=t_offset, mount=mount, plot_format=plot_format,
            label=label, plots=plots, truth_topic=truth_topic, truth_frame=truth_frame,
            align=align, rpe=rpe, rpe_delta=rpe_delta, rpe_unit=rpe_unit,
            rpe_all_pairs=rpe_all_pairs, frame=frame, html=html, html_only=html_only,
            frames_source=frames_source, tracks=tracks, image_topic=image_topic,
        )  # fmt: skip
    if code:
        raise typer.Exit(code=code)


def register(app: typer.Typer) -> None:
    """Add ``report`` to the ``vislog`` app."""
    app.command("report")(report)
