"""Vision observers against the simulated truth: exact without noise, better with filtering."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations, exp_so3, matrix_from_euler_zyx
from vislog.sim.camera_sim import (
    CameraSim,
    CameraSimConfig,
    camera_pose,
    default_camera,
    make_reference,
    project_velocities,
)
from vislog.sim.kalman import ConstantVelocityKalman, KalmanConfig, KalmanObserver
from vislog.sim.pad import default_pad
from vislog.sim.state import RigidBodyState
from vislog.sim.vision import (
    ImuAidedObserver,
    ImuConfig,
    SimulatedImu,
    VisionObserver,
    attitude_aided_position,
    attitude_aided_velocity,
    pad_points_from_reference,
)


def _state(p, v=(0, 0, 0), euler=(0, 0, 0), w=(0, 0, 0)) -> RigidBodyState:
    return RigidBodyState(
        p_w_b=np.asarray(p, float),
        v_w=np.asarray(v, float),
        R_w_b=matrix_from_euler_zyx(*euler),
        omega_b=np.asarray(w, float),
    )


TRUTH = _state(
    p=(0.8, -0.5, -4.0), v=(0.3, -0.2, 0.25), euler=(0.04, -0.03, 0.5), w=(0.05, -0.1, 0.2)
)


def test_pad_points_from_reference_recovers_the_pad() -> None:
    camera = default_camera()
    pad = default_pad()
    ids, pts = pad_points_from_reference(make_reference(camera, pad), camera)
    np.testing.assert_array_equal(ids, pad.feature_ids)
    np.testing.assert_allclose(pts, pad.points_w, atol=1e-12)


def test_attitude_aided_least_squares_is_exact_without_noise() -> None:
    camera = default_camera()
    pad = default_pad()
    p_b_c = np.array([0.1, -0.05, 0.12])
    s = TRUTH
    uv, duv, Z = project_velocities(
        camera, pad.points_w, s.p_w_b, s.v_w, s.R_w_b, s.omega_b, R_B_C_DOWN, p_b_c
    )
    p_w_c, R_w_c = camera_pose(s.p_w_b, s.R_w_b, R_B_C_DOWN, p_b_c)
    x = camera.normalized_from_pixel(uv)
    p_est, cond = attitude_aided_position(x, pad.points_w, R_w_c)
    np.testing.assert_allclose(p_est, p_w_c, atol=1e-10)
    assert cond < 1e6
    xdot = camera.normalized_velocity_from_pixel(uv, duv)
    v_c = attitude_aided_velocity(x, xdot, Z, R_B_C_DOWN.T @ s.omega_b)
    v_w_c = s.v_w + s.R_w_b @ np.cross(s.omega_b, p_b_c)
    np.testing.assert_allclose(R_w_c @ v_c, v_w_c, atol=1e-10)


def _noise_free(rate_hz: float = 30.0) -> CameraSimConfig:
    return CameraSimConfig(noise_px=0.0, flow_noise_pxps=0.0, rate_hz=rate_hz, quantum_px=0.0)


def test_vision_observer_is_exact_without_noise_and_logs_tracks() -> None:
    cfg = _noise_free()
    sim = CameraSim(cfg, np.random.default_rng(0))
    obs = VisionObserver(sim, make_reference(cfg.camera))
    assert obs.rate_hz == 30.0
    est = obs.observe(123_000_000, TRUTH)
    assert est is not None and est.valid
    assert est.t_ns == 123_000_000
    np.testing.assert_allclose(est.p_w_b, TRUTH.p_w_b, atol=1e-6)
    np.testing.assert_allclose(est.R_w_b, TRUTH.R_w_b, atol=1e-7)
    np.testing.assert_allclose(est.v_w, TRUTH.v_w, atol=1e-6)
    np.testing.assert_allclose(est.omega_b, TRUTH.omega_b, atol=1e-6)
    tracks = obs.tracks()
    assert tracks.n_observations == default_pad().n_features
    assert tracks.has_velocities
    cols = obs.estimate_columns()
    assert cols["pose_status"][0] == "ok"
    np.testing.assert_allclose(cols["x_m"], TRUTH.p_w_b[0], atol=1e-6)


def test_vision_observer_returns_none_when_the_pad_is_out_of_view() -> None:
    cfg = _noise_free()
    obs = VisionObserver(CameraSim(cfg, np.random.default_rng(0)), make_reference(cfg.camera))
    assert obs.observe(0, _state(p=(30.0, 0.0, -3.0))) is None
    assert obs.outputs == []
    assert len(obs.frames) == 1


def test_vision_observer_error_grows_with_noise_and_height() -> None:
    def mean_error(noise: float, height: float) -> float:
        cfg = CameraSimConfig(noise_px=noise)
        obs = VisionObserver(CameraSim(cfg, np.random.default_rng(5)), make_reference(cfg.camera))
        s = _state(p=(0.3, 0.2, -height), euler=(0.02, 0.01, 0.3))
        errs = []
        for i in range(60):
            e = obs.observe(i, s)
            assert e is not None
            errs.append(np.linalg.norm(e.p_w_b - s.p_w_b))
        return float(np.mean(errs))

    e1, e2 = mean_error(1.0, 3.0), mean_error(2.0, 3.0)
    assert 1.5 < e2 / e1 < 2.5  # linear in the pixel noise
    assert mean_error(2.0, 6.0) > 2.0 * e2


def test_imu_aided_observer_exact_without_noise() -> None:
    cfg = _noise_free()
    imu = SimulatedImu(
        ImuConfig(attitude_noise_rad=0.0, gyro_noise_radps=0.0), np.random.default_rng(1)
    )
    for method in ("attitude_aided", "planar"):
        sim = CameraSim(cfg, np.random.default_rng(0))
        obs = ImuAidedObserver(sim, make_reference(cfg.camera), imu, method=method)
        est = obs.observe(0, TRUTH)
        assert est is not None
        np.testing.assert_allclose(est.p_w_b, TRUTH.p_w_b, atol=1e-6)
        np.testing.assert_allclose(est.v_w, TRUTH.v_w, atol=1e-6)
        np.testing.assert_allclose(est.R_w_b, TRUTH.R_w_b, atol=1e-12)
        np.testing.assert_allclose(est.omega_b, TRUTH.omega_b, atol=1e-12)


def test_imu_aided_beats_pure_vision_far_from_the_pad() -> None:
    s = _state(p=(1.5, 0.8, -7.0), euler=(0.03, -0.02, 0.4))
    cfg = CameraSimConfig(noise_px=2.0)
    ref = make_reference(cfg.camera)
    vis = VisionObserver(CameraSim(cfg, np.random.default_rng(2)), ref)
    imu = SimulatedImu(ImuConfig(), np.random.default_rng(3))
    aided = ImuAidedObserver(CameraSim(cfg, np.random.default_rng(2)), ref, imu)
    ev, ea = [], []
    for i in range(100):
        a, b = vis.observe(i, s), aided.observe(i, s)
        assert a is not None and b is not None
        ev.append(np.linalg.norm(a.p_w_b - s.p_w_b))
        ea.append(np.linalg.norm(b.p_w_b - s.p_w_b))
        assert angle_between_rotations(b.R_w_b, s.R_w_b) < np.deg2rad(2.0)
    assert np.mean(ea) < 0.5 * np.mean(ev)


def test_simulated_imu_noise_statistics() -> None:
    imu = SimulatedImu(
        ImuConfig(attitude_noise_rad=0.01, gyro_noise_radps=0.02), np.random.default_rng(0)
    )
    errs_R, errs_w = [], []
    for _ in range(2000):
        R, w = imu.measure(TRUTH)
        dR = TRUTH.R_w_b.T @ R
        errs_R.append(angle_between_rotations(dR, np.eye(3)))
        errs_w.append(w - TRUTH.omega_b)
    # The angle of an isotropic Gaussian rotation vector is Maxwell distributed: mean 2 s sqrt(2/pi).
    assert np.mean(errs_R) == pytest.approx(0.01 * 2 * np.sqrt(2 / np.pi), rel=0.05)
    np.testing.assert_allclose(np.std(errs_w, axis=0), 0.02, rtol=0.06)


def test_constant_velocity_kalman_tracks_a_ramp() -> None:
    rng = np.random.default_rng(0)
    kf = ConstantVelocityKalman(accel_std_mps2=0.05)
    v = np.array([0.5, -0.2, 0.1])
    dt = 1 / 30
    kf.reset(np.zeros(3), np.zeros(3), 1.0, 1.0)
    for k in range(1, 600):
        kf.predict(dt)
        assert kf.update(v * k * dt + rng.normal(0, 0.05, 3), "p", 0.05, 1e9)
    np.testing.assert_allclose(kf.x[3:], v, atol=0.03)
    np.testing.assert_allclose(kf.x[:3], v * 599 * dt, atol=0.03)
    # The innovation gate rejects a 10-sigma outlier and leaves the state alone.
    before = kf.x.copy()
    assert not kf.update(kf.x[:3] + 10.0, "p", 0.05, 16.3)
    np.testing.assert_array_equal(kf.x, before)


def _moving_truth(t_s: float) -> RigidBodyState:
    p0 = np.array([0.5, -0.3, -3.0])
    v = np.array([0.2, 0.1, 0.05])
    w = np.array([0.0, 0.0, 0.1])
    return RigidBodyState(
        p_w_b=p0 + v * t_s,
        v_w=v,
        R_w_b=matrix_from_euler_zyx(0.02, -0.01, 0.3) @ exp_so3(w * t_s),
        omega_b=w,
    )


def test_kalman_observer_filters_vision_noise() -> None:
    cfg = CameraSimConfig(noise_px=2.0, flow_noise_pxps=20.0)
    ref = make_reference(cfg.camera)
    vis = VisionObserver(CameraSim(cfg, np.random.default_rng(9)), ref)
    kal = KalmanObserver(CameraSim(cfg, np.random.default_rng(9)), ref)
    ev, ek = [], []
    for k in range(240):
        t_ns = round(k * 1e9 / 30)
        s = _moving_truth(t_ns * 1e-9)
        a, b = vis.observe(t_ns, s), kal.observe(t_ns, s)
        assert a is not None and b is not None and b.valid
        if k >= 60:  # after the filter settled
            ev.append(np.linalg.norm(a.v_w - s.v_w))
            ek.append(np.linalg.norm(b.v_w - s.v_w))
    assert np.mean(ek) < 0.5 * np.mean(ev)
    # The measurement model fits the estimator's errors: the 0.1 % gate rejects almost nothing.
    assert np.mean([p and v for p, v in kal.accepted[60:]]) > 0.9


def test_kalman_observer_coasts_then_reports_invalid() -> None:
    cfg = _noise_free()
    kal = KalmanObserver(
        CameraSim(cfg, np.random.default_rng(0)),
        make_reference(cfg.camera),
        KalmanConfig(max_coast_s=0.5),
    )
    s = _moving_truth(0.0)
    e = kal.observe(0, s)
    assert e is not None and e.valid
    lost = _state(p=(40.0, 0.0, -3.0))  # pad out of view
    e = kal.observe(400_000_000, lost)
    assert e is not None and e.valid  # coasting, 0.4 s
    np.testing.assert_allclose(e.p_w_b, s.p_w_b + s.v_w * 0.4, atol=1e-5)
    e = kal.observe(600_000_000, lost)
    assert e is not None and not e.valid


def test_build_observer_takes_the_camera_from_the_scenario() -> None:
    from vislog.sim.observer import TruthObserver
    from vislog.sim.scenario import Scenario
    from vislog.sim.vision import build_observer

    sc = Scenario(
        noise_px=1.5, flow_noise_pxps=3.0, camera_hz=20.0, camera_f_px=350.0, dropout_prob=0.1
    )
    s = build_observer("vision", sc, seed=1)
    cfg = s.camera_config
    assert (cfg.noise_px, cfg.flow_sigma_pxps, cfg.rate_hz) == (1.5, 3.0, 20.0)
    assert cfg.camera.fx == 350.0 and cfg.frame_dropout_prob == 0.1
    assert s.observer.rate_hz == 20.0 and s.vision is s.observer
    assert (
        build_observer("vision", sc, seed=1, flow_noise_pxps=0.5).camera_config.flow_sigma_pxps
        == 0.5
    )
    # The reference is taken at the scenario's desired pose.
    sc2 = Scenario(p_d_m=(0.0, 0.0, -3.0))
    assert build_observer("kalman", sc2, seed=0).reference.distance_m == pytest.approx(3.0)
    t = build_observer("truth", sc, seed=0)
    assert (
        isinstance(t.observer, TruthObserver) and t.vision is None and t.shadow_camera is not None
    )
    with pytest.raises(ValueError, match="unknown observer"):
        build_observer("sonar", sc, seed=0)
