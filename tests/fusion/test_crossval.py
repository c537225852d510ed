"""The smoother's angular process noise by cross-validation, and the steady state behind the
corrected process weights: against Monte Carlo, brute-force leave-one-out and known densities."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vislog.fusion.crossval as cv
from vislog.fusion.crossval import cross_validated
from vislog.fusion.gating import loo_errors
from vislog.fusion.motion import integrator_chain_3d
from vislog.fusion.problem import Pieces, _Problem
from vislog.fusion.rts import chunk_index, rts_smooth
from vislog.fusion.smoother import _translation_problem
from vislog.fusion.steady import mean_change_fraction, steady_mean_change
from vislog.fusion.weights import process_weights


def _chain(order: int, n: int, q: float, dt: float, rng: np.random.Generator) -> np.ndarray:
    """A three-axis integrator chain ``(n, 3 order)`` driven by white noise of density ``q``."""
    A, Q0 = integrator_chain_3d(dt, order)
    L = np.linalg.cholesky(q * Q0)
    x = np.zeros((n, 3 * order))
    for k in range(1, n):
        x[k] = A @ x[k - 1] + L @ rng.standard_normal(3 * order)
    return x


def _smoothed(x: np.ndarray, order: int, q: float, dt: float, r: tuple[float, float],
              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The RTS means of ``x`` measured on its first two blocks with variances ``r``, and
    those measurements ``(n, 2, 3)``."""
    n = len(x)
    A, Q0 = integrator_chain_3d(dt, order)
    z = np.stack([x[:, :3], x[:, 3:6]], 1) + rng.standard_normal((n, 2, 3)) * np.sqrt(r)[:, None]
    R = np.broadcast_to(np.stack([r[0] * np.eye(3), r[1] * np.eye(3)]), (n, 1, 2, 3, 3))
    m = 3 * order
    res = rts_smooth(np.broadcast_to(A, (n, 1, m, m)), None, np.broadcast_to(q * Q0, (n, 1, m, m)),
                     np.zeros((1, m)), 1e4 * np.eye(m)[None], z[:, None], R,
                     np.ones((n, 1, 2), bool))  # fmt: skip
    return res.x[:, 0], z


@pytest.mark.parametrize("order", [2, 3])
def test_steady_fraction_matches_monte_carlo(order: int) -> None:
    """The smoothed means' share of the driven state's change, E|dx^_d|^2 / (q dt), from the
    steady state (doubling and Stein equation), equals its average over a long simulated
    stationary log smoothed by the batched RTS (3 axes x 3,000 steps: within 8 %)."""
    rng = np.random.default_rng(7)
    q, dt = (1.0 if order == 3 else 0.01), 1.0 / 30.0
    r = (0.0157**2, 0.02**2)  # 0.9 deg, 0.02 rad/s: a landing's at 2 px
    x = _chain(order, 3000, q, dt, rng)
    xs, _ = _smoothed(x, order, q, dt, r, rng)
    d = np.diff(xs[200:-200, -3:], axis=0)  # the ends (one-sided) left out
    mc = float(np.mean(d**2)) / (q * dt)
    a, b = r[0] / (q * dt ** (2 * order - 1)), r[1] / (q * dt ** (2 * order - 3))
    exact = float(steady_mean_change(np.array([a]), np.array([b]), order)[0])
    assert 0.05 < exact < 0.95
    assert mc == pytest.approx(exact, rel=0.08)
    # the table read between its grid points: within 2 % of the exact value
    ga, gb = 10 ** rng.uniform(-3, 12, 50), 10 ** rng.uniform(-5, 9, 50)
    tab, ex = mean_change_fraction(ga, gb, order), steady_mean_change(ga, gb, order)
    assert np.max(np.abs(tab / ex - 1.0)) < 0.02


def test_corrected_weights_leave_a_model_motion_its_density() -> None:
    """On motion that follows the model at the density used, the weights from the smoothed
    means alone lower that density to about (nu + 3 f) / (nu + 3) (f: the means' share of the
    change, about 0.2 here), while the corrected ones (the share divided out) keep it: median
    at least 0.7, and at most 1 (their cap)."""
    rng = np.random.default_rng(3)
    q, dt, r, nu, n = 1.0, 1.0 / 30.0, (0.0157**2, 0.02**2), 0.3, 2000
    x = _chain(3, n, q, dt, rng)
    xs, _ = _smoothed(x, 3, q, dt, r, rng)
    t, qs = np.arange(n) * dt, np.full(n, q)
    valid, ex = np.ones((n, 2), bool), np.zeros((n, 2), bool)
    var = np.broadcast_to(np.array([[r[0]] * 3, [r[1]] * 3]), (n, 2, 3))
    plain = process_weights(t, qs, valid, nu, xs, ex)
    corrected = process_weights(t, qs, valid, nu, xs, ex, meas_var=var, order=3)
    f = float(steady_mean_change(np.array([r[0] / dt**5]), np.array([r[1] / dt**3]), 3)[0])
    assert np.mean(plain) == pytest.approx((nu + 3 * f) / (nu + 3), rel=0.2)
    assert np.median(plain) < 0.5
    assert np.median(corrected) >= 0.7 and np.max(corrected) <= 1.0


@pytest.fixture(scope="module")
def jerk_log() -> tuple[_Problem, np.ndarray, float]:
    """A constant-acceleration flight with white jerk of density 4 (m/s^3)^2/Hz, 30 Hz, its
    position (2 cm) and velocity (5 cm/s) measured: the smoother's translation problem."""
    rng = np.random.default_rng(11)
    n, dt, q = 3000, 1.0 / 30.0, 4.0
    x = _chain(3, n, q, dt, rng)
    p = x[:, :3] + rng.normal(0.0, 0.02, (n, 3))
    v = x[:, 3:6] + rng.normal(0.0, 0.05, (n, 3))
    ok = np.ones(n, bool)
    cp, cv_ = np.tile(0.02**2 * np.eye(3), (n, 1, 1)), np.tile(0.05**2 * np.eye(3), (n, 1, 1))
    return _translation_problem(np.arange(n) * dt, p, v, cp, cv_, ok, ok), x, q


def test_loo_errors_equal_brute_force(jerk_log: tuple[_Problem, np.ndarray, float]) -> None:
    """Each measurement's leave-one-out error from one smoothing equals its error against the
    smoother run again without it (to 1e-6 of the error)."""
    prob, _, q = jerk_log
    prob = replace(prob, E=prob.E[:300], J=prob.J[:300], dt=prob.dt[:300], c=prob.c[:300],
                   z=prob.z[:300], R=prob.R[:300], valid=prob.valid[:300])  # fmt: skip
    chunks = chunk_index(300, 2048, 256)
    qs = np.full(300, q)
    none = np.zeros((300, 2), bool)
    x, P = prob.solve(qs, chunks, none)
    err, ok = loo_errors(prob, x, P, none)
    assert ok.all()
    for k, b in ((0, 0), (57, 1), (150, 0), (299, 1)):
        ex = none.copy()
        ex[k, b] = True
        xk, _ = prob.solve(qs, chunks, ex)
        brute = prob.z[k, b] - xk[k, 3 * b : 3 * b + 3]
        assert np.allclose(err[k, b], brute, rtol=0, atol=1e-6 * np.linalg.norm(brute))


@pytest.mark.parametrize("wrong", [1 / 16, 16.0])
def test_cross_validation_moves_a_wrong_density_toward_the_true_one(
    jerk_log: tuple[_Problem, np.ndarray, float], wrong: float
) -> None:
    """Given a density 16 times too low or too high, the cross-validation moves it toward the
    true one by its largest step (4x), and the smoothed velocity is closer to the truth than
    at the wrong density; on a log longer than ``CV_FRAMES``, scored on windows, alike."""
    prob, x, q = jerk_log
    n = prob.dt.shape[0]
    pieces = Pieces(16384, 256, 1)
    none = np.zeros((n, 2), bool)
    qw = np.full(n, q * wrong)
    rms = lambda xs: float(np.sqrt(np.mean((xs[:, 3:6] - x[:, 3:6]) ** 2)))  # noqa: E731
    x0, _ = prob.solve(qw, pieces, none)
    for frames in (4096, 1000):  # whole, then windows
        old = cv.CV_FRAMES
        cv.CV_FRAMES = frames
        try:
            xs, _, q_used, kept, level = cross_validated(prob, qw, [np.ones(n)], pieces, none)
        finally:
            cv.CV_FRAMES = old
        assert kept == 0
        assert level == (4.0 if wrong < 1 else 0.25)
        assert np.allclose(q_used, qw * level)
        assert rms(xs) < rms(x0)


def test_simulated_landing_with_lag_and_turbulence_meets_the_targets() -> None:
    """The Fig. 4 landing flown with the IMU in the loop (attitude and rates from the IMU),
    servo and flapping lags, moderate turbulence in a 3 m/s wind, 2 px (seed 2 of
    ``benchmarks/bench_sim_smooth.py --observer imu --conditions lag+turb``): the smoother on
    its camera tracks alone reaches angular velocity <= 0.5x and position <= 0.7x the
    per-frame RMSE against the recorded truth (the issue's targets)."""
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.fusion import smooth_trajectory
    from vislog.sim import run_closed_loop
    from vislog.sim.observers import build_observer
    from vislog.sim.scenario import Scenario

    sc = replace(Scenario(seed=2), servo_tau_s=0.033, flapping_tau_s=0.05,
                 turbulence="moderate", wind_speed_mps=3.0)  # fmt: skip
    setup = build_observer("imu", sc, seed=sc.seed, flow_noise_pxps=2.0)
    res = run_closed_loop(sc, setup.observer)
    assert setup.vision is not None
    est = estimate_tracks(setup.vision.tracks(), setup.vision.camera, setup.reference, workers=1)
    i = np.searchsorted(res.t_ns, est.t_ns)
    sm = smooth_trajectory((est.t_ns - est.t_ns[0]) * 1e-9, est.R_w_b, est.p_w_b, est.v_b,
                           est.omega_b, est.pose_ok, est.velocity_ok, pose_cov=est.pose_cov,
                           velocity_cov=est.velocity_cov)  # fmt: skip

    def rmse(e: np.ndarray) -> float:
        ok = np.isfinite(e).all(axis=1)
        return float(np.sqrt((e[ok] ** 2).sum(axis=1).mean()))

    w, p = res.omega_b[i], res.p_w_b[i]
    assert rmse(sm.omega_b - w) <= 0.5 * rmse(est.omega_b - w)
    assert rmse(sm.p_w_b - p) <= 0.7 * rmse(est.p_w_b - p)
    assert sm.process_weights in ("means", "corrected")
