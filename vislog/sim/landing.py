"""One landing, static pad or ship deck: the dispatch shared by ``vislog simulate`` and campaigns.

``vislog simulate`` and ``vislog campaign`` fly every flight through :func:`fly_landing` and
summarise it with :func:`landing_summary`, so a campaign row and ``vislog simulate --seed K``
(``summary.json``) with the same settings are the same numbers, deck or no deck:

- :func:`with_deck_sea_state` applies ``--deck-sea-state N`` (``deck_sea_state`` in a scenario
  or a campaign's ``--set``) to a scenario;
- :func:`fly_landing` flies the static-pad closed loop
  (:func:`vislog.sim.closed_loop.run_closed_loop`) when the scenario has no moving deck (no
  ``[deck]`` or sea state 0) and the ship-deck loop (:func:`vislog.sim.deck_loop.run_deck_loop`)
  otherwise;
- :func:`landing_summary` is :func:`vislog.sim.flight_stats.flight_summary` plus, for a deck
  landing, the deck keys of :func:`vislog.sim.deck_stats.add_deck_summary`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from vislog.errors import ConfigError
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.deck import MAX_SEA_STATE, DeckConfig, ShipDeck, build_deck
from vislog.sim.deck_loop import DeckRun, run_deck_loop
from vislog.sim.deck_stats import add_deck_summary
from vislog.sim.flight_stats import flight_summary
from vislog.sim.observers import Observer, VisionSetup
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario, air_key_set

__all__ = ["fly_landing", "landing_deck", "landing_summary", "with_deck_sea_state"]


def with_deck_sea_state(scenario: Scenario, sea_state: int | None) -> Scenario:
    """``scenario`` with its deck at WMO sea state ``sea_state`` (``None``: unchanged).

    Parameters
    ----------
    scenario : Scenario
        The flight; its ``[deck]`` table (ship speed, heading, pad offset...) is kept, or the
        :class:`~vislog.sim.deck.DeckConfig` defaults are used without one.
    sea_state : int or None
        0 (the static pad) to :data:`~vislog.sim.deck.MAX_SEA_STATE`.

    Raises
    ------
    ValueError
        For a sea state outside ``0..MAX_SEA_STATE``.
    """
    if sea_state is None:
        return scenario
    if not 0 <= sea_state <= MAX_SEA_STATE:
        raise ValueError(f"must be 0..{MAX_SEA_STATE}, got {sea_state}")
    deck = dataclasses.replace(scenario.deck or DeckConfig(), sea_state=sea_state)
    return dataclasses.replace(scenario, deck=deck)


def landing_deck(scenario: Scenario) -> ShipDeck | None:
    """The moving deck of ``scenario`` (seeded by its seed), ``None`` for the static pad."""
    return build_deck(scenario.deck, scenario.seed)


def fly_landing(
    scenario: Scenario,
    observer: Observer,
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
    *,
    progress: Callable[[float], None] | None = None,
) -> tuple[SimResult, DeckRun | None]:
    """Fly ``scenario`` with ``observer``: the static-pad loop, or the deck loop on a moving deck.

    Returns
    -------
    result : SimResult
        The flight; on a deck every array is relative to the deck frame (body in the pad frame,
        NED axes of the deck, m, m/s, rad).
    deck_run : DeckRun or None
        The deck's samples, the descent start and the deck motion at contact; ``None`` on the
        static pad.

    Raises
    ------
    ConfigError
        For an air key (wind, turbulence, gusts, ground effect) on a moving deck (static pad
        only; the aircraft's keys, servos, rotor lag, camera timing and IMU, fly on both), and
        for ``kalman_attitude = "model"`` on a moving deck.
    """
    deck = landing_deck(scenario)
    key = None if deck is None else air_key_set(scenario)
    if key is not None:
        raise ConfigError(
            f"scenario: key '{key}': the air (wind, turbulence, gusts, ground effect; "
            "docs/simulation.md section 9) is modelled over the static pad only: the air over a "
            "ship's deck is its airwake, which free-air Dryden turbulence does not describe, and "
            "ground effect over a heaving, tilting deck is not that over a pad at rest (the "
            "aircraft's own keys, servos, rotor lag, camera timing and IMU, do fly on the deck); "
            "set deck_sea_state = 0 or remove the key"
        )
    if deck is not None and scenario.kalman_attitude == "model":
        raise ConfigError(
            "scenario: key 'kalman_attitude': 'model' (the kalman observer's attitude filter on "
            "the commanded moments, docs/simulation.md section 9) is for the static pad: over a "
            "ship's deck the controller flies an INS attitude and the camera's attitude is "
            "relative to the moving deck, which the commanded moments do not drive; set "
            'kalman_attitude = "vision" or deck_sea_state = 0'
        )
    if deck is None:
        return run_closed_loop(scenario, observer, params, progress=progress), None
    return run_deck_loop(scenario, observer, deck, params, progress=progress)


def landing_summary(
    result: SimResult, setup: VisionSetup, *, kind: str, seed: int, deck_run: DeckRun | None
) -> dict[str, Any]:
    """``summary.json`` of a landing: the flight summary plus, on a deck, the deck keys."""
    summary = flight_summary(result, setup, kind=kind, seed=seed)
    if deck_run is not None:
        add_deck_summary(summary, result, deck_run)
    return summary
