"""The ``imu`` observer's attitude filter (:mod:`vislog.sim.observers.ahrs`) against closed forms:
the gyro-bias estimate's convergence (the linearised error dynamics, solved by the matrix
exponential), the tilt error under a constant horizontal acceleration (the second-order
response to the apparent vertical), the camera heading of a synthetic pose, the latency-aware
heading update, and the character of its errors in a closed-loop flight."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from _cli import run_command

from vislog.cli.simulate import register
from vislog.geometry.so3 import exp_so3, hat, log_so3
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.observers import build_observer
from vislog.sim.observers.ahrs import (
    AhrsGains,
    ComplementaryAhrs,
    heading_from_pad,
    matrix_from_quat,
    quat_from_matrix,
)
from vislog.sim.params import G_MPS2
from vislog.sim.scenario import Scenario

RATE_HZ = 200.0
DT = 1.0 / RATE_HZ


def _rz(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_the_filter_converges_to_a_constant_gyro_bias_as_the_linear_closed_form() -> None:
    """A level body turning about the vertical at 0.2 rad/s, read by a gyro with a constant
    bias ``b``, at rest (the accelerometer reads ``−g R^T e3``) and with the true heading at every
    sample. Linearised, the error ``δ`` (``R̂ = R exp(hat δ)``, body) and ``b̃ = b̂ − b`` obey
    ``δ' = −ω × δ − b̃ − K_P δ``, ``b̃' = K_I δ`` (``K = diag(tilt, tilt, heading)``), from
    ``δ = 0``, ``b̃ = −b``: the filter's bias estimate follows ``expm(A t)`` within 3 % of
    ``|b|`` (the discrete 200 Hz step and the second-order terms of a 0.6° error) and ends
    within 0.1 % of ``b``."""
    gains = AhrsGains(tilt_kp_per_s=1.0, tilt_ki_per_s2=0.25, heading_kp_per_s=0.8,
                      heading_ki_per_s2=0.2)  # fmt: skip
    b = np.array([0.006, -0.004, 0.005])
    w = np.array([0.0, 0.0, 0.2])
    ahrs = ComplementaryAhrs(gains, quat_from_matrix(np.eye(3)), 0)
    n = round(60.0 * RATE_HZ)
    est = np.zeros((n + 1, 3))
    f_b = (0.0, 0.0, -G_MPS2)  # level: R^T e3 = e3 at every yaw
    for k in range(1, n + 1):
        t_ns = round(k * DT * 1e9)
        ahrs.update(tuple(w * DT + b * DT), f_b, DT, t_ns)  # type: ignore[arg-type]
        ahrs.heading(0.2 * k * DT, t_ns)
        est[k] = ahrs.bias_radps
    kp = np.diag([gains.tilt_kp_per_s] * 2 + [gains.heading_kp_per_s])
    ki = np.diag([gains.tilt_ki_per_s2] * 2 + [gains.heading_ki_per_s2])
    A = np.block([[-hat(w) - kp, -np.eye(3)], [ki, np.zeros((3, 3))]])
    s0 = np.concatenate([np.zeros(3), -b])
    for t in (2.0, 5.0, 10.0, 20.0):
        b_tilde = (scipy.linalg.expm(A * t) @ s0)[3:]
        k = round(t * RATE_HZ)
        np.testing.assert_allclose(est[k], b + b_tilde, atol=0.03 * np.linalg.norm(b))
    np.testing.assert_allclose(est[-1], b, atol=1e-3 * np.linalg.norm(b))


def test_tilt_error_under_a_constant_horizontal_acceleration_is_the_second_order_response() -> None:
    """A helicopter accelerating north at 1 m/s² holds its thrust along ``a − g e3``: pitched
    down by ``θ = atan(a/g)``, its accelerometer reads a specific force along the body's −z, as if
    level. From the truth, the filter's tilt error ``ε`` (the angle between ``R̂^T e3`` and
    ``R^T e3``) is then ``θ + u(t)`` with ``u'' + k_P u' + k_I u = 0``, ``u(0) = −θ``,
    ``u'(0) = k_P θ``; here ``k_P = 1``, ``k_I = 0.16`` (roots −0.2 and −0.8): closed form
    within 1 % of θ, and the steady state ``ε → θ`` (5.8°)."""
    gains = AhrsGains(tilt_kp_per_s=1.0, tilt_ki_per_s2=0.16)
    a = 1.0
    theta = math.atan(a / G_MPS2)
    R = _ry(-theta)  # nose down: thrust (body -z) tilted toward +x
    f_b = R.T @ (np.array([a, 0.0, 0.0]) - np.array([0.0, 0.0, G_MPS2]))
    np.testing.assert_allclose(f_b[:2], 0.0, atol=1e-12)  # reads level
    ahrs = ComplementaryAhrs(gains, quat_from_matrix(R), 0)
    r1, r2 = -0.2, -0.8
    # u = A1 e^{r1 t} + A2 e^{r2 t}: A1 + A2 = -θ, r1 A1 + r2 A2 = k_P θ
    A2 = (gains.tilt_kp_per_s * theta + r1 * theta) / (r2 - r1)
    A1 = -theta - A2
    fb = (float(f_b[0]), float(f_b[1]), float(f_b[2]))
    checks = {round(t * RATE_HZ): t for t in (0.5, 1.0, 2.0, 4.0, 8.0, 40.0)}
    for k in range(1, round(40.0 * RATE_HZ) + 1):
        ahrs.update((0.0, 0.0, 0.0), fb, DT, round(k * DT * 1e9))
        if k in checks:
            t = checks[k]
            v_hat, v = ahrs.R_w_b[2], R[2]
            err = math.acos(min(1.0, float(v_hat @ v)))
            expect = theta + A1 * math.exp(r1 * t) + A2 * math.exp(r2 * t)
            assert err == pytest.approx(expect, abs=0.01 * theta), t
    assert math.acos(min(1.0, float(ahrs.R_w_b[2] @ R[2]))) == pytest.approx(theta, rel=1e-3)


def test_heading_from_pad_is_the_yaw_of_a_synthetic_pose() -> None:
    """Pad points on ``z = 0`` seen from a camera 4 m up, body yawed 0.7 rad and tilted 8°:
    with the true tilt, the bearings give the yaw exactly (projection by hand, no noise)."""
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-1.0, 1.0, (12, 2)), np.zeros(12)])
    R_b_c = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for psi in (0.7, -2.9, 3.1):
        R_w_b = _rz(psi) @ exp_so3(np.array([0.1, -0.08, 0.0]))
        p = np.array([0.3, -0.2, -4.0])
        X_c = (X - p) @ (R_w_b @ R_b_c)  # rows R_w_c^T (X - p)
        x = X_c[:, :2] / X_c[:, 2:3]
        got = heading_from_pad(x, X, R_w_b, R_b_c)
        yaw = math.atan2(R_w_b[1, 0], R_w_b[0, 0])
        assert got is not None and got == pytest.approx(yaw, abs=1e-9)
    assert heading_from_pad(x[:2], X[:2], R_w_b, R_b_c) is None


def test_a_late_heading_corrects_the_attitude_it_saw() -> None:
    """Turning at 0.5 rad/s with a perfect gyro, the camera's true heading of each frame (30 Hz)
    arriving 0.2 s late: compared with the filter's yaw at the frame's time the innovation is 0
    and the attitude stays exact; compared with the newer attitude (what a filter unaware of
    the latency does) it would be 0.1 rad each frame."""
    gains = AhrsGains(heading_kp_per_s=2.0, heading_ki_per_s2=1.0)
    ahrs = ComplementaryAhrs(gains, quat_from_matrix(np.eye(3)), 0)
    frames: list[tuple[int, float]] = []
    for k in range(1, round(5.0 * RATE_HZ) + 1):
        t_ns = round(k * DT * 1e9)
        ahrs.update((0.0, 0.0, 0.5 * DT), (0.0, 0.0, -G_MPS2), DT, t_ns)
        if k % 7 == 0:  # a frame every 35 ms
            frames.append((t_ns, 0.5 * k * DT))
        while frames and frames[0][0] <= t_ns - 200_000_000:
            ahrs.heading(frames[0][1], frames[0][0])
            frames.pop(0)
    R_true = _rz(0.5 * 5.0)
    assert np.linalg.norm(log_so3(R_true.T @ ahrs.R_w_b)) < 1e-9
    np.testing.assert_allclose(ahrs.bias_radps, 0.0, atol=1e-12)
    np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R_true)), R_true, atol=1e-12)


def _attitude_errors(res: SimResult) -> np.ndarray:
    """Per recorded row with an estimate: ``log(R^T R̂)`` (rad, body)."""
    ok = np.isfinite(res.est_R_w_b[:, 0, 0])
    return np.array(
        [log_so3(a.T @ b) for a, b in zip(res.R_w_b[ok], res.est_R_w_b[ok], strict=True)]
    )


@pytest.fixture(scope="module")
def fig4_flights() -> dict[str, SimResult]:
    """The Fig. 4 landing, seed 1, ``imu`` observer, with the filter and with the ideal AHRS."""
    out = {}
    for mode in ("filter", "ideal"):
        sc = Scenario(seed=1, imu_attitude=mode)
        out[mode] = run_closed_loop(
            sc, build_observer("imu", sc, seed=1, flow_noise_pxps=2.0).observer
        )
    return out


def _lag1(e: np.ndarray) -> np.ndarray:
    return np.array([np.corrcoef(e[:-1, i], e[1:, i])[0, 1] for i in range(e.shape[1])])


def test_closed_loop_attitude_errors_are_correlated_and_bounded(
    fig4_flights: dict[str, SimResult],
) -> None:
    """In the Fig. 4 landing the filter's errors are slow (lag-1 autocorrelation at 30 Hz above
    0.8 on every axis; the ideal AHRS's are white, within ±0.15) and bounded: the tilt error
    never exceeds 1.3× the largest apparent-vertical offset the accelerometer met,
    ``atan(|a_horizontal| / g)`` of the truth's accelerations (the filter's step response,
    ζ = 1, overshoots by 14 %; the gyro's drift over the flight is below 0.01°)."""
    res = fig4_flights["filter"]
    assert res.success
    e = _attitude_errors(res)
    assert np.all(_lag1(e) > 0.8), _lag1(e)
    assert np.all(np.abs(_lag1(_attitude_errors(fig4_flights["ideal"]))) < 0.15)
    ok = np.isfinite(res.est_R_w_b[:, 0, 0])
    tilt = [
        math.acos(min(1.0, float(a[2] @ b[2])))
        for a, b in zip(res.R_w_b[ok], res.est_R_w_b[ok], strict=True)
    ]
    t = res.t_ns * 1e-9
    acc = np.gradient(res.v_w, t, axis=0)
    offset = np.arctan(np.hypot(acc[:, 0], acc[:, 1]) / G_MPS2)
    assert max(tilt) <= 1.3 * float(offset.max()) + math.radians(0.01), (max(tilt), offset.max())
    assert np.sqrt(np.mean(np.square(e))) < math.radians(0.3)


def _simulate(*args: object) -> tuple[int, str]:
    return run_command(register, "simulate", *args)


def test_imu_attitude_keys_are_recorded_and_bad_values_name_the_key(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text('imu_attitude = "ideal"\nahrs_tilt_kp_per_s = 0.2\n')
    rc, err = _simulate(
        toml, "-o", tmp_path / "x.mcap", "--csv-dir", tmp_path / "c", "--duration", 0.5,
        "--observer", "imu",
    )  # fmt: skip
    assert rc == 0, err
    sim = json.loads((tmp_path / "c" / "summary.json").read_text())["simulation"]
    assert sim["imu_attitude"] == "ideal" and sim["ahrs_tilt_kp_per_s"] == 0.2
    assert sim["ahrs_heading_kp_per_s"] == Scenario().ahrs_heading_kp_per_s
    assert Scenario().imu_attitude == "filter"
    for line, key in (
        ('imu_attitude = "magic"', "imu_attitude"),
        ("ahrs_tilt_kp_per_s = -0.1", "ahrs_tilt_kp_per_s"),
        ('ahrs_heading_ki_per_s2 = "x"', "ahrs_heading_ki_per_s2"),
    ):
        toml.write_text(line + "\n")
        rc, err = _simulate(toml, "-o", tmp_path / "y.mcap")
        assert rc == 1, line
        assert err.startswith("vislog: error:") and err.count("\n") == 1
        assert f"key '{key}'" in err and "Traceback" not in err
    with pytest.raises(ValueError, match="imu_attitude"):
        replace(Scenario(), imu_attitude="none")
