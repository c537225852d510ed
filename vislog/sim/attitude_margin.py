"""The linearised roll loop of the attitude controller and its phase margin (pure numpy).

The model, ``G(s)``, its closed-form age averages and the no-lag margin are described in
:mod:`vislog.sim.attitude_design`, which designs the ``lag_aware`` gains with these functions
(``benchmarks/latency_margin.py`` prints them). Shapes: frequencies (K,) rad/s; times s;
margins deg. Kept below :mod:`vislog.sim.scenario`, which checks ``attitude_phase_margin_deg``
against :func:`no_lag_phase_margin_deg`.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

__all__ = ["lag_aware_wn", "no_lag_phase_margin_deg", "roll_loop", "roll_loop_margin"]

#: Lowest roll/pitch ω_n :func:`lag_aware_wn` considers, as a fraction of the asked one.
MIN_WN_FRACTION = 0.05
#: Resolution of the ``lag_aware`` search, rad/s.
WN_RESOLUTION_RADPS = 1e-3


def _age_means(s: ComplexArray, age0_s: float, span_s: float) -> tuple[ComplexArray, ComplexArray]:
    """``(E_p, E_d)`` of the module docstring for ``a`` uniform on ``[age0_s, age0_s + span_s]``."""
    e0 = np.exp(-s * age0_s)
    if span_s <= 0.0:
        return e0 * (1.0 + s * age0_s), e0
    e1 = np.exp(-s * (age0_s + span_s))
    e_d = (e0 - e1) / (s * span_s)
    # E[a e^{-sa}] from the antiderivative -e^{-sa} (a/s + 1/s^2).
    e_a = (e0 * (age0_s / s + 1.0 / s**2) - e1 * ((age0_s + span_s) / s + 1.0 / s**2)) / span_s
    return e_d + s * e_a, e_d


def roll_loop(
    w_radps: FloatArray,
    *,
    wn_radps: float,
    zeta: float,
    servo_tau_s: float = 0.0,
    flapping_tau_s: float = 0.0,
    delay_s: float = 0.0,
    frame_s: float = 0.0,
    hold_s: float = 0.0,
) -> ComplexArray:
    """Open-loop frequency response ``G(jω)`` (module docstring) at ``w_radps`` (K,) rad/s > 0.

    ``delay_s`` (``L``) and ``frame_s`` (``T``): the estimate's age on arrival and the period
    of the estimates, s; ``hold_s``: the control hold's delay, s. Returns (K,) complex.
    """
    w = np.asarray(w_radps, dtype=np.float64)
    s = np.asarray(1j * w, dtype=np.complex128)
    e_p, e_d = _age_means(s, delay_s, frame_s)
    lags = 1.0 / ((servo_tau_s * s + 1.0) * (flapping_tau_s * s + 1.0))
    pd = wn_radps**2 * e_p + 2.0 * zeta * wn_radps * s * e_d
    return np.asarray(pd * np.exp(-s * hold_s) * lags / s**2, dtype=np.complex128)


def roll_loop_margin(**loop: float) -> tuple[float, float]:
    """``(crossover rad/s, phase margin deg)`` of :func:`roll_loop` (its keyword arguments).

    Every gain crossover ``|G(jω)| = 1`` on ``[10⁻³, 10²] ω_n`` is found on a log grid (dense
    enough that the delays turn the phase by less than 0.3 rad between samples) and refined by
    bisection. The phase is unwrapped from the low-frequency end (``−180°`` plus the PD's lead,
    the double integrator's), so a delay that turns it past ``−360°`` is not mistaken for a
    margin; the margin is ``180° +`` that phase, the smallest over the crossovers.
    """
    wn = float(loop["wn_radps"])
    lag_s = sum(float(loop.get(k, 0.0)) for k in ("delay_s", "frame_s", "hold_s"))
    w_max = 1e2 * wn
    n = int(min(max(1201, math.ceil(math.log(1e5) * w_max * lag_s / 0.3)), 200_000))
    w = np.geomspace(1e-3 * wn, w_max, n)
    G = roll_loop(w, **loop)
    phase = np.unwrap(np.angle(G))
    phase -= 2.0 * np.pi * np.round((phase[0] + np.pi) / (2.0 * np.pi))
    mag = np.log(np.abs(G))
    idx = np.nonzero((mag[:-1] > 0.0) & (mag[1:] <= 0.0) | (mag[:-1] <= 0.0) & (mag[1:] > 0.0))[0]
    if idx.size == 0:
        raise ValueError("the roll loop has no gain crossover in [1e-3, 1e2] wn")
    lo, hi = np.log(w[idx]), np.log(w[idx + 1])
    sign_lo = np.sign(mag[idx])
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        m = np.log(np.abs(roll_loop(np.exp(mid), **loop)))
        same = np.sign(m) == sign_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    wc = np.exp(0.5 * (lo + hi))
    ph = phase[idx] + np.angle(roll_loop(wc, **loop) / G[idx])
    pm = 180.0 + np.degrees(ph)
    i = int(np.argmin(pm))
    return float(wc[i]), float(pm[i])


def no_lag_phase_margin_deg(zeta: float) -> float:
    """Phase margin of ``(ω_n² + 2ζω_n s)/s²`` (no lag, no delay): ``atan(2ζx)``, deg."""
    x = math.sqrt(2.0 * zeta**2 + math.sqrt(4.0 * zeta**4 + 1.0))
    return math.degrees(math.atan(2.0 * zeta * x))


@functools.lru_cache(maxsize=256)
def lag_aware_wn(target_pm_deg: float, *, wn_max_radps: float, **loop: float) -> float:
    """Largest ``ω_n ≤ wn_max_radps`` whose :func:`roll_loop_margin` is ``≥ target_pm_deg``.

    ``loop``: the other keyword arguments of :func:`roll_loop`. A descending scan in 1 % steps
    of ``wn_max_radps`` down to :data:`MIN_WN_FRACTION` of it, then by halving (down to
    ``1e-6 wn_max_radps``: as ``ω_n → 0`` the lags and delays stop mattering and the margin
    tends to :func:`no_lag_phase_margin_deg`), finds the first ``ω_n`` that keeps the margin;
    bisection then narrows it to :data:`WN_RESOLUTION_RADPS` (or 0.1 % of it) against the step
    above, where the margin is lost. Cached: a campaign's flights share their design. Raises
    ``ValueError`` if no ``ω_n`` of the scan keeps the margin.
    """

    def ok(wn: float) -> bool:
        return roll_loop_margin(wn_radps=wn, **loop)[1] >= target_pm_deg

    if ok(wn_max_radps):
        return float(wn_max_radps)
    steps = [
        wn_max_radps * (1.0 - 0.01 * k) for k in range(1, round((1 - MIN_WN_FRACTION) / 0.01) + 1)
    ]
    steps += [wn_max_radps * MIN_WN_FRACTION * 0.5**k for k in range(1, 16)]
    hi = wn_max_radps
    for lo in steps:
        if ok(lo):
            tol = min(WN_RESOLUTION_RADPS, 1e-3 * lo)
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return float(lo)
        hi = lo
    raise ValueError(
        f"no roll/pitch omega_n down to {steps[-1]:.3g} rad/s keeps {target_pm_deg} deg of "
        "phase margin"
    )
