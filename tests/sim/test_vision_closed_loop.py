"""Vision in the closed loop: the paper's Fig. 4 landing with the camera as the only sensor.

Each landing simulates about 23 s (1 kHz RK4, 100 Hz control, 30 Hz camera) and takes 2-4 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from vislog.sim.closed_loop import (
    SUCCESS_MAX_HORIZONTAL_M,
    SUCCESS_MAX_TILT_DEG,
    SUCCESS_MAX_VERTICAL_SPEED_MPS,
    SimResult,
    run_closed_loop,
)
from vislog.sim.ensemble import run_ensemble
from vislog.sim.scenario import Scenario
from vislog.sim.vision import build_observer, error_stats, estimate_errors, used_estimate_errors


def _land(kind: str, noise_px: float, seed: int) -> tuple[SimResult, object]:
    # Image-velocity noise: noise_px in px/s, the default of vislog simulate.
    scenario = Scenario(noise_px=noise_px, flow_noise_pxps=noise_px, seed=seed)
    setup = build_observer(kind, scenario, seed=seed)
    return run_closed_loop(scenario, setup.observer), setup


def _assert_landed(result: SimResult) -> None:
    td = result.touchdown
    assert result.outcome == "touchdown", result.outcome
    assert td is not None
    # The paper's success criteria, checked here against the recorded truth, independently of
    # the closed loop's own verdict.
    assert np.hypot(td.position_m[0], td.position_m[1]) <= SUCCESS_MAX_HORIZONTAL_M
    assert abs(td.vertical_speed_mps) <= SUCCESS_MAX_VERTICAL_SPEED_MPS
    assert td.tilt_deg <= SUCCESS_MAX_TILT_DEG
    assert td.success
    # It followed the approach: 2 m above the pad at the end of the hover (t = 18 s).
    i = int(np.searchsorted(result.t_ns, 18_000_000_000))
    np.testing.assert_allclose(result.p_w_b[i], [0.0, 0.0, -2.0], atol=0.15)


@pytest.mark.slow
@pytest.mark.parametrize("noise_px", [0.0, 1.0, 2.0])
def test_pure_vision_lands_at_each_noise_level(noise_px: float) -> None:
    result, setup = _land("vision", noise_px, seed=0)
    _assert_landed(result)
    vision = setup.vision  # type: ignore[attr-defined]
    assert result.n_dropouts == 0
    errs = estimate_errors(result, vision.outputs)
    assert errs["n"] == result.n_observations
    if noise_px == 0.0:
        # Only the tracker's 1e-4 px quantization is left.
        assert errs["position_rms_m"] < 1e-4
        assert errs["velocity_rms_mps"] < 1e-3
    else:
        # Centimetre-level on average; the error is dominated by the first seconds at 7 m. It
        # is linear in the pixel noise (small-noise regime); the seeded flights are
        # deterministic, so the bounds are 1.5 x the values measured now: position 0.0668 m
        # and 0.132 m RMS, attitude 0.844 and 1.70 deg RMS at 1 and 2 px. (The 2 px flight is
        # sample_data/landing.mcap, held to its Cramér-Rao bound in test_sample_data.py.)
        assert errs["position_rms_m"] < 0.099 * noise_px
        assert errs["attitude_rms_deg"] < 1.26 * noise_px


@pytest.fixture(scope="module")
def twenty_seeds() -> list[SimResult]:
    """The 2 px landing of seeds 0-19, flown as one lockstep ensemble: each flight equals its
    single run bit for bit (tests/sim/test_ensemble.py), at a fraction of the cost."""
    scenario = Scenario(noise_px=2.0, flow_noise_pxps=2.0)
    return [res for res, _ in run_ensemble(scenario, range(20))]


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_pure_vision_lands_at_2px_for_20_seeds(twenty_seeds: list[SimResult], seed: int) -> None:
    _assert_landed(twenty_seeds[seed])


def test_the_ensemble_s_flight_is_the_single_run(twenty_seeds: list[SimResult]) -> None:
    """The fixture's premise, on one seed here: the ensemble's flight is ``_land``'s."""
    alone, _ = _land("vision", 2.0, seed=3)
    np.testing.assert_array_equal(twenty_seeds[3].p_w_b, alone.p_w_b)
    a, b = twenty_seeds[3].touchdown, alone.touchdown
    assert a is not None and b is not None
    assert (a.time_s, a.vertical_speed_mps, a.tilt_deg) == (
        b.time_s,
        b.vertical_speed_mps,
        b.tilt_deg,
    )
    np.testing.assert_array_equal(a.position_m, b.position_m)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["imu", "kalman"])
def test_aided_and_filtered_observers_land_and_beat_pure_vision(
    twenty_seeds: list[SimResult], kind: str
) -> None:
    result, _ = _land(kind, 2.0, seed=3)
    _assert_landed(result)
    pure = twenty_seeds[3]
    e = used_estimate_errors(result)
    e_pure = used_estimate_errors(pure)
    assert e["position_rms_m"] < e_pure["position_rms_m"]
    assert e["velocity_rms_mps"] < e_pure["velocity_rms_mps"]


def test_error_stats_against_hand_computed_values() -> None:
    n = 4
    p_t = np.zeros((n, 3))
    v_t = np.zeros((n, 3))
    R_t = np.tile(np.eye(3), (n, 1, 1))
    w_t = np.zeros((n, 3))
    p = p_t + np.array([[3.0, 4.0, 0.0], [0, 0, 0], [0, 0, 0], [np.nan, 0, 0]])
    ang = np.deg2rad(2.0)
    Rz = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    R = R_t.copy()
    R[1] = Rz
    s = error_stats((p, v_t, R, w_t), (p_t, v_t, R_t, w_t))
    assert s["n"] == 3  # the NaN row is skipped
    assert s["position_rms_m"] == pytest.approx(5.0 / np.sqrt(3))
    assert s["position_max_m"] == pytest.approx(5.0)
    assert s["attitude_rms_deg"] == pytest.approx(2.0 / np.sqrt(3))
    assert s["velocity_rms_mps"] == 0.0


def test_the_h_alone_is_too_small_for_pure_vision_from_7_m() -> None:
    """Why the default pad has texture corners: with the 12 H corners only, the pose from 7 m
    is ambiguous (tilt vs. lateral offset) and the pure-vision loop crashes early."""
    from vislog.sim.pad import h_pattern_pad

    scenario = Scenario(noise_px=2.0, flow_noise_pxps=2.0, seed=0)
    setup = build_observer("vision", scenario, seed=0, pad=h_pattern_pad())
    result = run_closed_loop(scenario, setup.observer)
    assert result.touchdown is not None and not result.touchdown.success
    assert result.touchdown.time_s < 10.0  # long before the planned descent at 18 s
    # The same seed with the default pad lands (test_pure_vision_lands_at_each_noise_level).
