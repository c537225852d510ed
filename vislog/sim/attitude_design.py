"""Attitude gains designed for the actuator lags and the camera delay (scenario ``attitude_gains``).

The linearised roll (or pitch) loop of the controller (``docs/simulation.md`` §3 and §9, "Why
20 ms breaks the pure-vision loop"): the attitude law ``τ = −k_R e_R − k_Ω e_Ω`` with
``k_R = J ω_n²``, ``k_Ω = 2ζJω_n`` (:meth:`ControllerGains.from_bandwidths`) on the rigid
body ``J s²`` (the linearised eq. 11-13 of Shakernia et al., CDC 1999, about hover, without the
rotor's own damping), behind the servo and flapping first-order lags ``1/(τ_s s + 1)`` and
``1/(τ_f s + 1)``, the zero-order hold of the control tick (a delay ``h``, half a tick) and an
estimate of age ``a`` uniform over ``[L, L + T]`` (``L`` the delay of the estimate on arrival,
``T`` the period of the estimates). The proportional term sees the attitude predicted with the
estimate's rate, ``θ(t − a) + a θ̇(t − a)``, the damping term the estimate's rate ``θ̇(t − a)``.
``J`` cancels, so the open loop is

    G(s) = (ω_n² E_p(s) + 2ζω_n s E_d(s)) e^{−s h} / ((τ_s s + 1)(τ_f s + 1) s²),

with ``E_d(s) = E[e^{−s a}]`` and ``E_p(s) = E[e^{−s a}(1 + s a)]`` (the age averaged over the
frame: a describing-function view of the sampled loop), here in closed form. Without lags and
delays the phase margin is ``atan(2ζ x)``, ``x² = 2ζ² + sqrt(4ζ⁴ + 1)`` (the crossover
``ω_c = x ω_n``). The model leaves out the rotor's damping and is pessimistic against the
simulation (``benchmarks/latency_margin.py``): read its margin as a design figure.

``attitude_gains = "lag_aware"`` picks the largest roll/pitch ``ω_n`` (at most
``attitude_wn_radps``) whose loop keeps ``attitude_phase_margin_deg``, with the scenario's
``servo_tau_s``, ``flapping_tau_s`` and the observer's timing (:func:`attitude_timing`); the yaw
``ω_n`` and ``ζ`` are kept as given (no flapping lag acts on the tail rotor's yaw moment).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.errors import ConfigError
from vislog.sim.camera_clock import CameraClock
from vislog.sim.observers.base import Observer
from vislog.sim.scenario import Scenario

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

__all__ = [
    "AttitudeDesign",
    "attitude_design",
    "attitude_timing",
    "flown_bandwidths",
    "lag_aware_wn",
    "no_lag_phase_margin_deg",
    "roll_loop",
    "roll_loop_margin",
]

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

    Every gain crossover ``|G(jω)| = 1`` on ``[10⁻³, 10³] ω_n`` is found on a log grid and
    refined by bisection; the margin is the smallest over them, in ``[−180, 180)`` deg.
    """
    wn = float(loop["wn_radps"])
    w = np.geomspace(1e-3 * wn, 1e3 * wn, 1201)
    mag = np.log(np.abs(roll_loop(w, **loop)))
    idx = np.nonzero((mag[:-1] > 0.0) & (mag[1:] <= 0.0) | (mag[:-1] <= 0.0) & (mag[1:] > 0.0))[0]
    if idx.size == 0:
        raise ValueError("the roll loop has no gain crossover in [1e-3, 1e3] wn")
    lo, hi = np.log(w[idx]), np.log(w[idx + 1])
    sign_lo = np.sign(mag[idx])
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        m = np.log(np.abs(roll_loop(np.exp(mid), **loop)))
        same = np.sign(m) == sign_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    wc = np.exp(0.5 * (lo + hi))
    pm = (np.degrees(np.angle(roll_loop(wc, **loop))) + 360.0) % 360.0 - 180.0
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
    of ``wn_max_radps`` (down to :data:`MIN_WN_FRACTION` of it) finds the first ``ω_n`` that
    keeps the margin, then bisection to :data:`WN_RESOLUTION_RADPS` between it and the step
    above (where the margin is lost). Raises ``ValueError`` if no ``ω_n`` down to the floor keeps
    the margin. Cached: a campaign's flights share their design.
    """

    def ok(wn: float) -> bool:
        return roll_loop_margin(wn_radps=wn, **loop)[1] >= target_pm_deg

    if ok(wn_max_radps):
        return float(wn_max_radps)
    step = 0.01 * wn_max_radps
    hi = wn_max_radps
    for k in range(1, round((1.0 - MIN_WN_FRACTION) / 0.01) + 1):
        lo = wn_max_radps - k * step
        if ok(lo):
            while hi - lo > WN_RESOLUTION_RADPS:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return float(lo)
        hi = lo
    raise ValueError(
        f"no roll/pitch omega_n down to {MIN_WN_FRACTION * wn_max_radps:.3g} rad/s keeps "
        f"{target_pm_deg} deg of phase margin"
    )


def attitude_timing(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool = False
) -> tuple[float, float]:
    """``(delay_s, frame_s)`` of the attitude the controller uses, as the closed loops time it
    (:class:`~vislog.sim.camera_clock.CameraClock`): an observer whose attitude is its IMU's
    newest sample (the ``imu`` observer, timed or behind a delayed camera) has no camera delay
    and the IMU's period (0 if untimed); any other the camera's ``exposure_s / 2 +
    camera_latency_s`` (to the physics step) and the observer's period. ``ins_attitude``: the
    ship-deck loop, whose controller takes an ideal INS's attitude at each tick for an observer
    without an IMU (:mod:`vislog.sim.deck_loop`, "Attitude"): ``(0, 0)`` there."""
    clock = CameraClock(scenario, scenario.physics_hz, float(observer.rate_hz))
    imu = getattr(observer, "attitude_now", None) is not None
    if clock.imu_attitude(observer) or (ins_attitude and imu):
        rate = float(getattr(observer, "imu_rate_hz", 0.0))
        return 0.0, (1.0 / rate if rate > 0.0 else 0.0)
    if ins_attitude:
        return 0.0, 0.0
    return clock.delay_steps / scenario.physics_hz, 1.0 / float(observer.rate_hz)


@dataclass(frozen=True, slots=True, kw_only=True)
class AttitudeDesign:
    """The attitude gains of a flight (``summary.json``'s ``simulation.attitude_design``).

    ``wn_radps`` (roll, pitch, yaw) rad/s and ``zeta``: what the controller flies;
    ``delay_s``, ``frame_s``, ``hold_s``: the loop's timing (:func:`roll_loop`);
    ``phase_margin_deg`` and ``crossover_radps``: the roll loop's, with those gains;
    ``asked_phase_margin_deg``: the margin ``lag_aware`` was asked for (``None`` for ``fixed``).
    """

    mode: str
    wn_radps: tuple[float, float, float]
    zeta: float
    delay_s: float
    frame_s: float
    hold_s: float
    phase_margin_deg: float
    crossover_radps: float
    asked_phase_margin_deg: float | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "mode": self.mode,
            "wn_roll_pitch_radps": self.wn_radps[0],
            "wn_yaw_radps": self.wn_radps[2],
            "zeta": self.zeta,
            "model_delay_s": self.delay_s,
            "model_frame_s": self.frame_s,
            "model_hold_s": self.hold_s,
            "roll_phase_margin_deg": self.phase_margin_deg,
            "roll_crossover_radps": self.crossover_radps,
            "asked_phase_margin_deg": self.asked_phase_margin_deg,
        }


def flown_bandwidths(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool | None = None
) -> tuple[tuple[float, float, float], float]:
    """``((ω_n roll, pitch, yaw) rad/s, ζ)`` of :func:`attitude_design`, without computing the
    margin for ``fixed`` (the closed loops' gains; ``summary.json`` takes the whole design)."""
    if scenario.attitude_gains == "fixed":
        wn, wn_yaw = scenario.attitude_wn_radps, scenario.attitude_wn_yaw_radps
        return (wn, wn, wn_yaw), scenario.attitude_zeta
    d = attitude_design(scenario, observer, ins_attitude=ins_attitude)
    return d.wn_radps, d.zeta


def attitude_design(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool | None = None
) -> AttitudeDesign:
    """The attitude gains of ``scenario`` flown with ``observer`` (``attitude_gains`` key).

    ``ins_attitude`` (:func:`attitude_timing`): default, whether ``scenario`` lands on a
    moving deck (a ``[deck]`` table or ``deck_sea_state`` above 0).

    ``fixed``: ``attitude_wn_radps`` (roll, pitch), ``attitude_wn_yaw_radps``,
    ``attitude_zeta`` as given. ``lag_aware``: roll/pitch from :func:`lag_aware_wn`.

    Raises
    ------
    ConfigError
        When ``lag_aware`` finds no ``ω_n`` keeping ``attitude_phase_margin_deg``.
    """
    if ins_attitude is None:
        ins_attitude = scenario.deck is not None and scenario.deck.moving
    delay_s, frame_s = attitude_timing(scenario, observer, ins_attitude=ins_attitude)
    loop = {
        "zeta": scenario.attitude_zeta,
        "servo_tau_s": scenario.servo_tau_s,
        "flapping_tau_s": scenario.flapping_tau_s,
        "delay_s": delay_s,
        "frame_s": frame_s,
        "hold_s": 0.5 / scenario.control_hz,
    }
    wn = scenario.attitude_wn_radps
    asked = None
    if scenario.attitude_gains == "lag_aware":
        asked = scenario.attitude_phase_margin_deg
        try:
            wn = lag_aware_wn(asked, wn_max_radps=wn, **loop)
        except ValueError as exc:
            raise ConfigError(
                f"scenario: key 'attitude_phase_margin_deg': {exc} with this scenario's lags "
                'and camera delay; ask for a smaller margin or use attitude_gains = "fixed"'
            ) from None
    wc, pm = roll_loop_margin(wn_radps=wn, **loop)
    return AttitudeDesign(
        mode=scenario.attitude_gains,
        wn_radps=(wn, wn, scenario.attitude_wn_yaw_radps),
        zeta=scenario.attitude_zeta,
        delay_s=delay_s,
        frame_s=frame_s,
        hold_s=loop["hold_s"],
        phase_margin_deg=pm,
        crossover_radps=wc,
        asked_phase_margin_deg=asked,
    )
