"""The attitude/rate filter on the commanded moments (:mod:`vislog.sim.observers.attitude_model`)
against independent truth: the plant of the closed loop (:class:`vislog.sim.plant.Plant`: its
servos, flapping lag and RK4 rigid body) driven by known commands, with white angular
acceleration injected as torque where the test needs a process noise, and synthetic vision
measurements (attitude ``R exp(v)``, rate ``ω + v'``) of known Gaussian noise at 30 Hz."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
from numpy.typing import NDArray

from vislog.geometry.so3 import exp_so3, log_so3
from vislog.sim.dynamics import _pack, _rk4_rigid_c, hover_state
from vislog.sim.observers.attitude_model import (
    AttitudeFilterConfig,
    CommandedAcceleration,
    ModelAttitudeFilter,
)
from vislog.sim.params import HelicopterParams
from vislog.sim.plant import Plant, actuator_config
from vislog.sim.scenario import Scenario

F = NDArray[np.float64]
PARAMS = HelicopterParams()
STEP_NS = 1_000_000  # the plant's 1 ms physics step
TICK = 10  # control every 10 steps (100 Hz)
LAGS = {"servo_tau_s": 0.033, "flapping_tau_s": 0.05}


@dataclass
class Flight:
    """Truth at the frame steps and the commands of one synthetic flight."""

    frame_steps: list[int]
    R: F  # (N, 3, 3) true attitude at the frames
    w: F  # (N, 3) true body rate
    ticks: list[tuple[int, tuple[float, float, float, float]]]
    states: list[list[float]]  # true flat state at every step


def _fly(
    duration_s: float,
    accel_noise: float,
    seed: int,
    bias_rw: float = 0.0,
    bias0: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Flight:
    """The plant with the lags, commanded trim plus smooth and random cyclic / tail inputs every
    10 ms, plus an angular acceleration the commands do not explain, as a torque held over
    each 1 ms step: white, of density ``accel_noise²`` ((rad/s²)²/Hz), and a bias starting at
    ``bias0`` (rad/s²) with a random walk of density ``bias_rw²`` ((rad/s³)²/Hz)."""
    sc = replace(Scenario(), **LAGS)  # type: ignore[arg-type]
    state0, u_trim = hover_state(np.array([0.0, 0.0, -5.0]), 0.3, PARAMS)
    k = _pack(PARAMS)
    trim = u_trim.as_tuple()
    plant = Plant(sc, PARAMS, k, trim)
    rng = np.random.default_rng(seed)
    J = np.diag([PARAMS.Ixx_kgm2, PARAMS.Iyy_kgm2, PARAMS.Izz_kgm2])
    h = STEP_NS * 1e-9
    x = state0.to_vector()
    n_steps = round(duration_s / h)
    frames = [round(i * 1000 / 30) for i in range(int(duration_s * 30))]
    fset = set(frames)
    ticks = []
    Rs, ws, states = [], [], []
    cmd = trim
    b = np.array(bias0, dtype=np.float64)
    for n in range(n_steps):
        t = n * h
        if n in fset:
            Rs.append(np.array(x[6:15]).reshape(3, 3))
            ws.append(np.array(x[15:18]))
        if n % TICK == 0 and n > 0:  # the first tick holds the trim, as the closed loop does
            cmd = (
                trim[0] * (1.0 + 0.01 * np.sin(1.3 * t)),
                trim[1] + 0.2 * np.sin(2.1 * t) + 0.05 * rng.standard_normal(),
                trim[2] + 0.002 * np.sin(3.0 * t + 0.5) + 0.001 * rng.standard_normal(),
                trim[3] + 0.002 * np.sin(2.3 * t) + 0.001 * rng.standard_normal(),
            )
        if n % TICK == 0:
            ticks.append((n, cmd))
        states.append(list(x))
        fx, fy, fz, tx, ty, tz = plant.wrench(x, cmd, n)
        if accel_noise > 0.0 or bias_rw > 0.0 or b.any():
            d = J @ (b + accel_noise / np.sqrt(h) * rng.standard_normal(3))
            tx, ty, tz = tx + d[0], ty + d[1], tz + d[2]
            b = b + bias_rw * np.sqrt(h) * rng.standard_normal(3)
        x = _rk4_rigid_c(x, (fx, fy, fz, tx, ty, tz), h, plant.c)
    return Flight(frames, np.array(Rs), np.array(ws), ticks, states)


@dataclass
class Run:
    R: F  # filtered attitude at the frames (after the update)
    w: F
    R_meas: F
    w_meas: F
    nis: list[tuple[str, float, bool]]
    filt: ModelAttitudeFilter
    snapshots: dict[int, object]


def _filter(
    fl: Flight,
    sig_R: float,
    sig_w: float,
    seed: int,
    q: float,
    every: int = 1,
    bias: tuple[float, float] | None = None,
) -> Run:
    """Run the filter over ``fl``: commands at their ticks, measurements of std ``sig_R`` rad
    and ``sig_w`` rad/s at every ``every``-th frame, applied at their frame step; ``bias``:
    ``(bias_std_radps3, bias_init_std_radps2)`` of the filter (default: its defaults)."""
    rng = np.random.default_rng(seed)
    acc = CommandedAcceleration(PARAMS, actuator_config(replace(Scenario(), **LAGS)), STEP_NS)  # type: ignore[arg-type]
    cfg = AttitudeFilterConfig(ang_accel_std_radps2=q, attitude_floor_rad=0.0, rate_floor_radps=0.0)
    if bias is not None:
        cfg = replace(cfg, bias_std_radps3=bias[0], bias_init_std_radps2=bias[1])
    filt = ModelAttitudeFilter(acc, cfg)
    CR, Cw = np.eye(3) * sig_R**2, np.eye(3) * sig_w**2
    ticks = dict(fl.ticks)
    out_R, out_w, mR, mw = [], [], [], []
    snaps: dict[int, object] = {}
    fi = 0
    last = fl.frame_steps[-1]
    for n in range(last + 1):
        if fi < len(fl.frame_steps) and n == fl.frame_steps[fi]:
            Rm = fl.R[fi] @ exp_so3(sig_R * rng.standard_normal(3))
            wm = fl.w[fi] + sig_w * rng.standard_normal(3)
            mR.append(Rm)
            mw.append(wm)
            if fi % every == 0:
                if not filt.initialized:
                    filt.reset(n, Rm, wm, CR + np.eye(3) * 1e-24, Cw + np.eye(3) * 1e-24)
                else:
                    filt.propagate(n)
                    filt.update_attitude(Rm, CR)
                    filt.update_rate(wm, Cw)
            else:
                filt.propagate(n)
            assert filt.state is not None
            out_R.append(filt.state.R_w_b)
            out_w.append(filt.state.omega_b)
            snaps[n] = filt.state
            fi += 1
        if n in ticks:
            acc.command(n * STEP_NS, ticks[n])
    return Run(np.array(out_R), np.array(out_w), np.array(mR), np.array(mw), filt.nis_log,
               filt, snaps)  # fmt: skip


def _att_rms(Ra: F, Rb: F) -> float:
    e = log_so3(np.einsum("nji,njk->nik", Ra, Rb))
    return float(np.sqrt((e**2).sum(axis=1).mean()))


def _rms(e: F) -> float:
    return float(np.sqrt((e**2).sum(axis=1).mean()))


@pytest.fixture(scope="module")
def calm() -> Flight:
    """8 s of the plant with the lags and no process noise."""
    return _fly(8.0, 0.0, seed=3)


@pytest.fixture(scope="module")
def noisy() -> Flight:
    """40 s with white angular acceleration of 0.05 rad/s² per sqrt(Hz) and a bias random walk
    of 0.02 rad/s³ per sqrt(Hz) injected as torque."""
    return _fly(40.0, 0.05, seed=4, bias_rw=0.02)


@pytest.fixture(scope="module")
def noisy_run(noisy: Flight) -> Run:
    """The filter on ``noisy`` with the truth's process noise and vision-like measurements:
    attitude 1.7 deg and rate 0.035 rad/s RMS per frame (the loop's per-frame errors at 2 px,
    docs/simulation.md section 9)."""
    return _filter(noisy, *VISION_LIKE, seed=2, q=0.05, bias=(0.02, 0.1))


#: Per-axis stds of the vision-like measurements: 1.7 deg and 0.035 rad/s RMS over 3 axes.
VISION_LIKE = (float(np.radians(1.7) / np.sqrt(3.0)), 0.035 / np.sqrt(3.0))


def test_the_plant_flight_rotates(calm: Flight) -> None:
    """The commands move the body: rates of 0.05-1 rad/s, so tracking is not trivial."""
    rms = _rms(calm.w)
    assert 0.05 < rms < 1.0
    assert _rms(np.diff(calm.w, axis=0)) > 1e-3


def test_noise_free_errors_go_to_zero_with_the_noise(calm: Flight) -> None:
    """At every noise level the filter is below the raw measurements, and with 1e-6 noise its
    errors are ~1e-6: the process model reproduces the plant's rotation from the commands."""
    skip = 30  # the first second: the filter starts from one measurement
    for s in (1e-2, 1e-4, 1e-6):
        run = _filter(calm, s, s, seed=1, q=1e-3)
        ea, ew = _att_rms(run.R[skip:], calm.R[skip:]), _rms(run.w[skip:] - calm.w[skip:])
        assert ea < _att_rms(run.R_meas[skip:], calm.R[skip:]), s
        assert ew < _rms(run.w_meas[skip:] - calm.w[skip:]), s
    assert ea < 5e-6 and ew < 5e-6


def test_noise_free_model_prediction_alone_tracks_the_truth(calm: Flight) -> None:
    """Measured once at the start, then only predicted from the commands for 8 s: the truth
    to 1e-4 rad (the model integration is the plant's to that level)."""
    run = _filter(calm, 1e-9, 1e-9, seed=1, q=1e-9, every=10**9)
    assert _att_rms(run.R, calm.R) < 1e-4
    assert _rms(run.w - calm.w) < 1e-4


def _riccati_rms(q: float, qb: float, s_R: float, s_w: float, dt: float) -> tuple[float, float]:
    """Steady-state RMS (3 axes) of a per-axis chain ``[θ, ω, b]`` (``θ̇ = ω``, ``ω̇ = b + w``,
    ``ḃ = w_b``, white ``w`` of density ``q`` and ``w_b`` of ``qb``) with ``θ`` and ``ω``
    measured every ``dt``: the filtered covariance of the discrete Riccati recursion iterated
    to convergence, the filter's error if it is optimal."""
    Fm = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
    Qm = np.array(
        [
            [q * d3 / 3 + qb * d5 / 20, q * d2 / 2 + qb * d4 / 8, qb * d3 / 6],
            [q * d2 / 2 + qb * d4 / 8, q * dt + qb * d3 / 3, qb * d2 / 2],
            [qb * d3 / 6, qb * d2 / 2, qb * dt],
        ]
    )
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Rm = np.diag([s_R**2, s_w**2])
    P = np.eye(3)
    for _ in range(5000):
        P = Fm @ P @ Fm.T + Qm
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rm)
        P = P - K @ H @ P
    return float(np.sqrt(3 * P[0, 0])), float(np.sqrt(3 * P[1, 1]))


def test_with_vision_like_noise_the_filter_is_the_optimal_one(
    noisy: Flight, noisy_run: Run
) -> None:
    """Vision-like measurements (``VISION_LIKE``) on a flight with 0.05 rad/s² per sqrt(Hz) of
    unexplained white angular acceleration and a 0.02 rad/s³ per sqrt(Hz) bias random walk,
    the filter's model: the filtered errors are the steady-state Riccati ones of a per-axis
    chain (within 15 %), below 0.3x (attitude) and 0.8x (rate) the raw measurements'."""
    sR, sw = VISION_LIKE
    run = noisy_run
    skip = 30
    eR, ew = _att_rms(run.R[skip:], noisy.R[skip:]), _rms(run.w[skip:] - noisy.w[skip:])
    pR, pw = _riccati_rms(0.05**2, 0.02**2, sR, sw, 1.0 / 30.0)
    assert abs(eR / pR - 1.0) < 0.15 and abs(ew / pw - 1.0) < 0.15, (eR, pR, ew, pw)
    assert pR < 0.3 * np.radians(1.7) and pw < 0.8 * 0.035
    assert eR < 0.3 * _att_rms(run.R_meas[skip:], noisy.R[skip:])
    assert ew < 0.8 * _rms(run.w_meas[skip:] - noisy.w[skip:])


def test_nis_is_chi_square_consistent_on_a_long_series(noisy_run: Run) -> None:
    """With the process noise the truth has and the measurement noise the data have, the
    normalized innovations squared of each 3-dof update are chi-square with 3 dof: mean 3
    (within 4 standard errors of sqrt(6/N)) and 95 % below 7.81 (within 2 points)."""
    run = noisy_run
    for kind in ("R", "w"):
        nis = np.array([v for k, v, _ in run.nis[60:] if k == kind])
        n = len(nis)
        assert n > 1100
        assert abs(nis.mean() - 3.0) < 4.0 * np.sqrt(6.0 / n), (kind, nis.mean())
        assert 0.93 < float(np.mean(nis < 7.815)) < 0.97, kind


def test_delayed_measurement_predicted_forward_equals_the_undelayed_filter(calm: Flight) -> None:
    """A frame's update at its exposure step, carried forward through a latency L = 0.1 s with
    the stored commands, equals (noise-free) the filter that had the frame L later's update,
    and the truth; holding the rate constant instead (no command history) is off by far more."""
    # Measurements to 1e-8: the filter's own noise (its bias estimate's, from rate differences)
    # is then far below the tolerances.
    run = _filter(calm, 1e-8, 1e-8, seed=1, q=1e-3)
    L = 100  # steps (1 ms): three frames later, so the undelayed filter has a frame there
    errs_model, errs_cv = [], []
    for i, n in enumerate(calm.frame_steps[60:-10], start=60):
        snap = run.snapshots[n]
        R_p, w_p = run.filt.predict_mean(snap, n + L)  # type: ignore[arg-type]
        j = calm.frame_steps.index(n + L) if (n + L) in calm.frame_steps else None
        x = calm.states[n + L]
        R_true, w_true = np.array(x[6:15]).reshape(3, 3), np.array(x[15:18])
        if j is not None:
            assert np.allclose(R_p, run.R[j], atol=5e-6)
            assert np.allclose(w_p, run.w[j], atol=5e-5)
        errs_model.append(float(np.linalg.norm(log_so3(R_p.T @ R_true))))
        R_cv = snap.R_w_b @ exp_so3(snap.omega_b * L * 1e-3)  # type: ignore[attr-defined]
        errs_cv.append(float(np.linalg.norm(log_so3(R_cv.T @ R_true))))
        assert np.linalg.norm(w_p - w_true) < 1e-4, i
    assert max(errs_model) < 1e-5
    assert np.mean(errs_cv) > 20.0 * np.mean(errs_model)


def test_the_commanded_thrust_gives_the_plants_translation(calm: Flight) -> None:
    """The known input of ``kalman_position = "model"``: over 0.1 s from a frame, the velocity
    and position change the commanded thrust produces along the filtered attitude
    (``R f_b(u)/m + g e3``) are the plant's (no air here: that is all its translation) to
    1e-4 m/s and 1e-4 m, on changes of up to metres per second."""
    run = _filter(calm, 1e-6, 1e-6, seed=1, q=1e-3)
    L = 100
    biggest = 0.0
    for n in calm.frame_steps[60:-10]:
        _, _, dp, dv = run.filt.carry(run.snapshots[n], n + L)  # type: ignore[arg-type]
        x0, x1 = np.array(calm.states[n]), np.array(calm.states[n + L])
        true_dv = x1[3:6] - x0[3:6]
        true_dp = x1[0:3] - x0[0:3] - x0[3:6] * (L * 1e-3)
        assert np.linalg.norm(dv - true_dv) < 1e-4 and np.linalg.norm(dp - true_dp) < 1e-4
        biggest = max(biggest, float(np.linalg.norm(true_dv)))
    assert biggest > 0.5


def test_an_unexplained_constant_moment_is_learned_as_the_bias() -> None:
    """A constant angular acceleration the commands do not produce (0.4, -0.3, 1.0 rad/s²: of
    the order of the ground effect's main-rotor torque near the pad, simulation.md section 9)
    with vision-like noise: the filter's bias converges to it (within 0.1 rad/s² per axis over
    the last 2 s), and its attitude and rate errors are at most half those of the same filter
    without the bias state."""
    d = (0.4, -0.3, 1.0)
    fl = _fly(8.0, 0.0, seed=6, bias0=d)
    with_b = _filter(fl, *VISION_LIKE, seed=3, q=0.03)
    without = _filter(fl, *VISION_LIKE, seed=3, q=0.03, bias=(0.0, 0.0))
    assert with_b.filt.state is not None
    assert np.allclose(with_b.filt.state.bias, d, atol=0.1), with_b.filt.state.bias
    skip = 60
    eb = _att_rms(with_b.R[skip:], fl.R[skip:]), _rms(with_b.w[skip:] - fl.w[skip:])
    e0 = _att_rms(without.R[skip:], fl.R[skip:]), _rms(without.w[skip:] - fl.w[skip:])
    assert eb[0] < 0.5 * e0[0] and eb[1] < 0.5 * e0[1], (eb, e0)
