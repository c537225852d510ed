"""Ship-deck model and deck landings: closed-form kinematics, static deck, landings."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from vislog.errors import ConfigError
from vislog.geometry.so3 import hat
from vislog.sim import TruthObserver
from vislog.sim.deck import (
    SEA_STATE_HS_M,
    DeckConfig,
    ShipDeck,
    build_deck,
    pm_spectrum,
)
from vislog.sim.deck_loop import run_deck_loop
from vislog.sim.scenario import load_scenario, scenario_from_mapping

ROOT = Path(__file__).resolve().parents[2]
SHIP_DECK = ROOT / "scenarios" / "ship_deck.toml"


@pytest.mark.parametrize("sea_state", [2, 4, 6])
def test_deck_velocities_are_the_derivatives_of_the_poses(sea_state: int) -> None:
    deck = ShipDeck(DeckConfig(sea_state=sea_state, ship_heading_deg=30.0), seed=sea_state)
    t = np.linspace(0.0, 60.0, 241)
    h = 1e-5
    s, sp, sm = deck.sample(t), deck.sample(t + h), deck.sample(t - h)
    v_fd = (sp.p_n_d - sm.p_n_d) / (2 * h)
    np.testing.assert_allclose(s.v_n, v_fd, rtol=0, atol=1e-6)
    R_dot_fd = (sp.R_n_d - sm.R_n_d) / (2 * h)
    R_dot = np.einsum("nij,njk->nik", s.R_n_d, np.array([hat(w) for w in s.omega_d]))
    np.testing.assert_allclose(R_dot, R_dot_fd, rtol=0, atol=1e-7)
    # Rotations stay rotations; the ship makes good its speed along its heading on average.
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", s.R_n_d, s.R_n_d), np.broadcast_to(np.eye(3), s.R_n_d.shape),
        atol=1e-12,
    )  # fmt: skip
    for i in range(0, len(t), 20):  # the scalar fast path is the same closed form
        for a, b in zip(
            deck.state_at(float(t[i])), (s.p_n_d, s.R_n_d, s.v_n, s.omega_d), strict=True
        ):
            np.testing.assert_allclose(a, b[i], rtol=0, atol=1e-9)
    course = math.atan2(s.p_n_d[-1, 1] - s.p_n_d[0, 1], s.p_n_d[-1, 0] - s.p_n_d[0, 0])
    assert math.degrees(course) == pytest.approx(30.0, abs=1.0)


def test_pm_spectrum_has_the_variance_of_its_significant_height() -> None:
    w = np.linspace(0.05, 40.0, 400_001)
    for hs in SEA_STATE_HS_M[1:]:
        m0 = float(np.sum(pm_spectrum(w, hs)) * (w[1] - w[0]))
        assert m0 == pytest.approx(hs**2 / 16.0, rel=1e-3)


def test_deck_motion_is_seeded_and_grows_with_the_sea_state() -> None:
    a, b = ShipDeck(DeckConfig(sea_state=4), 3), ShipDeck(DeckConfig(sea_state=4), 3)
    t = np.linspace(0, 10, 11)
    np.testing.assert_array_equal(a.sample(t).p_n_d, b.sample(t).p_n_d)
    assert not np.array_equal(
        a.sample(t).p_n_d, ShipDeck(DeckConfig(sea_state=4), 4).sample(t).p_n_d
    )
    heave = [ShipDeck(DeckConfig(sea_state=s), 0).rms()["heave_m"] for s in range(1, 7)]
    assert all(x < y for x, y in itertools.pairwise(heave))
    assert build_deck(DeckConfig(sea_state=0), 0) is None and build_deck(None, 0) is None


def test_scenario_toml_deck_table_and_short_key() -> None:
    sc = load_scenario(SHIP_DECK)
    assert sc.deck is not None and sc.deck.sea_state == 4
    sc2 = scenario_from_mapping({"deck_sea_state": 3, "deck": {"ship_speed_mps": 4.0}})
    assert sc2.deck == DeckConfig(sea_state=3, ship_speed_mps=4.0)
    for bad, key in (
        ({"deck_sea_state": 7}, "deck.sea_state"),
        ({"deck": {"sea_stat": 1}}, "deck.sea_stat"),
        ({"deck": 4}, "deck"),
        ({"deck": {"pad_offset_m": [1, 2]}}, "deck.pad_offset_m"),
    ):
        with pytest.raises(ConfigError, match=key):
            scenario_from_mapping(bad, source="x.toml")


@pytest.mark.slow
def test_deck_run_records_consistent_deck_relative_truth() -> None:
    """The recorded truth is the body in the deck frame: its velocity is the derivative of its
    position, and composing it with the deck pose gives a smooth inertial path."""
    sc = replace(load_scenario(SHIP_DECK), duration_s=4.0, camera_hz=50.0)
    deck = ShipDeck(sc.deck, 1)  # type: ignore[arg-type]
    res, run = run_deck_loop(sc, TruthObserver(), deck)
    t = res.t_ns * 1e-9
    v_fd = np.gradient(res.p_w_b, t, axis=0, edge_order=2)
    np.testing.assert_allclose(res.v_w[2:-2], v_fd[2:-2], atol=2e-3)
    p_n = run.deck.p_n_d + np.einsum("nij,nj->ni", run.deck.R_n_d, res.p_w_b)
    assert np.all(np.linalg.norm(np.diff(p_n, axis=0), axis=1) < 0.2)  # 2.5 m/s at 50 Hz
    np.testing.assert_allclose(run.deck.t_s, t)
