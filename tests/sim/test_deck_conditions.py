"""The aircraft's flight conditions on the ship deck: the same plant, camera clock and IMU as on
the static pad (docs/simulation.md §8-9).

The oracle is the static-pad loop (:func:`vislog.sim.closed_loop.run_closed_loop`, whose servo,
rotor-lag, latency, exposure and IMU models have their own tests): the deck loop over a deck at
rest at the origin sees exactly the state the static loop sees, so with the static pad's gains
and no flare the two must fly the same landing, conditions and all.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.controller import ControllerGains
from vislog.sim.deck import DeckConfig, ShipDeck
from vislog.sim.deck_loop import DECK_FLARE_RATE_MPS, run_deck_loop
from vislog.sim.observers import build_observer
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario

P = HelicopterParams()
# A short landing (about 6 s), descending no faster than the deck's flare rate (no flare).
SHORT = Scenario(
    start_offset_m=(0.3, -0.2, -0.5), psi0_rad=0.1, approach_s=2.0, hover_until_s=3.0,
    descent_rate_mps=DECK_FLARE_RATE_MPS, duration_s=12.0, seed=3,
)  # fmt: skip
CONDITIONS = {
    "servo_tau_s": 0.033,
    "flapping_tau_s": 0.05,
    "rotor_thrust_tau_s": 0.02,
    "camera_latency_s": 0.05,
    "exposure_s": 0.01,
    "dropout_prob": 0.1,
    "imu_rate_hz": 200.0,
}


def _deck_at_rest() -> ShipDeck:
    """A deck that does not move: the closed form with every wave amplitude 0, a ship at rest,
    the pad at the ship origin (pose exactly the identity at the origin)."""
    cfg = DeckConfig(sea_state=4, ship_speed_mps=0.0, pad_offset_m=(0.0, 0.0, 0.0))
    deck = ShipDeck(cfg, seed=0)
    deck.amp = np.zeros_like(deck.amp)
    p, R, v, w = deck.state_at(1.234)
    assert not p.any() and not v.any() and not w.any() and np.array_equal(R, np.eye(3))
    return deck


def _fly(sc: Scenario, *, deck: bool) -> SimResult:
    obs = build_observer("imu", sc, seed=sc.seed, flow_noise_pxps=2.0).observer
    if not deck:
        return run_closed_loop(sc, obs, P)
    gains = ControllerGains.from_bandwidths(P)  # the static pad's, not the deck's
    return run_deck_loop(sc, obs, _deck_at_rest(), P, gains=gains)[0]


@pytest.fixture(scope="module")
def flights() -> dict[str, SimResult]:
    sc = replace(SHORT, **CONDITIONS)  # type: ignore[arg-type]
    return {
        "static": _fly(sc, deck=False),
        "deck": _fly(sc, deck=True),
        "deck_calm": _fly(SHORT, deck=True),
    }


def test_the_deck_at_rest_flies_the_conditions_as_the_static_pad(
    flights: dict[str, SimResult],
) -> None:
    """Servo, thrust and flapping lags, 50 ms of latency, exposure, dropped frames and the
    timed IMU: the deck loop over a deck at rest lands as the static loop does (the controller
    differs only by rounding: ``R̂_D`` is ``R R̂ᵀ`` filtered, the identity to 1e-16)."""
    static, deck = flights["static"], flights["deck"]
    assert static.touchdown is not None and deck.touchdown is not None
    assert deck.touchdown.time_s == pytest.approx(static.touchdown.time_s, abs=1e-6)
    np.testing.assert_allclose(deck.touchdown.position_m, static.touchdown.position_m, atol=1e-6)
    assert deck.touchdown.vertical_speed_mps == pytest.approx(
        static.touchdown.vertical_speed_mps, abs=1e-6
    )
    n = min(len(static.t_ns), len(deck.t_ns))
    np.testing.assert_array_equal(deck.t_ns[:n], static.t_ns[:n])
    np.testing.assert_allclose(deck.p_w_b[:n], static.p_w_b[:n], atol=1e-6)
    np.testing.assert_allclose(deck.omega_b[:n], static.omega_b[:n], atol=1e-5)
    np.testing.assert_allclose(deck.T_M_N, static.T_M_N, atol=1e-4)
    assert (deck.n_observations, deck.n_dropouts) == (static.n_observations, static.n_dropouts)
    assert deck.n_dropouts > 0
    # The estimate reaches the controller exposure/2 + latency after mid-exposure.
    age = deck.est_age_s[np.isfinite(deck.est_age_s)]
    assert age.min() >= 0.005 + 0.05 - 1e-9


def test_the_conditions_change_the_deck_landing(flights: dict[str, SimResult]) -> None:
    """Guard: the same deck flight without the conditions is measurably another flight, so the
    agreement above is not two loops both ignoring them."""
    calm, deck = flights["deck_calm"], flights["deck"]
    assert calm.touchdown is not None and deck.touchdown is not None
    n = min(len(calm.t_ns), len(deck.t_ns))
    assert np.abs(calm.p_w_b[:n] - deck.p_w_b[:n]).max() > 1e-3
    age = calm.est_age_s[np.isfinite(calm.est_age_s)]
    assert age.max() < 0.05
