"""Campaign results on disk: one small CSV per finished chunk, resume, ``runs.csv``, ``summary.csv``.

Layout of a campaign folder ``DIR``:

- ``DIR/runs/chunk-<hash>.csv``: the rows of one finished chunk, with their ``run_hash``
  (:attr:`vislog.campaign.grid.RunSpec.run_hash`), written atomically as soon as the chunk
  returns. A rerun reads these files and skips every run whose hash is there, so an interrupted
  campaign resumes and a finished one redoes nothing.
- ``DIR/runs.csv``: every run of the grid (condition-major, then seed), merged from the chunk
  files at the end; its bytes do not depend on the workers, the chunking or the order of
  completion.
- ``DIR/summary.csv``: one row per condition (:func:`vislog.campaign.stats.condition_summary`).

Values are written so that they read back exactly: floats as ``repr`` (shortest round-trip),
booleans as ``true``/``false``, missing values (no touchdown) empty.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from vislog.campaign.grid import Condition, RunSpec, format_value
from vislog.campaign.jobs import (
    CONDITION_COLUMNS,
    DECK_COLUMNS,
    FLOWN_GAIN_COLUMNS,
    RESULT_COLUMNS,
    SETTING_COLUMNS,
)
from vislog.campaign.stats import MEDIAN_COLUMNS, condition_summary
from vislog.io.atomic import write_text_atomic

SUMMARY_STATS = (
    "runs",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
    *(f"median_{c}" for c in MEDIAN_COLUMNS),
)
_TEXT_COLUMNS = {"reason", "outcome"}


def run_columns(set_keys: list[str], deck: bool = False, conditions: bool = False) -> list[str]:
    """Columns of ``runs.csv``: ``seed, noise_px``, the ``--set`` keys, the
    :data:`~vislog.campaign.jobs.SETTING_COLUMNS` not already a ``--set`` key, the result
    columns, then with ``deck`` the :data:`~vislog.campaign.jobs.DECK_COLUMNS` and with
    ``conditions`` the :data:`~vislog.campaign.jobs.CONDITION_COLUMNS` not already a ``--set``
    key (``--set deck_sea_state=0|4`` keeps its place), then the
    :data:`~vislog.campaign.jobs.FLOWN_GAIN_COLUMNS`."""
    settings = [c for c in SETTING_COLUMNS if c not in set_keys]
    extra = [c for c in DECK_COLUMNS if c not in set_keys] if deck else []
    if conditions:
        extra += [c for c in CONDITION_COLUMNS if c not in set_keys]
        extra += list(FLOWN_GAIN_COLUMNS)
    return ["seed", "noise_px", *set_keys, *settings, *RESULT_COLUMNS, *extra]


def cell(v: Any) -> str:
    if isinstance(v, float) and math.isnan(v):
        return ""
    return format_value(v)


def csv_text(header: list[str], rows: list[list[str]]) -> str:
    """CSV text (``\\n`` line ends) of a header and rows of cells (:func:`cell`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def write_chunk(runs_dir: Path, results: list[tuple[str, dict[str, Any]]], cols: list[str]) -> Path:
    """Write one finished chunk's rows to ``runs_dir/chunk-<hash>.csv`` (atomically)."""
    import hashlib

    name = hashlib.sha256("".join(h for h, _ in results).encode()).hexdigest()[:16]
    path = runs_dir / f"chunk-{name}.csv"
    rows = [[h, *(cell(row[c]) for c in cols)] for h, row in results]
    write_text_atomic(path, csv_text(["run_hash", *cols], rows))
    return path


def load_done(runs_dir: Path, cols: list[str]) -> dict[str, list[str]]:
    """Stored rows by run hash from every chunk file with this campaign's columns.

    Files with other columns (another campaign's grid) or that cannot be read are ignored.
    """
    done: dict[str, list[str]] = {}
    if not runs_dir.is_dir():
        return done
    want = ["run_hash", *cols]
    for path in sorted(runs_dir.glob("chunk-*.csv")):
        try:
            with path.open(newline="") as fh:
                rows = list(csv.reader(fh))
        except (OSError, UnicodeDecodeError, csv.Error):
            continue
        if not rows or rows[0] != want:
            continue
        for r in rows[1:]:
            if len(r) == len(want):
                done[r[0]] = r[1:]
    return done


def _typed(cols: list[str], cells: list[str]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for c, v in zip(cols, cells, strict=True):
        if c == "success":
            row[c] = v == "true"
        elif (c in RESULT_COLUMNS or c in DECK_COLUMNS) and c not in _TEXT_COLUMNS:
            row[c] = float(v) if v != "" else math.nan
        else:
            row[c] = v
    return row


def write_results(
    out_dir: Path,
    specs: list[RunSpec],
    conds: list[Condition],
    done: dict[str, list[str]],
    set_keys: list[str],
    deck: bool = False,
    conditions: bool = False,
) -> list[dict[str, Any]]:
    """Write ``runs.csv`` and ``summary.csv`` from the stored rows; return the summary rows.

    Every spec must be in ``done`` (rows of :func:`run_columns` ``(set_keys, deck)``). Summary
    rows hold the condition's values and :data:`SUMMARY_STATS`.
    """
    cols = run_columns(set_keys, deck, conditions)
    write_text_atomic(out_dir / "runs.csv", csv_text(cols, [done[s.run_hash] for s in specs]))
    by_cond: dict[int, list[dict[str, Any]]] = {c.index: [] for c in conds}
    for s in specs:
        by_cond[s.condition].append(_typed(cols, done[s.run_hash]))
    summaries = []
    lines = []
    for c in conds:
        stats = condition_summary(by_cond[c.index])
        noise = c.values["noise_px"]
        if noise is None:  # not varied: the scenario's value, as the runs report it
            noise = float(by_cond[c.index][0]["noise_px"]) if by_cond[c.index] else math.nan
        values = {"noise_px": noise, **{k: c.values[k] for k in set_keys}}
        summaries.append({"condition": c.label(), **values, **stats})
        lines.append([cell(v) for v in (*values.values(), *(stats[k] for k in SUMMARY_STATS))])
    write_text_atomic(
        out_dir / "summary.csv", csv_text(["noise_px", *set_keys, *SUMMARY_STATS], lines)
    )
    return summaries


def typed_rows(
    specs: list[RunSpec],
    done: dict[str, list[str]],
    set_keys: list[str],
    deck: bool = False,
    conditions: bool = False,
) -> list[dict[str, Any]]:
    """Every run's stored row as typed values, with its ``condition`` index (for the plots)."""
    cols = run_columns(set_keys, deck, conditions)
    return [{**_typed(cols, done[s.run_hash]), "condition": s.condition} for s in specs]
