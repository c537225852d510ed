"""``vislog evaluate noise|motion|discrete``: the paper's §4 Monte Carlo performance evaluation.

Each command writes ``DIR/<prefix><experiment>.csv`` (the table), ``.png`` (the plot) and
``.json`` (the protocol: focal length, image size, motion magnitudes, trials, seed), and prints
a one-line summary of what it wrote on stderr. Only typer is imported at module level; numpy,
matplotlib and the evaluation core are imported inside the commands so that ``vislog --help``
stays fast.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import echo_err, error_gate, stderr_is_terminal, workers_option

if TYPE_CHECKING:
    from vislog.evaluation.montecarlo import EvaluationResult

OutDir = Annotated[
    Path,
    typer.Option(
        "-o",
        "--output",
        "--out",
        metavar="DIR",
        help="Output folder (created if missing).",
        file_okay=False,
    ),
]
Trials = Annotated[
    int, typer.Option("--trials", metavar="N", min=1, help="Monte Carlo trials per case.")
]
Seed = Annotated[
    int, typer.Option("--seed", metavar="N", min=0, help="Root seed (numpy SeedSequence).")
]
Jobs = Annotated[
    int,
    workers_option("Worker processes; 0 = all cores. Results do not depend on it.", min=0),
]
Prefix = Annotated[
    str,
    typer.Option(
        "--prefix", metavar="PREFIX", help="File name prefix, e.g. 'eval_' gives eval_noise.csv."
    ),
]
Speed = Annotated[
    tuple[float, float] | None,
    typer.Option(
        "--speed", metavar="MIN MAX", help="|v| range, focal lengths per frame [default: 10 20]."
    ),
]
Rate = Annotated[
    tuple[float, float] | None,
    typer.Option("--rate", metavar="MIN MAX", help="|ω| range, degrees per frame [default: 2 4]."),
]

DEFAULT_OUT = Path("out/evaluate")


def _format_cell(v: Any) -> str:
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    return str(v)


def csv_text(res: EvaluationResult) -> str:
    """The result table as CSV text (header, then one line per row; floats in full precision)."""
    lines = [",".join(res.columns)]
    lines += [",".join(_format_cell(v) for v in row) for row in res.rows()]
    return "\n".join(lines) + "\n"


def _write_text_atomic(path: Path, text: str) -> None:
    from vislog.io.atomic import write_text_atomic

    write_text_atomic(path, text)


def _prepare_out(out: Path) -> None:
    from vislog.errors import InputError

    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} is a file; pass a folder with -o DIR")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            f"cannot create output folder {out}: {err.strerror}; pick another -o DIR"
        ) from None
    from vislog.io.atomic import ensure_directory

    ensure_directory(out, option="-o")  # writable: before the trials, not after


def run_evaluate(
    experiment: str,
    out: Path,
    *,
    trials: int = 500,
    seed: int = 0,
    jobs: int = 0,
    prefix: str = "",
    speed: tuple[float, float] | None = None,
    rate: tuple[float, float] | None = None,
) -> int:
    """Run the Monte Carlo experiment ``experiment`` and write its table, plot and metadata.

    The body of ``vislog evaluate noise|motion|discrete``: writes
    ``out/<prefix><experiment>.csv``, ``.png`` and ``.json`` and a one-line summary on stderr.

    Parameters
    ----------
    experiment : {"noise", "motion", "discrete"}
        A key of :data:`vislog.evaluation.montecarlo.EXPERIMENTS`.
    out : Path
        Output folder (created if missing).
    trials, seed, jobs, prefix, speed, rate :
        The command's options (``docs/cli.md``); ``jobs = 0`` means all cores, ``speed`` and
        ``rate`` ``None`` keep the protocol's ranges.

    Returns
    -------
    int
        The exit code, 0. Bad options raise :class:`vislog.errors.UsageError`, an unusable
        output folder :class:`vislog.errors.InputError`.
    """
    import json
    from dataclasses import replace

    from vislog.errors import UsageError
    from vislog.evaluation.montecarlo import EXPERIMENTS, EvalSetup

    if "/" in prefix or os.sep in prefix:
        raise UsageError(
            f"--prefix {prefix!r} must be a file name prefix, not a path; use -o for the folder"
        )
    setup = EvalSetup()
    for value, opt in ((speed, "--speed"), (rate, "--rate")):
        if value is not None and not (
            math.isfinite(value[0]) and math.isfinite(value[1]) and 0 < value[0] <= value[1]
        ):
            raise UsageError(f"{opt} {value[0]:g} {value[1]:g}: expected 0 < LOW <= HIGH")
    if speed is not None:
        setup = replace(setup, speed_range=(float(speed[0]), float(speed[1])))
    if rate is not None:
        setup = replace(setup, rate_range_deg=(float(rate[0]), float(rate[1])))
    _prepare_out(out)
    n_jobs = jobs if jobs > 0 else (os.cpu_count() or 1)

    runner = EXPERIMENTS[experiment]
    if stderr_is_terminal():
        from rich.console import Console
        from rich.progress import Progress

        with Progress(console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task(f"evaluate {experiment}", total=trials)
            res = runner(
                trials,
                seed,
                setup=setup,
                jobs=n_jobs,
                progress=lambda done, total: bar.update(task, completed=done),
            )
    else:
        res = runner(trials, seed, setup=setup, jobs=n_jobs)

    from vislog.viz.evaluation_plots import figure_for, save_png

    base = out / f"{prefix}{experiment}"
    csv_path, png_path, json_path = (base.with_suffix(s) for s in (".csv", ".png", ".json"))
    _write_text_atomic(csv_path, csv_text(res))
    meta = res.metadata() | {"columns": res.columns, "files": [csv_path.name, png_path.name]}
    _write_text_atomic(json_path, json.dumps(meta, indent=2, allow_nan=False) + "\n")
    save_png(figure_for(res), png_path)
    s = res.setup
    if experiment == "discrete":
        motion = (
            f"d0 {s.reference_distance:g}, rotation {s.pose_rotation_range_deg[0]:g}-"
            f"{s.pose_rotation_range_deg[1]:g} deg, |p|/d0 {s.pose_translation_range[0]:g}-"
            f"{s.pose_translation_range[1]:g}"
        )
    else:
        motion = (
            f"|v| {s.speed_range[0]:g}-{s.speed_range[1]:g} focal lengths/frame, "
            f"|w| {s.rate_range_deg[0]:g}-{s.rate_range_deg[1]:g} deg/frame"
        )
    echo_err(
        f"vislog evaluate {experiment}: {trials} trials, seed {seed}; f = {s.focal_px:g} px, "
        f"{s.image_size_px[0]}x{s.image_size_px[1]} px, {motion}; "
        f"wrote {csv_path}, {png_path}, {json_path}"
    )
    return 0


def register(app: typer.Typer) -> None:
    """Add the ``evaluate`` command group to the ``vislog`` app."""
    ev = typer.Typer(
        name="evaluate",
        no_args_is_help=True,
        help=(
            "Monte Carlo performance evaluation of the estimators (paper §4). Writes "
            "DIR/<experiment>.csv, .png and .json (protocol parameters).\n\n"
            "Examples:\n\n\b\n  vislog evaluate noise -o out/ --trials 200\n"
            "  vislog evaluate motion -o out/ -j 2\n  vislog evaluate discrete -o out/"
        ),
    )

    @ev.command("noise")
    def noise(
        out: OutDir = DEFAULT_OUT,
        trials: Trials = 500,
        seed: Seed = 0,
        jobs: Jobs = 0,
        prefix: Prefix = "",
        speed: Speed = None,
        rate: Rate = None,
    ) -> None:
        """Error against noise (0-5 px): planar differential vs differential 8-point (paper Fig 2).

        Examples:

        \b
          vislog evaluate noise -o out/ --trials 200 --seed 1
          vislog evaluate noise -o out/ --speed 5 10 --rate 1 2 -j 4 --prefix slow_
        """
        with error_gate():
            run_evaluate(
                "noise",
                out,
                trials=trials,
                seed=seed,
                jobs=jobs,
                prefix=prefix,
                speed=speed,
                rate=rate,
            )

    @ev.command("motion")
    def motion(
        out: OutDir = DEFAULT_OUT,
        trials: Trials = 500,
        seed: Seed = 0,
        jobs: Jobs = 0,
        prefix: Prefix = "",
        speed: Speed = None,
        rate: Rate = None,
    ) -> None:
        """Errors over translation axis x rotation axis at 3 px noise (paper Fig 3).

        Examples:

        \b
          vislog evaluate motion -o out/ --trials 200
          vislog evaluate motion -o out/ --workers 2 --seed 3
        """
        with error_gate():
            run_evaluate(
                "motion",
                out,
                trials=trials,
                seed=seed,
                jobs=jobs,
                prefix=prefix,
                speed=speed,
                rate=rate,
            )

    @ev.command("discrete")
    def discrete(
        out: OutDir = DEFAULT_OUT,
        trials: Trials = 500,
        seed: Seed = 0,
        jobs: Jobs = 0,
        prefix: Prefix = "",
    ) -> None:
        """Discrete (reference-image) pose estimator against noise: linear vs refined.

        Examples:

        \b
          vislog evaluate discrete -o out/ --trials 200
          vislog evaluate discrete -o out/ --prefix eval_ -j 1
        """
        with error_gate():
            run_evaluate("discrete", out, trials=trials, seed=seed, jobs=jobs, prefix=prefix)

    app.add_typer(ev)
