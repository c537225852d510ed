"""``vislog report EST1 EST2 ... --truth T``: several estimate tables against one truth.

One table (stdout; ``comparison.csv``), one figure (``comparison.png``) and one JSON
(``summary.json``: ``{"truth", "estimates": [each file's summary, with its "label"]}``);
each file's tables go to ``DIR/<label>/`` with the single-file names (``errors.csv``,
``summary.json``, ``rpe.csv``; no per-file plots). Labels are the file
stems, made unique with the parent directory's name and then a number.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from vislog.cli._report_summary import ensure_dir, summary_json
from vislog.evaluation.metrics import STAT_NAMES, summary_metrics


def unique_labels(paths: list[Path]) -> list[str]:
    """One label per path: the stem, else ``<parent>_<stem>``, else with ``_2``, ``_3`` ..."""
    stems = [p.stem or "estimate" for p in paths]
    labels = [
        s if stems.count(s) == 1 else f"{p.parent.name or 'estimate'}_{s}"
        for p, s in zip(paths, stems, strict=True)
    ]
    seen: dict[str, int] = {}
    out = []
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
        out.append(lab if seen[lab] == 1 else f"{lab}_{seen[lab]}")
    return out


def _columns(summary: dict[str, Any]) -> list[tuple[str, str]]:
    """(header, metric key) of the text table: the headline RMSEs present in ``summary``."""
    cols = [("pos", "pos_err_m"), ("horiz", "horiz_err_m"), ("vert", "vert_err_m")]
    cols.append(("att", "att_err_deg"))
    al = summary.get("alignment")
    if al is not None:
        m = al["method"]
        cols += [(f"pos_{m}", f"pos_{m}_err_m"), (f"att_{m}", f"att_{m}_err_deg")]
    if "rpe" in summary:
        cols += [("rpe_trans", "rpe_trans_err_m"), ("rpe_rot", "rpe_rot_err_deg")]
    return cols


def _fmt(v: Any, width: int) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-".rjust(width)
    return f"{v:>{width}.4g}"


def comparison_text(truth: str, labels: list[str], summaries: list[dict[str, Any]]) -> str:
    """One row per estimate file: matched frames, valid poses and the RMSE of each metric."""
    cols = _columns(summaries[0])
    w = max(12, *(len(lab) + 2 for lab in labels))
    lines = [f"vislog report: {len(labels)} estimate files against {truth} (RMSE per metric)"]
    head = f"{'estimate':<{w}}{'matched':>9}{'pose ok':>9}" + "".join(f"{h:>12}" for h, _ in cols)
    head += f"{'touchdown':>11}"
    lines += [head, "-" * len(head)]
    for lab, s in zip(labels, summaries, strict=True):
        a, fr = s["association"], s["frames"]
        row = f"{lab:<{w}}{a['n_matched']:>9}{100 * fr['pose_valid_ratio']:>8.1f}%"
        row += "".join(_fmt(s[k]["rmse"], 12) for _, k in cols)
        td = s.get("touchdown")
        row += _fmt(None if td is None else td["err_horiz_m"], 11)
        lines.append(row)
    units = ", ".join(f"{h} {k.rsplit('_', 1)[1]}" for h, k in cols)
    lines.append(f"units: {units}; touchdown: horizontal error at touchdown, m")
    return "\n".join(lines) + "\n"


def comparison_rows(
    labels: list[str], summaries: list[dict[str, Any]]
) -> tuple[list[str], list[list[Any]]]:
    """Header and rows of ``comparison.csv``: ``label, estimates, n_matched,
    pose_valid_ratio``, every metric statistic under its ``--fail-above`` name, then
    ``touchdown_horiz_m``."""
    metrics = summary_metrics(summaries[0])
    header = ["label", "estimates", "n_matched", "pose_valid_ratio"]
    header += [m.gate(st) for m in metrics for st in STAT_NAMES] + ["touchdown_horiz_m"]
    rows: list[list[Any]] = []
    for lab, s in zip(labels, summaries, strict=True):
        td = s.get("touchdown")
        vals = [s[m.key][st] for m in metrics for st in STAT_NAMES]
        vals.append(math.nan if td is None else td["err_horiz_m"])
        row: list[Any] = [lab, s["estimates"], s["association"]["n_matched"]]
        row.append(s["frames"]["pose_valid_ratio"])
        row += ["" if not math.isfinite(float(v)) else repr(float(v)) for v in vals]
        rows.append(row)
    return header, rows


def comparison_csv(labels: list[str], summaries: list[dict[str, Any]]) -> str:
    header, rows = comparison_rows(labels, summaries)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def comparison_json(truth: str, labels: list[str], summaries: list[dict[str, Any]]) -> str:
    return summary_json({"truth": truth, "labels": labels, "estimates": summaries})


def render(fmt: str, truth: str, labels: list[str], summaries: list[dict[str, Any]]) -> str:
    """Stdout of a comparison in ``fmt`` (text, json or csv)."""
    if fmt == "json":
        return comparison_json(truth, labels, summaries)
    if fmt == "csv":
        return comparison_csv(labels, summaries)
    return comparison_text(truth, labels, summaries)


def write_comparison(
    out: Path, truth: str, labels: list[str], runs: list[Any], *, plots: bool, fmt: str
) -> None:
    """``comparison.csv``, ``summary.json`` and (``plots``) ``comparison.<fmt>`` into ``out``."""
    from vislog.io.atomic import write_bytes_atomic

    ensure_dir(out, "--out")
    summaries = [r[0] for r in runs]
    write_bytes_atomic(out / "comparison.csv", comparison_csv(labels, summaries).encode())
    write_bytes_atomic(out / "summary.json", comparison_json(truth, labels, summaries).encode())
    if plots:
        from vislog.viz.compare_plots import figure_comparison
        from vislog.viz.plots import save_figure

        fig = figure_comparison(labels, [r[1] for r in runs])
        save_figure(fig, out / f"comparison.{fmt}", fmt)
