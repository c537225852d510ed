"""Attitude gains designed for the actuator lags (``attitude_gains = "lag_aware"``).

Truth: the phase margin of the PD loop on a double integrator in closed form, and a direct
numpy frequency sweep of the same transfer function (its age averaged by quadrature, not by the
module's closed form); the flights are judged by the simulator's own touchdown verdict.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from vislog.errors import ConfigError
from vislog.sim import Scenario
from vislog.sim.attitude_design import attitude_design, roll_loop, roll_loop_margin
from vislog.sim.controller import ControllerGains
from vislog.sim.landing import fly_landing, with_deck_sea_state
from vislog.sim.observers import Observer, build_observer
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import scenario_from_mapping

LAGS = {"servo_tau_s": 0.033, "flapping_tau_s": 0.05}


def _swept(w: np.ndarray, wn: float, zeta: float, L: float, T: float, h: float) -> np.ndarray:
    """``G(jω)`` with the lags, by a 801-point midpoint quadrature over the estimate's age."""
    a = L + T * (np.arange(801) + 0.5) / 801
    s = 1j * w[:, None]
    e_p = np.mean(np.exp(-s * a) * (1.0 + s * a), axis=1)
    e_d = np.mean(np.exp(-s * a), axis=1)
    s1 = 1j * w
    lags = 1.0 / ((LAGS["servo_tau_s"] * s1 + 1.0) * (LAGS["flapping_tau_s"] * s1 + 1.0))
    return (wn**2 * e_p + 2 * zeta * wn * s1 * e_d) * np.exp(-s1 * h) * lags / s1**2


@pytest.mark.parametrize("zeta", [0.3, 0.8, 1.2])
def test_margin_without_lag_or_delay_is_the_closed_form(zeta: float) -> None:
    """|G| = 1 at w_c: w^4 = wn^4 + 4 zeta^2 wn^2 w^2; PM = atan(2 zeta w_c / wn)."""
    wn = 8.0
    wc_true = wn * math.sqrt(2 * zeta**2 + math.sqrt(4 * zeta**4 + 1))
    wc, pm = roll_loop_margin(wn_radps=wn, zeta=zeta)
    assert wc == pytest.approx(wc_true, rel=1e-9)
    assert pm == pytest.approx(math.degrees(math.atan(2 * zeta * wc_true / wn)), abs=1e-7)


def test_margin_matches_a_numerical_sweep_of_the_same_loop() -> None:
    """A linear sweep on 0.2-40 rad/s, then a fine sweep between the two samples around the
    gain crossover: the crossover and the phase there."""
    loop = {"zeta": 0.8, "delay_s": 0.02, "frame_s": 1 / 30, "hold_s": 0.005, **LAGS}
    for wn in (2.0, 4.0, 8.0):
        w = np.linspace(0.2, 40.0, 2001)
        G = _swept(w, wn, 0.8, 0.02, 1 / 30, 0.005)
        np.testing.assert_allclose(roll_loop(w, wn_radps=wn, **loop), G, rtol=1e-5)
        k = int(np.nonzero(np.abs(G) < 1.0)[0][0])
        fine = np.linspace(w[k - 1], w[k], 2001)
        Gf = _swept(fine, wn, 0.8, 0.02, 1 / 30, 0.005)
        i = int(np.argmin(np.abs(np.abs(Gf) - 1.0)))
        pm_sweep = (np.degrees(np.angle(Gf[i])) + 360.0) % 360.0 - 180.0
        wc, pm = roll_loop_margin(wn_radps=wn, **loop)
        assert wc == pytest.approx(fine[i], abs=1e-4)
        assert pm == pytest.approx(pm_sweep, abs=0.01)


def _vision(sc: Scenario) -> Observer:
    return build_observer("vision", sc, seed=sc.seed, flow_noise_pxps=sc.noise_px).observer


@pytest.mark.parametrize("latency_s", [0.0, 0.05, 0.1])
def test_lag_aware_keeps_the_asked_margin_with_the_largest_wn(latency_s: float) -> None:
    sc = Scenario(attitude_gains="lag_aware", camera_latency_s=latency_s, **LAGS)  # type: ignore[arg-type]
    d = attitude_design(sc, _vision(sc))
    assert d.delay_s == pytest.approx(latency_s) and d.frame_s == pytest.approx(1 / 30)
    loop = {"zeta": 0.8, "delay_s": d.delay_s, "frame_s": d.frame_s, "hold_s": 0.005, **LAGS}
    wn = d.wn_radps[0]
    assert wn < 8.0 and d.wn_radps == (wn, wn, 4.0)
    assert roll_loop_margin(wn_radps=wn, **loop)[1] >= sc.attitude_phase_margin_deg
    assert roll_loop_margin(wn_radps=wn + 0.01, **loop)[1] < sc.attitude_phase_margin_deg
    # The fixed gains with the same lags have (almost) no margin left.
    assert roll_loop_margin(wn_radps=8.0, **loop)[1] < 5.0


def test_fixed_is_todays_gains_and_the_imu_attitude_does_not_wait_for_the_camera() -> None:
    sc = Scenario(camera_latency_s=0.05, **LAGS)  # type: ignore[arg-type]
    d = attitude_design(sc, _vision(sc))
    assert d.mode == "fixed" and d.wn_radps == (8.0, 8.0, 4.0) and d.zeta == 0.8
    g, ref = (
        ControllerGains.from_bandwidths(
            HelicopterParams(), attitude_wn_radps=d.wn_radps, attitude_zeta=d.zeta
        ),
        ControllerGains.from_bandwidths(HelicopterParams()),
    )
    assert np.array_equal(g.k_R_Nm_per_rad, ref.k_R_Nm_per_rad)
    assert np.array_equal(g.k_Omega_Nms_per_rad, ref.k_Omega_Nms_per_rad)
    imu = build_observer("imu", sc, seed=0).observer
    lag = replace(sc, attitude_gains="lag_aware")
    di, dv = attitude_design(lag, imu), attitude_design(lag, _vision(lag))
    assert di.delay_s == 0.0 and di.frame_s == pytest.approx(1 / sc.imu_rate_hz)
    assert di.wn_radps[0] > dv.wn_radps[0]


def test_lags_and_50ms_latency_crash_the_fixed_gains_and_not_lag_aware() -> None:
    """The Fig. 4 landing, pure vision at 2 px, the X-Cell lags and 50 ms of latency: the fixed
    gains lose the roll loop in the approach, lag_aware lands by the touchdown verdict (about
    1.5 s of wall time: the fixed flight ends at its crash)."""
    sc = Scenario(camera_latency_s=0.05, **LAGS)  # type: ignore[arg-type]
    fixed, _ = fly_landing(sc, _vision(sc))
    assert not fixed.success and fixed.t_ns[-1] * 1e-9 < sc.approach_s
    lag = replace(sc, attitude_gains="lag_aware")
    held, _ = fly_landing(lag, _vision(lag))
    assert held.outcome == "touchdown" and held.success


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("attitude_gains", "adaptive"),
        ("attitude_wn_radps", 0.0),
        ("attitude_wn_yaw_radps", -1.0),
        ("attitude_zeta", "high"),
        ("attitude_phase_margin_deg", 90.0),
    ],
)
def test_bad_attitude_keys_name_the_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"key '{key}'"):
        scenario_from_mapping({key: value})


def test_an_unreachable_margin_is_one_error_line_exit_1(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text('attitude_gains = "lag_aware"\nattitude_phase_margin_deg = 80.0\n')
    res = subprocess.run(
        [sys.executable, "-m", "vislog", "simulate", str(toml), "-o", str(tmp_path / "o.mcap")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error:"), res.stderr
    assert "attitude_phase_margin_deg" in lines[0]


def test_the_deck_designs_for_its_ins_attitude_and_summary_json_says_the_gains(
    tmp_path: Path,
) -> None:
    """On a deck the controller's attitude is an INS's at each tick (no camera delay); the
    flown design is in summary.json, and the keys with it."""
    lag = Scenario(attitude_gains="lag_aware", camera_latency_s=0.05, **LAGS)  # type: ignore[arg-type]
    deck = with_deck_sea_state(lag, 4)
    d = attitude_design(deck, _vision(deck))
    assert (d.delay_s, d.frame_s) == (0.0, 0.0)
    assert d.wn_radps[0] > attitude_design(lag, _vision(lag)).wn_radps[0]
    toml = tmp_path / "s.toml"
    toml.write_text(
        "servo_tau_s = 0.033\nflapping_tau_s = 0.05\ncamera_latency_s = 0.05\nduration_s = 1.0\n"
        'attitude_gains = "lag_aware"\nattitude_phase_margin_deg = 20.0\n'
    )
    out = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, "-m", "vislog", "simulate", str(toml), "-o", f"{out}.mcap",
         "--csv-dir", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    sim = json.loads((out / "summary.json").read_text())["simulation"]
    assert sim["attitude_gains"] == "lag_aware" and sim["attitude_phase_margin_deg"] == 20.0
    att = sim["attitude_design"]
    assert att["asked_phase_margin_deg"] == 20.0 and att["roll_phase_margin_deg"] >= 20.0
    sc = replace(lag, attitude_phase_margin_deg=20.0, duration_s=1.0)
    want = attitude_design(sc, _vision(sc))
    assert att["wn_roll_pitch_radps"] == want.wn_radps[0] and att["model_delay_s"] == 0.05


def test_any_margin_below_the_no_lag_one_is_reached_even_behind_a_second_of_latency() -> None:
    """As omega_n -> 0 the margin tends to the no-lag closed form, so 65 deg (< 69.9 deg at
    zeta 0.8) is found behind 1 s of latency (far below the 5 % of the linear scan)."""
    sc = Scenario(attitude_gains="lag_aware", camera_latency_s=1.0, attitude_phase_margin_deg=65.0)
    d = attitude_design(sc, _vision(sc))
    assert d.wn_radps[0] < 0.05 * 8.0 and d.phase_margin_deg >= 65.0


@pytest.mark.parametrize("delay_s", [0.05, 0.3, 1.0])
def test_margin_behind_a_pure_delay_is_the_closed_form_unwrapped(delay_s: float) -> None:
    """No lag, a fixed age L (frame 0, hold 0): G = (wn^2 (1 + sL) + 2 zeta wn s) e^{-sL} / s^2.
    |G| = 1 where w^4 = c w^2 + wn^4, c = (wn^2 L + 2 zeta wn)^2, and the margin is
    atan(sqrt(c) w / wn^2) - w L (rad), below -180 deg for the longer delays: the phase is
    not wrapped back into a false margin."""
    wn, zeta = 8.0, 0.8
    c = (wn**2 * delay_s + 2 * zeta * wn) ** 2
    wc_true = math.sqrt((c + math.sqrt(c * c + 4 * wn**4)) / 2)
    pm_true = math.degrees(math.atan(math.sqrt(c) * wc_true / wn**2) - wc_true * delay_s)
    wc, pm = roll_loop_margin(wn_radps=wn, zeta=zeta, delay_s=delay_s)
    assert wc == pytest.approx(wc_true, rel=1e-9)
    assert pm == pytest.approx(pm_true, abs=1e-6)
    if delay_s >= 0.3:
        assert pm < -180.0
