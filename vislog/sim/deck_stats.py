"""``summary.json`` additions of a ship-deck landing (:mod:`vislog.sim.deck_loop`).

The existing ``touchdown`` keys (``position_m``, ``vertical_speed_mps``, ``tilt_deg``,
``horizontal_error_m``) are already relative to the deck, because the whole
:class:`~vislog.sim.closed_loop.SimResult` of a deck landing is in the deck frame. The new keys
name that explicitly and add the deck's own motion at contact.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vislog.sim.closed_loop import SimResult, Touchdown
from vislog.sim.deck_loop import DeckRun

#: Window of the touchdown speed toward the deck, s (:func:`speed_before_contact`).
SPEED_WINDOW_S = 0.1
#: How ``summary.json`` computes ``touchdown.speed_toward_deck_mps`` (its ``..._method`` key).
SPEED_METHOD = (
    "mean over the last 0.1 s before contact: (z(t_c) - z(t_c - 0.1 s)) / 0.1 s of the c.g. "
    "along the deck normal (deck frame, truth); z(t_c - 0.1 s) interpolated linearly between "
    "the recorded truth rows (truth.csv); the instant of contact is "
    "speed_toward_deck_at_contact_mps"
)


def speed_before_contact(
    result: SimResult, td: Touchdown, window_s: float = SPEED_WINDOW_S
) -> float:
    """Mean speed toward the deck over ``[t_c − window_s, t_c]``, m/s (:data:`SPEED_METHOD`).

    ``z`` is the c.g.'s deck-frame z (down, along the deck normal) of the recorded truth rows
    (``result.t_ns``, ``result.p_w_b``) and, at ``t_c``, of the contact state.
    """
    t = result.t_ns * 1e-9
    z0 = float(np.interp(td.time_s - window_s, t, result.p_w_b[:, 2]))
    return (float(td.position_m[2]) - z0) / window_s


def add_deck_summary(summary: dict[str, Any], result: SimResult, run: DeckRun) -> None:
    """Add the deck keys to a :func:`~vislog.sim.flight_stats.flight_summary` dict in place.

    New keys: ``deck`` (sea state, ship, descent start, RMS motion of the model) and, with a
    touchdown, ``touchdown.position_on_pad_m`` (x, y of the c.g. in the deck frame, m),
    ``touchdown.speed_toward_deck_mps`` (mean over the last 0.1 s before contact, as
    ``touchdown.speed_toward_deck_method`` says; the instant of contact is
    ``touchdown.speed_toward_deck_at_contact_mps``), ``touchdown.tilt_relative_deck_deg`` and
    ``touchdown.deck`` (the deck's position / velocity in NED, body rate in the deck frame,
    heave rate, roll, pitch and tilt at contact).
    """
    cfg = result.scenario.deck
    assert cfg is not None
    summary["deck"] = {
        "sea_state": int(cfg.sea_state),
        "ship_speed_mps": float(cfg.ship_speed_mps),
        "ship_heading_deg": float(cfg.ship_heading_deg),
        "wave_heading_deg": float(cfg.wave_heading_deg),
        "pad_offset_m": [float(v) for v in cfg.pad_offset_m],
        "descent_start_s": run.descent_start_s,
        "frame": "truth, estimates and touchdown are relative to the deck; deck.csv is NED",
    }
    td = summary.get("touchdown")
    if td is None or result.touchdown is None:
        return
    t = result.touchdown
    td["position_on_pad_m"] = [float(t.position_m[0]), float(t.position_m[1])]
    td["speed_toward_deck_mps"] = speed_before_contact(result, t)
    td["speed_toward_deck_at_contact_mps"] = float(t.vertical_speed_mps)
    td["speed_toward_deck_method"] = SPEED_METHOD
    td["tilt_relative_deck_deg"] = float(t.tilt_deg)
    td["deck"] = run.contact
