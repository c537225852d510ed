"""Flight conditions in the closed loop: camera timing, relative wind, ground effect, servos, gusts,
and their scenario keys (bad values: one line naming the key, exit 1)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import typer
from _cli import CliRunner, app_with, run_command

from vislog.cli.simulate import register
from vislog.sim.air import ground_effect_ratio
from vislog.sim.closed_loop import run_closed_loop
from vislog.sim.dynamics import _pack, _saturate4, _wrench, hover_state
from vislog.sim.observer import StateEstimate, TruthObserver
from vislog.sim.params import HelicopterParams
from vislog.sim.plant import Plant
from vislog.sim.scenario import Scenario
from vislog.sim.state import RigidBodyState

P = HelicopterParams()
SHORT = Scenario(
    start_offset_m=(1.0, 0.5, -1.0), psi0_rad=0.2, approach_s=4.0, hover_until_s=5.0,
    duration_s=15.0,
)  # fmt: skip


class _Recording(TruthObserver):
    """The true state at 30 Hz, remembering when it was called."""

    def __init__(self) -> None:
        super().__init__(30.0)
        self.calls: list[int] = []

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate:
        self.calls.append(t_ns)
        return super().observe(t_ns, truth)


def test_latency_and_exposure_delay_the_estimate_by_their_definition() -> None:
    """Frame k is exposed from k/30 s for 10 ms: it is taken at mid-exposure (k/30 + 5 ms) and
    reaches the controller at the first control tick at least 5 + 80 ms later, so the age of
    the estimate in use is between 85 ms and 85 ms + one frame + one control period."""
    obs = _Recording()
    sc = replace(SHORT, camera_latency_s=0.08, exposure_s=0.01, duration_s=4.0)
    res = run_closed_loop(sc, obs)
    expected = [round((k / 30.0 + 0.005) * 1e3) * 1_000_000 for k in range(len(obs.calls))]
    assert obs.calls == expected
    age = res.est_age_s[np.isfinite(res.est_age_s)]
    assert age.size > 100
    assert age.min() >= 0.085 - 1e-9
    assert age.max() <= 0.085 + 1 / 30 + 0.01 + 1e-9
    # Without latency and exposure the age never exceeds a frame (today's loop).
    base = run_closed_loop(replace(sc, camera_latency_s=0.0, exposure_s=0.0), TruthObserver(30.0))
    assert np.nanmax(base.est_age_s) <= 1 / 30 + 0.01 + 1e-9


def _plant(**kw: object) -> tuple[Plant, list[float], tuple[float, float, float, float]]:
    sc = replace(SHORT, **kw)  # type: ignore[arg-type]
    state, u = hover_state(np.array([0.0, 0.0, -3.0]), 0.0, P)
    k = _pack(P)
    return Plant(sc, P, k, u.as_tuple()), state.to_vector(), u.as_tuple()


def test_mean_wind_is_fuselage_drag_of_the_relative_wind() -> None:
    """At rest in a 6 m/s wind from the north the air moves south: the body feels
    ``-1/2 rho S v_rel |v_rel|`` with ``v_rel_w = (6, 0, 0)``, rotated into the body."""
    plant, x, u = _plant(wind_speed_mps=6.0, wind_from_deg=0.0)
    calm = _wrench(*_saturate4(*u, plant.k), plant.k)
    w = plant.wrench(x, u, 0)
    R = np.array(x[6:15]).reshape(3, 3)
    v_rel_b = R.T @ np.array([6.0, 0.0, 0.0])
    drag = -0.5 * P.air_density_kgpm3 * np.array(P.fuselage_area_m2) * v_rel_b * 6.0
    np.testing.assert_allclose(np.subtract(w[:3], calm[:3]), drag, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(w[3:], calm[3:], atol=1e-12)  # drag acts at the c.g.
    # The same body moving north at 6 m/s in still air feels the same relative wind.
    _, x2, _ = _plant()
    x2[3] = 6.0
    plant2, _, _ = _plant(gust_mps=1e-9, gust_start_s=1e9)  # air on, but calm
    np.testing.assert_allclose(plant2.wrench(x2, u, 0)[:3], w[:3], rtol=1e-9)


def test_ground_effect_scales_the_thrust_by_the_cheeseman_bennett_ratio() -> None:
    plant, x, u = _plant(ground_effect=True)
    for height_m in (0.6, 1.0, 3.0):
        x[2] = -height_m
        R = np.array(x[6:15]).reshape(3, 3)
        z_hub = height_m - R[2] @ np.array([-P.l_M_m, P.y_M_m, -P.h_M_m])
        ratio = ground_effect_ratio(z_hub, P.rotor_radius_m)
        expect = 1.0 / (1.0 - (P.rotor_radius_m / (4.0 * max(z_hub, 0.5 * P.rotor_radius_m))) ** 2)
        assert ratio == pytest.approx(expect, rel=1e-12)
        fz = plant.wrench(x, u, 0)[2]
        TM, TT, a, b = _saturate4(*u, plant.k)
        assert fz == pytest.approx(_wrench(ratio * TM, TT, a, b, plant.k)[2], rel=1e-12)
    # Near the pad the extra thrust slows the touchdown (the controller does not model it).
    calm = run_closed_loop(SHORT, TruthObserver())
    ige = run_closed_loop(replace(SHORT, ground_effect=True), TruthObserver())
    assert calm.touchdown is not None and ige.touchdown is not None
    assert ige.touchdown.vertical_speed_mps < calm.touchdown.vertical_speed_mps


def test_lands_with_servo_and_rotor_lag_and_a_gust_crash_is_a_crash_with_its_reason() -> None:
    lag = {"servo_tau_s": 0.03, "flapping_tau_s": 0.05, "rotor_thrust_tau_s": 0.03}
    res = run_closed_loop(replace(SHORT, **lag), TruthObserver())  # type: ignore[arg-type]
    assert res.success, res.touchdown
    # A 9 m/s gust from the east in the last metre of the descent pushes the touchdown off the pad.
    td = res.touchdown
    assert td is not None
    gusty = replace(
        SHORT, **lag, gust_mps=9.0, wind_from_deg=90.0, gust_length_m=4.0,
        gust_start_s=td.time_s - 2.0,
    )  # type: ignore[arg-type]  # fmt: skip
    hit = run_closed_loop(gusty, TruthObserver())
    assert hit.outcome == "touchdown" and hit.touchdown is not None
    assert not hit.success and "horizontal error" in hit.touchdown.reason
    # ... and it blew west (the air moves from the east), where the pad is not.
    assert hit.touchdown.position_m[1] < -0.2


def test_turbulence_is_seeded_and_changes_the_flight() -> None:
    sc = replace(SHORT, turbulence="moderate", wind_speed_mps=3.0, duration_s=6.0)
    a = run_closed_loop(sc, TruthObserver())
    b = run_closed_loop(sc, TruthObserver())
    c = run_closed_loop(replace(sc, seed=1), TruthObserver())
    np.testing.assert_array_equal(a.p_w_b, b.p_w_b)
    assert not np.array_equal(a.p_w_b, c.p_w_b)
    calm = run_closed_loop(replace(sc, turbulence="none"), TruthObserver())
    assert np.abs(a.omega_b - calm.omega_b).max() > 1e-3


def _simulate(*args: object) -> tuple[int, str]:
    return run_command(register, "simulate", *args)


@pytest.mark.parametrize(
    ("line", "key"),
    [
        ("camera_latency_s = -0.05", "camera_latency_s"),
        ('turbulence = "stormy"', "turbulence"),
        ("wind_speed_mps = 15.0", "wind_speed_mps"),
        ("wind_speed_mps = 8.0\ngust_mps = 6.0", "gust_mps"),
        ("exposure_s = 0.05", "exposure_s"),
        ('ground_effect = "yes"', "ground_effect"),
    ],
)
def test_bad_condition_is_one_line_naming_the_key_exit_1(
    tmp_path: Path, line: str, key: str
) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text(line + "\n")
    rc, err = _simulate(toml, "-o", tmp_path / "x.mcap")
    assert rc == 1
    assert err.startswith("vislog: error:") and err.count("\n") == 1
    assert f"key '{key}'" in err and "Traceback" not in err
    assert not (tmp_path / "x.mcap").exists()


def test_conditions_are_recorded_in_summary_json(tmp_path: Path) -> None:
    import json

    toml = tmp_path / "s.toml"
    toml.write_text(
        'wind_speed_mps = 3.0\nwind_from_deg = 270.0\nturbulence = "light"\nservo_tau_s = 0.03\n'
    )
    rc, err = _simulate(
        toml, "-o", tmp_path / "x.mcap", "--csv-dir", tmp_path / "c", "--duration", 0.5
    )
    assert rc == 0, err
    sim = json.loads((tmp_path / "c" / "summary.json").read_text())["simulation"]
    assert sim["wind_speed_mps"] == 3.0 and sim["wind_from_deg"] == 270.0
    assert sim["turbulence"] == "light" and sim["servo_tau_s"] == 0.03
    assert sim["camera_latency_s"] == 0.0 and sim["ground_effect"] is False
    assert math.isfinite(sim["gust_length_m"])


def test_with_latency_the_imu_attitude_is_fresh_and_the_position_is_late() -> None:
    """The ``imu`` observer's attitude and rates do not wait for the camera: with 200 ms of
    latency the attitude the controller uses is as close to the truth as without latency
    (a fresh IMU sample at every tick), while its position is 200 ms old (the frame's)."""
    from vislog.geometry.so3 import log_so3
    from vislog.sim.observers import build_observer

    def att_err(latency_s: float) -> tuple[float, np.ndarray]:
        sc = replace(SHORT, camera_latency_s=latency_s, duration_s=6.0)
        obs = build_observer("imu", sc, seed=sc.seed, flow_noise_pxps=2.0).observer
        res = run_closed_loop(sc, obs)
        ok = np.isfinite(res.est_age_s)
        dR = np.swapaxes(res.R_w_b[ok], 1, 2) @ res.est_R_w_b[ok]
        return float(np.median(np.linalg.norm(log_so3(dR), axis=1))), res.est_age_s[ok]

    fresh, age0 = att_err(0.0)
    late, age = att_err(0.2)
    assert age.min() >= 0.2 - 1e-9 and age0.max() <= 1 / 30 + 0.01 + 1e-9
    assert late <= 1.5 * fresh


@pytest.mark.parametrize(
    "line",
    [
        "wind_speed_mps = 3.0",
        'turbulence = "light"',
        "gust_mps = 2.0",
        "ground_effect = true",
        "servo_tau_s = 0.033\nwind_from_deg = 90.0",
    ],
)
def test_air_keys_on_a_ship_deck_are_refused_naming_the_key(tmp_path: Path, line: str) -> None:
    """Over a deck the air is the ship's airwake (docs/simulation.md §9): each air key is one
    line naming it (the aircraft's keys beside it are not named), exit 1, nothing written."""
    toml = tmp_path / "deck.toml"
    toml.write_text(line + "\n")
    rc, err = _simulate(toml, "-o", tmp_path / "x.mcap", "--deck-sea-state", 4)
    assert rc == 1
    assert err.startswith("vislog: error:") and err.count("\n") == 1
    key = line.splitlines()[-1].split()[0]
    assert f"key '{key}'" in err and "static pad" in err and "airwake" in err
    assert "servo_tau_s" not in err
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("camera_latency_s=0|-0.05", "camera_latency_s"),
        ("turbulence=none|stormy", "turbulence"),
        ("wind_speed_mps=3|15", "wind_speed_mps"),
        ("imu_rate_hz=0", "imu_rate_hz"),
        ("imu_attitude=filter|magic", "imu_attitude"),
        ("kalman_attitude=model|magic", "kalman_attitude"),
        ("kalman_position=constant_velocity|model", "kalman_position"),
        ("ahrs_tilt_kp_per_s=0.1|-1", "ahrs_tilt_kp_per_s"),
    ],
)
def test_campaign_bad_condition_is_one_line_naming_the_key_exit_1(
    tmp_path: Path, setting: str, key: str
) -> None:
    """``vislog campaign --set`` with a bad flight-condition value: one line naming the key,
    exit 1, before any run is flown (no runs.csv)."""
    from vislog.cli.campaign import register as register_campaign

    app: typer.Typer = app_with(register_campaign)
    out = tmp_path / "camp"
    res = CliRunner().invoke(
        app, ["campaign", "-o", str(out), "--seeds", "0", "--set", setting, "--workers", "1"]
    )
    assert res.exit_code == 1, res.stderr
    assert res.stderr.startswith("vislog: error:") and res.stderr.count("\n") == 1
    assert f"key '{key}'" in res.stderr and "Traceback" not in res.stderr
    assert not (out / "runs.csv").exists()
