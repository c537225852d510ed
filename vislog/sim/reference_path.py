"""The reference path of the landing: the flat outputs ``(p, ψ)`` over time, with derivatives.

The controller (:mod:`vislog.sim.controller`) tracks this path; it is not a recorded trajectory
(that is :class:`vislog.data.StampedPoses`). A path is a start configuration plus a sum of smooth
*terms*, so blends between segments are smooth by construction:

- :class:`BlendTerm` moves by ``Δp, Δψ`` over ``[t0, t0 + T]`` with a polynomial smooth step
  ``s(τ)``, ``τ = (t − t0)/T``: quintic minimum-jerk ``s = 10τ³ − 15τ⁴ + 6τ⁵`` (order 5,
  ``C²`` at the joints) or septic minimum-snap ``s = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷`` (order 7,
  ``C³``: velocity, acceleration and jerk vanish at both ends);
- :class:`RampTerm` ramps a velocity (and yaw rate) from 0 to ``v`` with the same smooth step and
  then keeps it: displacement ``v T S(τ)``, ``S = ∫ s``, and ``v (t − t0 − T/2)`` after the ramp.

A hover is a path without terms; a constant-rate descent is a :class:`RampTerm`.
The controller needs ``p, ṗ, p̈, p⃛`` and ``ψ, ψ̇`` (the snap and ``ψ̈`` are given as well).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# Coefficients (ascending powers of τ) of the smooth steps and of their integrals.
_STEP_COEFFS: dict[int, tuple[float, ...]] = {
    5: (0.0, 0.0, 0.0, 10.0, -15.0, 6.0),
    7: (0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0),
}


def _derivative_coeffs(c: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(i * c[i] for i in range(1, len(c))) or (0.0,)


def _integral_coeffs(c: tuple[float, ...]) -> tuple[float, ...]:
    return (0.0, *(c[i] / (i + 1) for i in range(len(c))))


def _horner(c: tuple[float, ...], x: float) -> float:
    acc = 0.0
    for ci in reversed(c):
        acc = acc * x + ci
    return acc


def _chain(c: tuple[float, ...], n: int) -> list[tuple[float, ...]]:
    out = [c]
    for _ in range(n):
        out.append(_derivative_coeffs(out[-1]))
    return out


_STEP_DERIVS = {order: _chain(c, 4) for order, c in _STEP_COEFFS.items()}
_RAMP_DERIVS = {order: _chain(_integral_coeffs(c), 5) for order, c in _STEP_COEFFS.items()}


def smoothstep(tau: float, order: int = 7) -> tuple[float, float, float, float, float]:
    """Smooth step ``s(τ)`` and its first four derivatives with respect to ``τ``.

    ``s = 0`` for ``τ ≤ 0`` and ``s = 1`` for ``τ ≥ 1`` (derivatives 0 there). ``order`` is 5
    (minimum jerk) or 7 (minimum snap).
    """
    if order not in _STEP_DERIVS:
        raise ValueError(f"smoothstep order must be 5 or 7, got {order}")
    if tau <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    if tau >= 1.0:
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    d = _STEP_DERIVS[order]
    return (
        _horner(d[0], tau),
        _horner(d[1], tau),
        _horner(d[2], tau),
        _horner(d[3], tau),
        _horner(d[4], tau),
    )


@dataclass(frozen=True, slots=True)
class FlatOutput:
    """Reference flat outputs at one time: position and heading with derivatives.

    Attributes
    ----------
    t_s : float
        Time, s.
    p, v, a, j, s : (3,) float64
        Position (m), velocity (m/s), acceleration (m/s²), jerk (m/s³) and snap (m/s⁴) in ``w``.
    psi, psi_dot, psi_ddot : float
        Heading (rad) and its first two derivatives.
    """

    t_s: float
    p: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray
    s: FloatArray
    psi: float
    psi_dot: float
    psi_ddot: float


class ReferencePath(Protocol):
    """Anything that gives the reference flat outputs at a time (old name ``Trajectory``)."""

    def evaluate(self, t_s: float) -> FlatOutput:
        """Reference at ``t_s`` seconds."""
        ...


def _vec3(v: object, name: str) -> FloatArray:
    arr = np.array(v, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True)
class BlendTerm:
    """Smooth move by ``delta_p_m`` (3,) and ``delta_psi_rad`` over ``[t0_s, t0_s + duration_s]``."""

    t0_s: float
    duration_s: float
    delta_p_m: FloatArray
    delta_psi_rad: float = 0.0
    order: int = 7

    def __post_init__(self) -> None:
        object.__setattr__(self, "delta_p_m", _vec3(self.delta_p_m, "BlendTerm.delta_p_m"))
        if not self.duration_s > 0.0:
            raise ValueError(f"BlendTerm.duration_s must be > 0, got {self.duration_s}")
        if self.order not in _STEP_COEFFS:
            raise ValueError(f"BlendTerm.order must be 5 or 7, got {self.order}")

    def contribution(self, t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Position factors ``(d⁰..d⁴ of Δp scale)`` and yaw factors ``(ψ, ψ̇, ψ̈)`` at ``t_s``."""
        f = _factors(_plan(self), t_s)
        return f, (f[0], f[1], f[2])


@dataclass(frozen=True, slots=True, kw_only=True)
class RampTerm:
    """Velocity (and yaw rate) ramped smoothly from 0 to ``velocity_mps`` over ``duration_s``, then held."""

    t0_s: float
    duration_s: float
    velocity_mps: FloatArray
    yaw_rate_radps: float = 0.0
    order: int = 7

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity_mps", _vec3(self.velocity_mps, "RampTerm.velocity_mps"))
        if not self.duration_s > 0.0:
            raise ValueError(f"RampTerm.duration_s must be > 0, got {self.duration_s}")
        if self.order not in _STEP_COEFFS:
            raise ValueError(f"RampTerm.order must be 5 or 7, got {self.order}")

    def contribution(self, t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Scale factors of ``velocity_mps`` for ``(d⁰..d⁴)`` and of the yaw rate for ``(ψ, ψ̇, ψ̈)``."""
        f = _factors(_plan(self), t_s)
        return f, (f[0], f[1], f[2])


#: One term of a :class:`CompositePath` as :meth:`CompositePath.evaluate` reads it:
#: ``(is_blend, t0, T, T², T³, T⁴, derivative coefficients (5), vector (3 floats), yaw)``.
_Plan = tuple[
    bool, float, float, float, float, float, list[tuple[float, ...]], float, float, float, float
]


def _plan(term: BlendTerm | RampTerm) -> _Plan:
    """The constants of ``term`` that :meth:`CompositePath.evaluate` uses (its arrays are
    read-only, so they are read once)."""
    T = term.duration_s
    if isinstance(term, BlendTerm):
        v0, v1, v2 = term.delta_p_m.tolist()
        derivs, yaw = _STEP_DERIVS[term.order], term.delta_psi_rad
    else:
        v0, v1, v2 = term.velocity_mps.tolist()
        derivs, yaw = _RAMP_DERIVS[term.order], term.yaw_rate_radps
    blend = isinstance(term, BlendTerm)
    return (blend, term.t0_s, T, T**2, T**3, T**4, derivs, v0, v1, v2, yaw)


def _factors(plan: _Plan, t_s: float) -> tuple[float, float, float, float, float]:
    """A term's factors ``(d⁰..d⁴)`` at ``t_s`` from its :func:`_plan`: of ``Δp`` for a
    :class:`BlendTerm` (the smooth step and its derivatives over ``Tⁿ``), of the velocity for a
    :class:`RampTerm` (the step's integral times ``T``, then the step and its derivatives over
    ``Tⁿ⁻¹``; ``T/2 + (t − t0 − T)`` once ramped)."""
    blend, t0, T, T2, T3, T4, c = plan[:7]
    tau = (t_s - t0) / T
    if blend:
        if tau <= 0.0:
            return 0.0, 0.0 / T, 0.0 / T2, 0.0 / T3, 0.0 / T4
        if tau >= 1.0:
            return 1.0, 0.0 / T, 0.0 / T2, 0.0 / T3, 0.0 / T4
        return (
            _horner(c[0], tau),
            _horner(c[1], tau) / T,
            _horner(c[2], tau) / T2,
            _horner(c[3], tau) / T3,
            _horner(c[4], tau) / T4,
        )
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return T * 0.5 + (t_s - t0 - T), 1.0, 0.0, 0.0, 0.0
    return (
        T * _horner(c[0], tau),
        _horner(c[1], tau),
        _horner(c[2], tau) / T,
        _horner(c[3], tau) / T2,
        _horner(c[4], tau) / T3,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class CompositePath:
    """Start configuration ``(p0_m, psi0_rad)`` plus the sum of smooth terms.

    Old name ``CompositeTrajectory``.

    Examples
    --------
    >>> path = CompositePath(p0_m=np.zeros(3), psi0_rad=0.0, terms=(
    ...     BlendTerm(t0_s=0.0, duration_s=2.0, delta_p_m=np.array([1.0, 0.0, 0.0])),))
    >>> float(path.evaluate(1.0).p[0]), float(path.evaluate(5.0).v[0])
    (0.5, 0.0)
    """

    p0_m: FloatArray
    psi0_rad: float
    terms: tuple[BlendTerm | RampTerm, ...] = ()
    _plans: tuple[_Plan, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0_m", _vec3(self.p0_m, "CompositePath.p0_m"))
        if not math.isfinite(self.psi0_rad):
            raise ValueError("CompositePath.psi0_rad must be finite")
        object.__setattr__(self, "_plans", tuple(_plan(term) for term in self.terms))

    def evaluate(self, t_s: float) -> FlatOutput:
        """Reference position and heading with derivatives at ``t_s`` seconds.

        Plain floats, summed term by term in a fixed order: each term's factors
        (:func:`_factors`, its ``contribution``) times its vector and yaw, added to ``p0``
        (position, ψ) and to zero (derivatives).
        """
        p0, p1, p2 = self.p0_m.tolist()
        v0 = v1 = v2 = a0 = a1 = a2 = j0 = j1 = j2 = s0 = s1 = s2 = 0.0
        psi, psi_d, psi_dd = float(self.psi0_rad), 0.0, 0.0
        for plan in self._plans:
            f0, f1, f2, f3, f4 = _factors(plan, t_s)
            x, y, z, yaw = plan[7:]
            p0 += f0 * x
            p1 += f0 * y
            p2 += f0 * z
            v0 += f1 * x
            v1 += f1 * y
            v2 += f1 * z
            a0 += f2 * x
            a1 += f2 * y
            a2 += f2 * z
            j0 += f3 * x
            j1 += f3 * y
            j2 += f3 * z
            s0 += f4 * x
            s1 += f4 * y
            s2 += f4 * z
            psi += f0 * yaw
            psi_d += f1 * yaw
            psi_dd += f2 * yaw
        rows = np.array([[p0, p1, p2], [v0, v1, v2], [a0, a1, a2], [j0, j1, j2], [s0, s1, s2]])
        return FlatOutput(
            t_s=float(t_s),
            p=rows[0],
            v=rows[1],
            a=rows[2],
            j=rows[3],
            s=rows[4],
            psi=psi,
            psi_dot=psi_d,
            psi_ddot=psi_dd,
        )


def hover_path(p_m: FloatArray, psi_rad: float) -> CompositePath:
    """Constant reference: hover at ``p_m`` (3,) with heading ``psi_rad`` (old name
    ``hover_trajectory``)."""
    return CompositePath(p0_m=p_m, psi0_rad=psi_rad, terms=())
