"""Closed loop: landing with the true state, touchdown verdict, dropouts, prediction, robustness."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vislog.geometry.so3 import exp_so3, matrix_from_euler_zyx, matrix_from_quat_wxyz
from vislog.sim.closed_loop import (
    SUCCESS_MAX_HORIZONTAL_M,
    SUCCESS_MAX_TILT_DEG,
    SUCCESS_MAX_VERTICAL_SPEED_MPS,
    judge_touchdown,
    run_closed_loop,
)
from vislog.sim.controller import ControllerGains
from vislog.sim.observer import StateEstimate, TruthObserver, predict_estimate
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario
from vislog.sim.state import RigidBodyState

P = HelicopterParams()
GEAR_HEIGHT_M = max(p[2] for p in P.gear_points_b_m)

#: A short landing (≈ 10 s) for the tests that do not need the full Fig. 4 run.
SHORT = Scenario(
    start_offset_m=(1.0, 0.5, -1.0),
    psi0_rad=0.2,
    approach_s=4.0,
    hover_until_s=5.0,
    duration_s=15.0,
)


def test_thresholds_are_the_documented_ones() -> None:
    assert (SUCCESS_MAX_HORIZONTAL_M, SUCCESS_MAX_VERTICAL_SPEED_MPS, SUCCESS_MAX_TILT_DEG) == (
        0.2,
        0.5,
        5.0,
    )


@pytest.mark.parametrize(
    ("p", "v", "tilt_deg", "ok", "why"),
    [
        ((0.0, 0.0, -0.3), (0.0, 0.0, 0.4), 0.0, True, "ok"),
        ((0.12, -0.16, -0.3), (0.0, 0.0, 0.5), 5.0, True, "ok"),  # exactly at all limits
        ((0.13, -0.16, -0.3), (0.0, 0.0, 0.4), 1.0, False, "horizontal error"),
        ((0.0, 0.0, -0.3), (0.3, 0.0, 0.51), 1.0, False, "vertical speed"),
        ((0.0, 0.0, -0.3), (0.0, 0.0, 0.2), 5.1, False, "tilt"),
    ],
)
def test_touchdown_verdict(p, v, tilt_deg, ok, why) -> None:
    R = matrix_from_euler_zyx(math.radians(tilt_deg), 0.0, 1.0)  # tilt = roll here
    td = judge_touchdown(12.0, np.array(p), np.array(v), R)
    assert td.success is ok
    assert why in td.reason
    assert td.tilt_deg == pytest.approx(tilt_deg, abs=1e-9)
    assert td.horizontal_error_m == pytest.approx(math.hypot(p[0], p[1]))
    assert td.vertical_speed_mps == v[2]


@pytest.mark.slow
def test_fig4_landing_with_the_true_state() -> None:
    sc = Scenario()
    res = run_closed_loop(sc, TruthObserver())
    td = res.touchdown
    assert res.outcome == "touchdown" and td is not None and res.success, td
    # descent starts at 18 s, ramp 1 s (half of it lost), 2 m − gear height at 0.4 m/s
    expected_t = sc.hover_until_s + 0.5 * sc.descent_ramp_s + (2.0 - GEAR_HEIGHT_M) / 0.4
    assert td.time_s == pytest.approx(expected_t, abs=0.2)
    assert td.horizontal_error_m < 0.02
    assert td.vertical_speed_mps == pytest.approx(0.4, abs=0.03)
    assert td.position_m[2] == pytest.approx(-GEAR_HEIGHT_M, abs=0.02)
    assert td.tilt_deg < SUCCESS_MAX_TILT_DEG
    # tracking: about a millimetre at the end of the hover, a centimetre in the approach
    i18 = int(np.searchsorted(res.t_ns, 18_000_000_000))
    assert np.linalg.norm(res.p_w_b[i18] - res.ref_p_w[i18]) < 0.01
    assert np.abs(res.p_w_b - res.ref_p_w).max() < 0.05
    yaw = np.arctan2(res.R_w_b[:, 1, 0], res.R_w_b[:, 0, 0])
    assert yaw[0] == pytest.approx(0.4, abs=1e-9)
    assert abs(yaw[i18]) < 0.01
    # the result arrays: camera rate, consistent representations
    n = res.t_ns.shape[0]
    assert n == pytest.approx(td.time_s * sc.camera_hz, abs=2)
    assert np.all(np.diff(res.t_ns) > 0) and res.t_ns[0] == 0
    np.testing.assert_allclose(np.diff(res.t_ns) * 1e-9, 1 / 30, atol=1.01e-3)
    RtR = np.einsum("nji,njk->nik", res.R_w_b, res.R_w_b)
    assert np.abs(RtR - np.eye(3)).max() < 1e-12  # R stays a rotation over the whole flight
    np.testing.assert_allclose(matrix_from_quat_wxyz(res.q_w_b), res.R_w_b, atol=1e-12)
    np.testing.assert_allclose(res.v_b, np.einsum("nji,nj->ni", res.R_w_b, res.v_w), atol=1e-12)
    speed = np.linalg.norm(res.v_w, axis=1).max()
    err = np.linalg.norm(res.est_p_w_b - res.p_w_b, axis=1)
    assert err.max() < 0.011 * speed  # the truth, predicted over ≤ 10 ms
    assert res.u_t_ns.shape == res.T_M_N.shape and np.all(np.diff(res.u_t_ns) == 10_000_000)
    assert np.all(np.abs(res.a1s_rad) <= P.flap_max_rad)
    assert res.n_dropouts == 0
    assert res.n_observations == pytest.approx(td.time_s * 100, abs=2)


class _FlakyObserver:
    """Truth at 30 Hz; outage in [3 s, 3.5 s), every 7th call invalid, every 11th NaN."""

    rate_hz = 30.0

    def __init__(self) -> None:
        self.calls = 0
        self.expected_drops = 0

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        self.calls += 1
        est = TruthObserver().observe(t_ns, truth)
        if 3e9 <= t_ns < 3.5e9:
            self.expected_drops += 1
            return None
        if self.calls % 7 == 0:
            self.expected_drops += 1
            return replace(est, valid=False)
        if self.calls % 11 == 0:  # a corrupt estimate is a dropout, never used
            self.expected_drops += 1
            return replace(est, p_w_b=np.full(3, np.nan))
        return est


@pytest.mark.slow
def test_dropouts_are_counted_and_bridged_by_prediction() -> None:
    obs = _FlakyObserver()
    res = run_closed_loop(SHORT, obs)
    assert res.success, res.touchdown
    assert res.n_observations == obs.calls
    assert res.n_dropouts == obs.expected_drops >= 15
    # during the outage the estimate ages to 0.5 s and is a constant-velocity prediction
    out = (res.t_ns >= 3.0e9) & (res.t_ns < 3.5e9)
    assert res.est_age_s[out].max() == pytest.approx(0.5, abs=0.05)
    assert np.nanmax(res.est_age_s[~out]) < 0.1
    v = res.est_v_w[out]
    np.testing.assert_array_equal(v, np.broadcast_to(v[0], v.shape))
    t_used = (res.t_ns[out] // 10_000_000) * 10_000_000 * 1e-9  # the control tick's time
    line = res.est_p_w_b[out][0] + np.outer(t_used - t_used[0], v[0])
    np.testing.assert_allclose(res.est_p_w_b[out], line, atol=1e-12)
    err = np.linalg.norm(res.est_p_w_b - res.p_w_b, axis=1)
    assert 0.01 < err[out].max() < 0.3  # open-loop prediction drifts, and recovers after
    assert err[res.t_ns > 4.0e9].max() < 0.01


@pytest.mark.slow
def test_runs_are_deterministic() -> None:
    a = run_closed_loop(SHORT, TruthObserver())
    b = run_closed_loop(SHORT, TruthObserver())
    np.testing.assert_array_equal(a.p_w_b, b.p_w_b)
    np.testing.assert_array_equal(a.T_T_N, b.T_T_N)
    assert a.touchdown is not None and b.touchdown is not None
    assert a.touchdown.time_s == b.touchdown.time_s
    np.testing.assert_array_equal(a.touchdown.position_m, b.touchdown.position_m)


@pytest.mark.slow
def test_lands_with_actuator_lag_and_model_error() -> None:
    """Controller on the nominal model; plant 10 % heavier, 2× rotor torque, 50 ms lag."""
    plant = replace(
        P,
        mass_kg=1.1 * P.mass_kg,
        C_MQ=2 * P.C_MQ,
        actuator_tau_s=0.05,
        K_a_Nm_per_rad=42.0,
        K_b_Nm_per_rad=42.0,
    )
    res = run_closed_loop(SHORT, TruthObserver(), plant, controller_params=P)
    assert res.success, res.touchdown


@pytest.mark.slow
def test_controller_uses_the_estimate_not_the_truth() -> None:
    class Biased:
        rate_hz = 50.0

        def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate:
            est = TruthObserver().observe(t_ns, truth)
            return replace(est, p_w_b=est.p_w_b + np.array([0.3, 0.0, 0.0]))

    res = run_closed_loop(SHORT, Biased())
    td = res.touchdown
    assert td is not None and not td.success and "horizontal error" in td.reason
    assert td.position_m[0] == pytest.approx(-0.3, abs=0.05)


@pytest.mark.slow
def test_hard_landing_and_timeout_are_reported() -> None:
    hard = run_closed_loop(replace(SHORT, descent_rate_mps=1.0), TruthObserver())
    assert hard.outcome == "touchdown" and hard.touchdown is not None
    assert not hard.success and "vertical speed" in hard.touchdown.reason
    fractions: list[float] = []
    short = run_closed_loop(
        replace(SHORT, duration_s=3.0), TruthObserver(), progress=fractions.append
    )
    assert short.outcome == "timeout" and short.touchdown is None and not short.success
    assert short.t_ns[-1] == 3_000_000_000
    assert fractions[-1] == 1.0 and np.all(np.diff(fractions) >= 0) and len(fractions) > 10


class _SunkenPad:
    """A static pad 0.5 m below the origin of ``w`` (exercises the pad-motion hook)."""

    def pose(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array([0.0, 0.0, 0.5]), np.eye(3), np.zeros(3)


@pytest.mark.slow
def test_pad_motion_hook_moves_the_contact_plane() -> None:
    res = run_closed_loop(replace(SHORT, pad_motion=_SunkenPad()), TruthObserver())
    base = run_closed_loop(SHORT, TruthObserver())
    assert res.touchdown is not None and base.touchdown is not None
    assert res.touchdown.position_m[2] == pytest.approx(-GEAR_HEIGHT_M, abs=0.02)
    assert res.touchdown.time_s - base.touchdown.time_s == pytest.approx(0.5 / 0.4, abs=0.05)


def test_constant_velocity_prediction() -> None:
    R0 = matrix_from_euler_zyx(0.1, -0.2, 0.3)
    w = np.array([0.2, -0.4, 0.6])
    est = StateEstimate(
        t_ns=1_000_000_000,
        p_w_b=np.array([1.0, 2.0, -3.0]),
        v_w=np.array([0.5, -0.5, 0.25]),
        R_w_b=R0,
        omega_b=w,
    )
    pred = predict_estimate(est, 1_250_000_000)
    assert pred.t_ns == 1_250_000_000
    np.testing.assert_allclose(pred.p_w_b, est.p_w_b + 0.25 * est.v_w, atol=1e-15)
    np.testing.assert_allclose(pred.R_w_b, R0 @ exp_so3(0.25 * w), atol=1e-15)
    np.testing.assert_array_equal(pred.v_w, est.v_w)
    np.testing.assert_array_equal(pred.omega_b, est.omega_b)
    assert predict_estimate(est, est.t_ns) is est


@pytest.mark.slow
def test_pure_flat_approximation_tracks_with_a_bounded_offset() -> None:
    """Without the parasitic-force term (Koo-Sastry's approximation) the tail thrust, ignored by
    the design, leaves a lateral offset that the integrator removes only slowly."""
    gains = ControllerGains.from_bandwidths(P, compensate_parasitic=False)
    res = run_closed_loop(Scenario(), TruthObserver(), gains=gains)
    i18 = int(np.searchsorted(res.t_ns, 18_000_000_000))
    err = res.p_w_b[i18] - res.ref_p_w[i18]
    # Pushed along -y by the tail rotor. The noise-free flight is deterministic: the bands are
    # the values measured now (0.135 m at 18 s and at touchdown, docs/simulation.md) within
    # a factor 1.5 either way.
    assert 0.135 / 1.5 < -err[1] < 0.135 * 1.5
    assert abs(err[2]) < 0.01
    assert res.touchdown is not None
    assert 0.136 / 1.5 < res.touchdown.horizontal_error_m < 0.136 * 1.5
    assert res.outcome == "touchdown" and res.touchdown.vertical_speed_mps < 0.45


def test_compiled_bursts_equal_python_steps_to_the_contact() -> None:
    """The ensemble's compiled bursts of RK4 steps (gear check inside) return what the Python
    steps return, bit for bit, in bursts of every length and at the step that reaches the pad."""
    from vislog.sim.closed_loop import _advancer
    from vislog.sim.dynamics import _pack, hover_state

    params = HelicopterParams()
    k = _pack(params)
    gear = tuple((float(a), float(b), float(c)) for a, b, c in params.gear_points_b_m)
    rng = np.random.default_rng(17)
    py = _advancer(k, gear, None, 1e-3, False)
    nb = _advancer(k, gear, None, 1e-3, True)
    for _ in range(5):
        state, u = hover_state(np.array([0.1, -0.2, -0.8]), float(rng.uniform(-3, 3)), params)
        x = state.to_vector()
        x[3:6] = [float(v) for v in rng.normal(0.0, 0.2, 3)]
        x[5] = float(rng.uniform(0.3, 1.5))  # descending toward the pad (NED: +z is down)
        cmd = (u.T_M_N * float(rng.uniform(0.7, 1.0)), u.T_T_N, u.a1s_rad, u.b1s_rad)
        n, hit = 0, False
        while not hit and n < 5000:
            n_stop = n + int(rng.integers(1, 12))
            check = bool(rng.random() < 0.5)
            a, b = py(x, cmd, n, n_stop, check), nb(x, cmd, n, n_stop, check)
            assert a == b
            _, x_new, n_last, h = a
            assert n <= n_last < max(n_stop, n + 1)
            hit = h >= 0.0
            x, n = x_new, n_last + 1
        assert hit  # it did reach the pad


def test_bursts_from_a_tick_stop_after_a_diverged_first_step() -> None:
    """With ``check`` (a control tick) the Python and the compiled bursts stop after the first
    step where its state has an entry beyond ``_DIVERGED`` or NaN, and only there: without
    ``check``, or with the entry beyond only from the second step on, they run on."""
    from vislog.sim.closed_loop import _DIVERGED, _advancer, _diverged
    from vislog.sim.dynamics import _pack, hover_state

    params = HelicopterParams()
    k = _pack(params)
    gear = tuple((float(a), float(b), float(c)) for a, b, c in params.gear_points_b_m)
    state, u = hover_state(np.array([0.0, 0.0, -5.0]), 0.0, params)
    cmd = u.as_tuple()
    dt = 1e-3
    for advance in (_advancer(k, gear, None, dt, False), _advancer(k, gear, None, dt, True)):
        x = state.to_vector()
        x[0], x[3] = _DIVERGED - 0.5, 1000.0  # past the limit after one step (1 m per step)
        _, x_new, n_last, _ = advance(x, cmd, 0, 10, True)
        assert n_last == 0 and _diverged(x_new)
        _, x_new, n_last, _ = advance(x, cmd, 0, 10, False)
        assert n_last == 9 and _diverged(x_new)
        x[0] = _DIVERGED - 1.5  # past it after two steps: the first is within
        _, x_new, n_last, _ = advance(x, cmd, 0, 10, True)
        assert n_last == 9 and _diverged(x_new)
        x[0], x[16] = 0.0, float("nan")
        _, x_new, n_last, _ = advance(x, cmd, 0, 10, True)
        assert n_last == 0 and _diverged(x_new) and not _diverged(state.to_vector())
