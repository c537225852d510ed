"""``vislog campaign``: many closed-loop landings (seeds x conditions) on a Dask cluster.

Only typer is imported at module level; numpy, the simulator and dask are imported in the
command body so that ``vislog --help`` stays fast and other commands never load dask.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from vislog.cli._common import (
    echo_err,
    error_gate,
    output_option,
    stderr_is_terminal,
    warn,
    workers_option,
)

HELP = """Fly the closed-loop landing for every seed x condition and summarise the outcomes.

The conditions are the product of the --noise-px values and the --set values. Each run is
exactly `vislog simulate [SCENARIO] --seed K --noise-px X` with the --set keys written into the
scenario file (observer and feature_dropout are simulate's --observer and --feature-dropout),
so a row of runs.csv equals that command's summary.json. Writes into DIR:

\b
  runs.csv           one row per run: seed, noise_px, the --set keys, vision, success, touchdown
                     time, errors, speed, tilt, position, reason, estimate RMS errors;
                     on a ship deck also deck_sea_state, descent_start_s,
                     position_on_pad_x_m/_y_m, speed_toward_deck_mps,
                     tilt_relative_deck_deg and the deck's heave rate, roll, pitch, tilt;
                     with a flight condition (wind, latency, servos, gains...) also every
                     condition key and the attitude gains flown (attitude_flown_*)
  summary.csv        one row per condition: runs, successes, success_rate, ci_low, ci_high
                     (Wilson 95 %), medians of the touchdown values
  success_rate.png   success rate per condition with its interval
  touchdowns.png     touchdown points on the pad
  index.html         one interactive page (opens offline): success rate per condition
                     with its interval, touchdown points, the runs table (sortable)
  runs/              one file per finished chunk of runs: rerunning the same command skips
                     every run already there (resume), and redoes nothing when complete
  pages/RUN/         with --run-pages: each run flown again alone (identical), its truth.csv,
                     vision_estimates.csv and vislog report page (index.html, about 5 MB),
                     linked from the runs table of index.html; kept on a rerun

--set takes 'KEY=V1|V2|...' (quote it for the shell; TOML values; several pairs
comma-separated, or repeat --set); keys
are the scenario keys of docs/simulation.md (not seed, noise_px) plus observer and
feature_dropout. Without --scheduler the runs go to a local cluster of --workers processes
(default: one per core); with --scheduler tcp://HOST:PORT (or --scheduler-file) to a cluster
started with `dask scheduler` and `dask worker`. Results are identical on any cluster.
Exit codes: 0 done, 1 bad input, 2 bad options, 5 scheduler unreachable or a job lost.

Examples:

\b
  vislog campaign -o sweep/ --seeds 0-99 --noise-px 1,2,4
  vislog campaign -o drop/ --seeds 0-49 --set 'feature_dropout=0|0.2|0.4' --workers 2
  vislog campaign -o obs/ --seeds 0-19 --set 'observer=vision|kalman,approach_s=8|12'
  vislog campaign -o vision_cmp/ --seeds 0-9 --set 'vision=points|images'
  vislog campaign -o small/ --seeds 0-9 --noise-px 1,4 --run-pages
  vislog campaign -o big/ --seeds 0-999 --noise-px 2,4 --scheduler tcp://10.0.0.5:8786
  vislog campaign -o sea/ --seeds 0-19 --scenario scenarios/ship_deck.toml \
      --set 'deck_sea_state=0|2|4'
"""


def run_campaign(
    out_dir: Path | None,
    seeds: str,
    *,
    noise_px: str | None = None,
    scenario: Path | None = None,
    sets: list[str] | None = None,
    scheduler: str | None = None,
    scheduler_file: Path | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: bool | None = None,
    run_pages: bool = False,
) -> int:
    """Run a campaign (the body of ``vislog campaign``); returns the exit code 0.

    Parameters
    ----------
    out_dir : Path
        The campaign folder (created; ``runs/`` in it holds the per-chunk results).
    seeds, noise_px, sets : str
        ``--seeds A-B``, ``--noise-px 1,2,4``, the ``--set`` options
        (:mod:`vislog.campaign.grid`).
    scenario : Path, optional
        Scenario TOML (``vislog simulate``'s SCENARIO).
    scheduler, scheduler_file, workers :
        The cluster (:func:`vislog.campaign.engine.connect`).
    chunk_size : int, optional
        Runs per job (default :func:`vislog.campaign.grid.default_chunk_size`).
    run_pages : bool
        ``--run-pages``: each run's report page in ``DIR/pages/`` (:mod:`vislog.cli.campaign_pages`).

    Raises
    ------
    UsageError, ConfigError, ClusterError
        Bad options, a bad scenario, an unreachable scheduler.
    """
    from vislog.campaign import grid, jobs, store
    from vislog.cli.simulate import _scenario_data
    from vislog.errors import UsageError
    from vislog.sim.overrides import scenario_with_overrides

    out_dir = _check_out_dir(out_dir)
    if scheduler is not None and scheduler_file is not None:
        raise UsageError("give --scheduler or --scheduler-file, not both")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be >= 1, got {workers}")
    if chunk_size is not None and chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {chunk_size}")
    seed_list = grid.parse_seeds(seeds)
    set_values = grid.parse_sets(sets or [])
    conds = grid.conditions(grid.parse_noise(noise_px), set_values)
    base = _scenario_data(scenario)
    specs = grid.run_specs(conds, seed_list, base)
    if len(specs) > grid.MAX_RUNS:
        raise UsageError(f"{len(specs)} runs: more than {grid.MAX_RUNS}; split the campaign")
    source = str(scenario) if scenario is not None else "--set"
    for c in conds:  # a bad value is an error now, not on a worker
        s = next(sp for sp in specs if sp.condition == c.index)
        scenario_with_overrides(s.scenario or None, source=source, seed=s.seed, noise_px=s.noise_px)
    set_keys = list(set_values)
    deck = jobs.has_deck(specs)
    air = jobs.has_conditions(specs)
    cols = store.run_columns(set_keys, deck, air)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(exist_ok=True)
    done = store.load_done(runs_dir, cols)
    todo = [s for s in specs if s.run_hash not in done]
    closing: list[Any] = []  # the embedded cluster's close, finished after the outputs
    try:
        if todo:
            show = stderr_is_terminal() if progress is None else progress
            _execute(
                todo, runs_dir, cols, scheduler, scheduler_file, workers, chunk_size, show, done,
                closing,
            )  # fmt: skip
        summaries, links = _outputs(
            out_dir, specs, conds, done, (set_keys, deck, air, cols), run_pages
        )
    finally:
        for wait in closing:
            wait()
    ok = sum(s["successes"] for s in summaries)
    echo_err(
        f"vislog campaign: {len(specs)} runs in {len(conds)} condition(s), ran {len(todo)}, "
        f"reused {len(specs) - len(todo)}; {ok}/{len(specs)} landed; wrote {out_dir}/runs.csv, "
        f"summary.csv, success_rate.png, touchdowns.png, index.html"
        + (f", pages/ ({sum(x is not None for x in links)} run pages)" if links is not None else "")
    )
    return 0


def _outputs(
    out_dir: Path,
    specs: list[Any],
    conds: list[Any],
    done: dict[str, list[str]],
    layout: tuple[list[str], bool, bool, list[str]],
    run_pages: bool,
) -> tuple[list[dict[str, Any]], list[Any] | None]:
    """Write runs.csv, summary.csv, the plots, the run pages and index.html from the stored
    rows (``layout``: the ``--set`` keys, whether the deck and condition columns are in, and
    the runs table's columns, :func:`vislog.campaign.store.run_columns` of those);
    the summary rows and the run pages' links."""
    from vislog.campaign import store
    from vislog.cli.runs_html import write_campaign_index
    from vislog.sim.closed_loop import SUCCESS_MAX_HORIZONTAL_M

    set_keys, deck, air, cols = layout
    summaries = store.write_results(out_dir, specs, conds, done, set_keys, deck, air)
    typed = store.typed_rows(specs, done, set_keys, deck, air)
    _plots(out_dir, summaries, typed)
    links = None
    if run_pages:
        from vislog.cli.campaign_pages import write_run_pages

        links = write_run_pages(out_dir, specs)
    write_campaign_index(
        out_dir, summaries, typed, cols, radius_m=SUCCESS_MAX_HORIZONTAL_M, links=links
    )
    return summaries, links


def _check_out_dir(out_dir: Path | None) -> Path:
    from vislog.errors import UsageError

    if out_dir is None or not str(out_dir):
        raise UsageError("give the output folder with -o DIR (see --help)")
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"-o {out_dir} exists and is not a folder; give a folder name")
    return out_dir


def _execute(
    todo: list[Any],
    runs_dir: Path,
    cols: list[str],
    scheduler: str | None,
    scheduler_file: Path | None,
    workers: int | None,
    chunk_size: int | None,
    show: bool,
    done: dict[str, list[str]],
    closing: list[Any] | None = None,
) -> None:
    """Run the missing runs in chunks; store each chunk as it finishes (``done`` is updated).

    ``closing``: as :func:`vislog.campaign.engine.connect`'s ``deferred`` (the embedded
    cluster closes in the background while the caller writes its outputs)."""
    from vislog.campaign import chunks, engine, grid, store

    with engine.connect(scheduler, scheduler_file, workers, deferred=closing) as client:
        slots = engine.n_workers(client)
        if slots == 0:
            warn("the Dask scheduler has no workers yet; the runs wait for dask worker ADDRESS")
        size = chunk_size or grid.default_chunk_size(len(todo), slots)
        parts = grid.chunks(todo, size)
        left = len(parts)
        with _progress(show, len(todo)) as advance:
            for _, results in engine.run_unordered(client, chunks.run_chunk, parts):
                store.write_chunk(runs_dir, results, cols)
                for h, row in results:
                    done[h] = [store.cell(row[c]) for c in cols]
                advance(len(results))
                left -= 1
                if 0 < left < slots:  # a worker is idle now: its core loads the plotting code
                    _prefetch_outputs(closing)


_PREFETCHED = False


def _prefetch_outputs(closing: list[Any] | None) -> None:
    """Import the plotting modules (matplotlib, about 0.35 s) in a thread, once per process.

    Started when fewer chunks remain than workers, so that a core left idle by a finished
    worker does it while the last chunks fly; the outputs then find the modules loaded (an
    import that is under way makes the main thread wait for it, never import twice)."""
    import contextlib
    import importlib
    import threading

    global _PREFETCHED
    if _PREFETCHED:
        return
    _PREFETCHED = True

    def load() -> None:
        for name in ("vislog.viz.campaign_plots", "vislog.cli.runs_html"):
            with contextlib.suppress(Exception):  # the outputs' own import reports a failure
                importlib.import_module(name)

    loader = threading.Thread(target=load, name="vislog-prefetch")
    loader.start()
    if closing is not None:
        closing.append(loader.join)


class _progress:
    """A rich progress bar on stderr when ``show``; a no-op otherwise."""

    def __init__(self, show: bool, total: int) -> None:
        self.show, self.total = show, total
        self.bar: Any = None

    def __enter__(self) -> Any:
        if not self.show:
            return lambda n: None
        from rich.console import Console
        from rich.progress import Progress

        self.bar = Progress(console=Console(stderr=True), transient=True)
        self.bar.__enter__()
        task = self.bar.add_task("landings", total=self.total)
        return lambda n: self.bar.advance(task, n)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _plots(out_dir: Path, summaries: list[dict[str, Any]], rows: list[dict[str, Any]]) -> None:
    from vislog.sim.closed_loop import SUCCESS_MAX_HORIZONTAL_M
    from vislog.sim.deck_loop import DECK_MAX_HORIZONTAL_M
    from vislog.sim.pad import default_pad
    from vislog.viz.campaign_plots import write_campaign_plots

    # A moving deck (sea state > 0) is judged at its own radius; sea state 0 is the static pad.
    on_deck = {r["condition"] for r in rows if float(r.get("deck_sea_state") or 0) > 0}
    write_campaign_plots(
        out_dir,
        summaries,
        rows,
        success_radius_m=SUCCESS_MAX_HORIZONTAL_M,
        pad_half_m=float(default_pad().half_extent_m),
        radii_m=dict.fromkeys(on_deck, DECK_MAX_HORIZONTAL_M),
    )


def register(app: typer.Typer) -> None:
    """Add the ``campaign`` command to the ``vislog`` app."""

    @app.command("campaign", help=HELP, no_args_is_help=True)
    def campaign(
        out: Annotated[Path | None, output_option("Campaign folder (created). Required.", metavar="DIR")] = None,
        seeds: Annotated[str, typer.Option("--seeds", metavar="SEEDS", help="Seeds: A-B (inclusive), K, or a comma list.")] = "",
        noise_px: Annotated[str | None, typer.Option("--noise-px", metavar="PX_LIST", help="Pixel noise values, px, e.g. 1,2,4 [default: the scenario's].")] = None,
        scenario: Annotated[Path | None, typer.Option("--scenario", metavar="FILE", help="Scenario TOML (as for vislog simulate).")] = None,
        sets: Annotated[list[str] | None, typer.Option("--set", metavar="KEY=VALUES", help="KEY=V1|V2|... (repeatable; pairs comma-separated).")] = None,
        scheduler: Annotated[str | None, typer.Option("--scheduler", metavar="ADDRESS", help="Dask scheduler address, tcp://HOST:PORT.")] = None,
        scheduler_file: Annotated[Path | None, typer.Option("--scheduler-file", metavar="FILE", help="Scheduler file of dask scheduler --scheduler-file.")] = None,
        workers: Annotated[int | None, workers_option("Local cluster worker processes [default: one per core].")] = None,
        chunk_size: Annotated[int | None, typer.Option("--chunk-size", metavar="N", help="Runs per job [default: one job per worker, at most 40].")] = None,
        progress: Annotated[bool | None, typer.Option("--progress/--no-progress", help="Progress bar on stderr (default: only on a terminal).")] = None,
        run_pages: Annotated[bool, typer.Option("--run-pages", help="Also write each run's report page, DIR/pages/RUN/index.html (about 5 MB each), linked from DIR/index.html; e.g. --seeds 0-9 --run-pages.")] = False,
    ) -> None:  # fmt: skip
        with error_gate():
            from vislog.errors import UsageError

            if not seeds:
                raise UsageError("give the seeds with --seeds A-B, e.g. --seeds 0-99")
            code = run_campaign(
                out, seeds, noise_px=noise_px, scenario=scenario, sets=sets, scheduler=scheduler,
                scheduler_file=scheduler_file, workers=workers, chunk_size=chunk_size,
                progress=progress, run_pages=run_pages,
            )  # fmt: skip
            raise typer.Exit(code)
