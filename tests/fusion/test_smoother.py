"""The offline smoother against exact synthetic truth: accuracy ratios, gating, gaps."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.estimation.pipeline import estimate_tracks
from vislog.fusion import SmoothConfig, smooth_trajectory
from vislog.fusion.motion import integrator_chain, right_jacobian_so3
from vislog.fusion.rts import chunk_index
from vislog.geometry.so3 import exp_so3, log_so3, matrix_from_quat_wxyz
from vislog.testing import manoeuvring_flight, synthetic_flight


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(np.sum(e * e, axis=1))))


class _Case:
    """Per-frame estimates of a flight with its truth at the estimate frames."""

    def __init__(self, flight, vel_noise_scale: float = 1.0) -> None:  # type: ignore[no-untyped-def]
        est = estimate_tracks(flight.tracks, flight.camera, flight.reference, workers=1)
        tr = flight.truth
        i = np.searchsorted(tr.t_ns, est.t_ns)
        self.est = est
        self.t = (est.t_ns - est.t_ns[0]) * 1e-9
        self.R = matrix_from_quat_wxyz(tr.q_w_b[i])
        self.p, self.v, self.w = tr.p_w_b[i], tr.v_b[i], tr.omega_b[i]
        # A per-frame velocity with the noise scaled (the coming pose-aided default is ~2.2x
        # better than the planar one): the truth plus the planar errors times the factor.
        self.vm = self.v + (est.v_b - self.v) * vel_noise_scale
        self.wm = self.w + (est.omega_b - self.w) * vel_noise_scale

    def smooth(self, **kw):  # type: ignore[no-untyped-def]
        e = self.est
        return smooth_trajectory(
            self.t, kw.pop("R", e.R_w_b), kw.pop("p", e.p_w_b), self.vm, self.wm,
            kw.pop("pose_ok", e.pose_ok), e.velocity_ok, **kw,
        )  # fmt: skip

    def ratios(self, res, mask=None) -> dict[str, float]:  # type: ignore[no-untyped-def]
        e = self.est
        ok = e.pose_ok if mask is None else mask
        vok = e.velocity_ok
        att = lambda R: log_so3(np.swapaxes(self.R, 1, 2) @ R)  # noqa: E731
        return {
            "pos": _rmse(res.p_w_b - self.p) / _rmse((e.p_w_b - self.p)[ok]),
            "att": _rmse(att(res.R_w_b)) / _rmse(att(e.R_w_b)[ok]),
            "vel": _rmse(res.v_b - self.v) / _rmse((self.vm - self.v)[vok]),
            "omega": _rmse(res.omega_b - self.w) / _rmse((self.wm - self.w)[vok]),
        }


LIMITS = {"pos": 0.7, "att": 0.8, "vel": 0.5, "omega": 0.5}


@pytest.fixture(scope="module")
def descent() -> _Case:
    f = synthetic_flight(600, noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(3))
    return _Case(f)


@pytest.fixture(scope="module")
def manoeuvres() -> _Case:
    f = manoeuvring_flight(noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(5))
    return _Case(f)


@pytest.mark.parametrize("scale", [1.0, 0.45])
def test_descent_ratios_at_1px(descent: _Case, scale: float) -> None:
    """Smoothed vs per-frame RMSE against truth, planar velocities and ones 2.2x better."""
    case = _Case.__new__(_Case)
    case.__dict__.update(descent.__dict__)
    case.vm = case.v + (descent.est.v_b - case.v) * scale
    case.wm = case.w + (descent.est.omega_b - case.w) * scale
    r = case.ratios(case.smooth())
    assert all(r[k] <= LIMITS[k] for k in LIMITS), r


@pytest.mark.parametrize("scale", [1.0, 0.45])
def test_manoeuvres_ratios_at_1px(manoeuvres: _Case, scale: float) -> None:
    """Sharp jinks, drops and yaw steps: position, attitude and velocity meet their ratios.

    With the measurement noise from the data (no covariances) the angular velocity gains less
    (0.5-0.7x): its yaw steps take a few frames, and the per-frame rate there is already
    accurate to a few mrad/s; with the per-frame covariances it meets 0.5 (next test).
    """
    case = _Case.__new__(_Case)
    case.__dict__.update(manoeuvres.__dict__)
    case.vm = case.v + (manoeuvres.est.v_b - case.v) * scale
    case.wm = case.w + (manoeuvres.est.omega_b - case.w) * scale
    r = case.ratios(case.smooth())
    assert all(r[k] <= LIMITS[k] for k in ("pos", "att", "vel")), r
    assert r["omega"] < 0.8, r


def test_manoeuvres_ratios_with_covariances_at_1px(manoeuvres: _Case) -> None:
    """What ``vislog estimate --smooth`` does (pose-aided velocities with their per-frame
    covariances): all four target ratios (docs/smoothing.md), the angular velocity's 0.5 included (the
    Student-t process weights lower the angular process noise between the yaw steps)."""
    e = manoeuvres.est
    r = manoeuvres.ratios(manoeuvres.smooth(pose_cov=e.pose_cov, velocity_cov=e.velocity_cov))
    assert all(r[k] <= LIMITS[k] for k in LIMITS), r


def test_manoeuvres_smoothed_covariances_are_consistent(manoeuvres: _Case) -> None:
    """The smoothed rate and attitude covariances against the truth: the mean normalized
    error squared is near 3 (chi-square, 3 dof), within a factor 2 either way; lowering the
    process noise between the yaw steps must not make them overconfident."""
    e = manoeuvres.est
    res = manoeuvres.smooth(pose_cov=e.pose_cov, velocity_cov=e.velocity_cov)
    ew = res.omega_b - manoeuvres.w
    ea = log_so3(np.swapaxes(manoeuvres.R, 1, 2) @ res.R_w_b)
    for err, cov in ((ew, res.velocity_cov[:, 3:, 3:]), (ea, res.pose_cov[:, :3, :3])):
        nees = np.einsum("fi,fi->f", err, np.linalg.solve(cov, err[..., None])[..., 0])
        assert 1.5 < nees.mean() < 6.0, nees.mean()


@pytest.mark.parametrize("k", [200, 300])
def test_wrong_pose_in_manoeuvres_is_gated(manoeuvres: _Case, k: int) -> None:
    """A wrong pose (tilted 15 deg, shifted 0.3 m) between yaw steps (frame 200) or inside
    one (frame 300, 1.7 rad/s): gated, not absorbed by the per-step process weights, and
    its neighbours stay where the clean log puts them."""
    e = manoeuvres.est
    covs = {"pose_cov": e.pose_cov, "velocity_cov": e.velocity_cov}
    R, p = e.R_w_b.copy(), e.p_w_b.copy()
    R[k] = R[k] @ exp_so3(np.array([0.26, 0.0, 0.0]))
    p[k] = p[k] + np.array([0.3, -0.1, 0.05])
    clean = manoeuvres.smooth(**covs)
    res = manoeuvres.smooth(R=R, p=p, **covs)
    assert res.status[k] == "gated"
    near = np.r_[k - 5 : k + 6]
    d = log_so3(np.swapaxes(clean.R_w_b[near], 1, 2) @ res.R_w_b[near])
    assert np.max(np.linalg.norm(d, axis=1)) < 0.1 * 0.26
    assert np.max(np.abs(res.p_w_b[near] - clean.p_w_b[near])) < 0.1 * 0.3


def test_failed_frames_are_bridged(manoeuvres: _Case) -> None:
    """Frames whose per-frame pose failed inside the flight get a pose, close to the truth."""
    e = manoeuvres.est
    ok = e.pose_ok.copy()
    dropped = np.r_[100:110, 250, 251, 400:405]
    ok[dropped] = False
    R = e.R_w_b.copy()
    p = e.p_w_b.copy()
    R[dropped] = np.nan
    p[dropped] = np.nan
    res = manoeuvres.smooth(R=R, p=p, pose_ok=ok)
    assert set(res.status[dropped]) == {"bridged"}
    assert np.all(np.isfinite(res.p_w_b)) and np.all(np.isfinite(res.R_w_b))
    raw_rmse = _rmse((e.p_w_b - manoeuvres.p)[e.pose_ok])
    assert _rmse(res.p_w_b[dropped] - manoeuvres.p[dropped]) < 3 * raw_rmse
    att = log_so3(np.swapaxes(manoeuvres.R[dropped], 1, 2) @ res.R_w_b[dropped])
    raw_att = log_so3(np.swapaxes(manoeuvres.R, 1, 2) @ e.R_w_b)[e.pose_ok]
    assert _rmse(att) < 3 * _rmse(raw_att)


def test_long_gap_is_unbridged(descent: _Case) -> None:
    """A gap longer than twice max_bridge_s: its middle is NaN with status unbridged."""
    e = descent.est
    ok = e.pose_ok.copy()
    vok = np.ones_like(ok)
    ok[200:260] = False  # 2 s at 30 Hz
    vok[200:260] = False
    res = smooth_trajectory(
        descent.t, e.R_w_b, e.p_w_b, descent.vm, descent.wm, ok, vok,
        config=SmoothConfig(max_bridge_s=0.5),
    )  # fmt: skip
    t = descent.t
    far = np.minimum(t - t[199], t[260] - t) > 0.5 + 1e-9
    far[:200] = far[260:] = False
    assert far.sum() == 30  # frames 215..244
    assert set(res.status[far]) == {"unbridged"}
    assert np.all(np.isnan(res.p_w_b[far])) and np.all(np.isnan(res.q_w_b[far]))
    assert set(res.status[200:260][~far[200:260]]) == {"bridged"}
    assert np.all(np.isfinite(res.p_w_b[~far]))


def test_wrong_solution_pose_is_gated(descent: _Case) -> None:
    """A wrong pose (tilted 15 deg and shifted 0.3 m) is gated and does not pull its neighbours."""
    e = descent.est
    R, p = e.R_w_b.copy(), e.p_w_b.copy()
    k = 300
    R[k] = R[k] @ exp_so3(np.array([0.26, 0.0, 0.0]))
    p[k] = p[k] + np.array([0.3, -0.1, 0.05])
    clean = descent.smooth()
    res = descent.smooth(R=R, p=p)
    assert res.status[k] == "gated"
    near = np.r_[k - 5 : k + 6]
    assert np.max(np.abs(res.p_w_b[near] - clean.p_w_b[near])) < 0.1 * 0.3
    d = log_so3(np.swapaxes(clean.R_w_b[near], 1, 2) @ res.R_w_b[near])
    assert np.max(np.linalg.norm(d, axis=1)) < 0.1 * 0.26
    assert np.count_nonzero(res.status == "gated") <= np.count_nonzero(clean.status == "gated") + 1


def test_uneven_steps_and_given_noise(descent: _Case) -> None:
    """Every third frame dropped from the series (uneven dt); given process noise is used."""
    e = descent.est
    keep = np.ones(len(e), bool)
    keep[::3] = False
    res = smooth_trajectory(
        descent.t[keep], e.R_w_b[keep], e.p_w_b[keep], descent.vm[keep], descent.wm[keep],
        e.pose_ok[keep], e.velocity_ok[keep],
        config=SmoothConfig(accel_std_mps2=0.05, gyro_std_radps2=0.2),
    )  # fmt: skip
    assert res.accel_std_mps2 == 0.05 and res.gyro_std_radps2 == 0.2
    assert not res.fitted["accel_std_mps2"]
    raw = _rmse((e.p_w_b - descent.p)[keep])
    assert _rmse(res.p_w_b - descent.p[keep]) < 0.7 * raw


def test_chunked_equals_one_chunk(descent: _Case) -> None:
    """Overlapping chunks of the numpy engine give the one-piece smoother's result (the cut is
    invisible; the compiled engine's pieces: tests/fusion/test_compiled.py)."""
    q = {"accel_std_mps2": 0.05, "gyro_std_radps2": 0.2}
    one = descent.smooth(config=SmoothConfig(**q))
    assert chunk_index(len(descent.t), 100, 200)[0].shape[0] >= 5  # the log is really cut
    chunked = descent.smooth(
        config=SmoothConfig(engine="numpy", chunk_frames=100, chunk_margin=200, **q)
    )
    assert chunked.status.tolist() == one.status.tolist()
    raw = descent.est
    # The cut changes the result by less than 0.1 % of the per-frame errors.
    assert np.max(np.abs(chunked.p_w_b - one.p_w_b)) < 1e-3 * _rmse(raw.p_w_b - descent.p)
    assert np.max(np.abs(chunked.omega_b - one.omega_b)) < 1e-3 * _rmse(raw.omega_b - descent.w)


def test_covariances_given_are_used() -> None:
    """Given per-frame covariances weight the frames: a frame claimed 100x noisier is ignored."""
    rng = np.random.default_rng(0)
    n = 120
    t = np.arange(n) / 30.0
    R = np.repeat(np.eye(3)[None], n, axis=0)
    p_true = np.column_stack([0.5 * t, 0 * t, -3 + 0 * t])
    v_true = np.tile([0.5, 0.0, 0.0], (n, 1))
    p = p_true + rng.normal(0, 0.01, (n, 3))
    p[60] += 0.05  # within the gate if trusted at its claimed 1 m std
    pose_cov = np.tile(np.diag([1e-4] * 3 + [1e-4] * 3), (n, 1, 1))
    pose_cov[60, 3:, 3:] = np.eye(3)
    vel_cov = np.tile(np.diag([1e-4] * 3 + [1e-4] * 3), (n, 1, 1))
    ok = np.ones(n, bool)
    res = smooth_trajectory(t, R, p, v_true + rng.normal(0, 0.01, (n, 3)), np.zeros((n, 3)),
                            ok, ok, pose_cov=pose_cov, velocity_cov=vel_cov)  # fmt: skip
    assert abs(res.p_w_b[60, 0] - p_true[60, 0]) < 0.01
    assert res.pose_cov.shape == (n, 6, 6) and np.all(np.diagonal(res.pose_cov, 0, 1, 2) > 0)
    # The smoothed std is below the per-frame one inside the log.
    assert np.all(np.sqrt(res.pose_cov[20:100, 3, 3]) < 0.01)


def test_nothing_measured_is_all_unbridged() -> None:
    n = 10
    nan3 = np.full((n, 3), np.nan)
    res = smooth_trajectory(np.arange(n) / 30, np.full((n, 3, 3), np.nan), nan3, nan3, nan3,
                            np.zeros(n, bool), np.zeros(n, bool))  # fmt: skip
    assert set(res.status) == {"unbridged"} and np.all(np.isnan(res.p_w_b))


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="non-decreasing"):
        smooth_trajectory(np.array([0.0, 1.0, 0.5]), np.repeat(np.eye(3)[None], 3, 0),
                          np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)),
                          np.ones(3, bool), np.ones(3, bool))  # fmt: skip
    with pytest.raises(ValueError, match="shapes"):
        smooth_trajectory(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)),
                          np.zeros((3, 3)), np.ones(3, bool), np.ones(3, bool))  # fmt: skip


def test_integrator_chain_closed_form() -> None:
    """Against the continuous-time integral Q = int_0^dt e^{Ft} L L^T e^{F^T t} dt (numeric)."""
    dt = 0.07
    F, Q0 = integrator_chain(dt, 3)
    s = np.linspace(0, dt, 20001)
    g = np.stack([s**2 / 2, s, np.ones_like(s)], 1)  # e^{A s} e_3 for the chain
    Qn = np.trapezoid(g[:, :, None] * g[:, None, :], s, axis=0)
    assert np.allclose(Q0, Qn, rtol=1e-6, atol=1e-14)
    assert np.allclose(F, [[1, dt, dt**2 / 2], [0, 1, dt], [0, 0, 1]])


def test_right_jacobian_first_order() -> None:
    rng = np.random.default_rng(1)
    phi = rng.normal(0, 0.8, 3)
    d = rng.normal(0, 1e-6, 3)
    lhs = exp_so3(phi + d)
    rhs = exp_so3(phi) @ exp_so3(right_jacobian_so3(phi) @ d)
    assert np.max(np.abs(lhs - rhs)) < 1e-11


def test_frames_the_estimator_fails_on_get_a_pose() -> None:
    """Frames left with 2 tracks (the estimator fails: too few points) are bridged end to end."""
    from vislog.data import TrackLog

    f = manoeuvring_flight(noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(9))
    tr = f.tracks
    starved = np.isin(tr.frame, np.r_[200:208, 330]) & (tr.feature_id > 1)
    keep = ~starved
    tracks = TrackLog(
        t_ns=tr.t_ns[keep], frame=tr.frame[keep], feature_id=tr.feature_id[keep],
        u_px=tr.u_px[keep], v_px=tr.v_px[keep], du_pxps=tr.du_pxps[keep],
        dv_pxps=tr.dv_pxps[keep],
    )  # fmt: skip
    est = estimate_tracks(tracks, f.camera, f.reference, workers=1)
    failed = ~est.pose_ok
    assert failed.sum() == 9
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    res = smooth_trajectory(
        t, est.R_w_b, est.p_w_b, est.v_b, est.omega_b, est.pose_ok, est.velocity_ok
    )
    assert set(res.status[failed]) == {"bridged"}
    assert np.all(np.isfinite(res.p_w_b)) and np.all(np.isfinite(res.q_w_b))
    i = np.searchsorted(f.truth.t_ns, est.t_ns)
    err = np.linalg.norm(res.p_w_b[failed] - f.truth.p_w_b[i][failed], axis=1)
    raw = np.linalg.norm(est.p_w_b[~failed] - f.truth.p_w_b[i][~failed], axis=1)
    assert np.sqrt(np.mean(err**2)) < 2 * np.sqrt(np.mean(raw**2))


def _rate_series(omega: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Attitudes integrated from body rates ``omega`` (30 Hz), measured with white noise."""
    n, dt = len(omega), 1.0 / 30.0
    R = np.empty((n, 3, 3))
    R[0] = np.eye(3)
    for k in range(1, n):
        R[k] = R[k - 1] @ exp_so3(omega[k - 1] * dt)
    Rm = R @ exp_so3(rng.normal(0.0, 0.01, (n, 3)))
    wm = omega + rng.normal(0.0, 0.02, (n, 3))
    t = np.arange(n) * dt
    p = np.zeros((n, 3))
    return t, Rm, p, p.copy(), wm


@pytest.mark.parametrize("kind", ["random-walk", "smooth"])
def test_angular_model_chosen_by_likelihood(kind: str) -> None:
    """Body rates with white angular acceleration (a controller changing its torque every
    frame) get the random-walk model; smooth rates the white-angular-jerk one."""
    rng = np.random.default_rng(21)
    n = 600
    if kind == "random-walk":
        omega = np.cumsum(rng.normal(0.0, 0.02, (n, 3)), axis=0)
    else:
        tt = np.arange(n) / 30.0
        omega = 0.5 * np.column_stack([np.sin(1.3 * tt), np.cos(0.9 * tt), np.sin(0.5 * tt)])
    t, R, p, v, w = _rate_series(omega, rng)
    ok = np.ones(n, dtype=bool)
    res = smooth_trajectory(t, R, p, v, w, ok, ok)
    assert res.gyro_order == (2 if kind == "random-walk" else 3)
    assert _rmse(res.omega_b - omega) < _rmse(w - omega)


@pytest.fixture(scope="module")
def sim_landing() -> tuple[object, object]:
    """The simulator's closed-loop landing (sample_data), per-frame estimates with covariances."""
    from pathlib import Path

    from vislog.io.mcap_log import read_log

    log = read_log(Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap")
    est = estimate_tracks(log.tracks, log.camera, log.reference, workers=1)
    return log, est


def test_sim_landing_ratios(sim_landing: tuple[object, object]) -> None:
    """The target ratios (docs/smoothing.md) on the simulator's landing, with the per-frame covariances.

    Position, attitude and body velocity meet them. The angular velocity cannot: the true body
    rates of the closed loop change from frame to frame by more than the per-frame error (its
    controller reacts to each frame's estimate), so no motion model predicts a frame's rate
    from its neighbours much better than it is measured (docs/smoothing.md); the test checks
    that physical fact instead, that the smoother picked the random-walk rate model for it,
    and that the smoothed rates are never worse than the per-frame ones (a smoother on a log
    its model fits: true rate jumps are not gated as outliers).
    """
    log, est = sim_landing
    tr = log.truth  # type: ignore[attr-defined]
    e = est  # type: ignore[assignment]
    i = np.searchsorted(tr.t_ns, e.t_ns)  # type: ignore[attr-defined]
    Rt = matrix_from_quat_wxyz(tr.q_w_b[i])
    t = (e.t_ns - e.t_ns[0]) * 1e-9  # type: ignore[attr-defined]
    res = smooth_trajectory(
        t, e.R_w_b, e.p_w_b, e.v_b, e.omega_b, e.pose_ok, e.velocity_ok,  # type: ignore[attr-defined]
        pose_cov=e.pose_cov, velocity_cov=e.velocity_cov,  # type: ignore[attr-defined]
    )  # fmt: skip
    att = lambda R: log_so3(np.swapaxes(Rt, 1, 2) @ R)  # noqa: E731
    r = {
        "pos": _rmse(res.p_w_b - tr.p_w_b[i]) / _rmse(e.p_w_b - tr.p_w_b[i]),  # type: ignore[attr-defined]
        "att": _rmse(att(res.R_w_b)) / _rmse(att(e.R_w_b)),  # type: ignore[attr-defined]
        "vel": _rmse(res.v_b - tr.v_b[i]) / _rmse(e.v_b - tr.v_b[i]),  # type: ignore[attr-defined]
    }
    assert all(r[k] <= LIMITS[k] for k in r), r
    w_true = tr.omega_b[i]
    step = _rmse(np.diff(w_true, axis=0))
    assert step > 2 * _rmse(e.omega_b - w_true)  # type: ignore[attr-defined]
    assert res.gyro_order == 2
    assert _rmse(res.omega_b - w_true) <= 1.0 * _rmse(e.omega_b - w_true)  # type: ignore[attr-defined]


def test_wrong_pose_in_sim_landing_is_gated(sim_landing: tuple[object, object]) -> None:
    """With the rates as a random walk (the simulator's landing) a wrong pose (tilted 15 deg,
    shifted 0.3 m) in the violent first seconds is still gated, and its frame's rate with it
    when that rate is wrong too (a faulty frame fails both tests); the neighbours stay where
    the clean log puts them."""
    _log, e = sim_landing
    t = (e.t_ns - e.t_ns[0]) * 1e-9  # type: ignore[attr-defined]
    covs = {"pose_cov": e.pose_cov, "velocity_cov": e.velocity_cov}  # type: ignore[attr-defined]
    args = (e.v_b, e.omega_b, e.pose_ok, e.velocity_ok)  # type: ignore[attr-defined]
    clean = smooth_trajectory(t, e.R_w_b, e.p_w_b, *args, **covs)  # type: ignore[attr-defined]
    for k in (60, 400):
        R, p, w = e.R_w_b.copy(), e.p_w_b.copy(), e.omega_b.copy()  # type: ignore[attr-defined]
        R[k] = R[k] @ exp_so3(np.array([0.26, 0.0, 0.0]))
        p[k] = p[k] + np.array([0.3, -0.1, 0.05])
        w[k] = w[k] + np.array([0.0, 1.5, 0.0])
        res = smooth_trajectory(t, R, p, e.v_b, w, *args[2:], **covs)  # type: ignore[attr-defined]
        assert res.gyro_order == 2
        assert res.status[k] == "gated"
        # The count also holds the translation's gated body velocities, which move with the
        # attitude's process noise (chosen by cross-validation on each log): the frame's own
        # rate is checked by its smoothed value below (within 10 % of the error put in).
        assert res.counts["velocity_gated"] >= 1
        near = np.r_[k - 5 : k + 6]
        d = log_so3(np.swapaxes(clean.R_w_b[near], 1, 2) @ res.R_w_b[near])
        assert np.max(np.linalg.norm(d, axis=1)) < 0.1 * 0.26
        assert np.max(np.abs(res.p_w_b[near] - clean.p_w_b[near])) < 0.1 * 0.3
        assert np.max(np.abs(res.omega_b[near] - clean.omega_b[near])) < 0.1 * 1.5


def test_process_noise_follows_the_motion() -> None:
    """Violent rates, then calm ones: each part gets its own process noise, and both parts
    are smoothed below their measurement error (one density for the whole log would
    smooth the violent part away or leave the calm part noisy)."""
    rng = np.random.default_rng(4)
    n = 1024
    steps = rng.normal(0.0, 1.0, (n, 3)) * np.where(np.arange(n) < n // 2, 0.03, 0.001)[:, None]
    omega = np.cumsum(steps, axis=0)
    t, R, p, v, w = _rate_series(omega, rng)
    ok = np.ones(n, dtype=bool)
    res = smooth_trajectory(t, R, p, v, w, ok, ok, config=SmoothConfig(gyro_order=2))
    one = smooth_trajectory(
        t, R, p, v, w, ok, ok, config=SmoothConfig(gyro_order=2, local_process_noise=False)
    )
    for part in (slice(0, n // 2), slice(n // 2, n)):
        err = _rmse((res.omega_b - omega)[part])
        assert err < _rmse((w - omega)[part]), part
        assert err < _rmse((one.omega_b - omega)[part]), part
