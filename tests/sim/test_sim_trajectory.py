"""Reference trajectories: smooth steps, derivatives against finite differences, Fig. 4 reference."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.sim.scenario import Scenario
from vislog.sim.trajectory import (
    BlendTerm,
    CompositeTrajectory,
    RampTerm,
    hover_trajectory,
    smoothstep,
)


@pytest.mark.parametrize(("order", "flat"), [(5, 2), (7, 3)])
def test_smoothstep_end_conditions(order: int, flat: int) -> None:
    s0 = smoothstep(0.0 + 1e-15, order)
    s1 = smoothstep(1.0 - 1e-15, order)
    assert s0[0] == pytest.approx(0.0, abs=1e-12)
    assert s1[0] == pytest.approx(1.0, abs=1e-12)
    for n in range(1, flat + 1):  # derivatives that vanish at both ends
        assert s0[n] == pytest.approx(0.0, abs=1e-9)
        assert s1[n] == pytest.approx(0.0, abs=1e-9)
    assert abs(smoothstep(1.0 - 1e-12, order)[flat + 1]) > 1.0  # the next one does not
    taus = np.linspace(0.0, 1.0, 201)
    values = [smoothstep(float(t), order)[0] for t in taus]
    assert np.all(np.diff(values) >= 0.0)
    assert smoothstep(0.5, order)[0] == pytest.approx(0.5, abs=1e-15)


def _example() -> CompositeTrajectory:
    return CompositeTrajectory(
        p0_m=np.array([2.0, 1.0, -7.0]),
        psi0_rad=0.4,
        terms=(
            BlendTerm(
                t0_s=0.0, duration_s=12.0, delta_p_m=np.array([-2.0, -1.0, 5.0]), delta_psi_rad=-0.4
            ),
            BlendTerm(t0_s=3.0, duration_s=4.0, delta_p_m=np.array([0.5, 0.0, 0.0]), order=5),
            RampTerm(
                t0_s=14.0,
                duration_s=1.5,
                velocity_mps=np.array([0.1, 0.0, 0.4]),
                yaw_rate_radps=0.05,
            ),
        ),
    )


@pytest.mark.parametrize("t", [0.7, 2.9, 5.0, 6.99, 11.5, 14.3, 15.2, 20.0])
def test_derivatives_match_finite_differences(t: float) -> None:
    traj = _example()
    h = 1e-4

    def at(tt: float):
        return traj.evaluate(tt)

    lo, mid, hi = at(t - h), at(t), at(t + h)
    for name, dname in (("p", "v"), ("v", "a"), ("a", "j"), ("j", "s")):
        fd = (getattr(hi, name) - getattr(lo, name)) / (2 * h)
        np.testing.assert_allclose(getattr(mid, dname), fd, atol=1e-5, err_msg=f"{dname} at {t}")
    assert mid.psi_dot == pytest.approx((hi.psi - lo.psi) / (2 * h), abs=1e-7)
    assert mid.psi_ddot == pytest.approx((hi.psi_dot - lo.psi_dot) / (2 * h), abs=1e-6)


def test_septic_blends_are_jerk_continuous() -> None:
    traj = CompositeTrajectory(
        p0_m=np.zeros(3),
        psi0_rad=0.0,
        terms=(
            BlendTerm(t0_s=1.0, duration_s=2.0, delta_p_m=np.array([1.0, 2.0, 3.0])),
            RampTerm(t0_s=4.0, duration_s=1.0, velocity_mps=np.array([0.0, 0.0, 0.4])),
        ),
    )
    for joint in (1.0, 3.0, 4.0, 5.0):
        a, b = traj.evaluate(joint - 1e-9), traj.evaluate(joint + 1e-9)
        for name in ("p", "v", "a", "j"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-6)


def test_hover_is_constant() -> None:
    traj = hover_trajectory(np.array([1.0, 2.0, -3.0]), 0.3)
    r = traj.evaluate(12.3)
    np.testing.assert_array_equal(r.p, [1.0, 2.0, -3.0])
    assert not np.any(r.v) and not np.any(r.a) and not np.any(r.j)
    assert r.psi == 0.3


def test_fig4_reference() -> None:
    sc = Scenario()
    traj = sc.reference()
    r0 = traj.evaluate(0.0)
    np.testing.assert_allclose(r0.p, [2.0, 1.0, -7.0])
    assert r0.psi == pytest.approx(0.4)
    np.testing.assert_allclose(r0.v, 0.0)
    for t in (12.0, 15.0, 18.0):
        r = traj.evaluate(t)
        np.testing.assert_allclose(r.p, [0.0, 0.0, -2.0], atol=1e-12)
        assert r.psi == pytest.approx(0.0, abs=1e-12)
    r = traj.evaluate(21.0)
    np.testing.assert_allclose(r.v, [0.0, 0.0, 0.4], atol=1e-12)
    # after the ramp the reference has descended 0.4 m/s × (t − 18 − ramp/2)
    assert r.p[2] == pytest.approx(-2.0 + 0.4 * (21.0 - 18.0 - 0.5), abs=1e-12)


def test_terms_validate() -> None:
    with pytest.raises(ValueError, match="duration_s"):
        BlendTerm(t0_s=0.0, duration_s=0.0, delta_p_m=np.zeros(3))
    with pytest.raises(ValueError, match="order"):
        RampTerm(t0_s=0.0, duration_s=1.0, velocity_mps=np.zeros(3), order=6)
    with pytest.raises(ValueError, match="3-vector"):
        BlendTerm(t0_s=0.0, duration_s=1.0, delta_p_m=np.zeros(2))


def test_path_is_the_sum_of_its_terms_in_order_bit_for_bit() -> None:
    """``evaluate`` (plain floats) equals numpy's elementwise sum of the terms' contributions,
    taken in term order from ``p0`` (position, ψ) and from zero (derivatives): the same bits."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        terms: list[BlendTerm | RampTerm] = []
        for _ in range(int(rng.integers(1, 5))):
            t0, dur = float(rng.uniform(-2.0, 10.0)), float(rng.uniform(0.1, 5.0))
            vec, yaw = rng.standard_normal(3), float(rng.standard_normal())
            if rng.random() < 0.5:
                terms.append(BlendTerm(t0_s=t0, duration_s=dur, delta_p_m=vec, delta_psi_rad=yaw))
            else:
                terms.append(
                    RampTerm(t0_s=t0, duration_s=dur, velocity_mps=vec, yaw_rate_radps=yaw)
                )
        p0, psi0 = rng.standard_normal(3), float(rng.standard_normal())
        path = CompositeTrajectory(p0_m=p0, psi0_rad=psi0, terms=tuple(terms))
        for t in rng.uniform(-3.0, 20.0, 50):
            p, d, psi = p0.copy(), np.zeros((4, 3)), np.array([psi0, 0.0, 0.0])
            for term in terms:
                f, fy = term.contribution(float(t))
                is_blend = isinstance(term, BlendTerm)
                vec = term.delta_p_m if is_blend else term.velocity_mps
                yaw = term.delta_psi_rad if is_blend else term.yaw_rate_radps
                p = p + f[0] * vec
                d = d + np.array(f[1:])[:, None] * vec
                psi = psi + np.array(fy) * yaw
            r = path.evaluate(float(t))
            assert r.p.tolist() == p.tolist()
            assert [r.v.tolist(), r.a.tolist(), r.j.tolist(), r.s.tolist()] == d.tolist()
            assert [r.psi, r.psi_dot, r.psi_ddot] == psi.tolist()
