"""Figure of a ship-deck landing for ``docs/figures/deck_landing.png``.

Usage (from the repository root)::

    vislog simulate scenarios/ship_deck.toml -o /tmp/deck.mcap --csv-dir /tmp/deck --seed 4
    python benchmarks/deck_figure.py /tmp/deck docs/figures/deck_landing.png

Reads ``deck.csv`` (deck pose in NED) and ``truth.csv`` (body in the deck frame) of the CSV
folder and draws: the pad's height and the helicopter's height above the mean sea surface over
time (NED ``-z``), the height of the c.g. above the deck, and the relative trajectory (top view
and side view in the deck frame).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from vislog.geometry.so3 import matrix_from_quat_wxyz
from vislog.io.tables import read_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv_dir", type=Path)
    parser.add_argument("png", type=Path)
    args = parser.parse_args()
    deck = read_table(args.csv_dir / "deck.csv")
    truth = read_table(args.csv_dir / "truth.csv")
    summary = json.loads((args.csv_dir / "summary.json").read_text())
    t = truth["t_s"]
    p_rel = np.column_stack([truth["x_m"], truth["y_m"], truth["z_m"]])
    p_d = np.column_stack([deck["x_m"], deck["y_m"], deck["z_m"]])
    R_d = matrix_from_quat_wxyz(np.column_stack([deck[k] for k in ("qw", "qx", "qy", "qz")]))
    p_n = p_d + np.einsum("nij,nj->ni", R_d, p_rel)

    fig = Figure(figsize=(11, 7), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax1 = fig.add_subplot(2, 2, (1, 2))
    ax1.plot(t, -p_d[:, 2], label="pad centre (deck heave at the pad)")
    ax1.plot(t, -p_n[:, 2], label="helicopter c.g.")
    ax1.plot(t, -p_rel[:, 2], "--", label="c.g. above the deck (deck frame)")
    t_desc = summary.get("deck", {}).get("descent_start_s")
    if t_desc is not None:
        ax1.axvline(t_desc, color="0.5", lw=0.8, label="quiescent period: descent starts")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("height [m] (NED -z)")
    ss = summary.get("deck", {}).get("sea_state")
    td = summary.get("touchdown") or {}
    ax1.set_title(
        f"Deck landing, sea state {ss}: touchdown {td.get('horizontal_error_m', float('nan')):.3f} m "
        f"from the centre, {td.get('speed_toward_deck_mps', float('nan')):.2f} m/s toward the "
        f"deck, {td.get('tilt_relative_deck_deg', float('nan')):.1f} deg to the deck"
    )
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(alpha=0.3)
    ax2 = fig.add_subplot(2, 2, 3)
    ax2.plot(p_rel[:, 1], p_rel[:, 0])
    ax2.plot([p_rel[-1, 1]], [p_rel[-1, 0]], "rx", label="contact")
    ax2.add_patch(Circle((0, 0), 0.25, fill=False, ls="--", color="0.4", label="0.25 m"))
    ax2.set_aspect("equal")
    ax2.set_xlabel("y deck (starboard) [m]")
    ax2.set_ylabel("x deck (forward) [m]")
    ax2.set_title("relative trajectory, top view")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    ax3 = fig.add_subplot(2, 2, 4)
    ax3.plot(p_rel[:, 0], -p_rel[:, 2])
    ax3.axhline(0.0, color="k", lw=1)
    ax3.set_xlabel("x deck (forward) [m]")
    ax3.set_ylabel("height above deck [m]")
    ax3.set_title("relative trajectory, side view")
    ax3.grid(alpha=0.3)
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=90)


if __name__ == "__main__":
    main()
