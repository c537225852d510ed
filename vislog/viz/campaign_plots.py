"""Plots of a campaign: success rate per condition with its Wilson 95 % interval, touchdowns.

matplotlib's object API only; files are written through :func:`vislog.viz.plots.save_figure`
(atomic, deterministic).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from vislog.viz.plots import save_figure


def success_rate_figure(summaries: list[dict[str, Any]]) -> Figure:
    """Success rate (points) and Wilson 95 % interval (bars) of each condition.

    ``summaries`` rows hold ``condition`` (label), ``success_rate``, ``ci_low``, ``ci_high``,
    ``runs``.
    """
    n = len(summaries)
    fig = Figure(figsize=(max(5.0, 1.7 * n + 1.5), 4.0), layout="constrained")
    ax = fig.add_subplot()
    xs = list(range(n))
    rate = [s["success_rate"] for s in summaries]
    lo = [max(0.0, r - s["ci_low"]) for r, s in zip(rate, summaries, strict=True)]
    hi = [max(0.0, s["ci_high"] - r) for r, s in zip(rate, summaries, strict=True)]
    ax.errorbar(xs, rate, yerr=[lo, hi], fmt="o", capsize=5, color="C0", label="success rate")
    for x, s in zip(xs, summaries, strict=True):
        ax.annotate(f"{s['successes']}/{s['runs']}", (x, s["ci_high"]), textcoords="offset points",
                    xytext=(0, 4), ha="center", fontsize=8)  # fmt: skip
    labels = [s["condition"].replace(", ", "\n") for s in summaries]
    if n > 6:
        ax.set_xticks(xs, labels, rotation=60, ha="right", fontsize=7)
    else:
        ax.set_xticks(xs, labels, fontsize=8)
    ax.set_ylim(-0.05, 1.12)
    ax.set_xlim(-0.6, n - 0.4)
    ax.set_ylabel("success rate (Wilson 95 % interval)")
    ax.set_xlabel("condition")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title("Landing success per condition")
    return fig


def touchdown_figure(
    rows: list[dict[str, Any]], labels: dict[int, str], success_radius_m: float, pad_half_m: float,
    radii_m: dict[int, float] | None = None,
) -> Figure:  # fmt: skip
    """Touchdown points ``(position_x_m, position_y_m)`` on the pad (pad frame, m), per condition.

    ``rows`` carry ``condition`` (index), ``success`` and the touchdown position (NaN: none);
    filled markers succeeded, crosses failed. The circles are the success radii (``radii_m``
    per condition where they differ, e.g. a moving deck's 0.25 m beside the static pad's 0.2 m;
    else ``success_radius_m``), the square the textured pad.
    """
    fig = Figure(figsize=(8.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    radius = {c: (radii_m or {}).get(c, success_radius_m) for c in labels}
    radii = sorted(set(radius.values()) or {success_radius_m})
    for k, r in enumerate(radii):
        which = ", ".join(labels[c] for c in labels if radius[c] == r)
        ax.add_patch(Circle((0.0, 0.0), r, fill=False, color="k", ls=("--", ":", "-.")[k % 3],
                            label=f"success radius {r:g} m" + (f" ({which})" if len(radii) > 1 else "")))  # fmt: skip
    extent = max(radii) * 1.5
    for i, (cond, label) in enumerate(labels.items()):
        pts = [r for r in rows if r["condition"] == cond and math.isfinite(r["position_x_m"])]
        for ok, marker in ((True, "o"), (False, "x")):
            sel = [r for r in pts if bool(r["success"]) is ok]
            if not sel:
                continue
            xs = [r["position_x_m"] for r in sel]
            ys = [r["position_y_m"] for r in sel]
            extent = max(extent, *(abs(v) * 1.1 for v in xs + ys))
            ax.scatter(xs, ys, marker=marker, color=f"C{i % 10}", s=25,
                       label=label if ok or not any(r["success"] for r in pts) else None)  # fmt: skip
    extent = min(extent, pad_half_m * 1.2)
    if extent >= pad_half_m:
        ax.add_patch(Rectangle((-pad_half_m, -pad_half_m), 2 * pad_half_m, 2 * pad_half_m,
                               fill=False, color="0.6", lw=1, label="textured pad"))  # fmt: skip
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("touchdown x (pad frame), m")
    ax.set_ylabel("touchdown y (pad frame), m")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_title("Touchdown points (o landed, x failed)")
    return fig


def write_campaign_plots(
    out_dir: Path,
    summaries: list[dict[str, Any]],
    rows: list[dict[str, Any]],
    *,
    success_radius_m: float,
    pad_half_m: float,
    radii_m: dict[int, float] | None = None,
) -> list[Path]:
    """Write ``success_rate.png`` and ``touchdowns.png`` into ``out_dir``; return their paths.

    ``radii_m``: the success radius per condition index where it is not ``success_radius_m``.
    """
    labels = {i: s["condition"] for i, s in enumerate(summaries)}
    paths = [out_dir / "success_rate.png", out_dir / "touchdowns.png"]
    save_figure(success_rate_figure(summaries), paths[0])
    save_figure(touchdown_figure(rows, labels, success_radius_m, pad_half_m, radii_m), paths[1])
    return paths
