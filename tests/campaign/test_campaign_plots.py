"""The campaign's touchdown figure draws each condition's own success radius."""

from __future__ import annotations

import math

from matplotlib.patches import Circle

from vislog.viz.campaign_plots import touchdown_figure


def _circles(fig):  # type: ignore[no-untyped-def]
    ax = fig.axes[0]
    return sorted(
        ((p.radius, p.get_label()) for p in ax.patches if isinstance(p, Circle)),
        key=lambda c: c[0],
    )


def test_static_and_deck_conditions_get_their_radii() -> None:
    rows = [
        {"condition": 0, "success": True, "position_x_m": 0.05, "position_y_m": 0.0},
        {"condition": 1, "success": False, "position_x_m": 0.22, "position_y_m": 0.0},
        {"condition": 1, "success": True, "position_x_m": math.nan, "position_y_m": math.nan},
    ]
    labels = {0: "deck_sea_state=0", 1: "deck_sea_state=4"}
    circles = _circles(touchdown_figure(rows, labels, 0.2, 0.35, radii_m={1: 0.25}))
    assert [r for r, _ in circles] == [0.2, 0.25]
    assert "deck_sea_state=0" in circles[0][1] and "deck_sea_state=4" in circles[1][1]


def test_one_radius_when_all_conditions_share_it() -> None:
    rows = [{"condition": 0, "success": True, "position_x_m": 0.0, "position_y_m": 0.01}]
    circles = _circles(touchdown_figure(rows, {0: "noise_px=1"}, 0.2, 0.35))
    assert circles == [(0.2, "success radius 0.2 m")]
