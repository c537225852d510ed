"""Flatness controller: flat map, moment-map inversion, trim fixed point, limits."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vislog.geometry.so3 import matrix_from_euler_zyx, rot_z
from vislog.sim.controller import (
    ControllerGains,
    flatness_control,
    initial_controller_state,
    invert_moment_map,
    nominal_attitude,
)
from vislog.sim.dynamics import body_wrench, hover_state
from vislog.sim.observer import StateEstimate
from vislog.sim.params import HelicopterParams
from vislog.sim.state import Controls
from vislog.sim.trajectory import BlendTerm, CompositeTrajectory, hover_trajectory

P = HelicopterParams()
G = P.g_mps2


def test_nominal_attitude_in_hover_is_the_heading() -> None:
    R, w, thrust = nominal_attitude(np.zeros(3), np.zeros(3), 0.7, 0.2, G)
    np.testing.assert_allclose(R, rot_z(0.7), atol=1e-15)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.2], atol=1e-15)
    assert thrust == pytest.approx(G)


def test_nominal_attitude_is_the_flat_map() -> None:
    """Thrust along −b3 reproduces p̈, and ω is the finite-difference body rate of R(t)."""
    traj = CompositeTrajectory(
        p0_m=np.zeros(3),
        psi0_rad=0.3,
        terms=(
            BlendTerm(
                t0_s=0.0, duration_s=3.0, delta_p_m=np.array([4.0, -3.0, 2.0]), delta_psi_rad=1.0
            ),
        ),
    )
    h = 1e-5
    for t in (0.4, 1.1, 1.9, 2.6):
        r = traj.evaluate(t)
        R, w, thrust = nominal_attitude(r.a, r.j, r.psi, r.psi_dot, G)
        np.testing.assert_allclose(-thrust * R[:, 2] + [0, 0, G], r.a, atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        # heading: b1 lies in the vertical plane of c1 = (cos ψ, sin ψ, 0)
        c1 = np.array([math.cos(r.psi), math.sin(r.psi), 0.0])
        assert abs(R[:, 1] @ c1) < 1e-14
        rm, rp = traj.evaluate(t - h), traj.evaluate(t + h)
        Rm, _, _ = nominal_attitude(rm.a, rm.j, rm.psi, rm.psi_dot, G)
        Rp, _, _ = nominal_attitude(rp.a, rp.j, rp.psi, rp.psi_dot, G)
        W = R.T @ (Rp - Rm) / (2 * h)
        np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)


def test_moment_map_inversion_round_trip() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        T_M = rng.uniform(40.0, 150.0)
        u = Controls(T_M, rng.uniform(-5.0, 20.0), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2))
        _, tau = body_wrench(u, P)
        T_T, a, b, res = invert_moment_map(tau, T_M, P)
        assert res < 1e-9
        assert (T_T, a, b) == pytest.approx((u.T_T_N, u.a1s_rad, u.b1s_rad), abs=1e-9)
        _, tau_back = body_wrench(Controls(T_M, T_T, a, b), P)
        np.testing.assert_allclose(tau_back, tau, atol=1e-9)


def _estimate(state, t_ns: int = 0) -> StateEstimate:
    return StateEstimate(
        t_ns=t_ns, p_w_b=state.p_w_b, v_w=state.v_w, R_w_b=state.R_w_b, omega_b=state.omega_b
    )


@pytest.mark.parametrize("yaw", [0.0, 0.4])
def test_trim_is_a_fixed_point(yaw: float) -> None:
    p = np.array([0.0, 0.0, -2.0])
    state, u_trim = hover_state(p, yaw, P)
    gains = ControllerGains.from_bandwidths(P)
    u, mem = flatness_control(
        _estimate(state),
        hover_trajectory(p, yaw).evaluate(0.0),
        initial_controller_state(u_trim),
        0.01,
        P,
        gains,
    )
    assert pytest.approx(u_trim.T_M_N, rel=1e-6) == u.T_M_N
    assert pytest.approx(u_trim.T_T_N, abs=1e-3) == u.T_T_N
    assert u.a1s_rad == pytest.approx(u_trim.a1s_rad, abs=1e-4)
    assert u.b1s_rad == pytest.approx(u_trim.b1s_rad, abs=1e-4)
    np.testing.assert_array_equal(mem.integral_ms, 0.0)


def test_gains_from_bandwidths() -> None:
    g = ControllerGains.from_bandwidths(P)
    np.testing.assert_allclose(g.kp_per_s2, 1.44)
    np.testing.assert_allclose(g.kd_per_s, 2.16)
    np.testing.assert_allclose(g.k_R_Nm_per_rad, [0.18 * 64, 0.34 * 64, 0.28 * 16])
    np.testing.assert_allclose(
        g.k_Omega_Nms_per_rad, [2 * 0.8 * 0.18 * 8, 2 * 0.8 * 0.34 * 8, 2 * 0.8 * 0.28 * 4]
    )


def test_output_respects_limits_and_corrects_in_the_right_direction() -> None:
    p = np.array([0.0, 0.0, -5.0])
    state, u_trim = hover_state(p, 0.0, P)
    gains = ControllerGains.from_bandwidths(P)
    far = StateEstimate(
        t_ns=0,
        p_w_b=p + np.array([30.0, -30.0, 20.0]),
        v_w=np.array([5.0, -5.0, 5.0]),
        R_w_b=matrix_from_euler_zyx(0.6, -0.5, 2.0),
        omega_b=np.array([2.0, -2.0, 1.0]),
    )
    u, mem = flatness_control(
        far,
        hover_trajectory(p, 0.0).evaluate(0.0),
        initial_controller_state(u_trim),
        0.01,
        P,
        gains,
    )
    assert 0.0 <= u.T_M_N <= P.T_M_max_N
    assert P.T_T_min_N <= u.T_T_N <= P.T_T_max_N
    assert abs(u.a1s_rad) <= P.flap_max_rad and abs(u.b1s_rad) <= P.flap_max_rad
    assert np.all(np.abs(mem.integral_ms) <= gains.integral_limit_ms)
    # too low (z too large, NED) and sinking: more thrust than trim
    low = _estimate(state)
    low = StateEstimate(
        t_ns=0,
        p_w_b=p + np.array([0.0, 0.0, 1.0]),
        v_w=np.array([0, 0, 0.5]),
        R_w_b=low.R_w_b,
        omega_b=low.omega_b,
    )
    u, _ = flatness_control(
        low,
        hover_trajectory(p, 0.0).evaluate(0.0),
        initial_controller_state(u_trim),
        0.01,
        P,
        gains,
    )
    assert u_trim.T_M_N + 0.5 * P.mass_kg * (1.44 * 1.0 + 2.16 * 0.5) < u.T_M_N


def test_degenerate_references_do_not_raise() -> None:
    """A free-fall reference (no thrust wanted) and a thrust axis along the heading vector."""
    p = np.array([0.0, 0.0, -5.0])
    state, u_trim = hover_state(p, 0.0, P)
    gains = ControllerGains.from_bandwidths(P)
    ref = hover_trajectory(p, 0.0).evaluate(0.0)
    free_fall = replace(ref, a=np.array([0.0, 0.0, G]))
    u, _ = flatness_control(
        _estimate(state), free_fall, initial_controller_state(u_trim), 0.01, P, gains
    )
    assert all(math.isfinite(x) for x in u.as_tuple())
    assert u.T_M_N < 1.0  # (almost) no thrust
    sideways = replace(ref, a=np.array([-1e3, 0.0, G]))  # thrust axis ≈ +x = c1
    u, _ = flatness_control(
        _estimate(state), sideways, initial_controller_state(u_trim), 0.01, P, gains
    )
    assert all(math.isfinite(x) for x in u.as_tuple())


def test_compiled_demand_is_the_python_one_bit_for_bit() -> None:
    """The ensembles' compiled controller algebra (``_control_compiled.demand``) returns what the
    Python ``_demand`` returns, bit for bit, on random inputs: ordinary ones, no thrust demanded
    (``m = 0``, the current thrust axis kept), that axis along the heading (``b2`` from the
    current ``b1``), a singular flat map (``p̈ = g e3``, no rate feed-forward), no parasitic
    compensation, a NaN (NaN in the same places); and both raise ``ZeroDivisionError`` where
    ``b2`` is undefined."""
    from vislog.sim._control_compiled import demand
    from vislog.sim.controller import _demand

    rng = np.random.default_rng(23)
    for i in range(3000):
        z = rng.normal(size=43) * 10.0 ** rng.uniform(-3.0, 2.0, 43)
        c = np.abs(rng.normal(size=21)) * 10.0 ** rng.uniform(-1.0, 1.0, 21)
        psi = float(rng.uniform(-4.0, 4.0))
        z[30], z[31], z[37], z[40] = math.cos(psi), math.sin(psi), abs(z[37]), float(i % 2)
        case = i % 5
        if case == 1:  # no thrust demanded: b3d = R e3
            c[15] = 0.0
        elif case == 2:  # ... and along the heading c1
            c[15] = 0.0
            z[8], z[11], z[14] = z[30], z[31], 0.0
        elif case == 3:
            z[24:27] = (0.0, 0.0, c[16])
        elif case == 4:
            z[int(rng.integers(0, 43))] = np.nan
        py, nb = np.array(_demand(tuple(z.tolist()), tuple(c.tolist()))), np.array(demand(z, c))
        # NaN where NaN (its sign may differ: compiled code may take the other of two NaN
        # operands, as the compiled RK4 does), every other value bit for bit
        assert np.array_equal(np.isnan(py), np.isnan(nb))
        assert py[~np.isnan(py)].tobytes() == nb[~np.isnan(nb)].tobytes()
    z, c = np.zeros(43), np.ones(21)
    z[30], z[31], c[15] = 0.6, 0.8, 0.0  # heading (0.6, 0.8, 0), no thrust demanded (m = 0)
    z[6:15] = (0.6, 0.0, 0.6, 0.8, 0.0, 0.8, 0.0, 1.0, 0.0)  # R e3 and R e1 along the heading
    with pytest.raises(ZeroDivisionError):
        _demand(tuple(z.tolist()), tuple(c.tolist()))
    with pytest.raises(ZeroDivisionError):
        demand(z, c)


def test_flatness_control_with_the_compiled_kernel_is_the_same() -> None:
    """``flatness_control(..., kernel=demand)`` (the ensembles') equals the Python call, bit for
    bit, along random estimates around a descent."""
    from vislog.sim._control_compiled import demand

    rng = np.random.default_rng(5)
    traj = CompositeTrajectory(
        p0_m=np.array([1.0, -0.5, -6.0]),
        psi0_rad=0.4,
        terms=(BlendTerm(t0_s=0.0, duration_s=8.0, delta_p_m=np.array([-1.0, 0.5, 4.0])),),
    )
    gains = ControllerGains.from_bandwidths(P)
    _, u0 = hover_state(np.array([1.0, -0.5, -6.0]), 0.4, P)
    memory = initial_controller_state(u0)
    for i in range(200):
        est = StateEstimate(
            t_ns=0,
            p_w_b=traj.evaluate(0.04 * i).p + rng.normal(0.0, 0.3, 3),
            v_w=rng.normal(0.0, 0.5, 3),
            R_w_b=matrix_from_euler_zyx(*rng.normal(0.0, 0.1, 3)),
            omega_b=rng.normal(0.0, 0.3, 3),
        )
        a, mem_a = flatness_control(est, traj.evaluate(0.04 * i), memory, 0.01, P, gains)
        b, mem_b = flatness_control(
            est, traj.evaluate(0.04 * i), memory, 0.01, P, gains, kernel=demand
        )
        assert a.as_tuple() == b.as_tuple()
        assert mem_a.integral_ms.tobytes() == mem_b.integral_ms.tobytes()
        memory = mem_a
