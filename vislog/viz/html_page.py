"""Self-contained HTML pages of Plotly figures, tables and text (``index.html`` of a report).

A page is one file: plotly.js (the copy bundled with the ``plotly`` package,
``plotly.offline.get_plotlyjs()``, about 4.8 MB) is inlined once in its ``<head>``, every
figure is a ``<div class="plotly-graph-div">`` drawn by it, so the page opens offline (a USB
stick, a CI artifact) with no server and no network. Why Plotly: ``docs/report.md``, "The
interactive page". Tables are plain HTML; a table with ``sortable=True`` sorts on a click on its
header (a few lines of script in the page). Pages are written atomically
(:func:`vislog.io.atomic.write_bytes_atomic`): a temporary file, then a rename.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import plotly.graph_objects as go

from vislog.io.atomic import write_bytes_atomic

__all__ = ["esc", "figure_div", "page_html", "table_html", "write_page"]

#: Plotly's per-figure configuration: no logo, the image button saves a PNG of the view.
CONFIG: dict[str, Any] = {"displaylogo": False, "responsive": True}

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.2em 2em; color: #222; max-width: 1500px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
.tablewrap { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th { background: #f0f0f0; } td.text, th.text { text-align: left; }
table.sortable th { cursor: pointer; } .pass { color: #1a7f37; } .fail { color: #c62828; font-weight: bold; }
.note { color: #555; } .warning { color: #b35900; font-weight: bold; font-size: 1.1em; }
figure.thumb { display: inline-block; margin: 4px; font-size: 0.8em; vertical-align: top; }
figure.thumb figcaption { max-width: 320px; } .nothumb { width: 320px; padding: 2em 0; background: #eee; text-align: center; }
"""

#: Sorting of ``<table class="sortable">`` on a header click (numbers as numbers, blanks last).
_SORT_SCRIPT = """
document.querySelectorAll("table.sortable").forEach(function (t) {
  t.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var body = t.tBodies[0], rows = Array.from(body.rows);
      var asc = th.dataset.order !== "asc"; th.dataset.order = asc ? "asc" : "desc";
      function key(r) { var c = r.cells[col];
        if (c.dataset.v !== undefined) return parseFloat(c.dataset.v);
        var s = c.textContent.trim(); return (s === "" || s === "-") ? null : s; }
      rows.sort(function (a, b) { var x = key(a), y = key(b);
        if (x === null) return 1; if (y === null) return -1;
        var c = (typeof x === typeof y) ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === "number" ? -1 : 1);
        return asc ? c : -c; });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
"""


def esc(text: object) -> str:
    """``text`` escaped for HTML."""
    return html.escape(str(text), quote=True)


def fmt_value(v: Any) -> str:
    """A table cell: ``-`` for None/NaN, 4 significant digits for floats, ``str`` otherwise."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float | int) and not isinstance(v, bool):
        if isinstance(v, float) and not math.isfinite(v):
            return "-"
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    return str(v)


def figure_div(fig: go.Figure, div_id: str, *, attrs: dict[str, str] | None = None) -> str:
    """``fig`` as a ``<div>`` for a page that already holds plotly.js (``include_plotlyjs=False``).

    ``attrs`` are written as ``data-*`` attributes of a wrapping ``<div>`` (for tests and
    scripts, e.g. which subplot is the status timeline).
    """
    import plotly.io as pio

    inner = pio.to_html(
        fig, full_html=False, include_plotlyjs=False, div_id=div_id, config=CONFIG, validate=False
    )
    data = "".join(f' data-{esc(k)}="{esc(v)}"' for k, v in (attrs or {}).items())
    return f'<div class="vislog-figure"{data}>{inner}</div>'


def table_html(
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    sortable: bool = False,
    raw_html_columns: Sequence[int] = (),
    classes: Sequence[Sequence[str]] | None = None,
) -> str:
    """A ``<table>``: cells formatted by :func:`fmt_value` and escaped, except the columns in
    ``raw_html_columns`` (already HTML, e.g. links); ``classes[i][j]`` is cell ``(i, j)``'s
    CSS class (``pass``, ``fail``, ``text``); strings are left aligned."""
    cls = ' class="sortable"' if sortable else ""
    out = [f'<div class="tablewrap"><table{cls}><thead><tr>']
    out += [f"<th>{esc(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for i, row in enumerate(rows):
        out.append("<tr>")
        for j, v in enumerate(row):
            c = list(classes[i][j].split()) if classes is not None and classes[i][j] else []
            if isinstance(v, str) and "text" not in c:
                c.append("text")
            cell = v if j in raw_html_columns else esc(fmt_value(v))
            num = ""
            if isinstance(v, float | int) and not isinstance(v, bool):
                num = "" if isinstance(v, float) and not math.isfinite(v) else f' data-v="{v!r}"'
            ca = f' class="{" ".join(c)}"' if c else ""
            out.append(f"<td{ca}{num}>{cell}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def page_html(title: str, body: str) -> str:
    """The whole page: plotly.js inlined in the head, ``body`` (HTML) and the table script."""
    from plotly.offline import get_plotlyjs

    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{esc(title)}</title><style>{_STYLE}</style>"
        f'<script type="text/javascript">{get_plotlyjs()}</script></head>\n'
        f"<body><h1>{esc(title)}</h1>\n{body}\n<script>{_SORT_SCRIPT}</script></body></html>\n"
    )


def write_page(path: str | Path, title: str, body: str) -> int:
    """Write the page atomically to ``path``; returns its size in bytes."""
    data = page_html(title, body).encode("utf-8")
    write_bytes_atomic(path, data)
    return len(data)
