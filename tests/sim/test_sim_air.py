"""Air and actuators: Dryden spectra and variance, gust shape, ground effect, servo step response."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import welch

from vislog.sim.actuators import ActuatorConfig, Actuators, lag_step, servo_step
from vislog.sim.air import (
    DrydenTurbulence,
    dryden_low_altitude,
    dryden_psd,
    ground_effect_ratio,
    one_minus_cosine_gust,
    wind_vector_w,
)

FT = 0.3048
KT = 0.514444


def test_low_altitude_intensities_follow_mil_f_8785c() -> None:
    # At h = 50 ft, moderate (W20 = 30 kt): sigma_w = 3 kt, L_w = 50 ft, and the u/v ratios.
    sigma, L = dryden_low_altitude(50 * FT, "moderate")
    k = 0.177 + 0.000823 * 50
    np.testing.assert_allclose(sigma[2], 3.0 * KT, rtol=1e-12)
    np.testing.assert_allclose(sigma[:2], 3.0 * KT / k**0.4, rtol=1e-12)
    np.testing.assert_allclose(L, [50 * FT / k**1.2, 50 * FT / k**1.2, 50 * FT], rtol=1e-12)
    # Light and severe scale sigma with W20 (15, 45 kt); below 10 ft the 10 ft values hold.
    np.testing.assert_allclose(dryden_low_altitude(50 * FT, "severe")[0], 1.5 * sigma)
    np.testing.assert_allclose(dryden_low_altitude(50 * FT, "light")[0], 0.5 * sigma)
    np.testing.assert_array_equal(
        dryden_low_altitude(0.1, "light")[1], dryden_low_altitude(10 * FT, "light")[1]
    )
    assert not dryden_low_altitude(5.0, "none")[0].any()
    with pytest.raises(ValueError, match="turbulence"):
        dryden_low_altitude(5.0, "stormy")


@pytest.mark.parametrize("axis", ["u", "v", "w"])
def test_analytic_spectra_integrate_to_the_variance(axis: str) -> None:
    # The one-sided convention: sigma^2 = integral over 0..inf of Phi(omega) d omega.
    sigma, L, V = 1.7, 23.0, 5.0
    x = np.linspace(0.0, 1.0, 400_001)[:-1]  # omega = (V/L) tan(pi x / 2) covers 0..inf
    omega = (V / L) * np.tan(0.5 * np.pi * x)
    domega = (V / L) * 0.5 * np.pi / np.cos(0.5 * np.pi * x) ** 2
    total = np.sum(dryden_psd(omega, sigma, L, V, axis=axis) * domega) * (x[1] - x[0])
    assert total == pytest.approx(sigma**2, rel=1e-4)


def test_dryden_series_match_the_spectra_and_the_variance() -> None:
    """64 independent series of 1,000 s at 20 Hz (moderate, 2 m, V = 5 m/s; about 200
    correlation times of u each). Tolerances: variance within 5 % (its standard error here is
    about 1 %); PSD averaged over each of 6 log-spaced bands between 0.01 and 2 Hz within 10 %
    of the analytic Dryden form (Welch over ~560 segments: 4 % standard error per bin, 1-3 %
    per band of 3 to 100 bins; aliasing below 1.2 % at 2 Hz)."""
    sigma, L = dryden_low_altitude(2.0, "moderate")
    V, dt = 5.0, 0.05
    gen = DrydenTurbulence(sigma, L, V, dt, np.random.default_rng(7), n_series=64)
    x = gen.series(20_000)
    var = x.var(axis=(0, 1))
    np.testing.assert_allclose(var, sigma**2, rtol=0.05)
    edges = np.geomspace(0.01, 2.0, 7)
    for i, axis in enumerate("uvw"):
        f, p = welch(x[:, :, i], fs=1.0 / dt, nperseg=4096, axis=-1)
        p = p.mean(axis=0)
        # Welch's density is per Hz: p(f) df = Phi(omega) d omega, so p = 2 pi Phi(2 pi f).
        ana = 2.0 * np.pi * dryden_psd(2.0 * np.pi * f, sigma[i], L[i], V, axis=axis)
        for lo, hi in itertools.pairwise(edges):
            band = (f >= lo) & (f < hi)
            ratio = p[band].mean() / ana[band].mean()
            assert ratio == pytest.approx(1.0, abs=0.10), (axis, lo, hi, ratio)


def test_one_minus_cosine_gust_shape() -> None:
    vm, d = 4.0, 30.0
    x = np.array([-5.0, 0.0, 7.5, 15.0, 22.5, 30.0, 45.0])
    expected = [
        0.0,
        0.0,
        vm / 2 * (1 - math.cos(math.pi / 4)),
        vm / 2,
        vm / 2 * (1 + math.cos(math.pi / 4)),
        vm,
        vm,
    ]
    np.testing.assert_allclose(one_minus_cosine_gust(x, vm, d), expected, atol=1e-12)
    # Smooth at both ends: slope 0 at x = 0 and x = d, steepest (pi V_m / (2 d)) at d / 2.
    h = 1e-6

    def slope(x0: float) -> float:
        up = one_minus_cosine_gust(np.array([x0 + h]), vm, d)[0]
        down = one_minus_cosine_gust(np.array([x0 - h]), vm, d)[0]
        return float(up - down) / (2 * h)

    assert abs(slope(h)) < 1e-5 and abs(slope(d - h)) < 1e-5
    assert slope(d / 2) == pytest.approx(math.pi * vm / (2 * d), rel=1e-6)


@pytest.mark.parametrize(
    ("z_over_r", "expected"),
    [(0.5, 4.0 / 3.0), (1.25, 1.0 / 0.96), (2.0, 64.0 / 63.0), (10.0, 1.0 / (1 - 1 / 1600))],
)
def test_ground_effect_is_cheeseman_bennett(z_over_r: float, expected: float) -> None:
    R = 0.775
    assert ground_effect_ratio(z_over_r * R, R) == pytest.approx(expected, rel=1e-12)


def test_ground_effect_is_held_below_half_a_radius() -> None:
    assert ground_effect_ratio(0.1, 0.775) == ground_effect_ratio(0.5 * 0.775, 0.775)


def test_wind_blows_from_its_direction() -> None:
    np.testing.assert_allclose(wind_vector_w(5.0, 0.0), [-5.0, 0.0, 0.0], atol=1e-12)  # from north
    np.testing.assert_allclose(wind_vector_w(5.0, 90.0), [0.0, -5.0, 0.0], atol=1e-12)  # from east


def test_servo_step_response_without_slew_limit_is_the_exponential() -> None:
    tau, h = 0.05, 1e-3
    y, t = 0.0, 0.0
    for _ in range(200):
        y = servo_step(y, 1.0, h, tau, 1e9, -2.0, 2.0)
        t += h
        assert y == pytest.approx(1.0 - math.exp(-t / tau), abs=1e-12)


def test_servo_step_response_with_slew_limit_ramps_then_decays() -> None:
    """Closed form: slope r until the remaining error is r tau (t1 = (c - r tau) / r), then
    c - r tau exp(-(t - t1)/tau); the discrete servo stays within one step's slew r h."""
    tau, h, r, c = 0.05, 1e-4, 5.0, 1.0
    t1 = (c - r * tau) / r
    y, t = 0.0, 0.0
    for _ in range(5000):
        y = servo_step(y, c, h, tau, r, -2.0, 2.0)
        t += h
        exact = r * t if t <= t1 else c - r * tau * math.exp(-(t - t1) / tau)
        assert abs(y - exact) <= r * h
    # Travel limit: a command beyond the stop is the stop (never passed).
    y, peak = 0.0, 0.0
    for _ in range(20000):
        y = servo_step(y, 5.0, h, tau, r, -2.0, 2.0)
        peak = max(peak, y)
    assert peak <= 2.0 and y == pytest.approx(2.0, abs=1e-9)


def test_actuators_chain_servo_and_rotor_lag() -> None:
    cfg = ActuatorConfig(
        servo_tau_s=0.02, servo_speed_s_per_60deg=0.1, flapping_tau_s=0.1, rotor_thrust_tau_s=0.03
    )
    act = Actuators(cfg, (80.0, 4.0, 0.0, 0.0), T_M_max_N=200.0, flap_max_rad=0.25)
    h = 1e-3
    servo = rotor = 0.0
    rate = (
        (math.pi / 3 / 0.1) / (2 * math.radians(45.0)) * 0.5
    )  # flap range 0.5 rad over the travel
    for _ in range(300):
        out = act.step((80.0, 4.0, 0.1, 0.0), h)
        assert out[2] == pytest.approx(rotor, abs=1e-15)  # the output before the update
        servo = servo_step(servo, 0.1, h, 0.02, rate, -0.25, 0.25)
        rotor = lag_step(rotor, servo, h, 0.1)
        assert out[1] == 4.0 and out[0] == pytest.approx(80.0)  # tail direct; collective at trim
    assert not ActuatorConfig().enabled and cfg.enabled
