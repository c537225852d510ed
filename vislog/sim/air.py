"""The air around the helicopter: mean wind, Dryden turbulence, 1-cosine gust, ground effect.

Pure numpy. Frames: world ``w`` NED; wind velocities are the velocity of the air in ``w``, m/s
(``docs/simulation.md`` §9 lists the sources, the simplifications and what is unverified).

**Dryden turbulence** (MIL-F-8785C §3.7 / MIL-HDBK-1797, low altitude ``h < 1000 ft``), frozen
field at the airspeed ``V``, one-sided spectra (``σ² = ∫₀^∞ Φ(ω) dω``, ω in rad/s)::

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²      (w: L_w, σ_w)

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,     (h in ft, clamped to ≥ 10 ft)
    σ_w = 0.1 W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
    W20 = 15 / 30 / 45 kt for light / moderate / severe

These are the spectra of the MIL shaping filters ``H_u = σ_u √(2L_u/(πV)) / (1 + (L_u/V) s)``
and ``H_v = σ_v √(L_v/(πV)) (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)²`` driven by white noise of
intensity π (one-sided convention: unit intensity would give ``σ²/π``). The generator
(:class:`DrydenTurbulence`) samples the filters' state exactly at the steps ``Δt``: with the
stationary state covariance ``P`` (``A P + P Aᵀ + π B Bᵀ = 0``) and ``Φ = exp(A Δt)``, the
discrete noise covariance is ``Q = P − Φ P Φᵀ``, and the state starts from ``N(0, P)``; so every
sample has the variance σ² and the sampled series has the autocovariance of the continuous
process at the lags ``k Δt``. Axes: ``u`` along the mean wind (horizontal), ``v`` horizontal to
its right, ``w`` down.

**Gust** (MIL-F-8785C, MathWorks "Discrete Wind Gust Model"): ``V(x) = (V_m / 2)(1 − cos(π x /
d_m))`` for ``0 ≤ x ≤ d_m``, 0 before, ``V_m`` after; ``x = V_ref (t − t_0)``.

**Ground effect** (Cheeseman & Bennett 1955, ARC R&M 3021, image-source model, hover, constant
power): ``T_IGE / T_OGE = 1 / (1 − (R / (4 z))²)``, ``z`` the rotor-hub height above the ground,
``R`` the rotor radius; held at its ``z/R = 0.5`` value (4/3) below, where the formula is not
valid (it is singular at ``z/R = 0.25``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

FT_M = 0.3048
KT_MPS = 0.514444
#: Wind at 20 ft per turbulence level (MIL-F-8785C low-altitude model), knots.
W20_KT = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}
TURBULENCE_LEVELS = tuple(W20_KT)
#: Altitude below which the low-altitude forms are held at their 10 ft values, m.
MIN_TURBULENCE_ALTITUDE_M = 10.0 * FT_M
#: Floor of the frozen-field airspeed ``V`` (the field is not defined in still air), m/s [E].
MIN_FROZEN_FIELD_SPEED_MPS = 2.0
#: Below this ``z/R`` the ground-effect ratio is held at its value there (4/3).
GROUND_EFFECT_MIN_Z_OVER_R = 0.5


def dryden_low_altitude(altitude_m: float, level: str) -> tuple[FloatArray, FloatArray]:
    """Intensities ``(σ_u, σ_v, σ_w)`` (m/s) and scale lengths ``(L_u, L_v, L_w)`` (m).

    MIL-F-8785C low-altitude model at ``altitude_m`` above ground (clamped to
    :data:`MIN_TURBULENCE_ALTITUDE_M` .. 1000 ft) for ``level`` in :data:`TURBULENCE_LEVELS`.
    """
    if level not in W20_KT:
        raise ValueError(f"turbulence must be one of {', '.join(TURBULENCE_LEVELS)}, got {level!r}")
    h_ft = min(max(altitude_m, MIN_TURBULENCE_ALTITUDE_M), 1000.0 * FT_M) / FT_M
    k = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * W20_KT[level] * KT_MPS
    sigma_uv = sigma_w / k**0.4
    L_uv = h_ft / k**1.2 * FT_M
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([L_uv, L_uv, h_ft * FT_M])


def dryden_psd(
    omega_radps: FloatArray, sigma_mps: float, L_m: float, V_mps: float, *, axis: str
) -> FloatArray:
    """One-sided Dryden spectrum ``Φ(ω)`` of ``axis`` ``"u"`` or ``"v"``/``"w"``, (m/s)² s/rad."""
    x = (L_m / V_mps) * np.asarray(omega_radps, dtype=np.float64)
    if axis == "u":
        return np.asarray(sigma_mps**2 * (2.0 * L_m / (math.pi * V_mps)) / (1.0 + x * x))
    if axis in ("v", "w"):
        base = sigma_mps**2 * L_m / (math.pi * V_mps)
        return np.asarray(base * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2)
    raise ValueError(f"axis must be 'u', 'v' or 'w', got {axis!r}")


def _filter(axis: str, sigma: float, T: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """State space ``(A, B, C)`` of the MIL shaping filter of ``axis`` with ``T = L / V``."""
    if axis == "u":
        A = np.array([[-1.0 / T]])
        B = np.array([1.0 / T])
        C = np.array([sigma * math.sqrt(2.0 * T / math.pi)])
        return A, B, C
    A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
    B = np.array([0.0, 1.0 / T**2])
    C = sigma * math.sqrt(T / math.pi) * np.array([1.0, math.sqrt(3.0) * T])
    return A, B, C


def _expm_repeated_pole(A: FloatArray, pole: float, dt: float) -> FloatArray:
    """``exp(A dt)`` for ``A`` whose only eigenvalue ``pole`` has ``(A − pole I)² = 0``."""
    n = A.shape[0]
    N = A - pole * np.eye(n)
    return np.asarray(math.exp(pole * dt) * (np.eye(n) + N * dt))


def _lyapunov(A: FloatArray, Q: FloatArray) -> FloatArray:
    """``P`` with ``A P + P Aᵀ + Q = 0`` (small ``A``: Kronecker form)."""
    n = A.shape[0]
    M = np.kron(np.eye(n), A) + np.kron(A, np.eye(n))
    P = np.linalg.solve(M, -Q.reshape(-1)).reshape(n, n)
    return np.asarray(0.5 * (P + P.T))


def _psd_sqrt(Q: FloatArray) -> FloatArray:
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    return np.asarray(V * np.sqrt(np.clip(w, 0.0, None)))


@dataclass(frozen=True, slots=True, kw_only=True)
class _Channel:
    Phi: FloatArray
    Qs: FloatArray
    Ps: FloatArray
    C: FloatArray


class DrydenTurbulence:
    """Exact-discretisation sampler of the three Dryden channels (module docstring).

    Parameters
    ----------
    sigma_mps, L_m : (3,) float
        Intensities and scale lengths of ``u, v, w`` (:func:`dryden_low_altitude`).
    V_mps : float
        Frozen-field airspeed, m/s (> 0).
    dt_s : float
        Sample step, s.
    rng : numpy.random.Generator
        Source of the driving noise (and of the stationary start).
    n_series : int
        Independent realisations stepped side by side (rows of :meth:`step`'s output).
    """

    def __init__(
        self,
        sigma_mps: FloatArray,
        L_m: FloatArray,
        V_mps: float,
        dt_s: float,
        rng: np.random.Generator,
        *,
        n_series: int = 1,
    ) -> None:
        if not (V_mps > 0.0 and dt_s > 0.0):
            raise ValueError(f"V_mps and dt_s must be > 0, got {V_mps}, {dt_s}")
        self.rng = rng
        self.channels: list[_Channel] = []
        self.x: list[FloatArray] = []
        for axis, sigma, L in zip("uvw", sigma_mps, L_m, strict=True):
            T = float(L) / V_mps
            A, B, C = _filter(axis, float(sigma), T)
            P = _lyapunov(A, math.pi * np.outer(B, B))
            Phi = _expm_repeated_pole(A, -1.0 / T, dt_s)
            Q = P - Phi @ P @ Phi.T
            ch = _Channel(Phi=Phi, Qs=_psd_sqrt(Q), Ps=_psd_sqrt(P), C=C)
            self.channels.append(ch)
            n = A.shape[0]
            self.x.append(rng.standard_normal((n_series, n)) @ ch.Ps.T)

    def current(self) -> FloatArray:
        """The present gust velocities ``(n_series, 3)`` (u, v, w), m/s."""
        return np.stack([x @ ch.C for x, ch in zip(self.x, self.channels, strict=True)], axis=1)

    def step(self) -> FloatArray:
        """Advance one ``dt_s``; the new gust velocities ``(n_series, 3)``, m/s."""
        for i, ch in enumerate(self.channels):
            x = self.x[i]
            noise = self.rng.standard_normal(x.shape)
            self.x[i] = x @ ch.Phi.T + noise @ ch.Qs.T
        return self.current()

    def series(self, n_steps: int) -> FloatArray:
        """``(n_series, n_steps, 3)``: the present sample and the next ``n_steps − 1``."""
        out = np.empty((self.x[0].shape[0], n_steps, 3))
        out[:, 0] = self.current()
        for k in range(1, n_steps):
            out[:, k] = self.step()
        return out


def one_minus_cosine_gust(x_m: FloatArray, amplitude_mps: float, length_m: float) -> FloatArray:
    """The 1-cosine gust ``V(x)`` (module docstring) at distances ``x_m`` since its start, m/s."""
    x = np.asarray(x_m, dtype=np.float64)
    inside = 0.5 * amplitude_mps * (1.0 - np.cos(np.pi * np.clip(x, 0.0, length_m) / length_m))
    return np.asarray(np.where(x < 0.0, 0.0, np.where(x > length_m, amplitude_mps, inside)))


def ground_effect_ratio(z_m: float, radius_m: float) -> float:
    """Cheeseman-Bennett ``T_IGE / T_OGE`` at rotor height ``z_m`` above ground (module doc)."""
    z = max(z_m, GROUND_EFFECT_MIN_Z_OVER_R * radius_m)
    r = radius_m / (4.0 * z)
    return 1.0 / (1.0 - r * r)


def wind_vector_w(speed_mps: float, from_deg: float) -> FloatArray:
    """Horizontal air velocity in ``w`` (NED) of a wind of ``speed_mps`` blowing FROM
    ``from_deg`` (degrees clockwise from north, meteorological): from 0° it blows toward south."""
    a = math.radians(from_deg)
    return np.array([-speed_mps * math.cos(a), -speed_mps * math.sin(a), 0.0])
