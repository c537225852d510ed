"""Physics of the full helicopter model: closed forms, conservation laws, trim, RK4 order."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vislog.geometry.so3 import exp_so3, hat, matrix_from_euler_zyx
from vislog.sim.dynamics import (
    body_wrench,
    derivative,
    hover_state,
    hover_trim,
    rk4_step,
    rotor_torques,
    saturate,
)
from vislog.sim.params import HelicopterParams
from vislog.sim.state import Controls, RigidBodyState

P = HelicopterParams()


def _reference_wrench(u: Controls, p: HelicopterParams) -> tuple[np.ndarray, np.ndarray]:
    """Independent implementation of docs/simulation.md §1 with vectors (r × f)."""
    T, TT, a, b = u.T_M_N, u.T_T_N, u.a1s_rad, u.b1s_rad
    f_M = np.array([-T * math.sin(a), T * math.sin(b), -T * math.cos(a) * math.cos(b)])
    f_T = np.array([0.0, -TT, 0.0])
    r_M = np.array([-p.l_M_m, p.y_M_m, -p.h_M_m])
    r_T = np.array([-p.l_T_m, 0.0, -p.h_T_m])
    Q_M = p.C_MQ * T**1.5 + p.D_MQ_Nm
    Q_T = p.C_TQ * abs(TT) ** 1.5 + p.D_TQ_Nm
    s = p.rotor_direction
    hub = np.array(
        [
            p.K_b_Nm_per_rad * b - s * Q_M * math.sin(a),
            p.K_a_Nm_per_rad * a + s * Q_M * math.sin(b) - Q_T,
            -s * Q_M * math.cos(a) * math.cos(b),
        ]
    )
    return f_M + f_T, np.cross(r_M, f_M) + np.cross(r_T, f_T) + hub


def _state(p=(0.0, 0.0, -5.0), v=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return RigidBodyState(
        p_w_b=np.asarray(p, float),
        v_w=np.asarray(v, float),
        R_w_b=matrix_from_euler_zyx(*euler),
        omega_b=np.asarray(w, float),
    )


@pytest.mark.parametrize("direction", [1, -1])
def test_body_wrench_matches_the_vector_form(direction: int) -> None:
    rng = np.random.default_rng(1)
    params = replace(P, l_M_m=0.03, y_M_m=-0.02, rotor_direction=direction)
    for _ in range(20):
        u = Controls(
            rng.uniform(10, 150),
            rng.uniform(-10, 20),
            rng.uniform(-0.2, 0.2),
            rng.uniform(-0.2, 0.2),
        )
        f, tau = body_wrench(u, params)
        f_ref, tau_ref = _reference_wrench(u, params)
        np.testing.assert_allclose(f, f_ref, atol=1e-12)
        np.testing.assert_allclose(tau, tau_ref, atol=1e-12)


def test_moment_signs() -> None:
    """Positive a1s pitches the nose up, positive b1s rolls right, tail thrust yaws right."""
    T = P.weight_N
    base = Controls(T, 0.0, 0.0, 0.0)
    _, tau0 = body_wrench(base, P)
    _, tau_a = body_wrench(replace(base, a1s_rad=0.05), P)
    _, tau_b = body_wrench(replace(base, b1s_rad=0.05), P)
    _, tau_t = body_wrench(replace(base, T_T_N=5.0), P)
    assert tau_a[1] - tau0[1] > 0.05 * (P.K_a_Nm_per_rad + T * P.h_M_m) * 0.9
    assert tau_b[0] - tau0[0] > 0.05 * (P.K_b_Nm_per_rad + T * P.h_M_m) * 0.9
    assert tau_t[2] - tau0[2] == pytest.approx(5.0 * P.l_T_m, rel=1e-12)
    # the clockwise main rotor's reaction torque yaws the body to the left (negative N)
    assert tau0[2] == pytest.approx(-rotor_torques(T, 0.0, P)[0], rel=1e-12)


def test_free_fall_is_exact() -> None:
    """Zero thrust: p̈ = g e3, so p(t) = p0 + v0 t + ½ g t² e3 (RK4 is exact on a quadratic)."""
    state = _state(p=(1.0, -2.0, -30.0), v=(0.5, -0.25, -3.0), euler=(0.2, -0.1, 0.7))
    zero = Controls(0.0, 0.0, 0.0, 0.0)
    d = derivative(state, zero, P)
    np.testing.assert_array_equal(d.v_dot, [0.0, 0.0, P.g_mps2])
    s = state
    for _ in range(1000):
        s = rk4_step(s, zero, 1e-3, P)
    t = 1.0
    expected = state.p_w_b + state.v_w * t + 0.5 * P.g_mps2 * t**2 * np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(s.p_w_b, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(s.v_w, state.v_w + P.g_mps2 * t * np.array([0, 0, 1.0]), atol=1e-11)


@pytest.mark.parametrize("yaw", [0.0, 0.4, -2.5])
def test_hover_trim_balances_forces_and_moments(yaw: float) -> None:
    state, u = hover_state(np.array([0.0, 0.0, -7.0]), yaw, P)
    d = derivative(state, u, P)
    np.testing.assert_allclose(d.v_dot, 0.0, atol=1e-10)
    np.testing.assert_allclose(d.omega_dot, 0.0, atol=1e-10)
    # closed forms: the tail balances the main-rotor torque; the thrust carries the weight
    Q_M, _ = rotor_torques(u.T_M_N, u.T_T_N, P)
    assert pytest.approx(Q_M / P.l_T_m, rel=0.01) == u.T_T_N
    f, _ = body_wrench(u, P)
    assert np.linalg.norm(f) == pytest.approx(P.weight_N, rel=1e-10)
    # an independent first model of the same parameter set gave T_M = 80.3 N, b1s = 0.0049 rad, a1s = 0.0004 rad
    assert pytest.approx(80.3, abs=0.1) == u.T_M_N
    assert u.b1s_rad == pytest.approx(0.0049, abs=2e-4)
    assert u.a1s_rad == pytest.approx(0.0004, abs=1e-4)
    R, _ = hover_trim(P, yaw)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(yaw, abs=1e-12)


def test_torque_free_rigid_body_conserves_momentum_and_energy() -> None:
    params = replace(P, D_MQ_Nm=0.0, D_TQ_Nm=0.0, Ixz_kgm2=0.046)
    zero = Controls(0.0, 0.0, 0.0, 0.0)
    s = _state(euler=(0.3, 0.2, -1.0), w=(1.5, -0.7, 2.0))
    J = params.inertia_kgm2
    assert np.all(derivative(s, zero, params).omega_dot != 0.0)  # a non-trivial motion

    def invariants(st: RigidBodyState) -> tuple[float, np.ndarray, float]:
        Jw = J @ st.omega_b
        return float(np.linalg.norm(Jw)), st.R_w_b @ Jw, 0.5 * float(st.omega_b @ Jw)

    n0, L0, E0 = invariants(s)
    w0 = s.omega_b
    for _ in range(2000):
        s = rk4_step(s, zero, 1e-3, params)
    n1, L1, E1 = invariants(s)
    assert np.linalg.norm(s.omega_b - w0) > 0.1  # ω itself changed (precession)
    assert n1 == pytest.approx(n0, rel=1e-9)
    np.testing.assert_allclose(L1, L0, rtol=0, atol=1e-9 * np.linalg.norm(L0))
    assert pytest.approx(E0, rel=1e-9) == E1


def _flight_state_and_controls() -> tuple[RigidBodyState, Controls]:
    s = _state(p=(1.0, 2.0, -8.0), v=(2.0, -1.0, 0.5), euler=(0.2, -0.15, 0.8), w=(0.6, -0.4, 0.9))
    return s, Controls(95.0, 6.0, 0.08, -0.06)


def test_rk4_converges_with_order_four() -> None:
    s0, u = _flight_state_and_controls()
    T = 0.5

    def run(n: int) -> np.ndarray:
        s = s0
        for _ in range(n):
            s = rk4_step(s, u, T / n, P, reorthonormalize=False)
        return np.array(s.to_vector())

    # steps of 20, 10 and 5 ms: halving dt divides the error by 2⁴
    x1, x2, x4 = run(25), run(50), run(100)
    ratio = np.linalg.norm(x1 - x2) / np.linalg.norm(x2 - x4)
    assert ratio == pytest.approx(16.0, rel=0.05)


def test_rotation_stays_orthonormal() -> None:
    s, u = _flight_state_and_controls()
    for _ in range(3000):
        s = rk4_step(s, u, 1e-3, P)
    R = s.R_w_b
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-13
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)


def test_derivative_matches_the_equations() -> None:
    s, u = _flight_state_and_controls()
    d = derivative(s, u, P)
    f, tau = _reference_wrench(u, P)
    J = P.inertia_kgm2
    np.testing.assert_allclose(d.p_dot, s.v_w)
    np.testing.assert_allclose(d.v_dot, s.R_w_b @ f / P.mass_kg + [0, 0, P.g_mps2], atol=1e-12)
    np.testing.assert_allclose(d.R_dot, s.R_w_b @ hat(s.omega_b), atol=1e-14)
    w = s.omega_b
    np.testing.assert_allclose(
        d.omega_dot, np.linalg.solve(J, tau - np.cross(w, J @ w)), atol=1e-11
    )


def test_controls_are_clipped_to_the_limits() -> None:
    u = saturate(Controls(1e4, -100.0, 1.0, -1.0), P)
    assert u == Controls(P.T_M_max_N, P.T_T_min_N, P.flap_max_rad, -P.flap_max_rad)
    s = _state()
    d_hi = derivative(s, Controls(1e4, 0.0, 0.0, 0.0), P)
    d_max = derivative(s, Controls(P.T_M_max_N, 0.0, 0.0, 0.0), P)
    np.testing.assert_array_equal(d_hi.v_dot, d_max.v_dot)


def test_actuator_lag_is_first_order() -> None:
    tau = 0.05
    params = replace(P, actuator_tau_s=tau)
    state, u_trim = hover_state(np.zeros(3) - [0, 0, 10.0], 0.0, params)
    cmd = replace(u_trim, a1s_rad=u_trim.a1s_rad + 0.1)
    s = state
    for _ in range(100):
        s = rk4_step(s, cmd, 1e-3, params)
    assert s.u_applied is not None
    expected = cmd.a1s_rad + (u_trim.a1s_rad - cmd.a1s_rad) * math.exp(-0.1 / tau)
    assert s.u_applied[2] == pytest.approx(expected, abs=1e-9)
    with pytest.raises(ValueError, match="u_applied"):
        derivative(_state(), cmd, params)


def test_exp_so3_rotation_integration_matches_constant_rate() -> None:
    """With ω constant (symmetric body, no torque), R(t) = R0 exp(hat(ω) t)."""
    params = replace(P, Ixx_kgm2=0.3, Iyy_kgm2=0.3, Izz_kgm2=0.3, D_MQ_Nm=0.0, D_TQ_Nm=0.0)
    s0 = _state(euler=(0.1, 0.2, 0.3), w=(0.4, -1.1, 0.7))
    s = s0
    for _ in range(500):
        s = rk4_step(s, Controls(0.0, 0.0, 0.0, 0.0), 2e-3, params)
    np.testing.assert_allclose(s.R_w_b, s0.R_w_b @ exp_so3(s0.omega_b * 1.0), atol=1e-12)


def test_fused_rigid_rk4_is_bit_identical_to_the_general_kernel() -> None:
    """The closed loop's fused step (no actuator lag) equals textbook RK4 on ``_deriv_vec``."""
    from vislog.geometry.so3 import project_to_so3
    from vislog.sim.dynamics import _deriv_vec, _pack, _rk4_vec

    rng = np.random.default_rng(7)
    P = HelicopterParams()
    k = _pack(P)
    for _ in range(50):
        R = project_to_so3(np.eye(3) + 0.3 * rng.standard_normal((3, 3)))
        x = [*rng.standard_normal(6), *R.ravel(), *rng.standard_normal(3)]
        x = [float(v) for v in x]
        cmd = (float(rng.uniform(30, 90)), float(rng.uniform(-5, 5)), *rng.uniform(-0.1, 0.1, 2))
        cmd = tuple(float(c) for c in cmd)
        h = float(rng.choice([1e-3, 2.5e-4, 0.01]))
        k1 = _deriv_vec(x, cmd, k)
        k2 = _deriv_vec([a + 0.5 * h * d for a, d in zip(x, k1, strict=True)], cmd, k)
        k3 = _deriv_vec([a + 0.5 * h * d for a, d in zip(x, k2, strict=True)], cmd, k)
        k4 = _deriv_vec([a + h * d for a, d in zip(x, k3, strict=True)], cmd, k)
        ref = [
            a + h / 6.0 * (p + 2.0 * (q + r) + s)
            for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)
        ]
        assert _rk4_vec(x, cmd, h, k) == ref


def test_rk4_stepper_caches_the_wrench_per_held_command_bit_for_bit() -> None:
    """The closed loop's stepper (wrench once per held ``cmd``) equals ``_rk4_vec`` exactly,
    also when a new command with other values replaces the held one (no stale wrench)."""
    from vislog.geometry.so3 import project_to_so3
    from vislog.sim.dynamics import _pack, _rk4_vec, rk4_stepper

    rng = np.random.default_rng(11)
    k = _pack(HelicopterParams())
    step = rk4_stepper(k)
    R = project_to_so3(np.eye(3) + 0.2 * rng.standard_normal((3, 3)))
    x = [float(v) for v in [*rng.standard_normal(6), *R.ravel(), *rng.standard_normal(3)]]
    y = list(x)
    for _ in range(12):  # 12 held commands of 5 steps each
        cmd = tuple(float(c) for c in (rng.uniform(30, 90), rng.uniform(-5, 5), 0.05, -0.02))
        for _ in range(5):
            x, y = step(x, cmd, 1e-3), _rk4_vec(y, cmd, 1e-3, k)
            assert x == y


def test_static_gear_height_is_the_largest_gear_point_z() -> None:
    """The written-out maximum equals Python's ``max`` and numpy's max of the gear points' z."""
    from vislog.geometry.so3 import project_to_so3
    from vislog.sim.closed_loop import _gear_height_static

    rng = np.random.default_rng(5)
    gear = tuple(tuple(float(v) for v in g) for g in HelicopterParams().gear_points_b_m)
    for _ in range(100):
        R = project_to_so3(np.eye(3) + 0.5 * rng.standard_normal((3, 3)))
        x = [float(v) for v in [*rng.standard_normal(6), *R.ravel(), *rng.standard_normal(3)]]
        z = [x[2] + x[12] * gx + x[13] * gy + x[14] * gz for gx, gy, gz in gear]
        assert _gear_height_static(x, gear) == max(z)
        assert max(z) == pytest.approx(np.max(np.asarray(gear) @ R[2] + x[2]), abs=1e-12)


def test_packed_plant_constants_follow_the_params_object() -> None:
    """``_pack``'s one-entry cache never hands one plant's constants to another."""
    import dataclasses

    from vislog.sim.dynamics import _pack, _pack_new

    a = HelicopterParams()
    b = dataclasses.replace(a, mass_kg=2.0 * a.mass_kg)
    for p in (a, b, a, a, b):
        assert _pack(p) == _pack_new(p)
    assert _pack(b).m == 2.0 * _pack(a).m


def test_compiled_rk4_step_is_bit_identical_to_the_python_step() -> None:
    """The ensemble's numba step equals the Python stepper exactly: random states over several
    magnitudes, commands (with saturation), step sizes; held and replaced commands."""
    from vislog.geometry.so3 import project_to_so3
    from vislog.sim._rk4_compiled import rk4_rigid
    from vislog.sim.dynamics import _pack, _rigid_consts, _saturate4, _wrench, rk4_stepper

    rng = np.random.default_rng(13)
    k = _pack(HelicopterParams())
    py = rk4_stepper(k)
    c = np.array(_rigid_consts(k))

    def nb(x: list[float], cmd: tuple[float, ...], h: float) -> list[float]:
        w = np.array(_wrench(*_saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k), k))
        out: list[float] = rk4_rigid(np.array(x), w, h, c).tolist()
        return out

    for _ in range(300):
        R = project_to_so3(np.eye(3) + 0.5 * rng.standard_normal((3, 3)))
        scale = 10.0 ** rng.uniform(-3.0, 2.0, 9)
        x = [float(v) for v in [*(rng.standard_normal(6) * scale[:6]), *R.ravel()]]
        x += [float(v) for v in rng.standard_normal(3) * scale[6:]]
        cmd = (float(rng.uniform(-10, 150)), float(rng.uniform(-9, 9)), *rng.uniform(-0.3, 0.3, 2))
        cmd = tuple(float(c) for c in cmd)
        h = float(rng.choice([1e-3, 2.5e-4, 0.01, rng.uniform(0.0, 1e-3)]))
        y = list(x)
        for _ in range(3):  # the same held command object, then the next draw replaces it
            x, y = py(x, cmd, h), nb(y, cmd, h)
            assert x == y
