"""The timed IMU of the ``imu`` observer: its gyro noise against the closed forms (Allan
deviation, bias random-walk variance), its sample-and-hold timing, and its scenario keys."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _cli import run_command

from vislog.cli.simulate import register
from vislog.sim.closed_loop import run_closed_loop
from vislog.sim.observers import build_observer
from vislog.sim.observers.imu import ImuConfig, SimulatedImu
from vislog.sim.scenario import ACCEL_NOISE_MPS2_RTHZ, GYRO_NOISE_RAD_S_RTHZ, Scenario
from vislog.sim.state import RigidBodyState

#: A body at rest: the gyro reads its own errors.
REST = RigidBodyState(
    p_w_b=np.array([0.0, 0.0, -2.0]), v_w=np.zeros(3), R_w_b=np.eye(3), omega_b=np.zeros(3)
)


def _allan_variance(rate: np.ndarray, fs: float, m: int) -> float:
    """Overlapping Allan variance of a rate series (samples at ``fs`` Hz) at ``tau = m / fs``
    (IEEE Std 952-1997, from the integrated angle: ``sum(theta[k+2m] - 2 theta[k+m] +
    theta[k])^2 / (2 tau^2 (n - 2m))``)."""
    theta = np.concatenate([[0.0], np.cumsum(rate)]) / fs
    tau = m / fs
    d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
    return float(np.mean(d**2) / (2.0 * tau**2))


def test_gyro_allan_deviation_matches_white_noise_plus_bias_random_walk() -> None:
    """A timed gyro sampled once per period: its Allan variance is ``N^2 / tau + K^2 tau / 3``
    (angle random walk plus rate random walk) at taus on both sides of the crossover
    (``sqrt(3) N / K`` = 3.5 s here). 3 axes x 400 s at 100 Hz; the estimator's relative
    scatter at the longest tau (80 independent clusters per axis) is about 5 %, so 15 % is
    three of it."""
    N, K, fs = 0.01, 0.005, 100.0
    cfg = ImuConfig(
        attitude_noise_rad=0.0, gyro_noise_radps=N * np.sqrt(fs), rate_hz=fs,
        gyro_bias_rw_radps2_rthz=K,
    )  # fmt: skip
    imu = SimulatedImu(cfg, np.random.default_rng(7))
    n = 40_000
    w = np.array([imu.measure(REST, round(i * 1e9 / fs))[1] for i in range(n)])
    for tau in (0.05, 0.5, 5.0):
        m = round(tau * fs)
        avar = np.mean([_allan_variance(w[:, a], fs, m) for a in range(3)])
        expect = N**2 / tau + K**2 * tau / 3.0
        assert avar == pytest.approx(expect, rel=0.15), tau


def test_gyro_bias_variance_grows_as_k2_t_and_white_noise_is_n_sqrt_rate() -> None:
    """The bias's increments over disjoint 1 s intervals (a gyro without white noise read once
    a second, the 199 samples in between skipped: their steps in one draw) have variance
    ``K^2 * 1 s`` per axis: 3 axes x 9,000 intervals, estimator scatter sqrt(2 / 27000) =
    0.9 %, limit 5 %. One sample's white noise has std ``N sqrt(rate)`` (4,000 samples x 3
    axes: scatter 0.6 %, limit 4 %)."""
    K, fs = 0.02, 200.0
    cfg = ImuConfig(attitude_noise_rad=0.0, gyro_noise_radps=0.0, rate_hz=fs,
                    gyro_bias_rw_radps2_rthz=K)  # fmt: skip
    imu = SimulatedImu(cfg, np.random.default_rng(3))
    b = np.array([imu.measure(REST, i * 1_000_000_000)[1] for i in range(9001)])
    assert np.var(np.diff(b, axis=0)) == pytest.approx(K**2 * 1.0, rel=0.05)
    Nd = GYRO_NOISE_RAD_S_RTHZ
    white = SimulatedImu(
        ImuConfig.from_densities(fs, Nd, 0.0, attitude_noise_rad=0.0), np.random.default_rng(0)
    )
    w = np.array([white.measure(REST, round(i * 1e9 / fs))[1] for i in range(4000)])
    assert np.var(w) == pytest.approx(Nd**2 * fs, rel=0.04)


def test_accelerometer_bias_variance_grows_as_k2_t_and_white_noise_is_n_sqrt_rate() -> None:
    """The accelerometer's errors at rest (attitude exact): the measured acceleration in ``w``
    is ``b_a + n_a``; its bias increments over 1 s have variance ``K^2 * 1 s`` and one
    sample's white noise std ``N sqrt(rate)`` (scatter and limits as for the gyro)."""
    K, fs = 0.05, 200.0
    cfg = ImuConfig(attitude_noise_rad=0.0, gyro_noise_radps=0.0, rate_hz=fs,
                    accel_bias_rw_mps3_rthz=K)  # fmt: skip
    imu = SimulatedImu(cfg, np.random.default_rng(4))
    for i in range(9001):
        imu.measure(REST, i * 1_000_000_000)
    b = np.array(imu.history_a_w)
    assert np.var(np.diff(b, axis=0)) == pytest.approx(K**2 * 1.0, rel=0.05)
    Nd = ACCEL_NOISE_MPS2_RTHZ
    white = SimulatedImu(
        ImuConfig.from_densities(fs, 0.0, 0.0, accel_noise_mps2_rthz=Nd, attitude_noise_rad=0.0),
        np.random.default_rng(0),
    )
    for i in range(4000):
        white.measure(REST, round(i * 1e9 / fs))
    assert np.var(np.array(white.history_a_w)) == pytest.approx(Nd**2 * fs, rel=0.04)


def test_dead_reckoning_is_exact_for_a_constant_acceleration() -> None:
    """A body under a constant acceleration ``a`` (v = v0 + a t), an error-free IMU sampled at
    uneven times: :meth:`SimulatedImu.integrate` from a sample time to a later one gives
    ``p0 + v0 dt + a dt^2 / 2`` and ``v0 + a dt`` (closed form, to 1e-12); past the newest
    sample it goes on at constant velocity."""
    acc, v0 = np.array([0.3, -0.2, 0.5]), np.array([1.0, 0.5, -0.1])
    imu = SimulatedImu(
        ImuConfig(attitude_noise_rad=0.0, gyro_noise_radps=0.0, rate_hz=1000.0),
        np.random.default_rng(0),
    )
    times = [0, 3_000_000, 10_000_000, 11_000_000, 25_000_000, 40_000_000]
    for t in times:
        ts = t * 1e-9
        imu.measure(replace(REST, v_w=v0 + acc * ts), t)
    t0, t1 = 10_000_000, 40_000_000
    p0, va = np.array([0.1, 0.2, -2.0]), v0 + acc * 0.01
    p, v = imu.integrate(p0, va, t0, t1)
    dt = (t1 - t0) * 1e-9
    np.testing.assert_allclose(p, p0 + va * dt + 0.5 * acc * dt**2, atol=1e-12)
    np.testing.assert_allclose(v, va + acc * dt, atol=1e-12)
    p2, v2 = imu.integrate(p0, va, t0, t1 + 5_000_000)
    np.testing.assert_allclose(v2, v, atol=1e-15)
    np.testing.assert_allclose(p2, p + v * 0.005, atol=1e-12)


def test_a_timed_imu_holds_its_sample_within_a_period() -> None:
    """Calls inside one sample period return the period's sample (taken at the first call);
    the next period is a new sample of the state then."""
    imu = SimulatedImu(ImuConfig.from_densities(200.0, 1e-3, 1e-3), np.random.default_rng(0))
    a = imu.measure(REST, 10_000_000)  # 10 ms: sample 2 (10..15 ms)
    spin = replace(REST, omega_b=np.array([1.0, 0.0, 0.0]))
    b = imu.measure(spin, 14_999_000)
    assert b[0] is a[0] and b[1] is a[1]
    c = imu.measure(spin, 15_000_000)
    assert c[1][0] == pytest.approx(1.0, abs=0.05)
    with pytest.raises(ValueError, match="time"):
        imu.measure(REST)


SHORT = Scenario(
    start_offset_m=(1.0, 0.5, -1.0), psi0_rad=0.2, approach_s=4.0, hover_until_s=5.0,
    duration_s=3.0,
)  # fmt: skip


def test_the_controller_damps_with_the_imu_sample_of_its_tick() -> None:
    """``imu`` observer, IMU at the control rate without gyro noise or bias: at every recorded
    row that falls on a control tick (every 100 ms: 30 Hz rows, 100 Hz ticks) the body rate the
    controller used is the true rate there, not the last camera frame's (up to 33 ms old). The
    ideal AHRS: the attitude filter would take its own bias estimate off the rate."""
    sc = replace(SHORT, imu_rate_hz=100.0, gyro_noise_rad_s_rthz=0.0, gyro_bias_rw_rad_s2_rthz=0.0,
                 imu_attitude="ideal")  # fmt: skip
    obs = build_observer("imu", sc, seed=1, flow_noise_pxps=2.0).observer
    res = run_closed_loop(sc, obs)
    on_tick = (res.t_ns % 10_000_000 == 0) & np.isfinite(res.est_omega_b[:, 0])
    assert on_tick.sum() >= 25
    np.testing.assert_allclose(res.est_omega_b[on_tick], res.omega_b[on_tick], atol=1e-12)
    # the recorded rows between ticks used a sample up to 10 ms old: not equal there
    between = ~on_tick & np.isfinite(res.est_omega_b[:, 0])
    assert np.abs(res.est_omega_b[between] - res.omega_b[between]).max() > 1e-6


def _simulate(*args: object) -> tuple[int, str]:
    return run_command(register, "simulate", *args)


def test_imu_keys_are_recorded_and_bad_values_name_the_key(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text("imu_rate_hz = 400.0\ngyro_bias_rw_rad_s2_rthz = 1e-4\n")
    rc, err = _simulate(
        toml, "-o", tmp_path / "x.mcap", "--csv-dir", tmp_path / "c", "--duration", 0.5,
        "--observer", "imu",
    )  # fmt: skip
    assert rc == 0, err
    sim = json.loads((tmp_path / "c" / "summary.json").read_text())["simulation"]
    assert sim["imu_rate_hz"] == 400.0 and sim["gyro_bias_rw_rad_s2_rthz"] == 1e-4
    assert sim["gyro_noise_rad_s_rthz"] == pytest.approx(0.0135 * np.pi / 180)
    for line, key in (
        ("imu_rate_hz = 0", "imu_rate_hz"),
        ("imu_rate_hz = 2000.0", "imu_rate_hz"),
        ("gyro_noise_rad_s_rthz = -1e-4", "gyro_noise_rad_s_rthz"),
        ('gyro_bias_rw_rad_s2_rthz = "big"', "gyro_bias_rw_rad_s2_rthz"),
    ):
        toml.write_text(line + "\n")
        rc, err = _simulate(toml, "-o", tmp_path / "y.mcap")
        assert rc == 1, line
        assert err.startswith("vislog: error:") and err.count("\n") == 1
        assert f"key '{key}'" in err and "Traceback" not in err


def test_the_accelerometer_carries_the_position_through_800_ms_of_latency() -> None:
    """``imu`` observer, servo and flapping lag, every camera estimate 0.8 s late: the loop
    dead-reckons position and velocity through the latency with the accelerometer and lands
    (with the constant-velocity prediction alone it was lost within 10 s at 0.8 s,
    ``docs/simulation.md`` §9)."""
    sc = replace(SHORT, duration_s=15.0, camera_latency_s=0.8, servo_tau_s=0.033,
                 flapping_tau_s=0.05)  # fmt: skip
    obs = build_observer("imu", sc, seed=2, flow_noise_pxps=2.0).observer
    res = run_closed_loop(sc, obs)
    ok = np.isfinite(res.est_age_s)
    assert res.est_age_s[ok].min() >= 0.8 - 1e-9
    assert res.success, res.touchdown
