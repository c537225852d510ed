"""``index.html`` at the root of a campaign (``vislog campaign``) or a batch (``vislog batch``).

The page (:func:`vislog.viz.html_campaign.write_runs_page`): success rate per scenario with
its Wilson 95 % interval, touchdown points per scenario, the sortable runs table and, for a
batch, a link to each log's own report page (``NAME/report/index.html``). Only the standard
library at module level.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

#: The page's file name at the root of the campaign or batch folder.
PAGE_NAME = "index.html"


def _number(v: Any) -> Any:
    """A table cell: numbers stay numbers (sortable), the rest text."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        return v
    try:
        return float(v)
    except (TypeError, ValueError):
        return "" if v is None else str(v)


def write_campaign_index(
    out_dir: Path,
    summaries: list[dict[str, Any]],
    rows: list[dict[str, Any]],
    columns: list[str],
    *,
    radius_m: float,
    links: list[str | None] | None = None,
) -> int:
    """``out_dir/index.html`` of a campaign; returns its size in bytes.

    ``summaries``: one per condition (``condition``, ``runs``, ``successes``, ``ci_low``,
    ``ci_high``); ``rows``: every run, typed, with its ``condition`` index; ``columns``: those
    of ``runs.csv``, in order; ``links``: per row, its page relative to the index
    (``vislog campaign --run-pages``), or None.
    """
    from vislog.viz.html_campaign import Scenario, write_runs_page

    scenarios = []
    for i, s in enumerate(summaries):
        mine = [r for r in rows if r["condition"] == i]
        scenarios.append(
            Scenario(
                label=s["condition"], runs=s["runs"], successes=s["successes"],
                ci_low=s["ci_low"], ci_high=s["ci_high"],
                touchdown_x_m=[float(r["position_x_m"]) for r in mine],
                touchdown_y_m=[float(r["position_y_m"]) for r in mine],
                touchdown_ok=[bool(r["success"]) for r in mine],
                touchdown_names=[f"seed {r['seed']}, {s['condition']}" for r in mine],
            )
        )  # fmt: skip
    header = ["scenario", *columns]
    table = [
        [summaries[r["condition"]]["condition"], *(_number(r[c]) for c in columns)] for r in rows
    ]
    n_ok = sum(s.successes for s in scenarios)
    intro = [
        f"{len(rows)} landings in {len(scenarios)} scenario(s); {n_ok} landed. The numbers are "
        "those of runs.csv and summary.csv beside this page.",
        "A run is vislog simulate [SCENARIO] --seed K with its scenario's values"
        + (": the page column opens the run's own report page (truth and estimates of the run, "
           "flown again alone)." if links is not None else
           "; vislog campaign ... --run-pages writes each run's own report page, linked here."),
    ]  # fmt: skip
    return write_runs_page(
        out_dir / PAGE_NAME, title=f"vislog campaign: {out_dir.name or out_dir}", intro=intro,
        scenarios=scenarios, header=header, rows=table, radius_m=radius_m, links=links,
        touchdown_note="Touchdown points in the pad frame (x north, y east, m); the dashed "
        f"circle is the success radius, {radius_m:g} m.",
    )  # fmt: skip


def write_batch_index(out_dir: Path, rows: list[dict[str, Any]], columns: tuple[str, ...]) -> int:
    """``out_dir/index.html`` of a batch; returns its size in bytes.

    The scenario is the whole batch; a log succeeded when it was processed (status ``ok`` or
    ``truncated``, not ``failed``). Each row links to the log's report page where one was
    written.
    """
    from vislog.campaign.stats import wilson_interval
    from vislog.viz.html_campaign import Scenario, write_runs_page

    ok = sum(1 for r in rows if r["status"] != "failed")
    lo, hi = wilson_interval(ok, len(rows))
    links: list[str | None] = []
    for r in rows:
        page = out_dir / Path(str(r["output"])).name / "report" / "index.html"
        links.append(f"{Path(str(r['output'])).name}/report/index.html" if page.is_file() else None)
    table = [[_number(r[c]) if c not in ("log", "error", "output", "status") else str(r[c]) for c in columns]
             for r in rows]  # fmt: skip
    table = [[("" if isinstance(v, float) and math.isnan(v) else v) for v in row] for row in table]
    return write_runs_page(
        out_dir / PAGE_NAME, title=f"vislog batch: {out_dir.name or out_dir}",
        intro=[f"{len(rows)} log(s), {ok} processed, {len(rows) - ok} failed; the numbers are "
               "those of summary.csv beside this page. A log with ground truth links to its "
               "report page."],
        scenarios=[Scenario(label="all logs", runs=len(rows), successes=ok, ci_low=lo, ci_high=hi)],
        header=list(columns), rows=table, links=links, success_name="processed rate",
    )  # fmt: skip
