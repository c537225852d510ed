"""The index page of a campaign or a batch, ``DIR/index.html`` (self-contained, as a report's).

It holds the success rate of each scenario (a campaign's condition; a batch's logs) with its
Wilson 95 % interval (:func:`vislog.campaign.stats.wilson_interval`, computed by the caller),
the touchdown points per scenario (pad frame, m: x north, y east), and the runs table (sortable
on a click on a header) with a link to each run's own page where it has one (a batch's
``NAME/report/index.html``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import plotly.graph_objects as go

from vislog.viz.html_figures import COLORS
from vislog.viz.html_page import esc, figure_div, table_html, write_page

__all__ = ["Scenario", "write_runs_page"]


@dataclass(frozen=True, slots=True)
class Scenario:
    """One scenario's outcome: ``successes`` of ``runs`` with the Wilson interval, and the
    touchdown points of its runs (pad frame ``w``, m; NaN: no touchdown)."""

    label: str
    runs: int
    successes: int
    ci_low: float
    ci_high: float
    touchdown_x_m: Sequence[float] = ()
    touchdown_y_m: Sequence[float] = ()
    touchdown_ok: Sequence[bool] = ()
    touchdown_names: Sequence[str] = ()


def success_figure(scenarios: Sequence[Scenario], what: str) -> go.Figure:
    """Success rate per scenario (points) with the Wilson 95 % interval (asymmetric bars)."""
    labels = [s.label for s in scenarios]
    rate = [s.successes / s.runs if s.runs else math.nan for s in scenarios]
    fig = go.Figure(
        go.Scatter(
            x=labels, y=rate, mode="markers", name=what, marker={"size": 10, "color": COLORS[0]},
            error_y={"type": "data", "symmetric": False,
                     "array": [max(0.0, s.ci_high - r) for s, r in zip(scenarios, rate, strict=True)],
                     "arrayminus": [max(0.0, r - s.ci_low) for s, r in zip(scenarios, rate, strict=True)]},
            customdata=[[s.successes, s.runs, s.ci_low, s.ci_high] for s in scenarios],
            hovertemplate="%{x}<br>%{customdata[0]} of %{customdata[1]}: %{y:.3f}<br>"
            "Wilson 95 %: %{customdata[2]:.3f} .. %{customdata[3]:.3f}<extra></extra>",
        )
    )  # fmt: skip
    fig.update_layout(
        height=380, margin={"l": 60, "r": 20, "t": 30, "b": 80},
        yaxis={"title": f"{what} (Wilson 95 % interval)", "range": [-0.05, 1.08]},
        xaxis={"title": "scenario", "type": "category"},
    )  # fmt: skip
    return fig


def touchdown_figure(scenarios: Sequence[Scenario], radius_m: float | None) -> go.Figure:
    """Touchdown points per scenario: circles landed, crosses failed; the success radius."""
    fig = go.Figure()
    for i, s in enumerate(scenarios):
        color = COLORS[i % len(COLORS)]
        for ok, symbol in ((True, "circle"), (False, "x")):
            sel = [k for k, v in enumerate(s.touchdown_ok) if bool(v) is ok
                   and math.isfinite(s.touchdown_x_m[k]) and math.isfinite(s.touchdown_y_m[k])]  # fmt: skip
            if not sel:
                continue
            fig.add_trace(
                go.Scatter(
                    x=[s.touchdown_y_m[k] for k in sel], y=[s.touchdown_x_m[k] for k in sel],
                    mode="markers", name=f"{s.label} ({'landed' if ok else 'failed'})",
                    legendgroup=s.label, marker={"symbol": symbol, "size": 8, "color": color},
                    text=[s.touchdown_names[k] if s.touchdown_names else "" for k in sel],
                    hovertemplate="%{text}<br>north %{y:.3f} m, east %{x:.3f} m<extra></extra>",
                )
            )  # fmt: skip
    if radius_m is not None:
        fig.add_shape(type="circle", x0=-radius_m, y0=-radius_m, x1=radius_m, y1=radius_m,
                      line={"dash": "dash", "color": "black"})  # fmt: skip
    fig.update_layout(
        height=480, margin={"l": 60, "r": 20, "t": 30, "b": 50},
        xaxis={"title": "touchdown east (pad frame y) [m]", "zeroline": True},
        yaxis={"title": "touchdown north (pad frame x) [m]", "scaleanchor": "x", "scaleratio": 1},
    )  # fmt: skip
    return fig


def write_runs_page(
    path: str | Path,
    *,
    title: str,
    intro: Sequence[str],
    scenarios: Sequence[Scenario],
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    links: Sequence[str | None] | None = None,
    success_name: str = "success rate",
    radius_m: float | None = None,
    touchdown_note: str = "",
    extra: Mapping[str, str] | None = None,
) -> int:
    """Write the index page (atomically); returns its size in bytes.

    Parameters
    ----------
    intro : sequence of str
        Paragraphs at the top (what ran, where the files are).
    scenarios : sequence of Scenario
        The success-rate and touchdown figures' data, one per scenario.
    header, rows : the runs table (one row per run, values as in ``runs.csv``).
    links : sequence of (str or None), optional
        Per row, the relative URL of the run's own page (a ``page`` column with a link), or None.
    radius_m : float, optional
        The success radius drawn on the touchdown figure (m).
    extra : mapping of str to str, optional
        Further sections: heading -> HTML.
    """
    body = "".join(f"<p>{esc(t)}</p>" for t in intro)
    body += f"<h2>{esc(success_name.capitalize())} per scenario</h2>"
    body += figure_div(success_figure(scenarios, success_name), "fig-success")
    body += table_html(
        ["scenario", "runs", "successes", success_name, "Wilson 95 % low", "Wilson 95 % high"],
        [[s.label, s.runs, s.successes, s.successes / s.runs if s.runs else math.nan,
          s.ci_low, s.ci_high] for s in scenarios],
    )  # fmt: skip
    if any(len(s.touchdown_ok) for s in scenarios):
        body += "<h2>Touchdown points</h2>"
        if touchdown_note:
            body += f'<p class="note">{esc(touchdown_note)}</p>'
        body += figure_div(touchdown_figure(scenarios, radius_m), "fig-touchdown")
    body += f"<h2>Runs ({len(rows)})</h2>"
    body += '<p class="note">Click a column header to sort by it (again: reverse).</p>'
    hdr, tab = list(header), [list(r) for r in rows]
    raw: tuple[int, ...] = ()
    if links is not None:
        hdr.append("page")
        for r, link in zip(tab, links, strict=True):
            r.append(f'<a href="{esc(link)}">open</a>' if link else "-")
        raw = (len(hdr) - 1,)
    body += table_html(hdr, tab, sortable=True, raw_html_columns=raw)
    for heading, html_text in (extra or {}).items():
        body += f"<h2>{esc(heading)}</h2>{html_text}"
    return write_page(path, title, body)
