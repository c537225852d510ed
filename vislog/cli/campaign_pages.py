"""``vislog campaign --run-pages``: each run's own report page, linked from the index.

A campaign keeps one row per run, not the flights. With ``--run-pages`` every run is flown
once more, alone, in this process (:func:`vislog.campaign.jobs.run_one`'s flight: bit-identical
to the campaign's, as the rows equal single ``vislog simulate`` runs) and written to
``DIR/pages/RUN_HASH/``: ``truth.csv`` and the vision estimator's ``vision_estimates.csv`` (as
``vislog simulate --csv-dir`` writes them) and ``vislog report``'s ``errors.csv``, ``summary.json`` and ``index.html``
(``--html-only``). The folder is written under a temporary name and renamed when complete; a
rerun keeps the pages already there (resume). A run without a vision estimator (``observer =
truth``) has no page. The index's runs table links each row to
``pages/RUN_HASH/index.html``, a path relative to the index. Only the standard library at
module level.
"""

from __future__ import annotations

import contextlib
import io
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: The run pages' folder in the campaign folder.
PAGES_DIR = "pages"


def page_link(run_hash: str) -> str:
    """The run page's URL relative to the campaign's ``index.html``."""
    return f"{PAGES_DIR}/{run_hash}/index.html"


def _tables(spec: Any, images: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fly ``spec`` alone: ``(truth columns, the vision estimator's columns)`` (the latter
    empty when the run has no vision estimator)."""
    from vislog.campaign.jobs import flight
    from vislog.io.outputs.simulation import truth_columns
    from vislog.sim.landing import fly_landing

    scenario, setup = flight(spec, images=images)
    result, _deck_run = fly_landing(scenario, setup.observer)
    est = setup.vision.estimate_columns() if setup.vision is not None else {}
    return truth_columns(result), est


def write_run_page(folder: Path, spec: Any, images: Any = None) -> bool:
    """Write ``folder`` (``DIR/pages/RUN_HASH``) for one run; False when the run has no
    estimates to report on (an observer without vision). Atomic: a temporary folder beside
    it, renamed when complete."""
    from vislog.cli.report import run_report
    from vislog.io.tables import write_table

    truth, est = _tables(spec, images)
    if not est:
        return False
    tmp = folder.with_name(f".{folder.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        write_table(tmp / "truth.csv", truth, "csv")
        write_table(tmp / "vision_estimates.csv", est, "csv")
        with contextlib.redirect_stdout(io.StringIO()):
            run_report(tmp / "vision_estimates.csv", tmp / "truth.csv", out=tmp, fmt="json",
                       html_only=True, label=f"seed {spec.seed}")  # fmt: skip
        tmp.rename(folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return True


def write_run_pages(
    out_dir: Path, specs: Sequence[Any], *, step: Callable[[int, int], None] | None = None
) -> list[str | None]:
    """Each run's page under ``out_dir/pages`` (those already there are kept); per spec the
    link relative to the index, or None (no estimates)."""
    from vislog.video.sim_camera import image_measurement_source

    images = None
    links: list[str | None] = []
    for i, spec in enumerate(specs):
        folder = out_dir / PAGES_DIR / spec.run_hash
        ok = (folder / "index.html").is_file()
        if not ok:
            if images is None and spec.scenario.get("vision") == "images":
                images = image_measurement_source()
            ok = write_run_page(folder, spec, images)
        links.append(page_link(spec.run_hash) if ok else None)
        if step is not None:
            step(i + 1, len(specs))
    return links
