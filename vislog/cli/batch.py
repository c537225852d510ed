"""``vislog batch``: ``vislog estimate`` (and ``vislog report`` against the log's own truth) on
many logs, on a Dask cluster; one summary row per log, a failed log is a row.

Only typer is imported at module level; the estimators and dask are imported in the command
body (and in the job, on the worker).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from vislog.cli._common import (
    echo_err,
    error_gate,
    output_option,
    stderr_is_terminal,
    workers_option,
)

#: Columns of ``DIR/summary.csv``, one row per log in the order given.
SUMMARY_COLUMNS = (
    "log",
    "status",
    "frames",
    "pose_ok",
    "velocity_ok",
    "pos_rmse_m",
    "att_rmse_deg",
    "vel_rmse_mps",
    "error",
    "output",
)

HELP = """Estimate (and, where the log holds ground truth, report on) every LOG.

Each LOG goes through `vislog estimate LOG -o DIR/NAME/estimates.csv` (with --calib and
--reference when given, for every log) and, when it carries
truth (a vislog simulate MCAP, a recording with a truth topic), through `vislog report
DIR/NAME/estimates.csv --truth LOG -o DIR/NAME/report/` (summary.json, errors.csv, plots).
A recording's report page also shows its worst and failed frames (vislog report --source).
NAME is the log's file name without its extension (-2, -3, ... appended when two logs share
one). DIR/summary.csv has one row per log: log, status (ok, truncated or failed), frames,
pose_ok, velocity_ok, pos_rmse_m, att_rmse_deg, vel_rmse_mps (blank without truth), error
(the one-line error of a failed log) and output (its folder). DIR/index.html is one
interactive page (opens offline): the processed rate with its Wilson interval and the
sortable table of logs, each linked to its report page (DIR/NAME/report/index.html).

A log that fails is a row, not the end of the batch. Exit codes: 0 every log ok, 1 at least
one log failed, 3 none failed but one was truncated or damaged, 2 bad options, 5 scheduler
unreachable or a job lost. The cluster is chosen as for vislog campaign.

Examples:

\b
  vislog batch flights/*.mcap -o processed/
  vislog batch a.mcap b.mcap bag_dir/ -o out/ --workers 2
  vislog batch run*/tracks.csv -o out/ --calib camera.yaml --reference reference.yaml
  vislog batch season/*.mcap -o out/ --scheduler tcp://10.0.0.5:8786
"""


def batch_one(task: dict[str, str]) -> dict[str, Any]:
    """Estimate and report one log (the job of ``vislog batch``, run on a worker).

    ``task`` holds ``log`` (path), ``output`` (its output folder) and optionally ``calib`` and
    ``reference`` (``vislog estimate --calib/--reference``). Returns its summary row
    (:data:`SUMMARY_COLUMNS`); errors become ``status = "failed"`` and the ``error`` text.
    """
    import contextlib
    import io

    from vislog.errors import EXIT_TRUNCATED, VislogError

    row: dict[str, Any] = dict.fromkeys(SUMMARY_COLUMNS, "")
    row.update(log=task["log"], output=task["output"], status="ok")
    out = Path(task["output"])
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            codes = _estimate_and_report(
                Path(task["log"]), out, row, task.get("calib"), task.get("reference")
            )
        if EXIT_TRUNCATED in codes:
            row["status"] = "truncated"
    except VislogError as err:
        row.update(status="failed", error=str(err))
    except Exception as err:  # a bug in one log's processing must not end the batch
        row.update(status="failed", error=f"{type(err).__name__}: {err}")
    return row


def _estimate_and_report(
    log: Path, out: Path, row: dict[str, Any], calib: str | None, reference: str | None
) -> list[int]:
    import json

    import pandas as pd

    from vislog.cli.estimate import run_estimate
    from vislog.cli.report import run_report
    from vislog.errors import InputError
    from vislog.io.poses.files import read_truth

    out.mkdir(parents=True, exist_ok=True)
    est_path = out / "estimates.csv"
    est_code = run_estimate(
        str(log), calib=calib, reference=reference, out=str(est_path), quiet=True, progress=False
    )
    codes = [est_code]
    est = pd.read_csv(est_path, usecols=["pose_status", "velocity_status"])
    row["frames"] = len(est)
    row["pose_ok"] = int((est["pose_status"] == "ok").sum())
    row["velocity_ok"] = int((est["velocity_status"] == "ok").sum())
    try:
        read_truth(log)
    except InputError:
        return codes  # no truth in this log: estimates only
    from vislog.cli.track import is_recording_path

    # a recording's images: the report page shows its worst and failed frames
    frames = log if is_recording_path(str(log)) else None
    codes.append(run_report(est_path, log, out=out / "report", fmt="json", frames_source=frames))
    summary = json.loads((out / "report" / "summary.json").read_text())
    for col, key in (
        ("pos_rmse_m", "pos_err_m"),
        ("att_rmse_deg", "att_err_deg"),
        ("vel_rmse_mps", "vel_err_mps"),
    ):
        value = summary.get(key, {}).get("rmse")
        row[col] = float(value) if value is not None else math.nan
    return codes


def _output_names(logs: list[Path]) -> list[str]:
    names: list[str] = []
    for log in logs:
        base = log.name.split(".")[0] if log.name else "log"
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
    return names


def run_batch(
    logs: list[Path],
    out_dir: Path | None,
    *,
    scheduler: str | None = None,
    scheduler_file: Path | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    calib: Path | None = None,
    reference: Path | None = None,
) -> int:
    """Process every log (the body of ``vislog batch``) and write ``out_dir/summary.csv``.

    Returns
    -------
    int
        1 when any log failed, else 3 when one was truncated, else 0.
    """
    from vislog.campaign import engine
    from vislog.campaign.store import cell, csv_text
    from vislog.cli.campaign import _check_out_dir, _progress
    from vislog.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_TRUNCATED, UsageError
    from vislog.io.atomic import write_text_atomic

    if not logs:
        raise UsageError("give one or more logs, e.g. vislog batch flights/*.mcap -o out/")
    out_dir = _check_out_dir(out_dir)
    if scheduler is not None and scheduler_file is not None:
        raise UsageError("give --scheduler or --scheduler-file, not both")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be >= 1, got {workers}")
    out_dir.mkdir(parents=True, exist_ok=True)
    extra = {k: str(v.resolve()) for k, v in (("calib", calib), ("reference", reference)) if v}
    tasks = [
        {"log": str(log.resolve()), "output": str((out_dir / name).resolve()), **extra}
        for log, name in zip(logs, _output_names(logs), strict=True)
    ]
    rows: list[dict[str, Any]] = [{}] * len(tasks)
    show = stderr_is_terminal() if progress is None else progress
    with (
        engine.connect(scheduler, scheduler_file, workers) as client,
        _progress(show, len(tasks)) as advance,
    ):
        for i, row in engine.run_unordered(client, batch_one, tasks):
            rows[i] = {
                **row,
                "log": str(logs[i]),
                "output": str(out_dir / Path(row["output"]).name),
            }
            advance(1)
    table = [[cell(r[c]) for c in SUMMARY_COLUMNS] for r in rows]
    write_text_atomic(out_dir / "summary.csv", csv_text(list(SUMMARY_COLUMNS), table))
    from vislog.cli.runs_html import write_batch_index

    write_batch_index(out_dir, rows, SUMMARY_COLUMNS)
    failed = [r for r in rows if r["status"] == "failed"]
    for r in failed:
        echo_err(f"vislog batch: {r['log']}: failed: {r['error']}")
    echo_err(
        f"vislog batch: {len(rows)} log(s), {len(rows) - len(failed)} processed, {len(failed)} "
        f"failed; wrote {out_dir}/summary.csv and index.html"
    )
    if failed:
        return EXIT_BAD_INPUT
    return EXIT_TRUNCATED if any(r["status"] == "truncated" for r in rows) else EXIT_OK


def register(app: typer.Typer) -> None:
    """Add the ``batch`` command to the ``vislog`` app."""

    @app.command("batch", help=HELP, no_args_is_help=True)
    def batch(
        logs: Annotated[list[Path] | None, typer.Argument(metavar="LOGS", help="Logs (MCAP, CSV track logs, videos, recordings).")] = None,
        out: Annotated[Path | None, output_option("Output folder (created). Required.", metavar="DIR")] = None,
        scheduler: Annotated[str | None, typer.Option("--scheduler", metavar="ADDRESS", help="Dask scheduler address, tcp://HOST:PORT.")] = None,
        scheduler_file: Annotated[Path | None, typer.Option("--scheduler-file", metavar="FILE", help="Scheduler file of dask scheduler --scheduler-file.")] = None,
        workers: Annotated[int | None, workers_option("Local cluster worker processes [default: one per core].")] = None,
        progress: Annotated[bool | None, typer.Option("--progress/--no-progress", help="Progress bar on stderr (default: only on a terminal).")] = None,
        calib: Annotated[Path | None, typer.Option("--calib", metavar="FILE", help="Camera calibration for every log (as for vislog estimate).")] = None,
        reference: Annotated[Path | None, typer.Option("--reference", metavar="FILE", help="Reference for every log (as for vislog estimate).")] = None,
    ) -> None:  # fmt: skip
        with error_gate():
            code = run_batch(
                list(logs or []), out, scheduler=scheduler, scheduler_file=scheduler_file,
                workers=workers, progress=progress, calib=calib, reference=reference,
            )  # fmt: skip
            raise typer.Exit(code)
